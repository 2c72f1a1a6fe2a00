milltwin_test(test_cli SOURCES test_cli.cpp LIBS milltwin::synth nlohmann_json::nlohmann_json)
add_dependencies(test_cli milltwin)
milltwin_test(test_cli_guards SOURCES test_dem_guards.cpp test_cli_input.cpp ${PROJECT_SOURCE_DIR}/cli/src/dem_stability.cpp
              LIBS milltwin::twin nlohmann_json::nlohmann_json)
target_include_directories(test_cli_guards PRIVATE ${PROJECT_SOURCE_DIR}/cli/src)
add_dependencies(test_cli_guards milltwin)
