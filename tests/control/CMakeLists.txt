add_executable(control_tests controller_test.cpp params_test.cpp schedule_test.cpp
               valve_adaptation_test.cpp)
target_link_libraries(control_tests PRIVATE boomdamp_control boomdamp_config GTest::gtest_main)
target_compile_definitions(control_tests PRIVATE BOOMDAMP_ASSETS="${BOOMDAMP_ASSETS_DIR}")
gtest_discover_tests(control_tests PROPERTIES LABELS control)

# Closed loop in lockstep: the paper's experiments and the acceptance figures.
# integrator_test: issue 22's multirate integrator against RK4 through the daemon's loop (27 s;
# ASan would make it minutes, and the closed_loop label keeps it out of scripts/sanitize).
add_executable(closed_loop_tests closed_loop_test.cpp truck_loop_test.cpp integrator_test.cpp)
target_link_libraries(closed_loop_tests PRIVATE boomdamp_lockstep GTest::gtest_main)
target_compile_definitions(closed_loop_tests PRIVATE BOOMDAMP_ASSETS="${BOOMDAMP_ASSETS_DIR}")
# One label, matched by both `ctest -L control` and `ctest -L closed_loop` (-L is a regex):
# gtest_discover_tests flattens a list of labels into separate properties.
gtest_discover_tests(closed_loop_tests PROPERTIES LABELS control_closed_loop)
