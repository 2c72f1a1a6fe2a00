milltwin_test(test_calibrate SOURCES test_calibrate.cpp LIBS milltwin::calibrate milltwin::twin nlohmann_json::nlohmann_json)
add_dependencies(test_calibrate milltwin)
