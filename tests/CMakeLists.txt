find_package(GTest REQUIRED)
include(GoogleTest)

add_subdirectory(can)
add_subdirectory(sim)
