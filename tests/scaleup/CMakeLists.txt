milltwin_test(test_scaleup SOURCES test_scaleup.cpp LIBS milltwin::scaleup nlohmann_json::nlohmann_json)
add_dependencies(test_scaleup milltwin)
