add_library(milltwin_replay src/csv_burst.cpp src/gaps.cpp)
add_library(milltwin::replay ALIAS milltwin_replay)
target_include_directories(milltwin_replay PUBLIC include)
target_link_libraries(milltwin_replay PRIVATE OpenSSL::Crypto)
