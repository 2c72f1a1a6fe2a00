# Acquisition: register map (pure), source URLs, the polling thread (libmodbus, Asio), and
# the burst simulator (a Modbus server serving a recorded burst: `milltwin simulate`).
add_library(milltwin_acquire src/registers.cpp src/source.cpp src/modbus_tcp.cpp src/acquisition.cpp src/simulator.cpp
                             src/register_config.cpp)  # [registers.*] of a TOML file
add_library(milltwin::acquire ALIAS milltwin_acquire)
target_include_directories(milltwin_acquire PUBLIC include)
find_package(Threads REQUIRED)
target_link_libraries(milltwin_acquire PUBLIC Threads::Threads milltwin::replay milltwin::config
                                       PRIVATE Boost::headers PkgConfig::MODBUS)
