# boomdamp_shared: what the daemon, the simulator and the HMI all speak.
add_library(boomdamp_shared STATIC src/toml_reader.cpp)
target_include_directories(boomdamp_shared PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(boomdamp_shared PUBLIC tomlplusplus::tomlplusplus)

add_subdirectory(can)
add_subdirectory(bus)
add_subdirectory(ipc)
