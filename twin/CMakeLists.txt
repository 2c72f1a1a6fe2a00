# milltwin::twin — mill twins on the DEM engine: TOML mill files, the scene, settling and
# restart files, the measuring run, its files and plots, and the burst comparison.
find_package(Threads REQUIRED)
add_library(milltwin_twin src/config.cpp src/twin.cpp src/outputs.cpp src/ensemble.cpp src/convergence.cpp src/result_json.cpp)
add_library(milltwin::twin ALIAS milltwin_twin)
target_include_directories(milltwin_twin PUBLIC include)
target_link_libraries(milltwin_twin PUBLIC milltwin::dem milltwin::base nlohmann_json::nlohmann_json PRIVATE milltwin::config milltwin::contact milltwin::plot milltwin::replay milltwin::signal tomlplusplus::tomlplusplus Threads::Threads)
