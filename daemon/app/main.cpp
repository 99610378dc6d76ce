// boomdampd: the real-time damping daemon. Owns the C-joint sensors and valve on the CAN bus, runs
// the spring-damper control at absolute deadlines, supervises everything it reads and writes, and
// never lets a fault move the boom.
//
// Threads:
//   RT     DaemonLoop::cycle at the loop rate (SCHED_FIFO when permitted).
//   hub    (the main thread) drains the RT thread's rings every 5 ms: events, telemetry and frames
//          to the files, to the session store's rings and to the IPC thread's ring, with the
//          live KPIs (daemon/hub); feeds systemd's watchdog; turns signals into requests.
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
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <thread>

#include "boomdamp/bus/bus.hpp"
#include "boomdamp/bus/candump.hpp"
#include "boomdamp/can/bus_load.hpp"
#include "boomdamp/daemon/config.hpp"
#include "boomdamp/hub/hub.hpp"
#include "boomdamp/loop/daemon_loop.hpp"
#include "boomdamp/loop/realtime.hpp"
#include "boomdamp/server/server.hpp"
#include "boomdamp/server/status.hpp"
#include "boomdamp/store/reader.hpp"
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

  // The valve adaptation starts from its last estimate (issue 16 SS3): the valve on this truck
  // does not change between two starts of the daemon. Only one learned against this config's
  // curve counts: a new bench curve starts from nothing.
  if (cfg.store.enabled && cfg.controller.valve_adapt_time_constant_s > 0 &&
      std::filesystem::exists(cfg.store.path)) {
    try {
      boomdamp::store::SessionReader reader(cfg.store.path);
      if (const auto detail = reader.last_event_detail("valve_adapted", "valve_adaptation")) {
        boomdamp::control::ValveAdaptation learned;
        std::uint32_t hash = 0;
        if (!boomdamp::control::parse_valve_adaptation(*detail, learned, hash)) {
          std::fprintf(stderr,
                       "boomdampd: warning: the store's valve adaptation is unreadable "
                       "(\"%s\"): starting from the config's curve\n",
                       detail->c_str());
        } else if (hash != boomdamp::control::valve_curve_hash(cfg.controller.valve_curve)) {
          std::fprintf(stderr,
                       "boomdampd: the store's valve adaptation was learned against "
                       "another [valve_curve]: starting from this one\n");
        } else {
          loop->restore_valve_adaptation(learned);
          std::fprintf(stderr,
                       "boomdampd: valve adaptation restored: null %+.4f, dead band %+.4f\n",
                       learned.null_shift(), learned.dead_band_shift());
        }
      }
    } catch (const std::exception& e) {
      std::fprintf(stderr, "boomdampd: warning: valve adaptation not restored: %s\n", e.what());
    }
  }

  // Before any thread starts: they inherit it (the RT thread pins itself to [loop] cpu).
  if (!no_rt) {
    const std::string w = boomdamp::loop::keep_off_rt_cpu(cfg.loop);
    if (!w.empty()) std::fprintf(stderr, "boomdampd: warning: %s\n", w.c_str());
  }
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
    // Named, as each of the daemon's threads, so that perf, top -H and scripts/rt-trace can
    // tell them apart.
    pthread_setname_np(pthread_self(), "boomdamp-rt");
    if (!no_rt) rt = boomdamp::loop::setup_realtime(cfg.loop);
    rt_started.store(true);
    const boomdamp::loop::PhaseLockConfig lock = boomdamp::loop::phase_lock_config(cfg.loop);
    boomdamp::loop::run_loop(*loop, cfg.loop.rate_hz, g_stop, timing, stall_ns,
                             cfg.loop.phase_lock ? &lock : nullptr);
  });
  while (!rt_started.load()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  for (const std::string& w : rt.warnings)
    std::fprintf(stderr, "boomdampd: warning: %s\n", w.c_str());
  ipc.start();
  std::fprintf(stderr, "boomdampd %s: %s, %.0f Hz loop, bus %s%s%s, socket %s, store %s\n",
               BOOMDAMP_VERSION, cfg.file.c_str(), cfg.loop.rate_hz, cfg.bus.url.c_str(),
               rt.fifo ? ", SCHED_FIFO" : "", rt.locked ? ", memory locked" : "",
               cfg.ipc.socket_path.c_str(), cfg.store.enabled ? cfg.store.path.c_str() : "off");

  // The hub, here on the main thread: drains the RT rings into the files, the store and the IPC
  // server (daemon/hub/include/boomdamp/hub/hub.hpp); between drains, systemd and requests.
  boomdamp::hub::Hub hub(*loop, cfg.telemetry.rate_hz, t0);
  boomdamp::hub::FileSink files(events, telemetry, record, std::string(bus->name()), t0);
  boomdamp::hub::StoreSink store_sink(store, cfg.store.telemetry_rate_hz, t0);
  boomdamp::server::IpcSink ipc_sink(ipc, store);
  // Order: the store before the IPC server, so that an outcome counts its cycle's events.
  hub.add(files);
  hub.add(store_sink);
  hub.add(ipc_sink);
  bool ready_sent = false, engaged_once = false;
  std::uint64_t last_cycles = 0;
  auto next_engage = std::chrono::steady_clock::now();
  const auto started = std::chrono::steady_clock::now();
  // --test-hooks only: on SIGRTMIN, overrun_max + 10 stalls of 4 periods each. The RT thread
  // takes one stall per cycle; this thread re-arms it within 0.2 ms of being taken, long before
  // the stalled cycle ends, so that every cycle of the burst overruns.
  std::thread hook_thread;
  if (test_hooks) {
    hook_thread = std::thread([&] {
      pthread_setname_np(pthread_self(), "boomdamp-hook");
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
    hub.drain();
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
  hub.drain();
  hub.finish(boomdamp::bus::monotonic_now_ns());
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
    // The wake-up histogram's non-empty buckets as [upper edge in us, count]: scripts/bench
    // pools its loaded runs with these.
    json wake_hist = json::array();
    for (int b = 0; b < boomdamp::loop::LatencyHistogram::kBuckets; ++b) {
      if (const std::uint64_t n = timing.wake.count_in(b)) {
        const std::uint64_t edge = b + 1 == boomdamp::loop::LatencyHistogram::kBuckets
                                       ? timing.wake.max_ns()
                                       : boomdamp::loop::LatencyHistogram::upper_edge_ns(b);
        wake_hist.push_back(json::array({us(edge), n}));
      }
    }
    // What the IPC status says of the loop, the store and the server (server/status.hpp), and
    // what only the end of the run knows: the loop's timing, the rings, the fault episodes.
    json j = boomdamp::server::loop_status_json(loop->status());
    json ipc_json = boomdamp::server::ipc_stats_json(ipc_stats);
    ipc_json["socket"] = cfg.ipc.socket_path;
    ipc_json["hub_dropped"] = ipc.hub_dropped();
    j.update(json{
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
          {"mean", timing.wake.mean_ns() * 1e-3},
          {"histogram", wake_hist}}},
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
        {"phase_lock",
         {{"enabled", cfg.loop.phase_lock},
          {"locked", timing.phase_locked},
          {"locks", timing.phase_locks},
          {"lag_us", cfg.loop.phase_lock_lag_us},
          {"error_us", static_cast<double>(timing.phase_error_ns) * 1e-3}}},
        {"fault_episodes", faults},
        {"valve_adaptation",
         boomdamp::server::valve_adaptation_json(loop->status(), cfg.controller)},
        {"telemetry_dropped", loop->telemetry().dropped()},
        {"events_dropped", loop->events().dropped()},
        {"frames_dropped", loop->frames().dropped()},
        {"bus_load_1mbit", load.fraction},
        {"store", boomdamp::server::store_health_json(store_health, store_health.session_id)},
        // The RT thread's rings to the hub: the most records each held at once, of its capacity.
        {"rt_rings",
         {{"telemetry_high_water", loop->telemetry().high_water()},
          {"telemetry_capacity", loop->telemetry().capacity()},
          {"events_high_water", loop->events().high_water()},
          {"events_capacity", loop->events().capacity()},
          {"frames_high_water", loop->frames().high_water()},
          {"frames_capacity", loop->frames().capacity()}}},
        {"ipc", ipc_json},
    });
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
