# Commissioning's pure parts (issue 17) on synthetic machines with known answers.
add_executable(commission_tests commission_test.cpp)
target_link_libraries(commission_tests PRIVATE boomdamp_commission boomdamp_config GTest::gtest_main)
target_compile_definitions(commission_tests PRIVATE BOOMDAMP_ASSETS="${BOOMDAMP_ASSETS_DIR}")
gtest_discover_tests(commission_tests PROPERTIES LABELS commission)
