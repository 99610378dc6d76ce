# boomdampd: the control core and the safety logic (pure libraries), the config, the real-time
# loop and the daemon around them.
add_library(boomdamp_control STATIC
  control/src/params.cpp
  control/src/controller.cpp)
target_include_directories(boomdamp_control PUBLIC control/include)
target_link_libraries(boomdamp_control PUBLIC boomdamp_shared)

add_subdirectory(safety)

# Commissioning (issue 17): the test signals the RT loop runs (pure, RT-safe) and their analysis
# (off the RT thread, Eigen).
add_library(boomdamp_commission STATIC
  commission/src/test_signal.cpp
  commission/src/analysis.cpp
  commission/src/record.cpp)
target_include_directories(boomdamp_commission PUBLIC commission/include)
target_link_libraries(boomdamp_commission PUBLIC boomdamp_control nlohmann_json::nlohmann_json
                      PRIVATE Eigen3::Eigen)
target_compile_options(boomdamp_commission PRIVATE -O2)

add_library(boomdamp_config STATIC config/src/config.cpp)
target_include_directories(boomdamp_config PUBLIC config/include)
target_link_libraries(boomdamp_config PUBLIC boomdamp_control boomdamp_safety boomdamp_ipc)
# Binaries in the build tree's bin/ default to the repository's config, every other copy of them
# (cmake --install, the .deb) to /etc/boomdamp/boomdampd.toml: see default_config_path().
target_compile_definitions(boomdamp_config PRIVATE
  BOOMDAMP_DEFAULT_CONFIG="${BOOMDAMP_ASSETS_DIR}/config/boomdampd.toml"
  BOOMDAMP_BUILD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")

add_library(boomdamp_loop STATIC
  loop/src/timing.cpp
  loop/src/phase_lock.cpp
  loop/src/daemon_loop.cpp
  loop/src/realtime.cpp)
target_include_directories(boomdamp_loop PUBLIC loop/include)
target_link_libraries(boomdamp_loop PUBLIC boomdamp_config boomdamp_bus boomdamp_can boomdamp_commission
                      Threads::Threads)

find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)

add_executable(boomdampd app/main.cpp)
target_link_libraries(boomdampd PRIVATE boomdamp_loop CLI11::CLI11 nlohmann_json::nlohmann_json
                      PkgConfig::SYSTEMD)
target_compile_definitions(boomdampd PRIVATE BOOMDAMP_VERSION="${PROJECT_VERSION}")

# ---- Session store (SQLite), IPC server, boomdampctl (issue 5) ----
find_package(SQLite3 REQUIRED)

add_library(boomdamp_store STATIC
  store/src/records.cpp
  store/src/sqlite.cpp
  store/src/store.cpp
  store/src/reader.cpp)
target_include_directories(boomdamp_store PUBLIC store/include)
target_link_libraries(boomdamp_store PUBLIC boomdamp_config boomdamp_safety boomdamp_ipc
                      SQLite::SQLite3 Threads::Threads)

# The hub: drains the RT loop's rings into its sinks (files, store; the IPC server's sink is the
# server's), with the live KPIs.
add_library(boomdamp_hub STATIC
  hub/src/hub.cpp
  hub/src/kpi.cpp)
target_include_directories(boomdamp_hub PUBLIC hub/include)
target_link_libraries(boomdamp_hub PUBLIC boomdamp_loop boomdamp_store)

# The IPC server: the poll loop (server.cpp) around parts that are tested alone: the pure command
# handler (command.cpp, with param_check.cpp), the replies that wait (pending.cpp), a client's
# socket and send queue (connection.cpp), the telemetry message (telemetry_json.cpp).
add_library(boomdamp_server STATIC
  ipc/src/command.cpp
  ipc/src/commissioning.cpp
  ipc/src/connection.cpp
  ipc/src/param_check.cpp
  ipc/src/pending.cpp
  ipc/src/roles.cpp
  ipc/src/server.cpp
  ipc/src/status.cpp
  ipc/src/telemetry_json.cpp)
target_include_directories(boomdamp_server PUBLIC ipc/include)
target_link_libraries(boomdamp_server PUBLIC boomdamp_hub boomdamp_store boomdamp_ipc boomdamp_loop)
target_link_libraries(boomdampd PRIVATE boomdamp_server)

# build/bin/boomdampctl: one source file, the daemon through its socket.
add_executable(boomdampctl ctl/boomdampctl.cpp)
target_link_libraries(boomdampctl PRIVATE boomdamp_ipc CLI11::CLI11)
target_compile_definitions(boomdampctl PRIVATE BOOMDAMP_VERSION="${PROJECT_VERSION}")
