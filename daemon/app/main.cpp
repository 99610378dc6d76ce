// boomdampd: the real-time damping daemon. Owns the C-joint sensors and valve on the CAN bus, runs
// the spring-damper control at absolute deadlines, supervises everything it reads and writes, and
// never lets a fault move the boom.
//
// Threads:
//   RT     DaemonLoop::cycle at the loop rate (SCHED_FIFO when permitted).
//   hub    (the main thread) drains the RT thread's rings every 5 ms: events, telemetry and frames
//          to the files, to the session store's rings and to the IPC thread's ring; computes the
//          live KPIs; feeds systemd's watchdog; turns signals into requests.
//   IPC    the HMI / boomdampctl socket (daemon/ipc/include/boomdamp/server/server.hpp).
//   store  the SQLite writer (daemon/store/include/boomdamp/store/store.hpp).
// Nothing the hub, IPC or store threads do can make the RT thread wait: they meet it only through
// atomics and SPSC rings that drop (and count) when full.
// Operator requests arrive over the IPC socket, and as signals:
//   SIGUSR1  acknowledge faults, then damping on      SIGUSR2  damping off
//   SIGTERM / SIGINT  stop: valve to hold, files closed, session ended 'clean', exit 0
// Test only, with --test-hooks (off by default; without it SIGRTMIN keeps its default action):
//   SIGRTMIN  a loop-overrun burst: the RT thread busy-waits 4 periods in each of the next
//             overrun_max + 10 cycles (tests/faults: the loop_overrun fault)
#include <pthread.h>
#include <signal.h>
#include <systemd/sd-daemon.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <thread>

#include "boomdamp/bus/bus.hpp"
#include "boomdamp/bus/candump.hpp"
#include "boomdamp/can/bus_load.hpp"
#include "boomdamp/daemon/config.hpp"
#include "boomdamp/loop/daemon_loop.hpp"
#include "boomdamp/loop/realtime.hpp"
#include "boomdamp/server/kpi.hpp"
#include "boomdamp/server/server.hpp"
#include "boomdamp/store/store.hpp"
#include "boomdamp/toml_reader.hpp"

#ifndef BOOMDAMP_VERSION
#define BOOMDAMP_VERSION "dev"
#endif

namespace {

using boomdamp::loop::DaemonLoop;
namespace safety = boomdamp::safety;

std::atomic<bool> g_stop{false};
std::atomic<bool> g_usr1{false};
std::atomic<bool> g_usr2{false};
std::atomic<bool> g_stall_burst{false};  // --test-hooks only

extern "C" void on_signal(int sig) {
  if (sig == SIGUSR1)
    g_usr1.store(true);
  else if (sig == SIGUSR2)
    g_usr2.store(true);
  else if (sig == SIGRTMIN)
    g_stall_burst.store(true);
  else
    g_stop.store(true);
}

void install_signals(bool test_hooks) {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  for (int s : {SIGTERM, SIGINT, SIGUSR1, SIGUSR2}) sigaction(s, &sa, nullptr);
  if (test_hooks) sigaction(SIGRTMIN, &sa, nullptr);
}

double unix_now_s() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<double>(ts.tv_sec) + ts.tv_nsec * 1e-9;
}

// Wake-up latency percentiles over the last `n` telemetry samples (one second), for the HMI.
class WakeWindow {
 public:
  explicit WakeWindow(std::size_t n) : samples_(std::max<std::size_t>(n, 1), 0) {}
  void add(std::uint64_t ns) {
    samples_[next_++ % samples_.size()] = ns;
    count_ = std::min(count_ + 1, samples_.size());
  }
  std::uint64_t percentile(double q) {
    if (count_ == 0) return 0;
    scratch_.assign(samples_.begin(), samples_.begin() + static_cast<std::ptrdiff_t>(count_));
    const auto k = static_cast<std::ptrdiff_t>(std::lround(q * static_cast<double>(count_ - 1)));
    std::nth_element(scratch_.begin(), scratch_.begin() + k, scratch_.end());
    return scratch_[static_cast<std::size_t>(k)];
  }

 private:
  std::vector<std::uint64_t> samples_, scratch_;
  std::size_t next_ = 0, count_ = 0;
};

