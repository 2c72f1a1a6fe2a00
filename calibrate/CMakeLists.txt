# milltwin::calibrate — fits interaction parameters to experiments (docs/calibration.md).
pkg_check_modules(NLOPT REQUIRED IMPORTED_TARGET nlopt)
add_library(milltwin_calibrate src/rocking.cpp src/track.cpp src/experiment.cpp src/fit.cpp src/report.cpp src/drive.cpp src/drive_track.cpp src/hopper_fit.cpp)
add_library(milltwin::calibrate ALIAS milltwin_calibrate)
target_include_directories(milltwin_calibrate PUBLIC include)
target_link_libraries(milltwin_calibrate PUBLIC milltwin::dem PRIVATE milltwin::config milltwin::contact milltwin::twin milltwin::hopper milltwin::plot milltwin::replay milltwin::signal PkgConfig::NLOPT tomlplusplus::tomlplusplus Eigen3::Eigen)
