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
