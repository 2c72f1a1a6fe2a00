# Tiny runnable examples, one per library.
add_executable(dem_hello dem_hello.cpp)
target_link_libraries(dem_hello PRIVATE milltwin::dem)
