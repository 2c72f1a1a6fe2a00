# The `milltwin` command: thin; each subcommand is a Command struct over the libraries (src/command.hpp).
add_executable(milltwin src/main.cpp src/replay_commands.cpp src/replay_cmd.cpp src/trend_cmd.cpp src/term.cpp
                        src/simulate_cmd.cpp src/dem_cmd.cpp src/scaleup_cmd.cpp src/share.cpp src/calibrate_cmd.cpp
                        src/dem_stability.cpp src/queue_cmd.cpp src/liggghts_cmd.cpp)  # the time-step and energy-balance guards of dem run/compare
target_include_directories(milltwin PRIVATE src)
include(GNUInstallDirs)
# No source path is compiled in: the bundled data is found at run time (src/share.hpp).
target_compile_definitions(milltwin PRIVATE MILLTWIN_INSTALL_DATA_DIR="${CMAKE_INSTALL_FULL_DATADIR}/milltwin/data"
                                            MILLTWIN_VERSION="${PROJECT_VERSION}")
target_link_libraries(milltwin PRIVATE milltwin::pipeline milltwin::acquire milltwin::dem milltwin::twin
                                       milltwin::scaleup_experiment milltwin::calibrate milltwin::runqueue milltwin::liggghts
                                       CLI11::CLI11 nlohmann_json::nlohmann_json)
target_sources(milltwin PRIVATE src/hopper_cmd.cpp src/calibrate_hopper_cmd.cpp)  # hopper run, calibrate hopper
target_sources(milltwin PRIVATE src/calibrate_queue.cpp)  # calibrate drive's twins as run-queue jobs
target_link_libraries(milltwin PRIVATE milltwin::hopper milltwin::contact)
