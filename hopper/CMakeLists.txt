# milltwin::hopper — the vibrating miniature hopper: a powder-scale twin on the DEM engine
# (hopper files, the scene, fill and settling, the discharge run, its files and plots).
add_library(milltwin_hopper src/config.cpp src/run.cpp src/settled.cpp)
add_library(milltwin::hopper ALIAS milltwin_hopper)
target_include_directories(milltwin_hopper PUBLIC include)
target_link_libraries(milltwin_hopper PUBLIC milltwin::dem PRIVATE milltwin::config milltwin::contact milltwin::plot tomlplusplus::tomlplusplus)
