// The daemon's IPC server in this process, behind its real socket, reached through the real client
// (ipc::Connection, what boomdampctl and the HMI use): every command's arguments arrive as sent.
// The regression: a session's own "id" was written over by the request's id, so any session id
// returned the session whose number happened to equal the request id (boomdampctl: session 1).
// A DaemonLoop on a loopback bus that is never cycled stands behind it, and a session store whose
// file already holds three closed sessions, each with its own machine id.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "boomdamp/bus/bus.hpp"
#include "boomdamp/daemon/config.hpp"
#include "boomdamp/ipc/client.hpp"
#include "boomdamp/ipc/protocol.hpp"
#include "boomdamp/loop/daemon_loop.hpp"
#include "boomdamp/server/server.hpp"
#include "boomdamp/store/records.hpp"
#include "boomdamp/store/store.hpp"

namespace ipc = boomdamp::ipc;
using nlohmann::json;

namespace {

std::uint64_t mono_ns() { return boomdamp::bus::monotonic_now_ns(); }

boomdamp::store::SessionMeta meta(const std::string& machine) {
  boomdamp::store::SessionMeta m;
  m.daemon_version = "server-commands-test";
  m.config_file = "test.toml";
  m.config_hash = "fnv1a64:0";
  m.machine_id = machine;
  m.t0_mono_ns = mono_ns();
  m.t0_unix_s = 1.7e9;
  return m;
}

class ServerCommands : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/boomdamp-server-commands-XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    cfg_ = boomdamp::daemon::load_daemon_config(BOOMDAMP_ASSETS "/config/boomdampd.toml");
    cfg_.ipc.socket_path = dir_ + "/boomdampd.sock";
    cfg_.store.path = dir_ + "/sessions.db";
    cfg_.store.batch_interval_ms = 10;
    // Three earlier sessions, closed: ids 1, 2, 3 with machines pump-1, pump-2, pump-3.
    for (int i = 1; i <= 3; ++i) {
      boomdamp::store::SessionStore earlier(cfg_.store, meta("pump-" + std::to_string(i)));
      earlier.start();
      for (int k = 0; k < 200 && earlier.session_id() == 0; ++k) ::usleep(5000);
      ASSERT_EQ(earlier.session_id(), i);
      earlier.stop();
    }
    const std::uint64_t t0 = mono_ns();
    bus_ = boomdamp::bus::open_bus("loopback:srv" + std::to_string(::getpid() % 100000));
    loop_ = std::make_unique<boomdamp::loop::DaemonLoop>(cfg_, *bus_, t0);
    store_ = std::make_unique<boomdamp::store::SessionStore>(cfg_.store, meta("pump-live"));
    store_->start();
    for (int k = 0; k < 200 && store_->session_id() == 0; ++k) ::usleep(5000);
    ASSERT_EQ(store_->session_id(), 4);
    server_ = std::make_unique<boomdamp::server::IpcServer>(cfg_, *loop_, *store_, t0, "test");
    server_->listen();
    server_->start();
  }
  void TearDown() override {
    if (server_) server_->stop();
    if (store_) store_->stop();
    std::filesystem::remove_all(dir_);
  }

  ipc::Connection connect() {
    ipc::Connection c = ipc::Connection::connect_unix(cfg_.ipc.socket_path);
    c.hello("server-commands-test", "0");
    return c;
  }

  // A raw command as a client of any form would send it; returns its reply.
  static json raw(ipc::Connection& c, const json& msg) {
    c.send(msg);
    for (int i = 0; i < 100; ++i) {
      auto m = c.wait_message(100);
      if (m && m->value("type", "") == ipc::msg::kReply && (*m)["id"] == msg["id"]) return *m;
    }
    ADD_FAILURE() << "no reply to " << msg.dump();
    return json::object();
  }

  // session N through the client; drains its data so that the next one may follow.
  static json session(ipc::Connection& c, std::int64_t n) {
    json r = c.command(ipc::cmd::kSession, {{"id", n}});
    if (r.value("ok", false)) drain(c);
    return r;
  }
  static void drain(ipc::Connection& c) {
    for (int i = 0; i < 200; ++i) {
      auto m = c.wait_message(50);
      if (m && m->value("type", "") == ipc::msg::kSessionEnd) return;
    }
    ADD_FAILURE() << "no session_end";
  }

  std::string dir_;
  boomdamp::daemon::DaemonConfig cfg_;
  std::unique_ptr<boomdamp::bus::Bus> bus_;
  std::unique_ptr<boomdamp::loop::DaemonLoop> loop_;
  std::unique_ptr<boomdamp::store::SessionStore> store_;
  std::unique_ptr<boomdamp::server::IpcServer> server_;
};

