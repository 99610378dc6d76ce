# The plant simulator: a pure model library and the boomdamp-sim command.
add_library(boomdamp_sim STATIC
  src/plant_config.cpp
  src/structure.cpp
  src/plant.cpp
  src/sensors.cpp
  src/scenario.cpp
  src/metrics.cpp
  src/linear.cpp
  src/lockstep.cpp)
target_include_directories(boomdamp_sim PUBLIC include)
target_link_libraries(boomdamp_sim PUBLIC boomdamp_shared boomdamp_can boomdamp_control boomdamp_config Eigen3::Eigen)
# Eigen's dense kernels dominate the simulator's cost; keep them optimised in every build type.
target_compile_options(boomdamp_sim PRIVATE -O2)

add_executable(boomdamp-sim app/main.cpp)
target_link_libraries(boomdamp-sim PRIVATE boomdamp_sim CLI11::CLI11 nlohmann_json::nlohmann_json)

# `boomdamp-sim serve`: the plant in real time as a CAN node with fault injection (sim/serve/).
add_library(boomdamp_sim_serve STATIC
  serve/fault_injection.cpp
  serve/plant_node.cpp
  serve/control.cpp
  serve/status.cpp
  serve/serve.cpp)
target_include_directories(boomdamp_sim_serve PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(boomdamp_sim_serve PUBLIC
  boomdamp_sim boomdamp_bus CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads)
target_link_libraries(boomdamp-sim PRIVATE boomdamp_sim_serve)
