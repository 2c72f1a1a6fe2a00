# Benchmarks are programs, not tests: run bench/run.sh (docs/benchmarks.md).
add_executable(bench_replay bench_replay.cpp)
target_link_libraries(bench_replay PRIVATE milltwin::pipeline benchmark::benchmark)
target_compile_definitions(bench_replay PRIVATE MILLTWIN_DATA_DIR="${PROJECT_SOURCE_DIR}/data")

# The DEM engine's throughput on the attritor bed and its scaled-up versions
# (bench/dem_liggghts.sh also runs the same bed in LIGGGHTS).
if(TARGET milltwin::dem)
  add_executable(bench_dem bench_dem.cpp)
  target_link_libraries(bench_dem PRIVATE milltwin::dem)
  # a rotating drum of primitive walls, the scene bench/drum_liggghts.sh runs in both engines
  add_executable(bench_drum bench_drum.cpp)
  target_link_libraries(bench_drum PRIVATE milltwin::dem)
endif()
