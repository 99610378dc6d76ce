// `boomdamp-sim serve` as a separate process on a UDP multicast bus on loopback (TTL 0, a random
// group and port per test), observed and commanded through a Bus in this test and through its
// control socket: message ids, periods, counters and CRC; the valve following VALVE_CMD and going
// neutral within its timeout after the last command; faults injected live and from the command
// line; clean exits. Timing bounds are wide on purpose: the machine running this is shared and
// noisy. Every wait is bounded and every child is killed if it outlives its test.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/random.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "boomdamp/bus/bus.hpp"
#include "boomdamp/can/codec.hpp"
#include "boomdamp/can/rx_monitor.hpp"

extern char** environ;

namespace boomdamp::serve_test {
namespace {

using bus::BusStatus;
using bus::TimedFrame;
using nlohmann::json;

const std::string kSim = BOOMDAMP_SIM;
const std::string kPlant = std::string(BOOMDAMP_ASSETS) + "/plants/default.toml";
const std::string kAssets = BOOMDAMP_ASSETS;

constexpr std::uint32_t kCylState = 0x100, kCylPressures = 0x101, kValveStatus = 0x180;

std::uint64_t now_ns() { return bus::monotonic_now_ns(); }

void sleep_until_ns(std::uint64_t t) {
  timespec ts{static_cast<time_t>(t / 1'000'000'000ULL), static_cast<long>(t % 1'000'000'000ULL)};
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

void sleep_s(double s) { sleep_until_ns(now_ns() + static_cast<std::uint64_t>(s * 1e9)); }

std::uint64_t random_u64() {
  std::uint64_t v = 0;
  if (getrandom(&v, sizeof(v), 0) != sizeof(v)) std::abort();
  return v;
}

// A multicast group and port no other test on this host uses (bound to the group, so other
// groups on the same port do not mix in).
std::string unique_multicast_url() {
  const std::uint64_t r = random_u64();
  const unsigned a = static_cast<unsigned>(r & 0xFF);
  const unsigned b = static_cast<unsigned>((r >> 8) & 0xFF) | 1;
  const unsigned port = 20000 + static_cast<unsigned>((r >> 16) % 40000);
  return "udp:239.254." + std::to_string(a) + "." + std::to_string(b) + ":" + std::to_string(port);
}

class TempDir {
 public:
  TempDir() {
    const char* dir = std::getenv("TMPDIR");
    std::string pattern = std::string(dir != nullptr ? dir : "/tmp") + "/bd-serve-XXXXXX";
    std::vector<char> buf(pattern.begin(), pattern.end());
    buf.push_back('\0');
    if (mkdtemp(buf.data()) == nullptr) std::abort();
    path_ = buf.data();
  }
  ~TempDir() {
    for (const std::string& f : files_) std::remove(f.c_str());
    rmdir(path_.c_str());
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string file(const std::string& name) {
    files_.push_back(path_ + "/" + name);
    files_.push_back(path_ + "/" + name + ".tmp");
    return files_[files_.size() - 2];
  }

 private:
  std::string path_;
  std::vector<std::string> files_;
};

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

// A child process with stdout and stderr in files; killed if the test ends first.
class Child {
 public:
  Child(std::vector<std::string> args, TempDir& dir)
      : out_path_(dir.file("stdout-" + std::to_string(random_u64() % 100000))),
        err_path_(dir.file("stderr-" + std::to_string(random_u64() % 100000))) {
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, out_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                     0644);
    posix_spawn_file_actions_addopen(&actions, 2, err_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                     0644);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawn(&pid_, argv[0], &actions, nullptr, argv.data(), environ) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&actions);
  }
  ~Child() {
    if (pid_ > 0 && !exit_code_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  bool started() const { return pid_ > 0; }
  pid_t pid() const { return pid_; }
  std::optional<int> poll() {
    if (exit_code_ || pid_ <= 0) return exit_code_;
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    }
    return exit_code_;
  }
  std::optional<int> wait(int timeout_ms) {
    for (int i = 0; i < timeout_ms / 5 && !poll(); ++i) usleep(5000);
    return poll();
  }
  std::string out() const { return read_file(out_path_); }
  std::string err() const { return read_file(err_path_); }

 private:
  std::string out_path_, err_path_;
  pid_t pid_ = -1;
  std::optional<int> exit_code_;
};

// One line per command, one reply line per command.
class ControlClient {
 public:
  // Retries until the server listens (bounded): it binds the socket before its loop starts.
  explicit ControlClient(const std::string& path, Child& child) {
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, path.c_str(), sizeof(addr.sun_path) - 1);
    for (int i = 0; i < 500 && fd_ < 0 && !child.poll(); ++i) {
      const int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
      if (connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) == 0) {
        fd_ = fd;
      } else {
        close(fd);
        usleep(10'000);
      }
    }
  }
  ~ControlClient() {
    if (fd_ >= 0) close(fd_);
  }
  ControlClient(const ControlClient&) = delete;
  ControlClient& operator=(const ControlClient&) = delete;
  bool connected() const { return fd_ >= 0; }

  // The reply without its newline, or "<no reply>" after 3 s.
  std::string command(const std::string& line) {
    const std::string msg = line + "\n";
    if (send(fd_, msg.data(), msg.size(), MSG_NOSIGNAL) != static_cast<ssize_t>(msg.size())) {
      return "<send failed>";
    }
    const std::uint64_t deadline = now_ns() + 3'000'000'000ULL;
    while (true) {
      const std::size_t nl = buffer_.find('\n');
      if (nl != std::string::npos) {
        std::string reply = buffer_.substr(0, nl);
        buffer_.erase(0, nl + 1);
        return reply;
      }
      const std::uint64_t now = now_ns();
      if (now >= deadline) return "<no reply>";
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>((deadline - now) / 1'000'000) + 1) <= 0) continue;
      char buf[4096];
      const ssize_t n = read(fd_, buf, sizeof(buf));
      if (n <= 0) return "<closed>";
      buffer_.append(buf, static_cast<std::size_t>(n));
    }
  }

