# The pipeline's settings ([csv] [signal] [store] [batch]) read through milltwin::config.
milltwin_test(test_pipeline SOURCES test_settings.cpp LIBS milltwin::pipeline milltwin::config)
