#include "boomdamp/hub/hub.hpp"

#include <algorithm>
#include <cmath>

namespace boomdamp::hub {

store::TelemetryRow telemetry_row(const loop::TelemetrySample& s) noexcept {
  store::TelemetryRow r;
  r.t_ns = s.t_ns;
  r.rod_force_N = s.rod_force_N;
  r.piston_position_m = s.piston_position_m;
  r.piston_velocity_m_s = s.piston_velocity_m_s;
  r.v_set_m_s = s.v_set_m_s;
  r.valve_command = s.valve_command;
  r.spring_base_m = s.spring_base_m;
  r.state = s.state;
  r.valve_enable = s.valve_enable;
  return r;
}

WakeWindow::WakeWindow(std::size_t n) : samples_(std::max<std::size_t>(n, 1), 0) {}

void WakeWindow::add(std::uint64_t ns) {
  samples_[next_++ % samples_.size()] = ns;
  count_ = std::min(count_ + 1, samples_.size());
}

std::uint64_t WakeWindow::percentile(double q) {
  if (count_ == 0) return 0;
  scratch_.assign(samples_.begin(), samples_.begin() + static_cast<std::ptrdiff_t>(count_));
  const auto k = static_cast<std::ptrdiff_t>(std::lround(q * static_cast<double>(count_ - 1)));
  std::nth_element(scratch_.begin(), scratch_.begin() + k, scratch_.end());
  return scratch_[static_cast<std::size_t>(k)];
}

Hub::Hub(loop::DaemonLoop& loop, double telemetry_rate_hz, std::uint64_t t0_ns)
    : loop_(loop), t0_ns_(t0_ns), wake_(static_cast<std::size_t>(telemetry_rate_hz)) {}

void Hub::drain() {
  std::size_t n_outcomes = 0;
  while (n_outcomes < outcomes_.size() && loop_.request_outcomes().pop(outcomes_[n_outcomes])) {
    ++n_outcomes;
  }
  loop::LoggedEvent le;
  while (loop_.events().pop(le)) {
    const store::EventRow row = store::event_row(le.t_ns, le.event);
    for (Sink* s : sinks_) s->on_event(le, row);
  }
  batch_.clear();
  loop::TelemetrySample ts;
  while (loop_.telemetry().pop(ts)) {
    batch_.push_back(ts);
    wake_.add(ts.wake_latency_ns);
  }
  if (!batch_.empty()) {
    const std::uint64_t p50 = wake_.percentile(0.5), p99 = wake_.percentile(0.99);
    for (const loop::TelemetrySample& s : batch_) {
      // A damping episode's KPIs run on through DEGRADED: damping acts all along.
      const bool damping = s.state == static_cast<std::uint8_t>(safety::State::kDamping) ||
                           s.state == static_cast<std::uint8_t>(safety::State::kDegraded);
      const Kpi& k = kpi_.update((s.t_ns - t0_ns_) * 1e-9, s.rod_force_N, damping);
      if (auto row = episodes_.update(s.t_ns, damping, k)) {
        for (Sink* sink : sinks_) sink->on_kpi_episode(*row);
      }
      const TelemetryItem item{s, k, p50, p99};
      for (Sink* sink : sinks_) sink->on_telemetry(item);
    }
  }
  loop::LoggedFrame lf;
  while (loop_.frames().pop(lf)) {
    for (Sink* s : sinks_) s->on_frame(lf);
  }
  for (std::size_t i = 0; i < n_outcomes; ++i) {
    for (Sink* s : sinks_) s->on_outcome(outcomes_[i]);
  }
  for (Sink* s : sinks_) s->flush();
}

void Hub::finish(std::uint64_t t_ns) {
  if (auto row = episodes_.finish(t_ns)) {
    for (Sink* s : sinks_) s->on_kpi_episode(*row);
  }
}

FileSink::FileSink(std::FILE* events, std::FILE* telemetry, std::FILE* record, std::string bus_name,
                   std::uint64_t t0_ns)
    : events_(events),
      telemetry_(telemetry),
      record_(record),
      bus_name_(std::move(bus_name)),
      t0_ns_(t0_ns),
      candump_(record != nullptr ? record : stdout) {
  if (telemetry_) {
    std::fprintf(telemetry_,
                 "t_s,state,first_fault,rod_force_N,piston_position_m,piston_velocity_m_s,"
                 "v_set_m_s,valve_command,valve_enable,spring_base_m,p0_Pa,p_A_Pa,p_B_Pa,"
                 "c_N_per_m,d_Ns_per_m,wake_latency_us\n");
  }
}

void FileSink::on_event(const loop::LoggedEvent& /*e*/, const store::EventRow& row) {
  const std::string line = store::event_json(row, t0_ns_).dump();
  if (events_) std::fprintf(events_, "%s\n", line.c_str());
  std::fprintf(stderr, "boomdampd: %s\n", line.c_str());
}

void FileSink::on_telemetry(const TelemetryItem& item) {
  if (!telemetry_) return;
  const loop::TelemetrySample& s = item.sample;
  std::fprintf(telemetry_,
               "%.4f,%u,%u,%.1f,%.6f,%.5f,%.5f,%.5f,%d,%.6f,%.0f,%.0f,%.0f,%.0f,%.0f,%.1f\n",
               (s.t_ns - t0_ns_) * 1e-9, s.state, s.first_fault, s.rod_force_N, s.piston_position_m,
               s.piston_velocity_m_s, s.v_set_m_s, s.valve_command, s.valve_enable ? 1 : 0,
               s.spring_base_m, s.supply_pressure_Pa, s.pressure_A_Pa, s.pressure_B_Pa, s.c_N_per_m,
               s.d_Ns_per_m, s.wake_latency_ns * 1e-3);
}

void FileSink::on_frame(const loop::LoggedFrame& f) {
  if (record_) candump_.write(bus_name_, {f.frame, f.t_ns});
}

void FileSink::flush() {
  for (std::FILE* f : {events_, telemetry_, record_}) {
    if (f) std::fflush(f);
  }
}

StoreSink::StoreSink(store::SessionStore& store, double telemetry_rate_hz, std::uint64_t t0_ns)
    : store_(store),
      period_s_(telemetry_rate_hz > 0 ? 1.0 / telemetry_rate_hz : 0),
      t0_ns_(t0_ns) {}

void StoreSink::on_event(const loop::LoggedEvent& /*e*/, const store::EventRow& row) {
  store_.push_hub_event(row);
}

void StoreSink::on_telemetry(const TelemetryItem& item) {
  // Decimation: the loop's telemetry rate in, store.telemetry_rate_hz rows out.
  const double t_s = (item.sample.t_ns - t0_ns_) * 1e-9;
  if (period_s_ > 0 && t_s + 0.25 * period_s_ >= next_t_s_) {
    next_t_s_ = std::max(next_t_s_ + period_s_, t_s + 0.5 * period_s_);
    store_.push_telemetry(telemetry_row(item.sample));
  }
}

void StoreSink::on_kpi_episode(const store::KpiRow& row) { store_.push_kpi(row); }

}  // namespace boomdamp::hub
