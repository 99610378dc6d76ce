find_package(GTest REQUIRED)
include(GoogleTest)

add_subdirectory(can)
add_subdirectory(sim)
add_subdirectory(control)
add_subdirectory(bus)
add_subdirectory(safety)
add_subdirectory(daemon)
