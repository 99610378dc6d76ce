# boomdamp_bus: the Bus interface and its transports (socketcan, udp, loopback, replay), chosen by
# URL, plus the candump log format; and the two tools that record and play logs on any bus.
add_library(boomdamp_bus STATIC
  src/bus.cpp
  src/candump.cpp
  src/loopback_bus.cpp
  src/replay_bus.cpp
  src/socketcan_bus.cpp
  src/udp_bus.cpp
  src/udp_datagram.cpp)
target_include_directories(boomdamp_bus PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(boomdamp_bus PUBLIC boomdamp_can Threads::Threads)

# build/bin/boomdamp-candump URL: records a bus in candump -L format.
add_executable(boomdamp-candump tools/candump.cpp)
target_link_libraries(boomdamp-candump PRIVATE boomdamp_bus)

# build/bin/boomdamp-canplayer FILE --bus URL: plays a candump log onto a bus.
add_executable(boomdamp-canplayer tools/canplayer.cpp)
target_link_libraries(boomdamp-canplayer PRIVATE boomdamp_bus)
