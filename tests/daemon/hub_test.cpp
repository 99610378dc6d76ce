// The hub (issue 21, item 3): a daemon loop on its rig, drained into recording sinks. What every
// sink is handed, in which order, and what the hub adds: the KPIs of each sample, a KPI row per
// damping episode, the wake-up percentiles.
#include "boomdamp/hub/hub.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <string>
#include <vector>

#include "loop_rig.hpp"

namespace boomdamp::test {
namespace {

using safety::State;

// Records what it is handed, as one line per call: "event state_changed", "telemetry", ...
struct Recorder final : hub::Sink {
  std::vector<std::string> calls;
  std::vector<loop::TelemetrySample> samples;
  std::vector<store::KpiRow> episodes;
  std::vector<std::uint64_t> outcome_ids;
  std::uint64_t last_p99_ns = 0;
  int flushes = 0;
  void on_event(const loop::LoggedEvent&, const store::EventRow& row) override {
    calls.push_back(std::string("event ") + row.kind);
  }
  void on_telemetry(const hub::TelemetryItem& t) override {
    calls.emplace_back("telemetry");
    samples.push_back(t.sample);
    last_p99_ns = t.wake_p99_ns;
  }
  void on_kpi_episode(const store::KpiRow& row) override {
    calls.emplace_back("kpi");
    episodes.push_back(row);
  }
  void on_outcome(const loop::RequestOutcome& o) override {
    calls.emplace_back("outcome");
    outcome_ids.push_back(o.id);
  }
  void flush() override { ++flushes; }
};

TEST(Hub, EverySinkGetsEveryRecordAndTheOutcomeAfterItsEvents) {
  LoopRig r("hub-order");
  hub::Hub h(r.loop(), r.config().telemetry.rate_hz, r.now_ns());
  Recorder a, b;
  h.add(a);
  h.add(b);
  r.ticks(20);
  h.drain();
  ASSERT_TRUE(r.loop().request_queue().push({7, safety::Request::kDampingOn}));
  r.tick();
  h.drain();
  EXPECT_EQ(a.calls, b.calls) << "the same records, in the same order";
  EXPECT_EQ(a.flushes, 2);
  ASSERT_EQ(a.outcome_ids, std::vector<std::uint64_t>{7});
  // The outcome comes after the event of the cycle that took it (the reply waits for it).
  const auto event = std::find(a.calls.begin(), a.calls.end(), "event state_changed");
  const auto outcome = std::find(a.calls.begin(), a.calls.end(), "outcome");
  ASSERT_NE(event, a.calls.end());
  EXPECT_LT(event, outcome);
  EXPECT_EQ(a.calls.back(), "outcome");
  EXPECT_GE(a.samples.size(), 4u);
}

TEST(Hub, ADampingEpisodeEndsInOneKpiRowAndFinishClosesAnOpenOne) {
  LoopRig r("hub-kpi");
  hub::Hub h(r.loop(), r.config().telemetry.rate_hz, r.now_ns());
  Recorder rec;
  h.add(rec);
  r.ticks(20);
  r.loop().requests().damping_on.store(true);
  r.ticks(100);
  h.drain();
  EXPECT_TRUE(rec.episodes.empty());
  r.loop().requests().damping_off.store(true);
  r.ticks(10);
  h.drain();
  ASSERT_EQ(rec.episodes.size(), 1u);
  EXPECT_LT(rec.episodes[0].start_ns, rec.episodes[0].end_ns);
  r.loop().requests().damping_on.store(true);
  r.ticks(50);
  h.drain();
  h.finish(r.now_ns());
  ASSERT_EQ(rec.episodes.size(), 2u) << "the open episode ends when the daemon stops";
  EXPECT_EQ(rec.episodes[1].end_ns, r.now_ns());
  // Every sample carries its cycle's active conditions: none on this healthy rig.
  for (const loop::TelemetrySample& s : rec.samples) {
    EXPECT_EQ(s.faults, (std::array<std::uint64_t, 4>{})) << s.t_ns;
  }
}

// The percentiles the HMI shows as the loop's wake-up latency: over the last n samples only.
TEST(Hub, TheWakeWindowHoldsTheLastSamples) {
  hub::WakeWindow w(4);
  EXPECT_EQ(w.percentile(0.5), 0u) << "nothing yet";
  for (std::uint64_t ns : {10u, 40u, 20u, 30u, 1000u}) w.add(ns);  // the 10 falls out
  EXPECT_EQ(w.percentile(0.0), 20u);
  EXPECT_EQ(w.percentile(0.5), 40u);
  EXPECT_EQ(w.percentile(1.0), 1000u);
}

}  // namespace
}  // namespace boomdamp::test
