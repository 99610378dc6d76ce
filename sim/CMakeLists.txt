# The plant simulator: a pure model library and the boomdamp-sim command.
# The plant and scenario files' loaders (and the excitations they describe) on their own, without
# Eigen: what the fuzz targets of tests/fuzz/ need, so the fuzz build does not compile the model.
add_library(boomdamp_sim_config STATIC
  src/plant_config.cpp
  src/scenario.cpp)
target_include_directories(boomdamp_sim_config PUBLIC include)
target_link_libraries(boomdamp_sim_config PUBLIC boomdamp_shared)
add_library(boomdamp_sim STATIC
  src/structure.cpp
  src/plant.cpp
  src/sensors.cpp
  src/metrics.cpp
  src/linear.cpp)
target_include_directories(boomdamp_sim PUBLIC include)
target_link_libraries(boomdamp_sim PUBLIC boomdamp_sim_config boomdamp_shared boomdamp_can boomdamp_control boomdamp_config Eigen3::Eigen)
# Eigen's dense kernels dominate the simulator's cost; keep them optimised in every build type.
target_compile_options(boomdamp_sim PRIVATE -O2)
# The plant's derivative at -O3: its element-wise loops over the modes vectorise (bit for bit the
# same results, no reassociation), 5 % of a lockstep run.
set_source_files_properties(src/plant.cpp PROPERTIES COMPILE_OPTIONS -O3)

# The machine as a CAN node, pure (no bus, no clock): `serve` runs it in real time, the lockstep
# in simulated time.
add_library(boomdamp_sim_node STATIC
  serve/fault_injection.cpp
  serve/plant_node.cpp)
target_include_directories(boomdamp_sim_node PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(boomdamp_sim_node PUBLIC boomdamp_sim boomdamp_can)
target_compile_options(boomdamp_sim_node PRIVATE -O2)

# Lockstep runs: the node and the daemon's own cycle (boomdamp_loop) on an in-process bus.
# The uncertainty set and its corners (`boomdamp-sim corners`) run the lockstep on threads.
# The pumping envelope (`boomdamp-sim envelope`) draws its heatmap with libstb (stb_truetype,
# stb_image_write: the HMI's image library) and DejaVu Sans.
add_library(boomdamp_lockstep STATIC src/lockstep.cpp src/uncertainty.cpp src/commission.cpp
            src/envelope.cpp
            src/schedule.cpp)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SIM_STB REQUIRED IMPORTED_TARGET GLOBAL stb)
target_link_libraries(boomdamp_lockstep PUBLIC boomdamp_sim boomdamp_sim_node boomdamp_loop boomdamp_bus
                      Threads::Threads PRIVATE PkgConfig::SIM_STB)
target_compile_options(boomdamp_lockstep PRIVATE -O2)

add_executable(boomdamp-sim app/main.cpp)
set(BOOMDAMP_SIM_FONT_DIR /usr/share/fonts/truetype/dejavu CACHE PATH
    "Where boomdamp-sim envelope --png finds DejaVuSans.ttf (fonts-dejavu-core)")
target_compile_definitions(boomdamp-sim PRIVATE BOOMDAMP_FONT_DIR="${BOOMDAMP_SIM_FONT_DIR}")
target_link_libraries(boomdamp-sim PRIVATE boomdamp_lockstep boomdamp_store CLI11::CLI11
                      nlohmann_json::nlohmann_json)

# `boomdamp-sim serve`: the plant in real time as a CAN node with fault injection (sim/serve/).
add_library(boomdamp_sim_serve STATIC
  serve/control.cpp
  serve/status.cpp
  serve/serve.cpp)
target_include_directories(boomdamp_sim_serve PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(boomdamp_sim_serve PUBLIC
  boomdamp_sim_node boomdamp_bus CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads)
target_link_libraries(boomdamp-sim PRIVATE boomdamp_sim_serve)
