# boomdamp_safety: the watchdog (every check on what the daemon receives and computes) and the
# supervisor (the damping state machine). Pure, like boomdamp_control: no I/O, no clock, no
# allocation after construction, so the daemon's RT loop and the lockstep simulator run the same
# code and the tests drive time by hand.
add_library(boomdamp_safety STATIC
  src/fault.cpp
  src/supervisor.cpp
  src/watchdog.cpp)
target_include_directories(boomdamp_safety PUBLIC include)
target_link_libraries(boomdamp_safety PUBLIC boomdamp_can boomdamp_control)
