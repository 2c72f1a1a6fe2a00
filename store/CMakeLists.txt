add_library(milltwin_store src/store.cpp)
add_library(milltwin::store ALIAS milltwin_store)
target_include_directories(milltwin_store PUBLIC include)
target_link_libraries(milltwin_store PRIVATE SQLite::SQLite3)
