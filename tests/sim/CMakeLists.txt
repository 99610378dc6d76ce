add_executable(sim_tests
  beam_validation_test.cpp
  hydraulics_test.cpp
  calibration_test.cpp
  config_test.cpp
  metrics_test.cpp
  pipeline_pose_test.cpp
  commission_lockstep_test.cpp
  envelope_test.cpp)
target_link_libraries(sim_tests PRIVATE boomdamp_lockstep GTest::gtest_main PkgConfig::SIM_STB)
target_compile_definitions(sim_tests PRIVATE BOOMDAMP_ASSETS="${BOOMDAMP_ASSETS_DIR}")
gtest_discover_tests(sim_tests PROPERTIES LABELS sim)

add_test(NAME sim_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:boomdamp-sim>
         ${BOOMDAMP_ASSETS_DIR})
set_tests_properties(sim_cli PROPERTIES LABELS sim)

# Issue 15: modes --pose, tune --pose and run with [pose] agree on the pose's first frequency.
add_test(NAME sim_pose_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/pose_cli_test.sh
         $<TARGET_FILE:boomdamp-sim> ${BOOMDAMP_ASSETS_DIR})
set_tests_properties(sim_pose_cli PROPERTIES LABELS sim)

# The uncertainty set and its corners (sim/src/uncertainty.cpp): loader, design, apply, a tiny run.
add_executable(uncertainty_tests uncertainty_test.cpp)
target_link_libraries(uncertainty_tests PRIVATE boomdamp_lockstep GTest::gtest_main)
target_compile_definitions(uncertainty_tests PRIVATE BOOMDAMP_ASSETS="${BOOMDAMP_ASSETS_DIR}")
gtest_discover_tests(uncertainty_tests PROPERTIES LABELS sim)

# `boomdamp-sim corners --json/--table` end to end on a tiny design; a bad key exits 2, one line.
add_test(NAME sim_corners_cli
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/corners_cli_test.sh $<TARGET_FILE:boomdamp-sim>
         ${BOOMDAMP_ASSETS_DIR})
set_tests_properties(sim_corners_cli PROPERTIES LABELS sim)

# `boomdamp-sim limits`: the realised loop's stability on the corners over the allowed (c, d) box.
add_test(NAME sim_limits_cli
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/limits_cli_test.sh $<TARGET_FILE:boomdamp-sim>
         ${BOOMDAMP_ASSETS_DIR})
set_tests_properties(sim_limits_cli PROPERTIES LABELS sim)

# `boomdamp-sim envelope`: the issue's JSON keys on a small grid, the PNG, a bad grid refused.
add_test(NAME sim_envelope_cli
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/envelope_cli_test.sh $<TARGET_FILE:boomdamp-sim>
         ${BOOMDAMP_ASSETS_DIR})
set_tests_properties(sim_envelope_cli PROPERTIES LABELS sim)
add_test(NAME sim_schedule_cli
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/schedule_cli_test.sh $<TARGET_FILE:boomdamp-sim>
         ${BOOMDAMP_ASSETS_DIR})
set_tests_properties(sim_schedule_cli PROPERTIES LABELS sim)
