# Acquisition: register map (pure), source URLs, the polling thread (libmodbus, Asio).
add_library(milltwin_acquire src/registers.cpp src/source.cpp src/modbus_tcp.cpp src/acquisition.cpp)
add_library(milltwin::acquire ALIAS milltwin_acquire)
target_include_directories(milltwin_acquire PUBLIC include)
find_package(Threads REQUIRED)
target_link_libraries(milltwin_acquire PUBLIC Threads::Threads
                                       PRIVATE milltwin::replay Boost::headers PkgConfig::MODBUS)
