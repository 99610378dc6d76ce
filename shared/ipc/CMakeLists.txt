# boomdamp_ipc: the daemon <-> HMI/boomdampctl protocol (include/boomdamp/ipc/protocol.hpp is the
# contract): framing, message builders, socket paths and a client connection.
add_library(boomdamp_ipc STATIC
  src/protocol.cpp
  src/client.cpp)
target_include_directories(boomdamp_ipc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(boomdamp_ipc PUBLIC nlohmann_json::nlohmann_json)
