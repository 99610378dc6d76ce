// The truck's loop in simulated time, for the lockstep runs (lockstep.cpp) and the commissioning
// procedure (commission.cpp). Internal to the simulator.
#pragma once

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <deque>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "boomdamp/bus/bus.hpp"
#include "boomdamp/daemon/config.hpp"
#include "boomdamp/loop/daemon_loop.hpp"
#include "boomdamp/safety/fault.hpp"
#include "boomdamp/sim/plant_config.hpp"
#include "boomdamp/sim/scenario.hpp"
#include "serve/plant_node.hpp"

namespace boomdamp::sim {

// Sample -> valve acting, as the live loop has it with this config: locked to the frames
// ([loop] phase_lock), the lag plus the cycle's work and the two frames on a 1 Mbit/s bus
// (kLockedWorkNs: the locked loop's p99 end-to-end in scripts/bench is 0.24-0.49 ms with the
// 0.2 ms lag, before any wire time); free-running, one period (its worst case). Plus extra_ms.
inline constexpr std::uint64_t kLockedWorkNs = 300'000;
inline std::uint64_t lockstep_delay_ns(const daemon::DaemonConfig& dcfg, double extra_ms) {
  const auto period_ns = static_cast<std::uint64_t>(std::llround(1e9 / dcfg.loop.rate_hz));
  const std::uint64_t base =
      dcfg.loop.phase_lock
          ? std::min(period_ns,
                     static_cast<std::uint64_t>(std::llround(dcfg.loop.phase_lock_lag_us * 1e3)) +
                         kLockedWorkNs)
          : period_ns;
  return base + static_cast<std::uint64_t>(std::llround(extra_ms * 1e6));
}

// What the truck runs, in simulated time: the machine as its CAN node (sim/serve/plant_node: the
// sensors with their counters and CRC, a valve that takes only valid commands and goes neutral on
// its own timeout, VALVE_STATUS) and the daemon's own cycle (DaemonLoop: decode and check every
// frame, the watchdog, the law, the output check, the supervisor), on an in-process loopback bus.
// The operator is a request queue like the IPC server's and a panel that sends heartbeats.
//
// Timing, as the live system has it: the node samples at t_k and sends; the daemon's cycle reads
// those frames and sends its command; the valve acts on it when it arrives (PlantNode), delay_ns
// after the sample, and holds it until the next. The delay is what the live loop measures
// (lockstep_delay_ns): a loop locked to the sensor frames answers lag + its work after the frame,
// a free-running one at a random phase, up to one period (taken whole: the safe side).
class TruckLoop {
 public:
  TruckLoop(const PlantConfig& config, const daemon::DaemonConfig& dcfg,
            const std::vector<Excitation>& excitations, double first_mode_hz,
            std::uint64_t delay_ns, const std::vector<std::string>& fault_specs)
      : period_ns_(static_cast<std::uint64_t>(std::llround(1e9 / dcfg.loop.rate_hz))),
        delay_ns_(delay_ns),
        url_(bus_url()),
        node_(config, node_options(period_ns_, excitations, first_mode_hz)),
        daemon_bus_(bus::open_bus(url_)),
        node_bus_(bus::open_bus(url_)),
        loop_(dcfg, *daemon_bus_, kT0Ns) {
    loop_.set_stamp_with_cycle_time(true);
    // Faults of the node, as `serve --fault` takes them: the truck's watchdog has to catch them.
    for (const std::string& spec : fault_specs) {
      const serve::ParsedFault pf = serve::parse_fault_spec(spec);
      if (!pf.ok()) throw std::invalid_argument("--fault " + pf.error);
      serve::NodeCommand c;
      c.type = serve::NodeCommand::Type::kAddFault;
      c.fault = pf.fault;
      if (node_.apply(c) != serve::CommandResult::kOk) {
        throw std::invalid_argument("too many --fault");
      }
    }
  }

