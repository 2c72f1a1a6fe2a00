# The `milltwin` command: thin; each subcommand is a function over the libraries.
add_executable(milltwin src/main.cpp src/replay_cmd.cpp src/trend_cmd.cpp src/term.cpp src/simulate_cmd.cpp src/dem_cmd.cpp src/scaleup_cmd.cpp src/share.cpp src/calibrate_cmd.cpp)
target_link_libraries(milltwin PRIVATE milltwin::pipeline nlohmann_json::nlohmann_json)
target_include_directories(milltwin PRIVATE src)
include(GNUInstallDirs)
# No source path is compiled in: the bundled data is found at run time (src/share.hpp).
target_compile_definitions(milltwin PRIVATE MILLTWIN_INSTALL_DATA_DIR="${CMAKE_INSTALL_FULL_DATADIR}/milltwin/data"
                                            MILLTWIN_VERSION="${PROJECT_VERSION}")
target_link_libraries(milltwin PRIVATE CLI11::CLI11)
target_link_libraries(milltwin PRIVATE milltwin::acquire PkgConfig::MODBUS)
target_link_libraries(milltwin PRIVATE milltwin::dem)
target_link_libraries(milltwin PRIVATE milltwin::scaleup tomlplusplus::tomlplusplus)
target_link_libraries(milltwin PRIVATE milltwin::twin)
target_link_libraries(milltwin PRIVATE milltwin::calibrate)
target_sources(milltwin PRIVATE src/dem_stability.cpp)  # the time-step and energy-balance guards of dem run/compare
target_sources(milltwin PRIVATE src/hopper_cmd.cpp src/calibrate_hopper_cmd.cpp)  # milltwin hopper run, calibrate hopper
target_link_libraries(milltwin PRIVATE milltwin::hopper)
