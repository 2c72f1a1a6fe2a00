milltwin_test(test_acquire SOURCES test_registers.cpp test_source.cpp LIBS milltwin::acquire)
