// What `serve` tells the outside world: the status snapshot (published by the real-time loop
// every period, a plain copyable struct), its JSON form (built on the I/O thread for the `status`
// command and --status-json), and the ground-truth log sample (--log CSV).
#pragma once

#include <array>
#include <cstdint>
#include <cstdio>
#include <string>

#include "serve/fault_injection.hpp"
#include "serve/plant_node.hpp"

namespace boomdamp::sim::serve {

// Counters of the real-time loop itself.
struct LoopStats {
  std::uint64_t overruns = 0;          // ticks that woke more than one period after their deadline
  std::uint64_t resyncs = 0;           // so late that the schedule restarted (the sim paused)
  std::uint64_t max_lateness_ns = 0;   // worst wake-up after a deadline, wall clock
  std::uint64_t bus_tx_errors = 0;     // send() did not take a frame
  std::uint64_t bus_rx_errors = 0;     // receive() reported an error
  std::uint64_t log_dropped = 0;       // log samples lost because the writer lagged
  std::uint64_t commands_applied = 0;  // control commands taken by the loop
};

struct StatusSnapshot {
  std::uint64_t ticks = 0;
  double sim_time_s = 0;
  std::uint64_t mono_ns = 0;  // CLOCK_MONOTONIC of the tick
  bool finished = false;
  Truth truth;
  PlantInputs inputs;
  ValveView valve;
  ExcitationView excitation;
  can::RxCounts valve_cmd;
  RxStats rx;
  TxCounts tx;
  FaultStats fault_stats;
  std::array<Fault, FaultInjector::kMaxFaults> faults{};
  std::array<bool, FaultInjector::kMaxFaults> fault_active{};
  std::uint32_t fault_count = 0;
  LoopStats loop;
};

// Fills everything but `loop`, `mono_ns` and `finished` from the node. Real-time safe.
void fill_snapshot(const PlantNode& node, StatusSnapshot& out) noexcept;

// Fixed facts of a run, for the JSON.
struct RunInfo {
  std::string plant_file, plant_name, bus_url;
  double rate_factor = 1;
  double period_s = 0;
  double first_mode_hz = 0;
  std::uint32_t valve_timeout_ms = 0;
  const Scenario* scenario = nullptr;  // may be null
  std::uint64_t status_skipped = 0;    // publishes the box skipped (read by the I/O side)
};

// One line of JSON, no newline. Times that have not happened are null.
std::string status_json(const StatusSnapshot& s, const RunInfo& info);

struct LogSample {
  double t_s;
  double rod_force_N;
  double piston_position_m;
  double piston_velocity_m_s;
  double tip_z_m;
  std::uint8_t valve_enable;
  double valve_command;
  double spool;
  std::uint8_t valve_state;
  double p_A_Pa;
  double p_B_Pa;
  double tip_force_N;
};

LogSample make_log_sample(const PlantNode& node) noexcept;

inline constexpr const char* kLogHeader =
    "t_s,rod_force_N,piston_position_m,piston_velocity_m_s,tip_z_m,valve_enable,valve_command,"
    "spool,valve_state,p_A_Pa,p_B_Pa,tip_force_N\n";

// False on a write error.
bool write_log_row(std::FILE* f, const LogSample& s);

}  // namespace boomdamp::sim::serve