  // One period at t_k = k * period. `want_damping`: the operator's request stands (posted while
  // the supervisor is in STANDBY; a fault stays until someone acknowledges: nobody does here).
  void period(bool want_damping, double jog_rate_m_s) {
    // The commands that arrived since the last tick, each at its own time.
    const std::uint64_t t_ns = node_.now_ns();
    while (!to_valve_.empty() && to_valve_.front().first <= t_ns) {
      node_.on_frame(to_valve_.front().second, to_valve_.front().first,
                     kT0Ns + to_valve_.front().first);
      to_valve_.pop_front();
    }
    node_.tick(now_ns(), batch_);
    for (std::size_t i = 0; i < batch_.count; ++i) node_bus_->send(batch_.frames[i]);

    const auto state = static_cast<safety::State>(loop_.status().state.load());
    if (want_damping && state == safety::State::kStandby) {
      loop_.request_queue().push({next_id_++, safety::Request::kDampingOn});
    } else if (!want_damping &&
               (state == safety::State::kDamping || state == safety::State::kDegraded)) {
      loop_.request_queue().push({next_id_++, safety::Request::kDampingOff});
    }
    loop::Requests& r = loop_.requests();
    r.heartbeat_ns.store(now_ns());
    r.heartbeat_seen.store(true);
    r.jog_rate_m_s.store(jog_rate_m_s);
    loop_.cycle(now_ns(), 0, false);

    loop::RequestOutcome o;
    while (loop_.request_outcomes().pop(o)) {
    }
    loop::LoggedEvent e;
    while (loop_.events().pop(e)) {
      if (e.event.kind != safety::EventKind::kFaultRaised) continue;
      const std::string name = safety::fault_name(e.event.fault);
      if (std::find(faults_.begin(), faults_.end(), name) == faults_.end()) faults_.push_back(name);
    }
    loop::TelemetrySample ts;
    while (loop_.telemetry().pop(ts)) {
    }
    bus::TimedFrame f;
    while (node_bus_->receive(f) == bus::BusStatus::kOk) {
      to_valve_.emplace_back(t_ns + delay_ns_, f.frame);
    }
  }

  // As of the last period's sample (before its plant step), as PlantNode keeps them.
  const Truth& truth() const { return node_.truth(); }
  const serve::PlantNode& node() const { return node_; }
  const control::Output& output() const { return loop_.last_output(); }
  const std::vector<std::string>& faults() const { return faults_; }
  loop::DaemonLoop& loop() { return loop_; }
  // The cycle's time of the next period (simulated CLOCK_MONOTONIC).
  std::uint64_t now_ns() const { return kT0Ns + node_.ticks() * period_ns_; }
  // Sample -> valve acting: the delay, up to the plant's next sub-step boundary (PlantNode).
  double delay_ms() const {
    const std::uint64_t whole = delay_ns_ / period_ns_ * period_ns_;
    const std::uint64_t rest = node_.substeps_before(delay_ns_ - whole) * node_.substep_ns();
    return static_cast<double>(whole + rest) * 1e-6;
  }

 private:
  static constexpr std::uint64_t kT0Ns = 1'000'000'000;
  static serve::NodeOptions node_options(std::uint64_t period_ns,
                                         const std::vector<Excitation>& excitations,
                                         double first_mode_hz) {
    serve::NodeOptions o;
    o.period_ns = period_ns;
    o.excitations = excitations;
    o.first_mode_hz = first_mode_hz;
    return o;
  }
  // A bus of its own per run (names are per process; runs may share one).
  static std::string bus_url() {
    static std::atomic<unsigned> runs{0};
    return "loopback:ls" + std::to_string(::getpid() % 100000) + "." +
           std::to_string(runs.fetch_add(1) % 10000);
  }

  std::uint64_t period_ns_;
  std::uint64_t delay_ns_;
  std::string url_;
  serve::PlantNode node_;
  std::unique_ptr<bus::Bus> daemon_bus_, node_bus_;
  loop::DaemonLoop loop_;
  serve::TxBatch batch_;
  std::deque<std::pair<std::uint64_t, can::Frame>> to_valve_;  // (its arrival, sim ns; frame)
  std::vector<std::string> faults_;
  std::uint64_t next_id_ = 1;
};

}  // namespace boomdamp::sim
