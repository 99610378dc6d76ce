# boomdampd: the control core and the safety logic (pure libraries), the config, the real-time
# loop and the daemon around them.
add_library(boomdamp_control STATIC
  control/src/params.cpp
  control/src/controller.cpp)
target_include_directories(boomdamp_control PUBLIC control/include)
target_link_libraries(boomdamp_control PUBLIC boomdamp_shared)

add_subdirectory(safety)

add_library(boomdamp_config STATIC config/src/config.cpp)
target_include_directories(boomdamp_config PUBLIC config/include)
target_link_libraries(boomdamp_config PUBLIC boomdamp_control boomdamp_safety)
target_compile_definitions(boomdamp_config PRIVATE
  BOOMDAMP_DEFAULT_CONFIG="${BOOMDAMP_ASSETS_DIR}/config/boomdampd.toml")

add_library(boomdamp_loop STATIC
  loop/src/timing.cpp
  loop/src/daemon_loop.cpp
  loop/src/realtime.cpp)
target_include_directories(boomdamp_loop PUBLIC loop/include)
target_link_libraries(boomdamp_loop PUBLIC boomdamp_config boomdamp_bus boomdamp_can Threads::Threads)

find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)

add_executable(boomdampd app/main.cpp)
target_link_libraries(boomdampd PRIVATE boomdamp_loop CLI11::CLI11 nlohmann_json::nlohmann_json
                      PkgConfig::SYSTEMD)
target_compile_definitions(boomdampd PRIVATE BOOMDAMP_VERSION="${PROJECT_VERSION}")
