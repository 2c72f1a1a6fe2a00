milltwin_test(test_replay SOURCES test_csv_burst.cpp LIBS milltwin::replay milltwin::synth)
