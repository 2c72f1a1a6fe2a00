milltwin_test(test_signal
  SOURCES test_rolling.cpp test_period.cpp test_burst.cpp test_trend.cpp
  LIBS milltwin::signal)
