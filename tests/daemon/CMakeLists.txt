add_executable(daemon_loop_tests loop_test.cpp phase_lock_test.cpp commission_loop_test.cpp
               realtime_test.cpp timing_test.cpp)
target_link_libraries(daemon_loop_tests PRIVATE boomdamp_loop GTest::gtest_main)
target_compile_definitions(daemon_loop_tests PRIVATE BOOMDAMP_ASSETS="${BOOMDAMP_ASSETS_DIR}")
gtest_discover_tests(daemon_loop_tests PROPERTIES LABELS daemon)

add_executable(daemon_hub_tests hub_test.cpp)
target_link_libraries(daemon_hub_tests PRIVATE boomdamp_hub GTest::gtest_main)
target_compile_definitions(daemon_hub_tests PRIVATE BOOMDAMP_ASSETS="${BOOMDAMP_ASSETS_DIR}")
gtest_discover_tests(daemon_hub_tests PROPERTIES LABELS daemon)

# Own binary: it replaces the global operator new to count allocations (tests/common).
add_executable(daemon_loop_alloc_test loop_alloc_test.cpp)
target_link_libraries(daemon_loop_alloc_test PRIVATE boomdamp_loop boomdamp_test_alloc_counter)
target_compile_definitions(daemon_loop_alloc_test PRIVATE BOOMDAMP_ASSETS="${BOOMDAMP_ASSETS_DIR}")
add_test(NAME daemon.loop_allocations COMMAND daemon_loop_alloc_test)
set_tests_properties(daemon.loop_allocations PROPERTIES LABELS daemon)
