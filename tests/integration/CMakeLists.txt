# Real processes on a UDP bus on loopback: boomdamp-sim serve + boomdampd. Timing-sensitive, so
# they run one at a time (RUN_SERIAL) and assert with wide margins.
find_program(BOOMDAMP_PYTHON3_IT python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
foreach(name decay kill9 faults replay pumping valve_adaptation commission)
  add_test(NAME integration.${name}
           COMMAND ${BOOMDAMP_PYTHON3_IT} ${CMAKE_CURRENT_SOURCE_DIR}/bus_integration.py
                   ${CMAKE_BINARY_DIR}/bin ${BOOMDAMP_ASSETS_DIR} ${name})
  set_tests_properties(integration.${name} PROPERTIES LABELS integration RUN_SERIAL TRUE TIMEOUT 180)
endforeach()
# Commissioning retries a test that a sensor stall aborted, each time after waiting for a quiet
# machine, for up to 300 s per test (valve, boom): about 60 s when nothing stalls.
set_tests_properties(integration.commission PROPERTIES TIMEOUT 900)
# The decay's and the pumping's retries wait longer each time (10-40 s, 15-30 s).
set_tests_properties(integration.decay integration.pumping PROPERTIES TIMEOUT 360)
