milltwin_test(test_store SOURCES test_store.cpp LIBS milltwin::store SQLite::SQLite3)
