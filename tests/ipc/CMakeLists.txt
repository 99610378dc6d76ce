# Issue 5: the IPC protocol, the session store, boomdampctl and the install layout.
#   ipc_unit_tests       framing/decoder, client, role mapping, KPI estimator, store, config
#   ipc.integration.*    real processes: boomdamp-sim serve + boomdampd + boomdampctl (python3)
#   ipc.install_layout   cmake --install into a DESTDIR, then the layout and the installed binaries
#   ipc.deb_package      cpack -G DEB, then the package's contents and maintainer scripts

add_executable(ipc_unit_tests
  protocol_test.cpp
  client_test.cpp
  roles_test.cpp
  kpi_test.cpp
  store_test.cpp
  config_test.cpp
  server_commands_test.cpp
  param_check_test.cpp
  command_test.cpp
  pending_test.cpp
  connection_test.cpp
  telemetry_json_test.cpp
  valve_adaptation_status_test.cpp)
target_link_libraries(ipc_unit_tests PRIVATE boomdamp_server boomdamp_config GTest::gtest_main)
target_compile_definitions(ipc_unit_tests PRIVATE BOOMDAMP_ASSETS="${BOOMDAMP_ASSETS_DIR}")
gtest_discover_tests(ipc_unit_tests TEST_PREFIX "ipc." PROPERTIES LABELS ipc)

# Real processes on loopback (see the docstring of ipc_integration.py). Timing-sensitive and
# running SCHED_FIFO daemons, so one at a time, as tests/integration.
find_program(BOOMDAMP_PYTHON3_IPC python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
foreach(name session protocol slow_client jog kill9 store_locked crash_cycles)
  add_test(NAME ipc.integration.${name}
           COMMAND ${BOOMDAMP_PYTHON3_IPC} ${CMAKE_CURRENT_SOURCE_DIR}/ipc_integration.py
                   ${CMAKE_BINARY_DIR}/bin ${BOOMDAMP_ASSETS_DIR} ${name})
  set_tests_properties(ipc.integration.${name} PROPERTIES LABELS "ipc;integration" RUN_SERIAL TRUE
                       TIMEOUT 180 SKIP_RETURN_CODE 77)
endforeach()

add_test(NAME ipc.install_layout COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${CMAKE_BINARY_DIR})
set_tests_properties(ipc.install_layout PROPERTIES LABELS "ipc;install" TIMEOUT 300)
# The unit as systemd reads it: verify, and the security exposure at most 2.5.
add_test(NAME ipc.systemd_unit COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/systemd_unit_test.sh
                                       ${CMAKE_BINARY_DIR} ${BOOMDAMP_ASSETS_DIR})
set_tests_properties(ipc.systemd_unit PROPERTIES LABELS "ipc;install" TIMEOUT 120)
# scripts/test builds the package through this test.
add_test(NAME ipc.deb_package COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/deb_test.sh ${CMAKE_BINARY_DIR})
set_tests_properties(ipc.deb_package PROPERTIES LABELS "ipc;install" TIMEOUT 900 RUN_SERIAL TRUE)
