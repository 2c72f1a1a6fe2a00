# The one TOML reader: ranges, unknown keys and tables, where each key was set.
milltwin_test(test_config SOURCES test_config.cpp LIBS milltwin::config)
