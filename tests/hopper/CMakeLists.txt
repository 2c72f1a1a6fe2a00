milltwin_test(test_hopper
  SOURCES test_hopper.cpp
  LIBS milltwin::hopper milltwin::calibrate)
