# LIGGGHTS decks from constant-speed attritor twins, and their outputs read back.
add_library(milltwin_liggghts src/export.cpp src/import.cpp)
add_library(milltwin::liggghts ALIAS milltwin_liggghts)
target_include_directories(milltwin_liggghts PUBLIC include)
target_link_libraries(milltwin_liggghts PUBLIC milltwin::twin PRIVATE nlohmann_json::nlohmann_json)
