# Safety tests: the fault table, the event budget, every watchdog check at its boundaries, the
# supervisor's state x event table and precedence, both together, and a zero-allocation proof.
# Time is stepped by hand everywhere.
add_executable(boomdamp_safety_tests
  event_budget_test.cpp
  fault_test.cpp
  supervisor_test.cpp
  watchdog_test.cpp
  element_power_test.cpp
  integration_test.cpp)
target_link_libraries(boomdamp_safety_tests PRIVATE boomdamp_safety GTest::gtest_main)
gtest_discover_tests(boomdamp_safety_tests TEST_PREFIX "safety." PROPERTIES LABELS safety)

# Own binary: it replaces the global operator new to count allocations (tests/common).
add_executable(boomdamp_safety_alloc_test alloc_test.cpp)
target_link_libraries(boomdamp_safety_alloc_test PRIVATE
  boomdamp_safety boomdamp_test_alloc_counter GTest::gtest_main)
gtest_discover_tests(boomdamp_safety_alloc_test TEST_PREFIX "safety." PROPERTIES LABELS safety)
