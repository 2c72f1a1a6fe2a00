# milltwin::plot — SVG figures (round ticks, grid, log axes, legends) for the twins' and the
# replay's pictures. Links nothing: it knows no mill, burst or store.
add_library(milltwin_plot src/plot.cpp)
add_library(milltwin::plot ALIAS milltwin_plot)
target_include_directories(milltwin_plot PUBLIC include)