void print_bus_load(double rate_hz) {
  std::printf("bus load at a %.0f Hz loop, worst-case bit stuffing:\n", rate_hz);
  for (std::uint32_t br : {1'000'000u, 500'000u, 250'000u}) {
    const auto l = boomdamp::can::bus_load({br, rate_hz});
    std::printf("  %4u kbit/s  %6.1f %%  (%.0f bit/s)\n", br / 1000, 100 * l.fraction,
                l.bits_per_s);
  }
}

}  // namespace

// A function-try-block: an unexpected exception (allocation, JSON, filesystem) ends the daemon
// with its message and exit 1 instead of std::terminate's abort (clang-tidy
// bugprone-exception-escape). The valve goes neutral by its own timeout either way.
int main(int argc, char** argv) try {
  CLI::App app{"boomdampd: real-time active vibration damping of a concrete-pump boom"};
  std::string config_path = boomdamp::daemon::default_config_path();
  std::string bus_url, record_path, telemetry_path, events_path, status_path;
  std::string socket_path, store_path;
  double duration_s = 0;
  bool engage = false, bus_load = false, version = false, no_rt = false, no_store = false;
  bool test_hooks = false;
  app.add_option("--config", config_path, "Config file (TOML)")->capture_default_str();
  app.add_option("--bus", bus_url,
                 "Bus URL, overrides [bus] url (socketcan:can0, udp:G:P, replay:F)");
  app.add_flag("--engage", engage, "Request damping as soon as every sensor is fresh");
  app.add_option("--record", record_path, "Record every frame read and written, candump -L format");
  app.add_option("--telemetry", telemetry_path, "Write telemetry CSV at [telemetry] rate_hz");
  app.add_option("--events", events_path, "Write supervisor events as JSON lines");
  app.add_option("--status-json", status_path, "Write counters and loop timing here on exit");
  app.add_option("--duration", duration_s, "Stop after this many seconds (0 = run until SIGTERM)");
  app.add_flag("--bus-load", bus_load, "Print the bus load at the configured loop rate and exit");
  bool thresholds = false;
  app.add_flag("--watchdog-thresholds", thresholds,
               "Print the [watchdog] keys (default, range, why) as a Markdown table and exit");
  app.add_flag("--no-rt", no_rt, "Do not ask for SCHED_FIFO / mlockall (tests on shared machines)");
  app.add_flag("--version", version, "Print the version and exit");
  app.add_option("--socket", socket_path, "IPC socket, overrides [ipc] socket_path");
  app.add_option("--store", store_path, "Session database, overrides [store] path");
  app.add_flag("--no-store", no_store, "Do not record sessions (overrides [store] enabled)");
  app.add_flag("--test-hooks", test_hooks,
               "TESTS ONLY, never on a machine (default off): SIGRTMIN stalls the RT loop for a "
               "burst of overruns (tests/faults)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "boomdampd: %s (see --help)\n", e.what());
    return 2;
  }
  if (version) {
    std::printf("boomdampd %s\n", BOOMDAMP_VERSION);
    return 0;
  }
  if (thresholds) {
    std::fputs(boomdamp::daemon::watchdog_thresholds_markdown().c_str(), stdout);
    return 0;
  }

  boomdamp::daemon::DaemonConfig cfg;
  try {
    cfg = boomdamp::daemon::load_daemon_config(config_path);
  } catch (const boomdamp::ConfigError& e) {
    std::fprintf(stderr, "boomdampd: %s\n", e.what());
    return 2;
  }
  if (!bus_url.empty()) cfg.bus.url = bus_url;
  if (!socket_path.empty()) cfg.ipc.socket_path = socket_path;
  if (!store_path.empty()) cfg.store.path = store_path;
  if (no_store) cfg.store.enabled = false;
  if (bus_load) {
    print_bus_load(cfg.loop.rate_hz);
    return 0;
  }
  const auto load = boomdamp::can::bus_load({1'000'000u, cfg.loop.rate_hz});
  if (load.fraction > 0.30) {
    std::fprintf(stderr, "boomdampd: loop.rate_hz %.0f loads a 1 Mbit/s bus to %.0f %% (> 30 %%)\n",
                 cfg.loop.rate_hz, 100 * load.fraction);
    return 2;
  }

  auto open_out = [](const std::string& path) -> std::FILE* {
    if (path.empty()) return nullptr;
    std::FILE* f = std::fopen(path.c_str(), "w");
    if (f == nullptr) {
      std::fprintf(stderr, "boomdampd: cannot write %s: %s\n", path.c_str(), std::strerror(errno));
      std::exit(1);
    }
    return f;
  };
  std::FILE* record = open_out(record_path);
  std::FILE* telemetry = open_out(telemetry_path);
  std::FILE* events = open_out(events_path);

  std::unique_ptr<boomdamp::bus::Bus> bus;
  try {
    bus = boomdamp::bus::open_bus(cfg.bus.url);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "boomdampd: %s\n", e.what());
    return 1;
  }
  install_signals(test_hooks);

  const std::uint64_t t0 = boomdamp::bus::monotonic_now_ns();
  const double t0_unix_s = unix_now_s();
  auto loop = std::make_unique<DaemonLoop>(cfg, *bus, t0);
  loop->set_frame_logging(record != nullptr);

  boomdamp::store::SessionStore store(
      cfg.store, {BOOMDAMP_VERSION, cfg.file, cfg.file_hash, cfg.store.machine_id, t0, t0_unix_s});
  boomdamp::server::IpcServer ipc(cfg, *loop, store, t0, BOOMDAMP_VERSION);
  try {
    ipc.listen();
  } catch (const std::exception& e) {
    // Most likely a second daemon: two on one bus would both drive the valve. Do not start.
    std::fprintf(stderr, "boomdampd: %s\n", e.what());
    return 1;
  }
  for (const std::string& w : ipc.warnings()) {
    std::fprintf(stderr, "boomdampd: warning: %s\n", w.c_str());
  }
  store.start();
  boomdamp::loop::LoopTiming timing;
  std::atomic<std::uint64_t> stall_ns{0};
  boomdamp::loop::RealtimeReport rt;
  std::atomic<bool> rt_started{false};

  std::thread rt_thread([&] {
    if (!no_rt) rt = boomdamp::loop::setup_realtime(cfg.loop);
    rt_started.store(true);
    boomdamp::loop::run_loop(*loop, cfg.loop.rate_hz, g_stop, timing, stall_ns);
  });
  while (!rt_started.load()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  for (const std::string& w : rt.warnings)
    std::fprintf(stderr, "boomdampd: warning: %s\n", w.c_str());
  ipc.start();
  std::fprintf(stderr, "boomdampd %s: %s, %.0f Hz loop, bus %s%s%s, socket %s, store %s\n",
               BOOMDAMP_VERSION, cfg.file.c_str(), cfg.loop.rate_hz, cfg.bus.url.c_str(),
               rt.fifo ? ", SCHED_FIFO" : "", rt.locked ? ", memory locked" : "",
               cfg.ipc.socket_path.c_str(), cfg.store.enabled ? cfg.store.path.c_str() : "off");

  if (telemetry) {
    std::fprintf(telemetry,
                 "t_s,state,first_fault,rod_force_N,piston_position_m,piston_velocity_m_s,"
                 "v_set_m_s,valve_command,valve_enable,spring_base_m,p0_Pa,p_A_Pa,p_B_Pa,"
                 "c_N_per_m,d_Ns_per_m,wake_latency_us\n");
  }
  boomdamp::bus::CandumpWriter candump(record != nullptr ? record : stdout);
  const std::string iface(bus->name());

  // Writer thread work, here on the main thread: drain rings, feed systemd, handle requests.
  bool ready_sent = false, engaged_once = false;
  std::uint64_t last_cycles = 0;
  auto next_engage = std::chrono::steady_clock::now();
  const auto started = std::chrono::steady_clock::now();
  boomdamp::server::KpiEstimator kpi;
  boomdamp::server::EpisodeTracker episodes;
  WakeWindow wake_window(static_cast<std::size_t>(cfg.telemetry.rate_hz));
  safety::FaultSet active_faults;
  // Store decimation: telemetry.rate_hz samples in, store.telemetry_rate_hz rows out.
  const double store_period_s =
      cfg.store.telemetry_rate_hz > 0 ? 1.0 / cfg.store.telemetry_rate_hz : 0;
  double next_store_t_s = 0;
  std::array<boomdamp::loop::RequestOutcome, 64> outcomes{};
  auto drain = [&] {
    // The outcomes first: the RT thread pushes a cycle's events before its outcomes, so every
    // event of the cycles whose outcomes are taken here is in the event ring by now.
    std::size_t n_outcomes = 0;
    while (n_outcomes < outcomes.size() && loop->request_outcomes().pop(outcomes[n_outcomes])) {
      ++n_outcomes;
    }
    boomdamp::loop::LoggedEvent le;
    while (loop->events().pop(le)) {
      const boomdamp::store::EventRow row = boomdamp::store::event_row(le);
      const std::string line = boomdamp::store::event_json(row, t0).dump();
      if (events) std::fprintf(events, "%s\n", line.c_str());
      std::fprintf(stderr, "boomdampd: %s\n", line.c_str());
      if (le.event.kind == safety::EventKind::kFaultRaised) active_faults.set(le.event.fault);
      if (le.event.kind == safety::EventKind::kFaultCleared) active_faults.reset(le.event.fault);
      store.push_hub_event(row);
      boomdamp::server::HubItem item;
      item.kind = boomdamp::server::HubItem::Kind::kEvent;
      item.event = row;
      ipc.push(item);
    }
    boomdamp::loop::TelemetrySample s;
    std::vector<boomdamp::loop::TelemetrySample> batch;
    while (loop->telemetry().pop(s)) {
      batch.push_back(s);
      wake_window.add(s.wake_latency_ns);
      if (!telemetry) continue;
      std::fprintf(telemetry,
                   "%.4f,%u,%u,%.1f,%.6f,%.5f,%.5f,%.5f,%d,%.6f,%.0f,%.0f,%.0f,%.0f,%.0f,%.1f\n",
                   (s.t_ns - t0) * 1e-9, s.state, s.first_fault, s.rod_force_N, s.piston_position_m,
                   s.piston_velocity_m_s, s.v_set_m_s, s.valve_command, s.valve_enable ? 1 : 0,
                   s.spring_base_m, s.supply_pressure_Pa, s.pressure_A_Pa, s.pressure_B_Pa,
                   s.c_N_per_m, s.d_Ns_per_m, s.wake_latency_ns * 1e-3);
    }
    if (!batch.empty()) {
      const std::uint64_t p50 = wake_window.percentile(0.5), p99 = wake_window.percentile(0.99);
      for (const auto& ts : batch) {
        const double t_s = (ts.t_ns - t0) * 1e-9;
        // A damping episode's KPIs run on through DEGRADED: damping acts all along.
        const bool damping = ts.state == static_cast<std::uint8_t>(safety::State::kDamping) ||
                             ts.state == static_cast<std::uint8_t>(safety::State::kDegraded);
        const boomdamp::server::Kpi& k = kpi.update(t_s, ts.rod_force_N, damping);
        if (auto row = episodes.update(ts.t_ns, damping, k)) store.push_kpi(*row);
        if (store_period_s > 0 && t_s + 0.25 * store_period_s >= next_store_t_s) {
          next_store_t_s = std::max(next_store_t_s + store_period_s, t_s + 0.5 * store_period_s);
          store.push_telemetry(boomdamp::store::telemetry_row(ts));
        }
        boomdamp::server::HubItem item;
        item.kind = boomdamp::server::HubItem::Kind::kTelemetry;
        item.sample = ts;
        item.kpi = k;
        item.faults = active_faults.words();
        item.wake_p50_ns = p50;
        item.wake_p99_ns = p99;
        ipc.push(item);
      }
    }
    boomdamp::loop::LoggedFrame lf;
    while (loop->frames().pop(lf)) candump.write(iface, {lf.frame, lf.t_ns});
    for (std::FILE* f : {events, telemetry, record}) {
      if (f) std::fflush(f);
    }
    for (std::size_t i = 0; i < n_outcomes; ++i) {
      boomdamp::server::HubItem item;
      item.kind = boomdamp::server::HubItem::Kind::kOutcome;
      item.outcome = outcomes[i];
      item.store_events = store.hub_events_pushed();
      ipc.push(item);
    }
    ipc.notify();
  };
  // --test-hooks only: on SIGRTMIN, overrun_max + 10 stalls of 4 periods each. The RT thread
  // takes one stall per cycle; this thread re-arms it within 0.2 ms of being taken, long before
  // the stalled cycle ends, so that every cycle of the burst overruns.
  std::thread hook_thread;
  if (test_hooks) {
    hook_thread = std::thread([&] {
      // Just below the RT thread where permitted, so that a busy machine does not delay re-arming.
      if (!no_rt) {
        sched_param sp{};
        sp.sched_priority = std::max(1, cfg.loop.rt_priority - 1);
        pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
      }
      const auto stall = static_cast<std::uint64_t>(4e9 / cfg.loop.rate_hz);
      std::uint32_t left = 0;
      while (!g_stop.load()) {
        if (g_stall_burst.exchange(false)) left = cfg.watchdog.overrun_max + 10;
        if (left > 0 && stall_ns.load() == 0) {
          stall_ns.store(stall);
          --left;
        }
        std::this_thread::sleep_for(std::chrono::microseconds(left > 0 ? 200 : 2000));
      }
    });
  }
  int tick = 0;
  while (!g_stop.load()) {
    // 5 ms: replies to damping commands wait for the events of the cycles after the request.
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    drain();
    if (++tick % 4 != 0) continue;
    const auto& st = loop->status();
    const std::uint64_t cycles = st.cycles.load();
    // Healthy: the loop advanced since the last look. systemd restarts us otherwise.
    const bool healthy = cycles > last_cycles;
    last_cycles = cycles;
    if (healthy && !ready_sent) {
      sd_notify(0, "READY=1");
      ready_sent = true;
    }
    if (healthy) sd_notify(0, "WATCHDOG=1");
    if (g_usr1.exchange(false)) {
      loop->requests().ack.store(true);
      loop->requests().damping_on.store(true);
    }
    if (g_usr2.exchange(false)) loop->requests().damping_off.store(true);
    if (engage && !engaged_once && std::chrono::steady_clock::now() >= next_engage) {
      // Once engaged (or faulted on the way) the operator decides: --engage asks only at start.
      if (st.state.load() != static_cast<std::uint8_t>(safety::State::kStandby)) {
        engaged_once = true;
      } else if (st.sensors_ready.load()) {
        loop->requests().damping_on.store(true);
        next_engage = std::chrono::steady_clock::now() + std::chrono::milliseconds(200);
      }
    }
    if (duration_s > 0 &&
        std::chrono::steady_clock::now() - started > std::chrono::duration<double>(duration_s)) {
      g_stop.store(true);
    }
  }
  rt_thread.join();
  if (hook_thread.joinable()) hook_thread.join();
  loop->send_hold();
  sd_notify(0, "STOPPING=1");
  drain();
  if (auto row = episodes.finish(boomdamp::bus::monotonic_now_ns())) store.push_kpi(*row);
  ipc.stop();
  store.stop();
  const boomdamp::store::StoreHealth store_health = store.health();
  const boomdamp::server::ServerStats ipc_stats = ipc.stats();
  if (!store_health.ok) {
    std::fprintf(stderr, "boomdampd: session store failing at exit: %s\n",
                 store_health.error.c_str());
  }

  if (!status_path.empty()) {
    using nlohmann::json;
    const auto& wd = loop->watchdog();
    json faults = json::object();
    for (const auto& info : safety::kFaultTable) {
      if (const auto n = wd.episodes(info.fault)) faults[info.name] = n;
    }
    auto us = [](std::uint64_t ns) { return ns * 1e-3; };
    const json j{
        {"version", BOOMDAMP_VERSION},
        {"cycles", timing.cycles},
        {"overruns", timing.overruns},
        {"loop_rate_hz", cfg.loop.rate_hz},
        {"sched_fifo", rt.fifo},
        {"memory_locked", rt.locked},
        {"wake_latency_us",
         {{"p50", us(timing.wake.percentile_ns(0.5))},
          {"p99", us(timing.wake.percentile_ns(0.99))},
          {"p999", us(timing.wake.percentile_ns(0.999))},
          {"max", us(timing.wake.max_ns())},
          {"mean", timing.wake.mean_ns() * 1e-3}}},
        {"cycle_time_us",
         {{"p50", us(timing.cycle.percentile_ns(0.5))},
          {"p99", us(timing.cycle.percentile_ns(0.99))},
          {"max", us(timing.cycle.max_ns())}}},
        // Sensor frame's bus receive stamp -> that cycle's valve command handed to the bus.
        {"end_to_end_us",
         {{"p50", us(loop->end_to_end().percentile_ns(0.5))},
          {"p99", us(loop->end_to_end().percentile_ns(0.99))},
          {"max", us(loop->end_to_end().max_ns())},
          {"count", loop->end_to_end().count()}}},
        {"state", safety::state_name(static_cast<safety::State>(loop->status().state.load()))},
        {"first_fault",
         safety::fault_name(static_cast<safety::Fault>(loop->status().first_fault.load()))},
        {"hold_cause",
         safety::fault_name(static_cast<safety::Fault>(loop->status().hold_cause.load()))},
        {"holds", loop->status().holds.load()},
        {"sensor_lost", safety::sensor_group_name(
                            static_cast<safety::SensorGroup>(loop->status().sensor_lost.load()))},
        {"fault_episodes", faults},
        {"tx_frames", loop->status().tx_frames.load()},
        {"tx_errors", loop->status().tx_errors.load()},
        {"rx_frames", loop->status().rx_frames.load()},
        {"telemetry_dropped", loop->telemetry().dropped()},
        {"events_dropped", loop->events().dropped()},
        {"frames_dropped", loop->frames().dropped()},
        {"bus_load_1mbit", load.fraction},
        {"store",
         {{"enabled", store_health.enabled},
          {"ok", store_health.ok},
          {"error", store_health.error},
          {"path", store_health.path},
          {"session_id", store_health.session_id},
          {"rows_written", store_health.rows_written},
          {"dropped", store_health.dropped},
          {"commits", store_health.commits},
          {"last_commit_ms", store_health.last_commit_ms},
          {"queue_high_water", store_health.queue_high_water},
          {"telemetry_ring_high_water", store_health.telemetry_ring_high_water},
          {"telemetry_ring_capacity", store_health.telemetry_ring_capacity},
          {"event_ring_high_water", store_health.event_ring_high_water},
          {"event_ring_capacity", store_health.event_ring_capacity},
          {"kpi_ring_high_water", store_health.kpi_ring_high_water}}},
        // The RT thread's rings to the hub: the most records each held at once, of its capacity.
        {"rt_rings",
         {{"telemetry_high_water", loop->telemetry().high_water()},
          {"telemetry_capacity", loop->telemetry().capacity()},
          {"events_high_water", loop->events().high_water()},
          {"events_capacity", loop->events().capacity()},
          {"frames_high_water", loop->frames().high_water()},
          {"frames_capacity", loop->frames().capacity()}}},
        {"ipc",
         {{"socket", cfg.ipc.socket_path},
          {"clients_accepted", ipc_stats.clients_accepted},
          {"clients_refused", ipc_stats.clients_refused},
          {"clients_dropped", ipc_stats.clients_dropped},
          {"telemetry_sent", ipc_stats.telemetry_sent},
          {"telemetry_skipped", ipc_stats.telemetry_skipped},
          {"commands", ipc_stats.commands},
          {"commands_refused", ipc_stats.commands_refused},
          {"protocol_errors", ipc_stats.protocol_errors},
          {"hub_dropped", ipc.hub_dropped()}}},
    };
    std::ofstream(status_path) << j.dump(2) << "\n";
  }
  // A write error of buffered output shows only here: the recorded files are incomplete.
  int rc = 0;
  for (std::FILE* f : {events, telemetry, record}) {
    if (f && std::fclose(f) != 0) {
      std::fprintf(stderr, "boomdampd: writing an output file failed: %s\n", std::strerror(errno));
      rc = 1;
    }
  }
  return rc;
} catch (const std::exception& e) {
  std::fprintf(stderr, "boomdampd: fatal: %s\n", e.what());
  return 1;
}
