// What the IPC thread keeps of the commissioning tests (issue 17): the test it started, and what
// the analysis (daemon/commission, run here off the RT thread once the loop's record is complete)
// found in the last ones; and the JSON `commission show` answers with.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "boomdamp/commission/analysis.hpp"
#include "boomdamp/loop/daemon_loop.hpp"
#include "boomdamp/store/records.hpp"

namespace boomdamp::server {

// Where the boom stood when its test ended (issue 18: a commissioning at a pose is a point of
// the pose schedule): the inclinometers' A-D and the pump's line, as the daemon heard them.
struct PoseAtTest {
  double inclination_deg[4] = {0, 0, 0, 0};
  int line_filled = -1;  // 1 full, 0 empty, -1 no pump heard
};

struct Commissioning {
  commission::TestKind running = commission::TestKind::kNone;  // started here, not yet analysed
  std::uint32_t expect_starts = 0;  // LoopStatus::test_starts once the loop has taken it
  store::Who who;                   // who started it
  std::optional<commission::ValveFit> valve;
  std::optional<commission::BoomFit> boom;
  std::optional<commission::Suggestion> suggestion;
  std::optional<PoseAtTest> boom_pose;  // the last boom test's; none without fresh inclinometers
  std::string last;  // the last test's end: "valve done", "boom aborted: speed_bound"
};

// The loop has ended the test `c.running` (its record complete): analyse it into `c`. Returns
// the commissioning event's detail for the store (at most 95 characters).
std::string analyse_test(Commissioning& c, const commission::TestSignal& t,
                         const control::ControllerParams& p, const loop::MachineState& machine);

// The store's row of the test analyse_test() has just analysed (figures, drawing, raw record),
// and of the technician applying the suggestion (c, d and the fit it came from).
store::CommissioningRow commissioning_row(const Commissioning& c, const commission::TestSignal& t,
                                          const control::ControllerParams& p);
// The technician discarding the results: what was discarded, and who.
store::CommissioningRow discard_row(const Commissioning& c, const store::Who& who);
// The technician applying them: the c, d and the valve's play as now set.
store::CommissioningRow apply_row(const Commissioning& c, const store::Who& who, double c_N_per_m,
                                  double d_Ns_per_m, double valve_hysteresis);

// {"inclination_deg": [A, B, C, D], "line": "full" | "empty" | "unknown"}, null without one.
nlohmann::json pose_json(const std::optional<PoseAtTest>& pose);

nlohmann::json commission_json(const Commissioning& c, const loop::LoopStatus& s);
// The few figures telemetry carries for the technician's screen (~250 bytes): the test's state
// and progress, and the last valve's edges, modes and suggestion when there are some.
nlohmann::json commission_summary_json(const Commissioning& c, const loop::LoopStatus& s);

}  // namespace boomdamp::server
