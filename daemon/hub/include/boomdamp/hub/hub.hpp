// The hub: the thread that drains the RT loop's rings (daemon_loop.hpp) and hands every record on
// to its sinks - the output files, the session store, the IPC server. It computes what belongs to
// no single sink: the live KPIs of each telemetry sample (kpi.hpp), the damping episodes' KPI
// rows, and the loop's wake-up latency over the last second. One drain() takes, in this order:
//   1. the request outcomes (the RT thread pushes a cycle's events before its outcomes, so every
//      event of the cycles whose outcomes are taken here is in the event ring by now),
//   2. the events, 3. the telemetry, 4. the frames - each record to every sink in the order the
//      sinks were added -, then 5. the outcomes taken in 1., and 6. flush() on every sink.
// Sinks never block: each writes to a file, a ring that drops, or a buffer.
#pragma once

#include <array>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "boomdamp/bus/candump.hpp"
#include "boomdamp/hub/kpi.hpp"
#include "boomdamp/loop/daemon_loop.hpp"
#include "boomdamp/store/records.hpp"
#include "boomdamp/store/store.hpp"

namespace boomdamp::hub {

// One telemetry sample as the hub hands it on: the sample (with the active faults of its cycle),
// its KPIs, and the loop's wake-up latency percentiles over the last second.
struct TelemetryItem {
  const loop::TelemetrySample& sample;
  const Kpi& kpi;
  std::uint64_t wake_p50_ns, wake_p99_ns;
};

class Sink {
 public:
  virtual ~Sink() = default;
  // The event as the loop logged it, and as a store row (kind names, codes).
  virtual void on_event(const loop::LoggedEvent& /*event*/, const store::EventRow& /*row*/) {}
  virtual void on_telemetry(const TelemetryItem& /*item*/) {}
  virtual void on_kpi_episode(const store::KpiRow& /*row*/) {}  // a damping episode ended
  virtual void on_frame(const loop::LoggedFrame& /*frame*/) {}
  virtual void on_outcome(const loop::RequestOutcome& /*outcome*/) {}
  virtual void flush() {}  // the end of one drain()
};

// The store's row of a telemetry sample.
store::TelemetryRow telemetry_row(const loop::TelemetrySample& s) noexcept;

// Wake-up latency percentiles over the last `n` telemetry samples.
class WakeWindow {
 public:
  explicit WakeWindow(std::size_t n);
  void add(std::uint64_t ns);
  std::uint64_t percentile(double q);

 private:
  std::vector<std::uint64_t> samples_, scratch_;
  std::size_t next_ = 0, count_ = 0;
};

class Hub {
 public:
  // telemetry_rate_hz: the loop's telemetry rate (the wake window is a second of it); t0_ns: the
  // daemon's start, the zero of the KPIs' time.
  Hub(loop::DaemonLoop& loop, double telemetry_rate_hz, std::uint64_t t0_ns);
  void add(Sink& sink) { sinks_.push_back(&sink); }
  void drain();
  // The daemon stops: the damping episode still open ends at t_ns (after the last drain()).
  void finish(std::uint64_t t_ns);

 private:
  loop::DaemonLoop& loop_;
  std::uint64_t t0_ns_;
  std::vector<Sink*> sinks_;
  KpiEstimator kpi_;
  EpisodeTracker episodes_;
  WakeWindow wake_;
  std::array<loop::RequestOutcome, 64> outcomes_{};
  std::vector<loop::TelemetrySample> batch_;
};

// --events (JSON lines, each also on stderr), --telemetry (CSV) and --record (candump -L). A
// nullptr file is not written. t0_ns: the daemon's start, the zero of t_s.
class FileSink final : public Sink {
 public:
  FileSink(std::FILE* events, std::FILE* telemetry, std::FILE* record, std::string bus_name,
           std::uint64_t t0_ns);
  void on_event(const loop::LoggedEvent& e, const store::EventRow& row) override;
  void on_telemetry(const TelemetryItem& item) override;
  void on_frame(const loop::LoggedFrame& f) override;
  void flush() override;

 private:
  std::FILE *events_, *telemetry_, *record_;
  std::string bus_name_;
  std::uint64_t t0_ns_;
  bus::CandumpWriter candump_;
};

// The session store: every event, the KPI rows, telemetry decimated to store.telemetry_rate_hz
// (0 = none).
class StoreSink final : public Sink {
 public:
  StoreSink(store::SessionStore& store, double telemetry_rate_hz, std::uint64_t t0_ns);
  void on_event(const loop::LoggedEvent& e, const store::EventRow& row) override;
  void on_telemetry(const TelemetryItem& item) override;
  void on_kpi_episode(const store::KpiRow& row) override;

 private:
  store::SessionStore& store_;
  double period_s_;
  std::uint64_t t0_ns_;
  double next_t_s_ = 0;
};

}  // namespace boomdamp::hub
