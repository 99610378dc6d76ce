// `boomdamp-sim serve`: the plant in real time as a CAN node, standing in for the machine's
// sensors and valve on a bus (udp multicast on a laptop, vcan/can in the lab), with fault
// injection for testing the daemon against the real process.
//
// Threads: the calling thread runs the real-time loop (bus I/O, plant, sensors, valve, faults) on
// CLOCK_MONOTONIC absolute deadlines; one I/O thread serves the control socket and writes the
// --log CSV. They share only preallocated channels (rt_channels.hpp): commands in through an SPSC
// ring (acknowledged through an atomic sequence number), log samples out through another, the
// status snapshot through a try-lock box. The loop never waits on the I/O thread, so a slow disk
// or a client asking for status every millisecond cannot make it miss a deadline.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "boomdamp/can/messages.gen.hpp"

namespace CLI {
class App;
}

namespace boomdamp::sim::serve {

struct ServeOptions {
  std::string plant_path;
  std::string bus_url;
  std::string scenario_path;  // empty: no scenario excitation
  std::string control_path;   // empty: no control socket
  std::vector<std::string> faults;
  std::string log_path;              // empty: no ground-truth CSV
  std::string status_json_path;      // empty: none written on exit
  std::optional<double> duration_s;  // sim time; none: until SIGINT/SIGTERM/quit
  double rate_factor = 1;            // > 1 runs faster than real time (tests)
  std::uint32_t valve_timeout_ms = can::kValveCmdDesc.timeout_ms;  // BoomdampTimeoutMs
};

// Registers the `serve` subcommand on the boomdamp-sim app, bound to `opts`.
CLI::App* add_serve_subcommand(CLI::App& app, ServeOptions& opts);

// Runs until --duration, SIGINT/SIGTERM or `quit`. Returns 0 on a clean stop, 2 on bad arguments
// (one line on stderr: "boomdamp-sim: ..."), 1 on a runtime failure.
int serve_main(const ServeOptions& opts);

}  // namespace boomdamp::sim::serve
