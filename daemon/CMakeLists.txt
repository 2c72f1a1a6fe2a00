# milltwind: the live daemon. A thin executable over milltwin_daemon (docs/daemon.md).
# The dashboard page (daemon/web/) compiled into the library as byte arrays.
set(MILLTWIN_WEB_FILES index.html static/dashboard.js static/dashboard.css
    static/vendor/uplot/uPlot.iife.min.js static/vendor/uplot/uPlot.min.css static/vendor/uplot/LICENSE)
set(web_sources "")
foreach(f IN LISTS MILLTWIN_WEB_FILES)
  list(APPEND web_sources "${CMAKE_CURRENT_SOURCE_DIR}/web/${f}")
endforeach()
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/dashboard_assets.cpp
  COMMAND ${CMAKE_COMMAND} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/dashboard_assets.cpp
          -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/web "-DFILES=${MILLTWIN_WEB_FILES}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/web/embed.cmake
  DEPENDS ${web_sources} ${CMAKE_CURRENT_SOURCE_DIR}/web/embed.cmake
  COMMENT "Embedding the dashboard page"
  VERBATIM)

add_library(milltwin_daemon src/settings.cpp src/daemon.cpp src/batch.cpp src/live.cpp src/writer.cpp src/twin_worker.cpp src/routes.cpp src/http.cpp src/metrics.cpp src/health.cpp src/instance.cpp
                            src/api_extra.cpp src/rollup.cpp
                            src/dashboard.cpp ${CMAKE_CURRENT_BINARY_DIR}/dashboard_assets.cpp)
add_library(milltwin::daemon ALIAS milltwin_daemon)
target_include_directories(milltwin_daemon PUBLIC include)
target_link_libraries(milltwin_daemon PUBLIC milltwin::acquire milltwin::pipeline Boost::headers
                                      PRIVATE milltwin::config milltwin::twin milltwin::calibrate nlohmann_json::nlohmann_json)
set_property(SOURCE src/metrics.cpp APPEND PROPERTY COMPILE_DEFINITIONS MILLTWIN_VERSION="${PROJECT_VERSION}")

add_executable(milltwind src/main.cpp)
target_link_libraries(milltwind PRIVATE milltwin::daemon CLI11::CLI11)
target_compile_definitions(milltwind PRIVATE MILLTWIN_VERSION="${PROJECT_VERSION}")
if(SYSTEMD_FOUND)
  target_compile_definitions(milltwind PRIVATE MILLTWIN_HAVE_SYSTEMD=1)
  target_link_libraries(milltwind PRIVATE PkgConfig::SYSTEMD)
endif()
