milltwin_test(test_replay SOURCES test_csv_burst.cpp test_gaps.cpp LIBS milltwin::replay milltwin::synth)
