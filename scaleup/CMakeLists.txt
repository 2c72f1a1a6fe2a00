# Scale-up by the milling dose (docs/science.md §2): pure arithmetic with uncertainties.
add_library(milltwin_scaleup src/scaleup.cpp src/dose_models.cpp)
add_library(milltwin::scaleup ALIAS milltwin_scaleup)
target_include_directories(milltwin_scaleup PUBLIC include)
target_link_libraries(milltwin_scaleup PUBLIC milltwin::base)

# The experiment files of `milltwin scaleup` (docs/scaleup.md): E_d from a value, a twin
# result or a twin run (the caller runs it). Apart from milltwin::scaleup, which stays pure.
add_library(milltwin_scaleup_experiment src/experiment.cpp)
add_library(milltwin::scaleup_experiment ALIAS milltwin_scaleup_experiment)
target_link_libraries(milltwin_scaleup_experiment PUBLIC milltwin::scaleup milltwin::twin
                                                  PRIVATE milltwin::config nlohmann_json::nlohmann_json)
