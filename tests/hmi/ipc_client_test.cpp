// The HMI's IPC client against a fake daemon on a real Unix socket, speaking the protocol through
// shared/ipc's framing: hello/welcome, subscribe, telemetry into the model, commands out, replies
// and refusals back, the daemon going away, and reconnecting with backoff. Poll() never waits.
#include "app/ipc_client.hpp"

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <boomdamp/ipc/protocol.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <thread>

namespace boomdamp::hmi {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

class FakeDaemon {
 public:
  explicit FakeDaemon(const std::string& path) : path_(path) {
    listen_fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, path.c_str(), sizeof addr.sun_path - 1);
    ::unlink(path.c_str());
    EXPECT_EQ(::bind(listen_fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
    EXPECT_EQ(::listen(listen_fd_, 4), 0);
  }
  ~FakeDaemon() { Stop(); }
  void Stop() {
    if (fd_ >= 0) ::close(fd_);
    if (listen_fd_ >= 0) ::close(listen_fd_);
    fd_ = listen_fd_ = -1;
    ::unlink(path_.c_str());
  }
  void CloseClient() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  bool Accept() {
    if (fd_ < 0) fd_ = ::accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK);
    return fd_ >= 0;
  }
  void Send(const json& m) {
    const std::string f = ipc::encode_frame(m);
    ASSERT_EQ(::send(fd_, f.data(), f.size(), MSG_NOSIGNAL), static_cast<ssize_t>(f.size()));
  }
  // Messages received so far.
  std::vector<json> Receive() {
    std::vector<json> out;
    char buf[8192];
    ssize_t n;
    while (fd_ >= 0 && (n = ::recv(fd_, buf, sizeof buf, MSG_DONTWAIT)) > 0) {
      decoder_.feed(buf, static_cast<std::size_t>(n));
    }
    for (;;) {
      auto r = decoder_.next();
      if (r.status != ipc::FrameDecoder::Status::kMessage) break;
      out.push_back(r.message);
    }
    return out;
  }

