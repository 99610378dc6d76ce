// The telemetry message, and the fault lists that telemetry and the status share. Pure: a sample
// with its KPIs and what the server knows beside it in, the protocol's JSON out (the keys of
// shared/ipc/include/boomdamp/ipc/protocol.hpp). Per client the server only adds "skipped".
#pragma once

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "boomdamp/control/params.hpp"
#include "boomdamp/hub/kpi.hpp"
#include "boomdamp/loop/daemon_loop.hpp"

namespace boomdamp::server {

// The active faults (a bit per safety::fault_code) by name, in the fault table's order.
nlohmann::json fault_names(const std::array<std::uint64_t, 4>& words);

// The active conditions as the cab display shows them: most important first (those that latch the
// valve to neutral and block re-engaging, then the transients that pause damping, then those that
// stop motion, then warnings; by code within a class), each with its class and the operator's
// sentence. The first fault the supervisor latched may be long cleared while another is active:
// this says which block now.
nlohmann::json fault_details(const std::array<std::uint64_t, 4>& words);

// What goes into a telemetry message beside the sample and its KPIs.
struct TelemetryContext {
  std::uint64_t t0_ns = 0;                         // the daemon's time zero: t_s counts from it
  std::uint64_t now_ns = 0;                        // CLOCK_MONOTONIC when encoded: the data's age
  std::uint64_t wake_p50_ns = 0, wake_p99_ns = 0;  // over the last second of samples
  std::uint64_t cycles = 0, overruns = 0;
  bool sensors_ready = false;
  const control::ControllerParams* params = nullptr;  // the running set: its c/d limits
  bool store_ok = true;
  std::string store_error;
  // The valve adaptation's estimate (LoopStatus): for the technician's screen.
  double valve_null_shift = 0, valve_dead_band_shift = 0, valve_excited_s = 0;
  // Commissioning (issue 17): commission_summary_json(); nullptr = not sent.
  const nlohmann::json* commissioning = nullptr;
};

nlohmann::json telemetry_json(const loop::TelemetrySample& sample, const hub::Kpi& kpi,
                              const TelemetryContext& ctx);

// The machine's work around the C-joint (issue 18) as telemetry and the status carry it: an
// object with "pump", "pose" and "schedule" (protocol.hpp).
nlohmann::json machine_json(const loop::TelemetrySample& sample,
                            const control::ControllerParams& params);

// The schedule's points as the welcome and the status carry them: [{"name", "inclination_deg",
// "line": "full"|"empty"|"any", "c_N_per_m", "d_Ns_per_m"}], `names` index by index ("" beyond).
nlohmann::json schedule_table_json(const control::Schedule& schedule,
                                   const std::vector<std::string>& names);

}  // namespace boomdamp::server
