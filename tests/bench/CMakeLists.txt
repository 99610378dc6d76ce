# Benchmarks: numbers, not pass/fail timing. `scripts/bench` runs them; ctest only smoke-runs
# each one briefly so that a broken benchmark is noticed.
find_package(benchmark REQUIRED)
add_executable(boomdamp_bench_core bench_core.cpp)
target_link_libraries(boomdamp_bench_core PRIVATE boomdamp_loop boomdamp_sim benchmark::benchmark)
target_compile_definitions(boomdamp_bench_core PRIVATE BOOMDAMP_ASSETS="${BOOMDAMP_ASSETS_DIR}")
add_test(NAME bench.core_smoke
         COMMAND boomdamp_bench_core --benchmark_min_time=0.01 --benchmark_filter=Controller|Daemon)
set_tests_properties(bench.core_smoke PROPERTIES LABELS bench)

add_executable(boomdamp_bench_store bench_store.cpp)
target_link_libraries(boomdamp_bench_store PRIVATE boomdamp_store)
target_compile_definitions(boomdamp_bench_store PRIVATE BOOMDAMP_ASSETS="${BOOMDAMP_ASSETS_DIR}")

# scripts/bench itself, in its quick mode (about 2 s per latency run, no apt, no build): every
# benchmark runs and out/bench.json has every key (tests/bench/check_bench_json.py).
add_test(NAME bench.script_smoke
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bench_smoke.sh ${CMAKE_SOURCE_DIR}
                 $<TARGET_FILE_DIR:boomdampd> ${CMAKE_CURRENT_BINARY_DIR}/bench-smoke)
set_tests_properties(bench.script_smoke PROPERTIES LABELS bench TIMEOUT 120 RUN_SERIAL ON)

# scripts/rt-trace's report, on a made-up scheduler trace with one late wake-up of each kind.
add_test(NAME bench.rt_trace_report
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/rt_trace_report_test.py)
set_tests_properties(bench.rt_trace_report PROPERTIES LABELS bench)
