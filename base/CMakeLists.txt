# milltwin::base — what every module shares: Result (a value or an error naming the place)
# the Debug-only floating-point trap of the engine's steps (fp_trap.hpp) and the FNV-1a hash
# of every fingerprint (fnv1a.hpp), and the sample mean and std (sample_stats.hpp).
add_library(milltwin_base INTERFACE)
add_library(milltwin::base ALIAS milltwin_base)
target_include_directories(milltwin_base INTERFACE include)
option(MILLTWIN_TRAP_FP "Debug builds: SIGFPE at the first invalid operation, division by zero or overflow in an engine step" ON)
if(MILLTWIN_TRAP_FP)
  target_compile_definitions(milltwin_base INTERFACE $<$<CONFIG:Debug>:MILLTWIN_TRAP_FP>)
endif()
