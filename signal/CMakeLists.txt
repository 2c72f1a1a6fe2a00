add_library(milltwin_signal
  src/rolling.cpp
  src/period.cpp
  src/burst.cpp
  src/trend.cpp)
add_library(milltwin::signal ALIAS milltwin_signal)
target_include_directories(milltwin_signal PUBLIC include)
target_link_libraries(milltwin_signal PRIVATE PkgConfig::FFTW3 Eigen3::Eigen)
