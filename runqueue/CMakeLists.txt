# The run queue: many independent milltwin jobs on this machine's cores or a Slurm job
# array, results cached by fingerprint. Knows nothing of mills (see cli/ for the jobs).
add_library(milltwin_runqueue src/runqueue.cpp src/local.cpp src/slurm.cpp)
add_library(milltwin::runqueue ALIAS milltwin_runqueue)
target_include_directories(milltwin_runqueue PUBLIC include)
target_link_libraries(milltwin_runqueue PRIVATE milltwin::config)