TEST(CommandEnvelope, ArgumentsLiveInTheirOwnObject) {
  const json m = ipc::make_command(7, "session", {{"id", 3}, {"telemetry", true}});
  EXPECT_EQ(m["id"], 7);
  EXPECT_EQ(m["args"]["id"], 3);
  EXPECT_EQ(m["args"]["telemetry"], true);
  std::string error;
  EXPECT_EQ(ipc::command_args(m, &error), &m["args"]);
  const json older = {{"v", 1}, {"type", "command"}, {"id", 1}, {"cmd", "jog"}, {"rate_m_s", 0}};
  EXPECT_EQ(ipc::command_args(older, &error), &older);
  const json bad = {{"v", 1}, {"type", "command"}, {"id", 1}, {"cmd", "jog"}, {"args", 3}};
  EXPECT_EQ(ipc::command_args(bad, &error), nullptr);
  EXPECT_NE(error.find("args"), std::string::npos);
}

TEST_F(ServerCommands, EverySessionIdReturnsThatSession) {
  ipc::Connection c = connect();
  // Whatever the request ids are, each session is the one asked for, in any order.
  for (const std::int64_t n : {2, 3, 1, 3, 2}) {
    const json r = session(c, n);
    ASSERT_TRUE(r.value("ok", false)) << r.dump();
    EXPECT_EQ(r["session"]["id"], n);
    EXPECT_EQ(r["session"]["machine_id"], "pump-" + std::to_string(n));
  }
  const json live = session(c, 4);
  ASSERT_TRUE(live.value("ok", false)) << live.dump();
  EXPECT_EQ(live["session"]["machine_id"], "pump-live");
}

TEST_F(ServerCommands, AnUnknownSessionIsRefusedByNumber) {
  ipc::Connection c = connect();
  for (const std::int64_t n : {99, 5, 0, -1}) {
    const json r = session(c, n);
    EXPECT_FALSE(r.value("ok", true)) << r.dump();
    EXPECT_EQ(r.value("code", ""), ipc::code::kInvalid);
    EXPECT_EQ(r.value("error", ""), "no session " + std::to_string(n)) << r.dump();
  }
}

TEST_F(ServerCommands, TheOlderFormNamesTheSessionSessionId) {
  ipc::Connection c = connect();
  json r =
      raw(c, {{"v", 1}, {"type", "command"}, {"id", 1}, {"cmd", "session"}, {"session_id", 3}});
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
  EXPECT_EQ(r["session"]["id"], 3);
  drain(c);
  // Without "args", "id" is the request's own: never taken for the session's.
  r = raw(c, {{"v", 1}, {"type", "command"}, {"id", 2}, {"cmd", "session"}});
  EXPECT_FALSE(r.value("ok", true)) << r.dump();
  EXPECT_NE(r.value("error", "").find("session_id"), std::string::npos) << r.dump();
}

TEST_F(ServerCommands, ArgumentsRoundTripForEveryCommandThatTakesThem) {
  ipc::Connection c = connect();
  json r = c.command(ipc::cmd::kSessions, {{"limit", 2}});
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
  ASSERT_EQ(r["sessions"].size(), 2u);  // newest first: the live one, then 3
  EXPECT_EQ(r["sessions"][0]["id"], 4);
  EXPECT_EQ(r["sessions"][1]["id"], 3);

  r = c.command(ipc::cmd::kSubscribe, {{"rate_hz", 10}});
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
  EXPECT_DOUBLE_EQ(r.value("rate_hz", 0.0), 10);
  r = c.command(ipc::cmd::kUnsubscribe);
  EXPECT_TRUE(r.value("ok", false)) << r.dump();

  r = c.command(ipc::cmd::kJog, {{"rate_m_s", 0.0}});
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
  EXPECT_DOUBLE_EQ(r.value("rate_m_s", 1.0), 0.0);
  // Not damping: a jog would be taken and move nothing; it is refused with why (a stop is not).
  r = c.command(ipc::cmd::kJog, {{"rate_m_s", 0.02}});
  EXPECT_FALSE(r.value("ok", true)) << r.dump();
  EXPECT_NE(r.value("error", "").find("only while damping (now standby)"), std::string::npos)
      << r.dump();

  // An argument the command does not take is named, in the args object as beside the envelope.
  r = c.command(ipc::cmd::kSessions, {{"limit", 2}, {"bogus", 1}});
  EXPECT_FALSE(r.value("ok", true));
  EXPECT_NE(r.value("error", "").find("'bogus'"), std::string::npos) << r.dump();
  r = raw(c, {{"v", 1}, {"type", "command"}, {"id", 50}, {"cmd", "heartbeat"}, {"x", 1}});
  EXPECT_NE(r.value("error", "").find("'x'"), std::string::npos) << r.dump();
  // "args" that is not an object is malformed.
  r = raw(c, {{"v", 1}, {"type", "command"}, {"id", 51}, {"cmd", "heartbeat"}, {"args", 1}});
  EXPECT_FALSE(r.value("ok", true));
  EXPECT_EQ(r.value("code", ""), ipc::code::kInvalid);
  // A wrong type of an argument is refused with its name.
  r = c.command(ipc::cmd::kSession, {{"id", 2}, {"telemetry", "yes"}});
  EXPECT_FALSE(r.value("ok", true));
  EXPECT_NE(r.value("error", "").find("telemetry"), std::string::npos) << r.dump();
}

