# Issue 8: libFuzzer targets, one per parser of outside input, each with ASan + UBSan.
#   ipc_frame       the IPC frame decoder (u32 LE length + JSON) and the envelope check
#   can_frame       the DBC codec's check/decode of every bus message, RxMonitor, re-encode
#   udp_datagram    the udp: bus's datagram decoder
#   candump_line    candump -L lines, format round trip, and whole logs through replay:FILE
#   daemon_config   the daemon's strict TOML config loader
#   plant_config    the simulator's plant loader
#   scenario        the simulator's scenario loader (and the excitation it describes)
#   ipc_server      boomdampd's IPC server in-process behind its Unix socket: bytes -> requests
#   ipc_command     the server's command handler directly: bytes -> decisions, at full speed
# scripts/fuzz builds, replays the corpus (corpus/<target>/) and fuzzes; see its header.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "BOOMDAMP_FUZZ needs clang (libFuzzer): CXX=clang++ cmake ...")
endif()

set(BOOMDAMP_FUZZ_SANITIZERS address,undefined)
set(fuzz_compile -fsanitize=fuzzer-no-link,${BOOMDAMP_FUZZ_SANITIZERS}
    -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)

# The code under test gets coverage instrumentation and the sanitizers; whatever links these
# libraries links the sanitizer runtimes too (so the rest of this build tree still links).
foreach(lib boomdamp_shared boomdamp_can boomdamp_bus boomdamp_ipc boomdamp_control
            boomdamp_safety boomdamp_config boomdamp_sim_config)
  target_compile_options(${lib} PRIVATE ${fuzz_compile})
  target_link_options(${lib} INTERFACE -fsanitize=${BOOMDAMP_FUZZ_SANITIZERS})
endforeach()

add_custom_target(boomdamp_fuzz)
function(boomdamp_fuzz_target name)
  add_executable(fuzz_${name} ${name}.cpp)
  target_link_libraries(fuzz_${name} PRIVATE ${ARGN})
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,${BOOMDAMP_FUZZ_SANITIZERS}
                         -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,${BOOMDAMP_FUZZ_SANITIZERS})
  add_dependencies(boomdamp_fuzz fuzz_${name})
endfunction()

boomdamp_fuzz_target(ipc_frame boomdamp_ipc)
boomdamp_fuzz_target(can_frame boomdamp_can)
boomdamp_fuzz_target(udp_datagram boomdamp_bus)
boomdamp_fuzz_target(candump_line boomdamp_bus)
boomdamp_fuzz_target(daemon_config boomdamp_config)
boomdamp_fuzz_target(plant_config boomdamp_sim_config)
boomdamp_fuzz_target(scenario boomdamp_sim_config)

# The IPC server behind its socket: the daemon's libraries, in this process.
foreach(lib boomdamp_loop boomdamp_store boomdamp_hub boomdamp_server)
  target_compile_options(${lib} PRIVATE ${fuzz_compile})
  target_link_options(${lib} INTERFACE -fsanitize=${BOOMDAMP_FUZZ_SANITIZERS})
endforeach()
boomdamp_fuzz_target(ipc_server boomdamp_server)
boomdamp_fuzz_target(ipc_command boomdamp_server)
target_compile_definitions(fuzz_ipc_server PRIVATE BOOMDAMP_ASSETS="${BOOMDAMP_ASSETS_DIR}")
