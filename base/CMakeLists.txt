# milltwin::base — what every module shares: Result (a value or an error naming the place).
add_library(milltwin_base INTERFACE)
add_library(milltwin::base ALIAS milltwin_base)
target_include_directories(milltwin_base INTERFACE include)