// The bug of the reply-by-timestamp era: a damping_on posted between the loop's wake and its take
// of the requests was refused by the supervisor while its client was told {"ok": true}. Here the
// loop really cycles (every ~1 ms, on its own thread, as the RT thread would) with no sensor node
// at all, so the supervisor refuses every damping_on; three clients fire damping on/off/ack at
// random moments. Every damping_on reply must be the supervisor's refusal, with its reason, and
// every reply's state the loop's. The hub's part (outcomes, then events, to the server and the
// store) is done here as daemon/app/main.cpp does it.
TEST_F(ServerCommands, EveryDampingReplyIsTheSupervisorsAnswerForThatRequest) {
  std::atomic<bool> stop{false};
  std::thread rt([&] {
    std::array<boomdamp::loop::RequestOutcome, 64> outcomes{};
    while (!stop.load()) {
      loop_->cycle(mono_ns(), 0, false);
      std::size_t n = 0;
      while (n < outcomes.size() && loop_->request_outcomes().pop(outcomes[n])) ++n;
      boomdamp::loop::LoggedEvent le;
      while (loop_->events().pop(le)) {
        boomdamp::server::HubItem item;
        item.kind = boomdamp::server::HubItem::Kind::kEvent;
        item.event = boomdamp::store::event_row(le.t_ns, le.event);
        store_->push_hub_event(item.event);
        server_->push(item);
      }
      for (std::size_t i = 0; i < n; ++i) {
        boomdamp::server::HubItem item;
        item.kind = boomdamp::server::HubItem::Kind::kOutcome;
        item.outcome = outcomes[i];
        item.store_events = store_->hub_events_pushed();
        server_->push(item);
      }
      server_->notify();
      ::usleep(1000);
    }
  });
  std::atomic<int> on_refused{0}, on_ok{0}, others{0};
  std::vector<std::string> wrong;
  std::mutex wrong_m;
  auto client = [&](unsigned seed) {
    ipc::Connection c = connect();
    for (int i = 0; i < 40; ++i) {
      seed = seed * 1103515245u + 12345u;
      const unsigned pick = (seed >> 16) % 4;
      ::usleep((seed >> 8) % 1500);  // anywhere in the loop's cycle
      const bool ack = pick == 3;
      const json r =
          ack ? c.command(ipc::cmd::kAck) : c.command(ipc::cmd::kDamping, {{"on", pick != 2}});
      const std::string reason = r.value("reason", "");
      const bool on = !ack && pick != 2;
      std::lock_guard<std::mutex> g(wrong_m);
      if (on && r.value("ok", false)) {
        ++on_ok;
        wrong.push_back("damping on answered ok: " + r.dump());
      } else if (on) {
        ++on_refused;
        if (reason != "sensors_not_ready" && reason != "in_fault" && reason != "fault_active" &&
            reason != "off_requested") {
          wrong.push_back("damping on refused without the supervisor's reason: " + r.dump());
        }
      } else {
        ++others;
        if (!r.value("ok", false) && reason.empty())
          wrong.push_back("refusal with no reason: " + r.dump());
      }
      if (!r.contains("state")) wrong.push_back("no state: " + r.dump());
    }
  };
  std::vector<std::thread> clients;
  for (unsigned k = 1; k <= 3; ++k) clients.emplace_back(client, k * 7919u);
  for (auto& t : clients) t.join();
  stop = true;
  rt.join();
  EXPECT_EQ(on_ok.load(), 0);
  EXPECT_GT(on_refused.load(), 10);
  EXPECT_GT(others.load(), 10);
  for (const auto& w : wrong) ADD_FAILURE() << w;
}

}  // namespace
