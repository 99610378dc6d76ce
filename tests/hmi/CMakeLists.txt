# boomdamp-hmi tests, label "hmi". Off-screen rendering is pinned to llvmpipe so that snapshots
# are the same on every machine; goldens live in assets/goldens/ and are rewritten only by
# scripts/update-goldens (BOOMDAMP_UPDATE_GOLDENS=1).
set(HMI_RENDER_ENV GALLIUM_DRIVER=llvmpipe LIBGL_ALWAYS_SOFTWARE=1 MESA_LOADER_DRIVER_OVERRIDE=swrast
    EGL_PLATFORM=surfaceless LP_NUM_THREADS=1)
find_package(SQLite3 REQUIRED)
find_program(BOOMDAMP_PYTHON3_HMI python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
set(HMI_GOLDENS ${BOOMDAMP_ASSETS_DIR}/goldens)

add_executable(hmi_tests model_test.cpp ipc_client_test.cpp)
target_link_libraries(hmi_tests PRIVATE boomdamp_hmi_app GTest::gtest_main)
gtest_discover_tests(hmi_tests PROPERTIES LABELS hmi)

add_executable(hmi_report_tests report_test.cpp)
target_link_libraries(hmi_report_tests PRIVATE boomdamp_hmi_app boomdamp_hmi_backend boomdamp_store
                      boomdamp_lockstep boomdamp_server boomdamp_config SQLite::SQLite3
                      GTest::gtest_main)
target_compile_definitions(hmi_report_tests PRIVATE BOOMDAMP_HMI_BIN="$<TARGET_FILE:boomdamp-hmi>"
                           BOOMDAMP_SIM_BIN="$<TARGET_FILE:boomdamp-sim>"
                           BOOMDAMP_ASSETS="${BOOMDAMP_ASSETS_DIR}")
add_dependencies(hmi_report_tests boomdamp-hmi boomdamp-sim)
gtest_discover_tests(hmi_report_tests PROPERTIES LABELS hmi ENVIRONMENT "${HMI_RENDER_ENV}")

add_executable(hmi_golden_check golden_check.cpp)
target_link_libraries(hmi_golden_check PRIVATE boomdamp_hmi_backend nlohmann_json::nlohmann_json)

# Every scene of `boomdamp-hmi --list-scenes`, each against its golden.
set(HMI_SCENES
  standby damping hold_sensor_timeout compact_hold fault_sensor_timeout degraded_gauges
  fault_valve fault_superseded stale_link refused technician compact_damping compact_fault
  night_damping compact_technician compact_tech_sessions trend commissioning commissioning_suggest
  pumping
  compact_pumping technician_schedule compact_tech_schedule)
list(JOIN HMI_SCENES "," HMI_SCENES_CSV)
add_test(NAME hmi.golden.every_scene_tested
         COMMAND hmi_golden_check --hmi $<TARGET_FILE:boomdamp-hmi> --expect-scenes ${HMI_SCENES_CSV})
set_tests_properties(hmi.golden.every_scene_tested PROPERTIES LABELS hmi)
foreach(scene IN LISTS HMI_SCENES)
  add_test(NAME hmi.golden.${scene}
           COMMAND hmi_golden_check --hmi $<TARGET_FILE:boomdamp-hmi> --scene ${scene}
                   --golden ${HMI_GOLDENS}/${scene}.png --out-dir ${CMAKE_CURRENT_BINARY_DIR}/golden)
  set_tests_properties(hmi.golden.${scene} PROPERTIES LABELS hmi ENVIRONMENT "${HMI_RENDER_ENV}")
  # The same scene at the other display size: no golden, but the same touch-target and text
  # layout checks (no text cut, split mid-word or drawn over another control), so that every
  # screen is checked at both 1280x800 and 800x480.
  if(scene MATCHES "^compact_")
    set(other_size 1280x800)
  else()
    set(other_size 800x480)
  endif()
  add_test(NAME hmi.layout.${scene}.${other_size}
           COMMAND hmi_golden_check --hmi $<TARGET_FILE:boomdamp-hmi> --scene ${scene}
                   --layout-only ${other_size} --out-dir ${CMAKE_CURRENT_BINARY_DIR}/layout)
  set_tests_properties(hmi.layout.${scene}.${other_size} PROPERTIES LABELS hmi
                       ENVIRONMENT "${HMI_RENDER_ENV}")
endforeach()

# The commissioning report page (issue 17) from a lockstep commissioning kept as the daemon keeps
# it: its figures and its golden. Named hmi.golden.* so that scripts/update-goldens rewrites it too.
add_test(NAME hmi.golden.commissioning_report
         COMMAND ${BOOMDAMP_PYTHON3_HMI} ${CMAKE_CURRENT_SOURCE_DIR}/commissioning_report_test.py
                 $<TARGET_FILE:boomdamp-sim> $<TARGET_FILE:boomdamp-hmi>
                 $<TARGET_FILE:hmi_golden_check> ${HMI_GOLDENS}/commissioning_report.png
                 ${CMAKE_CURRENT_BINARY_DIR}/commissioning_report ${BOOMDAMP_ASSETS_DIR})
set_tests_properties(hmi.golden.commissioning_report PROPERTIES LABELS hmi
                     ENVIRONMENT "${HMI_RENDER_ENV}" TIMEOUT 120)

# A real window under Xvfb (GLFW + GLX on llvmpipe), read back and screenshotted.
add_test(NAME hmi.window_xvfb
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/window_test.sh $<TARGET_FILE:boomdamp-hmi>
                 $<TARGET_FILE:hmi_golden_check> ${HMI_GOLDENS} ${CMAKE_CURRENT_BINARY_DIR}/window)
set_tests_properties(hmi.window_xvfb PROPERTIES LABELS hmi ENVIRONMENT "${HMI_RENDER_ENV}"
                     TIMEOUT 120)

# The frame-cost benchmark, smoke-run only (timing on shared cores is not a test).
add_test(NAME hmi.bench_smoke COMMAND boomdamp-hmi-bench --frames 10)
set_tests_properties(hmi.bench_smoke PROPERTIES LABELS hmi ENVIRONMENT "${HMI_RENDER_ENV}"
                     PASS_REGULAR_EXPRESSION "ratio: [0-9.]+")

# Live: boomdamp-sim serve + boomdampd + boomdamp-hmi off-screen; the HMI's scripted tap engages
# damping, killing the daemon greys the HMI within 1 s. Real processes and timing: run alone.
add_test(NAME hmi.live
         COMMAND ${BOOMDAMP_PYTHON3_HMI} ${CMAKE_CURRENT_SOURCE_DIR}/live_test.py
                 ${CMAKE_BINARY_DIR}/bin ${BOOMDAMP_ASSETS_DIR} ${CMAKE_CURRENT_BINARY_DIR}/live)
set_tests_properties(hmi.live PROPERTIES LABELS hmi RUN_SERIAL TRUE TIMEOUT 180
                     ENVIRONMENT "${HMI_RENDER_ENV}")
