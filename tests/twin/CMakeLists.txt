milltwin_test(test_twin SOURCES test_twin.cpp LIBS milltwin::twin)