 private:
  std::string path_;
  int listen_fd_ = -1;
  int fd_ = -1;
  ipc::FrameDecoder decoder_;
};

json Welcome(const char* role) {
  return {{"v", 1},
          {"type", "welcome"},
          {"role", role},
          {"protocol", 1},
          {"params",
           {{{"name", "spring_damper.c_N_per_m"},
             {"value", 930000},
             {"min", 1e4},
             {"max", 1e8},
             {"unit", "N/m"},
             {"access", "operator"}},
            {{"name", "limits.c_max_N_per_m"},
             {"value", 6e6},
             {"min", 1e4},
             {"max", 1e8},
             {"unit", "N/m"},
             {"access", "technician"}}}}};
}

json TelemetryMsg(double force_N) {
  return {{"v", 1},
          {"type", "telemetry"},
          {"t_s", 12.5},
          {"rod_force_N", force_N},
          {"piston_position_m", 0.74},
          {"piston_velocity_m_s", 0.01},
          {"v_set_m_s", 0.012},
          {"state", "damping"},
          {"faults", json::array()},
          {"first_fault", "none"},
          {"fault_action", ""},
          {"c_N_per_m", 930000},
          {"d_Ns_per_m", 1.2e6},
          {"limits",
           {{"c_min_N_per_m", 3e5},
            {"c_max_N_per_m", 6e6},
            {"d_min_Ns_per_m", 7e5},
            {"d_max_Ns_per_m", 4e6}}},
          {"link", {{"sensors_ready", true}, {"data_age_ms", 3}}},
          {"kpi", {{"amplitude_N", 2100}, {"decay_time_s", nullptr}, {"damping_ratio", 0.14}}}};
}

class IpcClientTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ =
        std::filesystem::temp_directory_path() / ("boomdamp-hmi-ipc-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    path_ = (dir_ / "d.sock").string();
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  double Now() const { return std::chrono::duration<double>(Clock::now() - t0_).count(); }
  // Polls the client (and lets the fake daemon act) until pred() or 2 s.
  template <class Pred>
  bool Until(IpcClient& c, AppModel& m, FakeDaemon& d, Pred pred) {
    for (int i = 0; i < 400; ++i) {
      c.Poll(m, Now());
      d.Accept();
      if (pred()) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return false;
  }

  std::filesystem::path dir_;
  std::string path_;
  Clock::time_point t0_ = Clock::now();
};

TEST_F(IpcClientTest, HelloWelcomeSubscribeTelemetryCommandsAndLoss) {
  FakeDaemon d(path_);
  AppModel m;
  IpcClient c({path_});
  std::vector<json> got;
  ASSERT_TRUE(Until(c, m, d, [&] {
    for (json& j : d.Receive()) got.push_back(j);
    return !got.empty();
  }));
  EXPECT_EQ(got[0]["type"], "hello");
  EXPECT_EQ(got[0]["v"], 1);
  EXPECT_EQ(got[0]["client"], "boomdamp-hmi");
  EXPECT_EQ(m.link().phase, LinkPhase::kConnecting);

  d.Send(Welcome("technician"));
  got.clear();
  ASSERT_TRUE(Until(c, m, d, [&] {
    for (json& j : d.Receive()) got.push_back(j);
    return !got.empty();
  }));
  EXPECT_EQ(m.link().phase, LinkPhase::kConnected);
  EXPECT_EQ(m.role(), Role::kTechnician);
  ASSERT_EQ(m.params().size(), 2u);
  EXPECT_EQ(m.params()[1].name, "limits.c_max_N_per_m");
  EXPECT_TRUE(m.params()[1].technician_only);
  EXPECT_EQ(got[0]["type"], "command");
  EXPECT_EQ(got[0]["cmd"], "subscribe");

  d.Send(TelemetryMsg(171e3));
  ASSERT_TRUE(Until(c, m, d, [&] { return m.force().size() == 1; }));
  EXPECT_TRUE(m.Live(Now()));
  EXPECT_EQ(m.state(), DampingState::kDamping);
  EXPECT_DOUBLE_EQ(m.rod_force_N(), 171e3);
  EXPECT_TRUE(std::isnan(m.kpis().decay_time_s)) << "null is no estimate";
  EXPECT_DOUBLE_EQ(m.kpis().damping_ratio, 0.14);
  EXPECT_TRUE(m.kpis().valid) << "a daemon before kpi.valid: an estimate is all it sent";
  EXPECT_EQ(m.first_fault(), "") << "\"none\" is no fault";
  EXPECT_DOUBLE_EQ(m.limits().d_min_Ns_per_m, 7e5);
  EXPECT_FALSE(m.has_fault_details());

  // The daemon says why there is no decay to show.
  json calm = TelemetryMsg(170.5e3);
  calm["kpi"] = {{"amplitude_N", 340},
                 {"decay_time_s", nullptr},
                 {"damping_ratio", nullptr},
                 {"valid", false},
                 {"reason", "calm"}};
  d.Send(calm);
  ASSERT_TRUE(Until(c, m, d, [&] { return m.force().size() == 2; }));
  EXPECT_FALSE(m.kpis().valid);
  EXPECT_EQ(m.kpis().reason, "calm");
  EXPECT_STREQ(KpiReasonText(m.kpis().reason), "calm: no swing to measure");

  // fault_details: the daemon's ranking of what is active, each with its class and sentence.
  json faulted = TelemetryMsg(170e3);
  faulted["state"] = "fault";
  faulted["first_fault"] = "cyl_state_timeout";
  faulted["fault_action"] = "Position/force sensor silent: ...";
  faulted["faults"] = {"force_frozen", "stroke_end"};
  faulted["fault_details"] = {
      {{"name", "force_frozen"}, {"class", "latching"}, {"action", "Rod force reading stuck: ..."}},
      {{"name", "stroke_end"}, {"class", "warning"}, {"action", "Near a stroke end."}},
      {{"class", "warning"}}};  // no name: skipped
  d.Send(faulted);
  ASSERT_TRUE(Until(c, m, d, [&] { return m.fault_details().size() == 2; }));
  ASSERT_NE(m.BlockingFault(), nullptr);
  EXPECT_EQ(m.BlockingFault()->name, "force_frozen");
  EXPECT_EQ(m.BlockingFault()->action, "Rod force reading stuck: ...");
  EXPECT_EQ(m.fault_details()[1].fault_class, "warning");
  EXPECT_EQ(m.first_fault(), "cyl_state_timeout");

  // A command goes out in the protocol's shape, its refusal comes back to the model.
  m.RequestDamping(false, Now());
  got.clear();
  ASSERT_TRUE(Until(c, m, d, [&] {
    for (json& j : d.Receive()) got.push_back(j);
    return !got.empty();
  }));
  ASSERT_EQ(got[0]["cmd"], "damping");
  EXPECT_EQ(got[0]["args"]["on"], false);
  d.Send({{"v", 1},
          {"type", "reply"},
          {"id", got[0]["id"]},
          {"ok", false},
          {"code", "refused"},
          {"error", "damping refused"},
          {"reason", "off_requested"}});
  ASSERT_TRUE(Until(c, m, d, [&] { return !m.Pending("damping"); }));
  const Feedback* fb = m.FeedbackFor("damping", Now());
  ASSERT_NE(fb, nullptr);
  EXPECT_FALSE(fb->ok);
  EXPECT_EQ(fb->text, "damping refused (off_requested)");

  m.RequestC(7e6, Now());  // clamped to the telemetry's 6e6 before it leaves
  got.clear();
  ASSERT_TRUE(Until(c, m, d, [&] {
    for (json& j : d.Receive()) got.push_back(j);
    return !got.empty();
  }));
  EXPECT_EQ(got[0]["cmd"], "set");
  EXPECT_DOUBLE_EQ(got[0]["args"]["c_N_per_m"].get<double>(), 6e6);

  // The daemon dies: the data is greyed at once, not after the stale timeout.
  d.Stop();
  ASSERT_TRUE(Until(c, m, d, [&] { return m.link().phase == LinkPhase::kLost; }));
  EXPECT_FALSE(m.Live(Now()));
  EXPECT_NE(m.NotLiveReason(Now()).find("link lost"), std::string::npos);
  EXPECT_TRUE(std::isfinite(m.link().next_retry_s));
}

TEST_F(IpcClientTest, NoDaemonNeverBlocksAndBacksOff) {
  AppModel m;
  IpcClient c({path_});  // nothing listens there
  std::vector<double> retries;
  const Clock::time_point start = Clock::now();
  double worst_ms = 0;
  for (int i = 0; i < 300 && retries.size() < 4; ++i) {
    const Clock::time_point t = Clock::now();
    c.Poll(m, Now());
    worst_ms =
        std::max(worst_ms, std::chrono::duration<double, std::milli>(Clock::now() - t).count());
    if (retries.empty() || m.link().next_retry_s != retries.back()) {
      if (std::isfinite(m.link().next_retry_s)) retries.push_back(m.link().next_retry_s);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  (void)start;
  EXPECT_LT(worst_ms, 20.0) << "a Poll without a daemon must not wait";
  ASSERT_GE(retries.size(), 3u);
  // Intervals between attempts double: 0.25, 0.5, 1 s ...
  const double gap1 = retries[2] - retries[1], gap0 = retries[1] - retries[0];
  EXPECT_GT(gap1, gap0 * 1.5);
  EXPECT_EQ(m.link().phase, LinkPhase::kConnecting);
  EXPECT_FALSE(m.link().last_error.empty());
}

TEST_F(IpcClientTest, SessionIsAssembledFromItsDataMessages) {
  FakeDaemon d(path_);
  AppModel m;
  IpcClient c({path_});
  ASSERT_TRUE(Until(c, m, d, [&] { return !d.Receive().empty(); }));
  d.Send(Welcome("technician"));
  ASSERT_TRUE(Until(c, m, d, [&] { return m.link().phase == LinkPhase::kConnected; }));
  d.Receive();
  m.SelectSession(7, Now());
  std::vector<json> got;
  ASSERT_TRUE(Until(c, m, d, [&] {
    for (json& j : d.Receive()) got.push_back(j);
    return !got.empty();
  }));
  ASSERT_EQ(got[0]["cmd"], "session");
  EXPECT_EQ(got[0]["id"].is_number(), true);
  EXPECT_EQ(got[0]["args"]["telemetry"], true);
  EXPECT_EQ(got[0]["args"]["id"], 7);  // the session asked for, whatever the request's id
  const json id = got[0]["id"];
  d.Send({{"v", 1},
          {"type", "reply"},
          {"id", id},
          {"ok", true},
          {"session", {{"id", 7}, {"started_unix_s", 1.7e9}, {"ended_unix_s", 1.7e9 + 60}}}});
  d.Send({{"v", 1},
          {"type", "session_data"},
          {"id", id},
          {"table", "telemetry"},
          {"columns",
           {"t_s", "rod_force_N", "piston_position_m", "v_set_m_s", "valve_command", "state"}},
          {"rows",
           {{1.0, 170e3, 0.7, 0.0, 0.0, "standby"}, {1.02, 171e3, 0.7, 0.0, 0.0, "damping"}}}});
  d.Send({{"v", 1},
          {"type", "session_data"},
          {"id", id},
          {"table", "kpis"},
          {"columns",
           {"start_t_s", "end_t_s", "amplitude_start_N", "amplitude_max_N", "amplitude_end_N",
            "decay_time_s", "damping_ratio"}},
          {"rows", {{1.02, 9.0, 50e3, 50e3, 1e3, 1.6, nullptr}}}});
  d.Send({{"v", 1}, {"type", "session_end"}, {"id", id}, {"rows", {{"telemetry", 2}}}});
  ASSERT_TRUE(Until(c, m, d, [&] { return m.session().has_value(); }));
  const SessionData& s = *m.session();
  EXPECT_EQ(s.summary.id, 7);
  ASSERT_EQ(s.samples.size(), 2u);
  EXPECT_EQ(s.samples[1].state, DampingState::kDamping);
  ASSERT_EQ(s.kpis.size(), 1u);
  EXPECT_DOUBLE_EQ(s.kpis[0].decay_time_s, 1.6);
  EXPECT_TRUE(std::isnan(s.kpis[0].damping_ratio));
}

TEST(IpcMessages, CommandsHaveTheProtocolsShape) {
  Command jog(Command::Kind::kJog);
  jog.id = 5;
  jog.value = -0.05;
  const json j = CommandMessage(jog);
  EXPECT_EQ(j["v"], 1);
  EXPECT_EQ(j["type"], "command");
  EXPECT_EQ(j["id"], 5);
  EXPECT_EQ(j["cmd"], "jog");
  EXPECT_DOUBLE_EQ(j["args"]["rate_m_s"].get<double>(), -0.05);
  Command p(Command::Kind::kSetParam);
  p.name = "limits.c_max_N_per_m";
  p.value = 5e6;
  EXPECT_EQ(CommandMessage(p)["args"]["name"], "limits.c_max_N_per_m");
  Command session(Command::Kind::kSession);
  session.id = 1;
  session.session_id = 7;
  // The session's own id beside the request's: the envelope must not write over it.
  EXPECT_EQ(CommandMessage(session)["id"], 1);
  EXPECT_EQ(CommandMessage(session)["args"]["id"], 7);
  EXPECT_EQ(CommandMessage(Command(Command::Kind::kAck))["cmd"], "ack");
  Command hold(Command::Kind::kCommission);
  hold.name = "hold";
  EXPECT_EQ(CommandMessage(hold)["cmd"], "commission");
  EXPECT_EQ(CommandMessage(hold)["args"]["action"], "hold");
}

// Telemetry's `commissioning`, in the keys daemon/ipc/src/commissioning.cpp writes
// (tests/ipc: TelemetryJson.CarriesTheCommissioningSummary holds the daemon's side).
TEST(IpcMessages, CommissioningReachesTheTelemetry) {
  const json msg = json::parse(R"({"v": 1, "type": "telemetry", "t_s": 3.0,
      "commissioning": {"running": "boom", "state": "running", "progress": 0.4,
                        "last": "valve done",
                        "valve": {"dead_band": 0.0392, "offset": 0.0108, "hysteresis": 0.0088},
                        "modes_hz": [0.812, 3.028],
                        "suggestion": {"c_N_per_m": 9.88e5, "d_Ns_per_m": 1.02e6,
                                       "predicted_settle_s": 0.98}}})");
  const Telemetry t = ParseTelemetry(msg);
  ASSERT_TRUE(t.commissioning);
  EXPECT_EQ(t.commissioning->running, "boom");
  EXPECT_EQ(t.commissioning->state, "running");
  EXPECT_DOUBLE_EQ(t.commissioning->progress, 0.4);
  EXPECT_EQ(t.commissioning->last, "valve done");
  EXPECT_DOUBLE_EQ(t.commissioning->dead_band.value_or(0), 0.0392);
  EXPECT_DOUBLE_EQ(t.commissioning->offset.value_or(0), 0.0108);
  ASSERT_EQ(t.commissioning->modes_hz.size(), 2u);
  EXPECT_DOUBLE_EQ(t.commissioning->suggested_d_Ns_per_m.value_or(0), 1.02e6);
  EXPECT_FALSE(ParseTelemetry(json::parse(R"({"v": 1, "type": "telemetry"})")).commissioning);
}

// Telemetry's `pump`, `pose` and `schedule` (issue 18), as daemon/ipc/src/telemetry_json.cpp
// writes them (tests/ipc: TelemetryJson.PumpAndPoseWithTheirState).
TEST(IpcMessages, PumpPoseAndScheduleReachTheModel) {
  const json msg = json::parse(R"({"v": 1, "type": "telemetry", "t_s": 3.0,
      "pump": {"state": "ok", "pumping": true, "line_filled": true, "strokes": 17,
               "delivery_rate_m3_h": 140.5, "concrete_pressure_Pa": 6.5e6},
      "pose": {"state": "lost", "inclination_deg": [45, 15, 0, -30]},
      "schedule": {"enabled": true, "active": false, "points": 12}})");
  const Telemetry t = ParseTelemetry(msg);
  ASSERT_TRUE(t.machine);
  EXPECT_EQ(t.machine->pump_state, "ok");
  EXPECT_TRUE(t.machine->pumping);
  EXPECT_TRUE(t.machine->line_filled);
  EXPECT_DOUBLE_EQ(t.machine->strokes, 17);
  EXPECT_DOUBLE_EQ(t.machine->delivery_rate_m3_h, 140.5);
  EXPECT_EQ(t.machine->pose_state, "lost");
  EXPECT_DOUBLE_EQ(t.machine->inclination_deg[3], -30);
  EXPECT_TRUE(t.machine->schedule_enabled);
  EXPECT_FALSE(t.machine->schedule_active);
  // An older daemon says nothing of them: the model keeps "absent".
  EXPECT_FALSE(ParseTelemetry(json::parse(R"({"v": 1, "type": "telemetry"})")).machine);
  AppModel m;
  m.OnTelemetry(t, 3.0);
  EXPECT_EQ(m.machine().pose_state, "lost");
}

// The technician's schedule page: the points from the welcome, where the boom is in them from
// telemetry (both as the daemon computes them; the HMI does not interpolate).
TEST(IpcMessages, TheScheduleAndWhereTheBoomIsInIt) {
  const json welcome = json::parse(R"({"v": 1, "type": "welcome", "role": "technician",
      "params": [], "schedule": [
        {"name": "yard", "inclination_deg": [0, 0, 0, 0], "line": "full",
         "c_N_per_m": 1.2e6, "d_Ns_per_m": 1.2e6},
        {"name": "", "inclination_deg": [45, 15, 0, -30], "line": "any",
         "c_N_per_m": 1.3e6, "d_Ns_per_m": 1.1e6},
        {"bad": true}, 7]})");
  const std::vector<SchedulePointInfo> pts = ParseSchedule(welcome);
  ASSERT_EQ(pts.size(), 3U);  // an object without keys is a point of NaNs, 7 none
  EXPECT_EQ(pts[0].name, "yard");
  EXPECT_EQ(pts[0].line, "full");
  EXPECT_DOUBLE_EQ(pts[1].inclination_deg[3], -30);
  EXPECT_DOUBLE_EQ(pts[1].c_N_per_m, 1.3e6);
  EXPECT_EQ(pts[1].line, "any");
  EXPECT_TRUE(std::isnan(pts[2].c_N_per_m));
  EXPECT_TRUE(ParseSchedule(json::parse(R"({"type": "welcome"})")).empty());  // an older daemon

  const Telemetry t = ParseTelemetry(json::parse(R"({"v": 1, "type": "telemetry",
      "pose": {"state": "ok", "inclination_deg": [40, 15, 0, -30]},
      "schedule": {"enabled": false, "active": false, "points": 2, "weights": [0.03, 0.97],
                   "at_pose": {"c_N_per_m": 1.29e6, "d_Ns_per_m": 1.1e6}}})"));
  ASSERT_TRUE(t.machine);
  ASSERT_EQ(t.machine->schedule_weights.size(), 2U);
  EXPECT_DOUBLE_EQ(t.machine->schedule_weights[1], 0.97);
  EXPECT_DOUBLE_EQ(t.machine->schedule_c_N_per_m.value_or(0), 1.29e6);
  const Telemetry none = ParseTelemetry(json::parse(R"({"v": 1, "type": "telemetry",
      "pose": {"state": "lost"}, "schedule": {"weights": [], "at_pose": null}})"));
  ASSERT_TRUE(none.machine);
  EXPECT_TRUE(none.machine->schedule_weights.empty());
  EXPECT_FALSE(none.machine->schedule_c_N_per_m);

  AppModel m;
  m.OnSchedule(pts);
  m.tech_page = TechPage::kSchedule;
  EXPECT_EQ(m.schedule().size(), 3U);
  m.OnSchedule({});  // a daemon without one: the page goes back to the sessions
  EXPECT_EQ(m.tech_page, TechPage::kSessions);
}

}  // namespace
}  // namespace boomdamp::hmi
