milltwin_test(test_store SOURCES test_store.cpp LIBS milltwin::store SQLite::SQLite3)
milltwin_test(test_store_rollup SOURCES test_rollup.cpp LIBS milltwin::store SQLite::SQLite3)
