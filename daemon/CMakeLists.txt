# milltwind: the live daemon. A thin executable over milltwin_daemon (docs/daemon.md).
add_library(milltwin_daemon src/settings.cpp src/daemon.cpp src/http.cpp src/metrics.cpp src/health.cpp src/instance.cpp src/api_extra.cpp)
add_library(milltwin::daemon ALIAS milltwin_daemon)
target_include_directories(milltwin_daemon PUBLIC include)
target_link_libraries(milltwin_daemon PUBLIC milltwin::acquire milltwin::pipeline Boost::headers
                                      PRIVATE milltwin::twin tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json)
set_property(SOURCE src/metrics.cpp APPEND PROPERTY COMPILE_DEFINITIONS MILLTWIN_VERSION="${PROJECT_VERSION}")

add_executable(milltwind src/main.cpp)
target_link_libraries(milltwind PRIVATE milltwin::daemon CLI11::CLI11)
target_compile_definitions(milltwind PRIVATE MILLTWIN_VERSION="${PROJECT_VERSION}")
if(SYSTEMD_FOUND)
  target_compile_definitions(milltwind PRIVATE MILLTWIN_HAVE_SYSTEMD=1)
  target_link_libraries(milltwind PRIVATE PkgConfig::SYSTEMD)
endif()
