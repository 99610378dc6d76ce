# boomdampd: the control core (pure library) and the real-time daemon around it.
add_library(boomdamp_control STATIC
  control/src/params.cpp
  control/src/controller.cpp
  control/src/config.cpp)
target_include_directories(boomdamp_control PUBLIC control/include)
target_link_libraries(boomdamp_control PUBLIC boomdamp_shared)
target_compile_definitions(boomdamp_control PRIVATE
  BOOMDAMP_DEFAULT_CONFIG="${BOOMDAMP_ASSETS_DIR}/config/boomdampd.toml")

add_subdirectory(safety)
