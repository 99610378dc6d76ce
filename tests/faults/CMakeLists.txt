# Issue 8, injected faults: one ctest per fault kind (faults.<kind>), real processes
# (boomdamp-sim serve + boomdampd with its store and IPC socket, see fault_suite.py). Timing-
# sensitive and SCHED_FIFO, so one at a time; they need root (roles, tmpfs) and skip without.
find_program(BOOMDAMP_PYTHON3_FAULTS python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
set(BOOMDAMP_FAULT_CASES
    cyl_state_lost cyl_pressures_lost force_frozen pressure_a_frozen force_nan
    position_out_of_range force_out_of_range pressure_b_out_of_range force_noisy
    force_implausible bad_counter bad_checksum wrong_length bus_silent period_jitter
    valve_fault valve_silent sensor_stall loop_overrun hmi_lost_jogging hmi_flood kill9 sigterm
    db_locked db_full db_unwritable config_broken)
foreach(name ${BOOMDAMP_FAULT_CASES})
  add_test(NAME faults.${name}
           COMMAND ${BOOMDAMP_PYTHON3_FAULTS} ${CMAKE_CURRENT_SOURCE_DIR}/fault_suite.py
                   ${CMAKE_BINARY_DIR}/bin ${BOOMDAMP_ASSETS_DIR} ${name})
  set_tests_properties(faults.${name} PROPERTIES LABELS faults RUN_SERIAL TRUE TIMEOUT 180
                       SKIP_RETURN_CODE 77)
endforeach()
# The list above must name every case of the suite.
add_test(NAME faults.case_list
         COMMAND ${CMAKE_COMMAND} -DPY=${BOOMDAMP_PYTHON3_FAULTS}
                 -DSUITE=${CMAKE_CURRENT_SOURCE_DIR}/fault_suite.py "-DCASES=${BOOMDAMP_FAULT_CASES}"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_cases.cmake)
set_tests_properties(faults.case_list PROPERTIES LABELS faults)
