# Scale-up by the milling dose (docs/science.md §2): pure arithmetic with uncertainties.
add_library(milltwin_scaleup src/scaleup.cpp)
add_library(milltwin::scaleup ALIAS milltwin_scaleup)
target_include_directories(milltwin_scaleup PUBLIC include)
