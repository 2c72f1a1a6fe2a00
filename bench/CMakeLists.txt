# Benchmarks are programs, not tests: run bench/run.sh (docs/benchmarks.md).
add_executable(bench_replay bench_replay.cpp)
target_link_libraries(bench_replay PRIVATE milltwin::pipeline benchmark::benchmark)
target_compile_definitions(bench_replay PRIVATE MILLTWIN_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
