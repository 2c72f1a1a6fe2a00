# milltwin::config — the one TOML reader: typed, ranged lookups collecting every error with
# FILE:LINE and the key, --set overrides, unknown keys refused (config.hpp).
add_library(milltwin_config src/config.cpp)
add_library(milltwin::config ALIAS milltwin_config)
target_include_directories(milltwin_config PUBLIC include)
target_link_libraries(milltwin_config PUBLIC milltwin::base tomlplusplus::tomlplusplus)
