# Synthetic drive bursts: the generator of the bundled sample data (data/bursts)
# and of test inputs.
add_library(milltwin_synth synth/src/drive_burst.cpp)
add_library(milltwin::synth ALIAS milltwin_synth)
target_include_directories(milltwin_synth PUBLIC synth/include)

add_executable(milltwin-gen-bursts gen_bursts.cpp)
target_link_libraries(milltwin-gen-bursts PRIVATE milltwin::synth)

# Synthetic rolling-ball tracks (configs/calibration, docs/calibration.md).
add_executable(milltwin-gen-rolling-track gen_rolling_track.cpp)
target_link_libraries(milltwin-gen-rolling-track PRIVATE milltwin::calibrate)

# Synthetic drive bursts made by the twin (data/bursts/twin-synthetic-loads, docs/calibration.md).
add_executable(milltwin-gen-twin-bursts gen_twin_bursts.cpp)
target_link_libraries(milltwin-gen-twin-bursts PRIVATE milltwin::twin)
