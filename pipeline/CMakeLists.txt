# Composes replay, signal and store: settings (TOML), one burst's analysis, its record and its pictures.
add_library(milltwin_pipeline src/settings.cpp src/analyse.cpp src/figures.cpp)
add_library(milltwin::pipeline ALIAS milltwin_pipeline)
target_include_directories(milltwin_pipeline PUBLIC include)
target_link_libraries(milltwin_pipeline PUBLIC milltwin::base milltwin::replay milltwin::signal milltwin::store milltwin::plot
                                        PRIVATE milltwin::config)