  json status() {
    const std::string r = command("status");
    try {
      return json::parse(r);
    } catch (const std::exception& e) {
      ADD_FAILURE() << "status is not JSON: " << r;
      return json::object();
    }
  }

 private:
  int fd_ = -1;
  std::string buffer_;
};

// Every frame that arrives within `seconds`.
std::vector<TimedFrame> capture(bus::Bus& b, double seconds) {
  std::vector<TimedFrame> out;
  const std::uint64_t end = now_ns() + static_cast<std::uint64_t>(seconds * 1e9);
  TimedFrame tf{};
  while (now_ns() < end) {
    const BusStatus st = b.receive(tf);
    if (st == BusStatus::kOk) {
      out.push_back(tf);
      continue;
    }
    const auto left_ms = static_cast<int>((end - std::min(end, now_ns())) / 1'000'000);
    b.wait_readable(std::clamp(left_ms, 1, 10));
  }
  return out;
}

void drain(bus::Bus& b) {
  TimedFrame tf{};
  for (int i = 0; i < 1'000'000 && b.receive(tf) == BusStatus::kOk; ++i) {
  }
}

std::vector<TimedFrame> only(const std::vector<TimedFrame>& frames, std::uint32_t id) {
  std::vector<TimedFrame> out;
  for (const TimedFrame& f : frames) {
    if (f.frame.id == id) out.push_back(f);
  }
  return out;
}

