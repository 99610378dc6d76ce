# Benchmarks: numbers, not pass/fail timing. `scripts/bench` runs them; ctest only smoke-runs
# each one briefly so that a broken benchmark is noticed.
find_package(benchmark REQUIRED)
add_executable(boomdamp_bench_core bench_core.cpp)
target_link_libraries(boomdamp_bench_core PRIVATE boomdamp_loop boomdamp_sim benchmark::benchmark)
target_compile_definitions(boomdamp_bench_core PRIVATE BOOMDAMP_ASSETS="${BOOMDAMP_ASSETS_DIR}")
add_test(NAME bench.core_smoke
         COMMAND boomdamp_bench_core --benchmark_min_time=0.01 --benchmark_filter=Controller|Daemon)
set_tests_properties(bench.core_smoke PROPERTIES LABELS bench)
