milltwin_test(test_cli SOURCES test_cli.cpp LIBS milltwin::synth nlohmann_json::nlohmann_json)
add_dependencies(test_cli milltwin)