template <class Msg>
std::vector<Msg> decode_all(const std::vector<TimedFrame>& frames) {
  std::vector<Msg> out;
  for (const TimedFrame& f : frames) {
    Msg m{};
    if (f.frame.id == can::MessageTraits<Msg>::kDesc.id &&
        can::decode(f.frame, m) == can::DecodeStatus::kOk) {
      out.push_back(m);
    }
  }
  return out;
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// A running `serve` with its bus, control socket and output files.
struct Server {
  explicit Server(std::vector<std::string> extra = {}, bool with_control = true)
      : url(unique_multicast_url()),
        control(dir.file("ctl.sock")),
        status_path(dir.file("status.json")),
        log_path(dir.file("log.csv")),
        listener(bus::open_bus(url)) {
    std::vector<std::string> args = {kSim,        "serve", kPlant,  "--bus", url, "--status-json",
                                     status_path, "--log", log_path};
    args.insert(args.begin() + 2, "--plant");
    if (with_control) {
      args.push_back("--control");
      args.push_back(control);
    }
    // A bound on every run, in case a test fails before it says quit.
    if (std::find(extra.begin(), extra.end(), "--duration") == extra.end()) {
      args.push_back("--duration");
      args.push_back("120");
    }
    args.insert(args.end(), extra.begin(), extra.end());
    child.emplace(args, dir);
    if (with_control) client.emplace(control, *child);
  }
  bool ready() { return child->started() && (!client || client->connected()); }
  // Quit through the socket and wait for a clean exit.
  std::optional<int> quit() {
    EXPECT_EQ(client->command("quit"), "ok");
    return child->wait(5000);
  }

  TempDir dir;
  std::string url, control, status_path, log_path;
  std::unique_ptr<bus::Bus> listener;
  std::optional<Child> child;
  std::optional<ControlClient> client;
};

// ---- The frames -----------------------------------------------------------------------------

TEST(ServeProcess, FramesHaveTheirIdsPeriodsCountersAndCrc) {
  Server s;
  ASSERT_TRUE(s.ready()) << s.child->err();
  sleep_s(0.1);
  drain(*s.listener);
  const std::vector<TimedFrame> frames = capture(*s.listener, 1.0);
  std::set<std::uint32_t> ids;
  for (const TimedFrame& f : frames) ids.insert(f.frame.id);
  EXPECT_EQ(ids, (std::set<std::uint32_t>{kCylState, kCylPressures, kValveStatus,
                                          can::kPumpStateDesc.id, can::kBoomPoseDesc.id}));

  struct Expect {
    std::uint32_t id;
    const can::MessageDesc* desc;
    double period_ms;
  };
  for (const Expect& e : {Expect{kCylState, &can::kCylStateDesc, 2.0},
                          Expect{kCylPressures, &can::kCylPressuresDesc, 2.0},
                          Expect{kValveStatus, &can::kValveStatusDesc, 10.0},
                          Expect{can::kPumpStateDesc.id, &can::kPumpStateDesc, 20.0},
                          Expect{can::kBoomPoseDesc.id, &can::kBoomPoseDesc, 20.0}}) {
    const std::vector<TimedFrame> f = only(frames, e.id);
    const double nominal = 1000.0 / e.period_ms;
    ASSERT_GT(f.size(), 0.8 * nominal) << std::hex << e.id;
    EXPECT_LT(f.size(), 1.05 * nominal) << std::hex << e.id;
    std::vector<double> gaps_ms;
    can::RxMonitor mon(*e.desc, f.front().rx_time_ns);
    for (std::size_t i = 0; i < f.size(); ++i) {
      ASSERT_EQ(f[i].frame.len, 8);
      const auto crc_ok = can::check_frame(f[i].frame, *e.desc) == can::DecodeStatus::kOk;
      EXPECT_TRUE(crc_ok) << "CRC of frame " << i << " of " << std::hex << e.id;
      const auto counter = static_cast<std::uint8_t>(
          can::unpack_raw(f[i].frame.data, e.desc->signals[e.desc->counter_signal]));
      mon.on_frame(can::DecodeStatus::kOk, counter, f[i].rx_time_ns);
      if (i > 0) gaps_ms.push_back((f[i].rx_time_ns - f[i - 1].rx_time_ns) * 1e-6);
    }
    // Counters: every frame one more than the one before (nothing is lost on loopback).
    EXPECT_GE(mon.counts().accepted, f.size() - f.size() / 100) << std::hex << e.id;
    // Absolute deadlines: the mean period is exact however the single gaps scatter.
    const double mean_ms = (f.back().rx_time_ns - f.front().rx_time_ns) * 1e-6 / (f.size() - 1);
    EXPECT_NEAR(mean_ms, e.period_ms, 0.05 * e.period_ms) << std::hex << e.id;
    EXPECT_NEAR(median(gaps_ms), e.period_ms, 0.5 * e.period_ms) << std::hex << e.id;
    std::printf("[timing] %03X: %zu frames in 1 s, mean period %.4f ms, median gap %.3f ms\n", e.id,
                f.size(), mean_ms, median(gaps_ms));
  }
  // The values are a boom at rest with a closed valve.
  for (const can::CylState& c : decode_all<can::CylState>(frames)) {
    EXPECT_GT(c.piston_position_m, 0.1);
    EXPECT_LT(c.piston_position_m, 1.9);
  }
  for (const can::ValveStatus& v : decode_all<can::ValveStatus>(frames)) {
    EXPECT_EQ(v.valve_state, can::ValveStatus::kValveStateNeutral);
    EXPECT_NEAR(v.spool_position, 0, 1e-3);
  }
  const json st = s.client->status();
  EXPECT_EQ(st["valve"]["state"], "neutral");
  EXPECT_EQ(st["valve"]["neutral_reason"], "startup");
  EXPECT_TRUE(st["valve"]["last_valid_cmd_s"].is_null());
  EXPECT_EQ(s.quit(), 0) << s.child->err();
}

// ---- The valve ------------------------------------------------------------------------------

// Sends VALVE_CMD every 2 ms on absolute deadlines for `seconds`, reading the bus in between.
// Returns the send time of the last frame.
std::uint64_t command_for(bus::Bus& b, double seconds, bool enable, double u, std::uint8_t& counter,
                          std::vector<TimedFrame>& seen) {
  const std::uint64_t start = now_ns();
  const auto n = static_cast<int>(seconds / 0.002);
  std::uint64_t last = start;
  TimedFrame tf{};
  for (int i = 0; i < n; ++i) {
    sleep_until_ns(start + static_cast<std::uint64_t>(i) * 2'000'000ULL);
    b.send(can::encode(can::ValveCmd{static_cast<std::uint8_t>(enable ? 1 : 0), u}, counter++));
    last = now_ns();
    while (b.receive(tf) == BusStatus::kOk) seen.push_back(tf);
  }
  return last;
}

// The first VALVE_STATUS with the given state, waiting at most `seconds`.
std::optional<TimedFrame> wait_for_state(bus::Bus& b, std::uint8_t state, double seconds,
                                         std::vector<TimedFrame>* seen = nullptr) {
  const std::uint64_t end = now_ns() + static_cast<std::uint64_t>(seconds * 1e9);
  TimedFrame tf{};
  while (now_ns() < end) {
    if (b.receive(tf) != BusStatus::kOk) {
      b.wait_readable(2);
      continue;
    }
    if (seen != nullptr) seen->push_back(tf);
    can::ValveStatus v{};
    if (tf.frame.id == kValveStatus && can::decode(tf.frame, v) == can::DecodeStatus::kOk &&
        v.valve_state == state) {
      return tf;
    }
  }
  return std::nullopt;
}

double last_position(const std::vector<TimedFrame>& frames) {
  const std::vector<can::CylState> c = decode_all<can::CylState>(frames);
  return c.empty() ? NAN : c.back().piston_position_m;
}

TEST(ServeProcess, ValveFollowsCommandsAndGoesNeutralWithinTheTimeout) {
  Server s;
  ASSERT_TRUE(s.ready()) << s.child->err();
  sleep_s(0.1);
  const double y0 = last_position(capture(*s.listener, 0.05));
  ASSERT_TRUE(std::isfinite(y0));

  std::uint8_t counter = 0;
  std::vector<double> bus_ms, sim_ms;
  constexpr int kCycles = 6;
  for (int cycle = 0; cycle < kCycles; ++cycle) {
    const double u = cycle % 2 == 0 ? 0.3 : -0.3;  // back and forth: stay mid-stroke
    std::vector<TimedFrame> seen;
    const double y_before = last_position(capture(*s.listener, 0.02));
    const std::uint64_t last_cmd_ns = command_for(*s.listener, 0.4, true, u, counter, seen);
    // Active while commanded, the spool following the command's sign.
    bool active = false;
    double spool = 0;
    for (const can::ValveStatus& v : decode_all<can::ValveStatus>(seen)) {
      active |= v.valve_state == can::ValveStatus::kValveStateActive;
      spool = v.spool_position;
    }
    const double sign = u > 0 ? 1.0 : -1.0;
    EXPECT_TRUE(active) << "cycle " << cycle;
    EXPECT_GT(spool * sign, 0.1) << "cycle " << cycle << " spool " << spool;
    const double moved = last_position(seen) - y_before;
    EXPECT_GT(moved * sign, 0.003) << "cycle " << cycle << ": the piston moved " << moved << " m";

    const std::optional<TimedFrame> neutral =
        wait_for_state(*s.listener, can::ValveStatus::kValveStateNeutral, 1.0);
    ASSERT_TRUE(neutral) << "no neutral VALVE_STATUS within 1 s of the last command";
    const double dt_ms = (static_cast<double>(neutral->rx_time_ns) - last_cmd_ns) * 1e-6;
    bus_ms.push_back(dt_ms);
    // 50 ms timeout, + one 2 ms tick to notice, + up to one 10 ms VALVE_STATUS period; the rest
    // is this machine's scheduling noise.
    EXPECT_GE(dt_ms, 45) << "cycle " << cycle;
    EXPECT_LE(dt_ms, 150) << "cycle " << cycle;

    const json st = s.client->status();
    const json& v = st["valve"];
    EXPECT_EQ(v["state"], "neutral");
    EXPECT_EQ(v["neutral_reason"], "timeout");
    EXPECT_EQ(v["timeout_neutral_count"], cycle + 1);
    const double sim_dt_ms =
        (v["timeout_neutral_s"].get<double>() - v["last_valid_cmd_s"].get<double>()) * 1e3;
    sim_ms.push_back(sim_dt_ms);
    EXPECT_GT(sim_dt_ms, 50.0);
    EXPECT_LE(sim_dt_ms, 54.01) << "the sim decides on the first 2 ms tick past 50 ms";
    // The sim's record of the last command is our last frame, on the same monotonic clock.
    const double stamp_ms =
        (static_cast<double>(v["last_valid_cmd_mono_ns"].get<std::uint64_t>()) - last_cmd_ns) *
        1e-6;
    EXPECT_GT(stamp_ms, -1.0);
    EXPECT_LT(stamp_ms, 20.0);
    sleep_s(0.05);
  }
  EXPECT_EQ(s.quit(), 0) << s.child->err();

  auto report = [](const char* what, std::vector<double> v) {
    std::sort(v.begin(), v.end());
    std::printf("[timing] %s over %zu cycles: min %.1f  median %.1f  max %.1f ms\n", what, v.size(),
                v.front(), v[v.size() / 2], v.back());
    std::printf("[timing]   values:");
    for (const double x : v) std::printf(" %.2f", x);
    std::printf("\n");
  };
  report("VALVE_STATUS neutral after the last VALVE_CMD (bus)", bus_ms);
  report("sim's timeout_neutral_s - last_valid_cmd_s", sim_ms);

  // The final status and the ground-truth log agree with what happened.
  const json fin = json::parse(read_file(s.status_path));
  EXPECT_TRUE(fin["finished"].get<bool>());
  EXPECT_EQ(fin["valve"]["timeout_neutral_count"], kCycles);
  EXPECT_EQ(fin["valve"]["activations"], kCycles);
  EXPECT_GE(fin["frames"]["valve_cmd"]["accepted"].get<int>(), kCycles * 190);
  EXPECT_EQ(fin["frames"]["rejected"], 0);
  const std::vector<std::string> log = lines_of(read_file(s.log_path));
  ASSERT_GT(log.size(), 100U);
  EXPECT_EQ(log[0],
            "t_s,rod_force_N,piston_position_m,piston_velocity_m_s,tip_z_m,valve_enable,"
            "valve_command,spool,valve_state,p_A_Pa,p_B_Pa,tip_force_N");
  int enabled_rows = 0;
  double prev_t = -1;
  for (std::size_t i = 1; i < log.size(); ++i) {
    double t = 0, f = 0, y = 0, v = 0, z = 0, cmd = 0, spool = 0, pa = 0, pb = 0, tip = 0;
    unsigned en = 0, state = 0;
    ASSERT_EQ(std::sscanf(log[i].c_str(), "%lf,%lf,%lf,%lf,%lf,%u,%lf,%lf,%u,%lf,%lf,%lf", &t, &f,
                          &y, &v, &z, &en, &cmd, &spool, &state, &pa, &pb, &tip),
              12)
        << log[i];
    if (prev_t >= 0) {
      EXPECT_NEAR(t - prev_t, 0.01, 1e-6) << "100 Hz";
    }
    prev_t = t;
    if (en == 1) {
      ++enabled_rows;
      EXPECT_EQ(state, 1U);
      EXPECT_NEAR(std::abs(cmd), 0.3, 1e-3);
    }
  }
  // 6 x 0.4 s active (+ 50 ms timeout each) at 100 Hz.
  EXPECT_GT(enabled_rows, kCycles * 40);
  EXPECT_LT(enabled_rows, kCycles * 50);
}

TEST(ServeProcess, ValveFaultWhileCommandedDropsTheSpoolAndRecovers) {
  Server s;
  ASSERT_TRUE(s.ready()) << s.child->err();
  std::uint8_t counter = 0;
  std::vector<TimedFrame> seen;
  command_for(*s.listener, 0.3, true, 0.4, counter, seen);
  ASSERT_EQ(s.client->command("valve_fault=7+0.4"), "ok");
  seen.clear();
  command_for(*s.listener, 0.3, true, 0.4, counter, seen);
  const std::vector<can::ValveStatus> during = decode_all<can::ValveStatus>(seen);
  ASSERT_FALSE(during.empty());
  EXPECT_EQ(during.back().valve_state, can::ValveStatus::kValveStateFault);
  EXPECT_EQ(during.back().valve_fault_code, 7);
  EXPECT_LT(std::abs(during.back().spool_position), 0.05) << "spool to neutral";
  seen.clear();
  command_for(*s.listener, 0.3, true, 0.4, counter, seen);
  const std::vector<can::ValveStatus> after = decode_all<can::ValveStatus>(seen);
  ASSERT_FALSE(after.empty());
  EXPECT_EQ(after.back().valve_state, can::ValveStatus::kValveStateActive);
  EXPECT_EQ(after.back().valve_fault_code, 0);
  EXPECT_GT(after.back().spool_position, 0.2);
  EXPECT_EQ(s.quit(), 0);
}

// ---- Faults through the control socket --------------------------------------------------------

struct Captured {
  std::vector<TimedFrame> all;
  std::vector<TimedFrame> of(std::uint32_t id) const { return only(all, id); }
};

class LiveFaults : public ::testing::Test {
 protected:
  void SetUp() override {
    s.emplace();
    ASSERT_TRUE(s->ready()) << s->child->err();
    sleep_s(0.05);
  }
  void TearDown() override {
    if (s && s->client && s->client->connected()) {
      EXPECT_EQ(s->quit(), 0);
    }
  }
  // Applies a fault, captures the bus for `seconds` (after a short settling time), clears.
  Captured with_fault(const std::string& spec, double seconds = 0.2) {
    EXPECT_EQ(s->client->command(spec), "ok") << spec;
    sleep_s(0.01);
    drain(*s->listener);
    Captured c{capture(*s->listener, seconds)};
    EXPECT_EQ(s->client->command("clear"), "ok");
    return c;
  }
  std::optional<Server> s;
};

TEST_F(LiveFaults, DropStopsOneMessageUntilItExpires) {
  ASSERT_EQ(s->client->command("drop:cyl_state+0.3"), "ok");
  sleep_s(0.01);
  drain(*s->listener);
  const Captured c{capture(*s->listener, 0.2)};
  EXPECT_EQ(c.of(kCylState).size(), 0U);
  EXPECT_GT(c.of(kCylPressures).size(), 50U);
  const json st = s->client->status();
  ASSERT_EQ(st["faults"].size(), 1U);
  EXPECT_EQ(st["faults"][0]["spec"].get<std::string>().rfind("drop:cyl_state@", 0), 0U);
  EXPECT_TRUE(st["faults"][0]["active"].get<bool>());
  sleep_s(0.15);
  EXPECT_GT(capture(*s->listener, 0.1).size(), 0U);
  EXPECT_GT(only(capture(*s->listener, 0.05), kCylState).size(), 10U) << "back after 0.3 s";
  EXPECT_EQ(s->client->status()["faults"].size(), 0U) << "an expired fault is gone";
}

TEST_F(LiveFaults, BadChecksumBadCounterWrongLength) {
  Captured c = with_fault("bad_checksum:cyl_pressures");
  ASSERT_GT(c.of(kCylPressures).size(), 50U);
  for (const TimedFrame& f : c.of(kCylPressures)) {
    EXPECT_EQ(can::check_frame(f.frame, can::kCylPressuresDesc), can::DecodeStatus::kBadChecksum);
  }
  for (const TimedFrame& f : c.of(kCylState)) {
    EXPECT_EQ(can::check_frame(f.frame, can::kCylStateDesc), can::DecodeStatus::kOk);
  }

  c = with_fault("bad_counter:cyl_state");
  const std::vector<TimedFrame> cs = c.of(kCylState);
  ASSERT_GT(cs.size(), 50U);
  can::RxMonitor mon(can::kCylStateDesc, 0);
  for (const TimedFrame& f : cs) {
    can::CylState m{};
    std::uint8_t ctr = 0;
    const can::DecodeStatus st = can::decode(f.frame, m, &ctr);
    EXPECT_EQ(st, can::DecodeStatus::kOk) << "the CRC still matches";
    mon.on_frame(st, ctr, f.rx_time_ns);
  }
  EXPECT_LE(mon.counts().accepted, 2U);
  EXPECT_GE(mon.counts().bad_counter, cs.size() - 2);

  c = with_fault("wrong_length:cyl_state");
  ASSERT_GT(c.of(kCylState).size(), 50U);
  for (const TimedFrame& f : c.of(kCylState)) EXPECT_EQ(f.frame.len, 7);
  for (const TimedFrame& f : c.of(kCylPressures)) EXPECT_EQ(f.frame.len, 8);
}

TEST_F(LiveFaults, SignalFaults) {
  // Healthy: the strain gauges are noisy (300 N sigma), so the force changes frame to frame.
  drain(*s->listener);
  std::set<double> healthy;
  for (const can::CylState& m : decode_all<can::CylState>(capture(*s->listener, 0.1))) {
    healthy.insert(m.rod_force_N);
  }
  EXPECT_GT(healthy.size(), 10U);

  Captured c = with_fault("freeze:force");
  std::set<double> frozen;
  can::RxMonitor mon(can::kCylStateDesc, 0);
  for (const TimedFrame& f : c.of(kCylState)) {
    can::CylState m{};
    std::uint8_t ctr = 0;
    ASSERT_EQ(can::decode(f.frame, m, &ctr), can::DecodeStatus::kOk);
    mon.on_frame(can::DecodeStatus::kOk, ctr, f.rx_time_ns);
    frozen.insert(m.rod_force_N);
  }
  EXPECT_EQ(frozen.size(), 1U) << "one value";
  EXPECT_GE(mon.counts().accepted, c.of(kCylState).size() - 1) << "with live counters";

  c = with_fault("raw:pressure_a=0xFFFF");
  for (const can::CylPressures& m : decode_all<can::CylPressures>(c.all)) {
    EXPECT_DOUBLE_EQ(m.pressure_a_Pa, 65535e3);
  }
  c = with_fault("value:force=9e9");
  for (const can::CylState& m : decode_all<can::CylState>(c.all)) {
    EXPECT_DOUBLE_EQ(m.rod_force_N, 524287);
  }
  c = with_fault("range:position=2.5");
  for (const can::CylState& m : decode_all<can::CylState>(c.all)) {
    EXPECT_NEAR(m.piston_position_m, 2.5, 1e-9);
  }
  c = with_fault("nan:pressure_a");
  const std::vector<can::CylPressures> nan_frames = decode_all<can::CylPressures>(c.all);
  ASSERT_GT(nan_frames.size(), 50U);
  for (const can::CylPressures& m : nan_frames) EXPECT_EQ(m.pressure_a_Pa, 0.0);
  EXPECT_GT(s->client->status()["frames"]["fault_not_finite"].get<int>(), 50);

  c = with_fault("noise:force=50000", 0.3);
  double sum = 0, sum_sq = 0;
  const std::vector<can::CylState> noisy = decode_all<can::CylState>(c.all);
  ASSERT_GT(noisy.size(), 100U);
  for (const can::CylState& m : noisy) {
    sum += m.rod_force_N;
    sum_sq += m.rod_force_N * m.rod_force_N;
  }
  const double mean = sum / noisy.size();
  EXPECT_NEAR(std::sqrt(sum_sq / noisy.size() - mean * mean), 50000, 12000);
}

TEST_F(LiveFaults, SilenceValveSilentAndJitter) {
  ASSERT_EQ(s->client->command("bus_silence+0.3"), "ok");
  sleep_s(0.01);
  drain(*s->listener);
  EXPECT_EQ(capture(*s->listener, 0.2).size(), 0U) << "nothing at all";
  sleep_s(0.15);
  EXPECT_GT(capture(*s->listener, 0.1).size(), 50U) << "and back";

  Captured c = with_fault("valve_silent");
  EXPECT_EQ(c.of(kValveStatus).size(), 0U);
  EXPECT_GT(c.of(kCylState).size(), 50U);

  c = with_fault("jitter:valve_status=3", 1.0);
  const std::vector<TimedFrame> vs = c.of(kValveStatus);
  ASSERT_GT(vs.size(), 20U);
  double min_ms = 1e9, max_ms = 0;
  for (std::size_t i = 1; i < vs.size(); ++i) {
    const double g = (vs[i].rx_time_ns - vs[i - 1].rx_time_ns) * 1e-6;
    min_ms = std::min(min_ms, g);
    max_ms = std::max(max_ms, g);
  }
  EXPECT_LT(min_ms, 8.0);
  EXPECT_GT(max_ms, 14.0);
  EXPECT_LT(max_ms, 60.0) << "at most 3 periods late, plus one period";
  EXPECT_LT(vs.size(), 95U) << "slots skipped while a late frame waited";
}

TEST_F(LiveFaults, CommandsStatusAndErrors) {
  EXPECT_EQ(s->client->command("drop:nothing").rfind("error: fault 'drop:nothing': ", 0), 0U);
  EXPECT_EQ(s->client->command("hello").rfind("error: unknown command 'hello'", 0), 0U);
  EXPECT_EQ(s->client->command("tip 5000").rfind("error: usage: tip", 0), 0U);

  ASSERT_EQ(s->client->command("tip 20000 0.5"), "ok");
  sleep_s(0.05);
  json st = s->client->status();
  EXPECT_DOUBLE_EQ(st["excitation"]["tip_force_N"].get<double>(), 20000);
  sleep_s(0.3);
  EXPECT_GT(s->client->status()["truth"]["tip_z_m"].get<double>(), 0.005) << "pushed up";

  ASSERT_EQ(s->client->command("shake 1000 0 0.5"), "ok");
  st = s->client->status();
  EXPECT_NEAR(st["excitation"]["shake_frequency_hz"].get<double>(),
              st["first_mode_hz"].get<double>(), 1e-12);
  EXPECT_GT(st["first_mode_hz"].get<double>(), 0.5);

  // Every documented key is there.
  for (const char* k :
       {"sim_time_s", "ticks", "mono_ns", "finished", "plant", "bus", "rate_factor", "period_s",
        "first_mode_hz", "truth", "excitation", "valve", "frames", "loop", "faults", "scenario"}) {
    EXPECT_TRUE(st.contains(k)) << k;
  }
  for (const char* k : {"piston_position_m", "piston_velocity_m_s", "rod_force_N", "tip_z_m",
                        "p_A_Pa", "p_B_Pa", "spool"}) {
    EXPECT_TRUE(st["truth"].contains(k)) << k;
  }
  for (const char* k : {"state", "state_code", "enable", "spool", "fault_code", "last_valid_cmd_s",
                        "last_valid_cmd_mono_ns", "neutral_since_s", "timeout_neutral_s",
                        "timeout_neutral_mono_ns", "neutral_reason"}) {
    EXPECT_TRUE(st["valve"].contains(k)) << k;
  }
  for (const char* k : {"sent", "suppressed", "received", "rejected", "valve_cmd"}) {
    EXPECT_TRUE(st["frames"].contains(k)) << k;
  }
  const double t1 = st["sim_time_s"].get<double>();
  sleep_s(0.2);
  const double t2 = s->client->status()["sim_time_s"].get<double>();
  EXPECT_NEAR(t2 - t1, 0.2, 0.1) << "real time";

  // A full fault table is an error, not a silent replacement.
  std::string last;
  for (int i = 0; i < 33; ++i) last = s->client->command("bad_checksum:valve_status");
  EXPECT_EQ(last.rfind("error: 32 faults are active already", 0), 0U) << last;
  EXPECT_EQ(s->client->command("clear"), "ok");
  EXPECT_EQ(s->client->status()["faults"].size(), 0U);
}

// ---- Command line, rate factor, exits -------------------------------------------------------

TEST(ServeProcess, CommandLineFaultWindowDurationAndRateFactor) {
  // 3 s of sim time at 4x: 0.75 s of wall time. CYL_STATE dropped from 1 s to 1.5 s sim time.
  Server s({"--rate-factor", "4", "--duration", "3", "--fault", "drop:cyl_state@1+0.5"}, false);
  ASSERT_TRUE(s.ready());
  const std::uint64_t t0 = now_ns();
  std::vector<TimedFrame> frames;
  std::optional<int> rc;
  for (int i = 0; i < 100 && !(rc = s.child->poll()); ++i) {
    const std::vector<TimedFrame> part = capture(*s.listener, 0.05);
    frames.insert(frames.end(), part.begin(), part.end());
  }
  const double wall_s = (now_ns() - t0) * 1e-9;
  ASSERT_TRUE(rc) << "still running after 5 s";
  EXPECT_EQ(*rc, 0) << s.child->err();
  EXPECT_GT(wall_s, 0.6);
  EXPECT_LT(wall_s, 2.5);

  const std::vector<TimedFrame> cs = only(frames, kCylState);
  const std::vector<TimedFrame> cp = only(frames, kCylPressures);
  ASSERT_GT(cp.size(), 1000U);
  EXPECT_NEAR(static_cast<double>(cp.size()), 1500, 150) << "500 Hz of sim time";
  EXPECT_NEAR(static_cast<double>(cs.size()), 1250, 150);
  double max_gap_ms = 0;
  for (std::size_t i = 1; i < cs.size(); ++i) {
    max_gap_ms = std::max(max_gap_ms, (cs[i].rx_time_ns - cs[i - 1].rx_time_ns) * 1e-6);
  }
  EXPECT_NEAR(max_gap_ms, 125, 45) << "0.5 s of sim time at 4x";

  const json st = json::parse(read_file(s.status_path));
  EXPECT_TRUE(st["finished"].get<bool>());
  EXPECT_NEAR(st["sim_time_s"].get<double>(), 2.998, 1e-9);
  EXPECT_EQ(st["ticks"], 1500);
  EXPECT_EQ(st["rate_factor"], 4.0);
  EXPECT_EQ(st["frames"]["suppressed"]["cyl_state"], 250);
  EXPECT_EQ(st["frames"]["sent"]["cyl_pressures"], 1500);
  ASSERT_EQ(st["faults"].size(), 0U) << "expired by the end";
  const std::vector<std::string> log = lines_of(read_file(s.log_path));
  EXPECT_EQ(log.size(), 301U) << "header + 3 s at 100 Hz";
}

TEST(ServeProcess, ScenarioDrivesTheTipAndItsEventsAreListed) {
  Server s({"--rate-factor", "10", "--duration", "1.6", "--scenario",
            kAssets + "/scenarios/tip-impulse.toml"},
           false);
  ASSERT_TRUE(s.ready());
  ASSERT_EQ(s.child->wait(5000), 0) << s.child->err();
  const json st = json::parse(read_file(s.status_path));
  EXPECT_EQ(st["scenario"]["name"], "tip-impulse");
  const std::vector<std::string> log = lines_of(read_file(s.log_path));
  ASSERT_EQ(log.size(), 161U);
  for (std::size_t i = 1; i < log.size(); ++i) {
    double t = 0;
    std::sscanf(log[i].c_str(), "%lf", &t);
    const double tip = std::stod(log[i].substr(log[i].rfind(',') + 1));
    // 3 kN from 1.0 s to 1.3 s (a 10 ms log row on either edge may see either value).
    if (t > 1.005 && t < 1.295) {
      EXPECT_DOUBLE_EQ(tip, 3000) << log[i];
    } else if (t < 0.995 || t > 1.305) {
      EXPECT_DOUBLE_EQ(tip, 0) << log[i];
    }
  }

  Server e({"--rate-factor", "10", "--duration", "0.2", "--scenario",
            kAssets + "/scenarios/engage-at-rest.toml"},
           false);
  ASSERT_EQ(e.child->wait(5000), 0) << e.child->err();
  const json ev = json::parse(read_file(e.status_path))["scenario"]["events"];
  ASSERT_EQ(ev.size(), 2U);
  EXPECT_EQ(ev[0]["action"], "damping_on");
  EXPECT_DOUBLE_EQ(ev[0]["time_s"].get<double>(), 2.0);
  EXPECT_EQ(ev[1]["action"], "damping_off");
}

TEST(ServeProcess, SigtermAndSigintStopCleanly) {
  for (const int sig : {SIGTERM, SIGINT}) {
    Server s({}, true);
    ASSERT_TRUE(s.ready());
    sleep_s(0.2);
    kill(s.child->pid(), sig);
    EXPECT_EQ(s.child->wait(3000), 0) << "signal " << sig << ": " << s.child->err();
    const json st = json::parse(read_file(s.status_path));
    EXPECT_TRUE(st["finished"].get<bool>());
    EXPECT_GT(st["sim_time_s"].get<double>(), 0.1);
    struct stat info {};
    EXPECT_NE(lstat(s.control.c_str(), &info), 0) << "control socket removed";
    s.client.reset();
  }
}

TEST(ServeCli, BadArgumentsExitTwoWithOneLine) {
  TempDir dir;
  const std::string url = unique_multicast_url();
  struct Case {
    std::vector<std::string> args;
    std::string must_contain;
  };
  const std::vector<Case> cases = {
      {{"serve"}, "--plant"},
      {{"serve", "--plant", kPlant}, "--bus"},
      {{"serve", "--plant", kPlant, "--bus", url, "--fault", "nonsense"}, "--fault 'nonsense'"},
      {{"serve", "--plant", kPlant, "--bus", url, "--fault", "noise:force"}, "noise needs"},
      {{"serve", "--plant", kPlant, "--bus", "bogus:x"}, "--bus"},
      {{"serve", "--plant", "/nonexistent.toml", "--bus", url}, "nonexistent"},
      {{"serve", "--plant", kPlant, "--bus", url, "--rate-factor", "0"}, "--rate-factor"},
      {{"serve", "--plant", kPlant, "--bus", url, "--duration", "-1"}, "--duration"},
      {{"serve", "--plant", kPlant, "--bus", url, "--valve-timeout-ms", "0"}, "--valve-timeout"},
      {{"serve", "--plant", kPlant, "--bus", url, "--scenario",
        kAssets + "/scenarios/bench-sine.toml"},
       "bench"},
      {{"serve", "--plant", kPlant, "--bus", url, "--control", "/nonexistent-dir/x.sock"},
       "--control"},
      {{"serve", "--plant", kPlant, "--bus", url, "--log", "/nonexistent-dir/x.csv"}, "--log"},
      {{"serve", "--plant", kPlant, "--bus", url, "--status-json", "/nonexistent-dir/x.json"},
       "--status-json"},
  };
  for (const Case& c : cases) {
    std::vector<std::string> args = {kSim};
    args.insert(args.end(), c.args.begin(), c.args.end());
    Child child(args, dir);
    const std::optional<int> rc = child.wait(5000);
    std::string joined;
    for (const std::string& a : c.args) joined += a + " ";
    ASSERT_TRUE(rc) << joined << "did not exit";
    EXPECT_EQ(*rc, 2) << joined;
    const std::vector<std::string> err = lines_of(child.err());
    ASSERT_EQ(err.size(), 1U) << joined << ":\n" << child.err();
    EXPECT_EQ(err[0].rfind("boomdamp-sim: ", 0), 0U) << err[0];
    EXPECT_NE(err[0].find(c.must_contain), std::string::npos) << joined << ": " << err[0];
  }

  Child help({kSim, "serve", "--help"}, dir);
  ASSERT_EQ(help.wait(5000), 0);
  const std::string h = help.out();
  for (const char* s :
       {"Fault SPEC: KIND[:TARGET][=VALUE][@START_S][+DURATION_S]", "bus_silence",
        "jitter:MSG=PERIODS", "Control socket", "status", "shake AMPLITUDE_N FREQ_HZ DURATION_S",
        "--rate-factor", "--valve-timeout-ms"}) {
    EXPECT_NE(h.find(s), std::string::npos) << s;
  }
}

}  // namespace
}  // namespace boomdamp::serve_test
