#include "boomdamp/server/server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <grp.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <pthread.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <mutex>
#include <stdexcept>

#include "boomdamp/control/params.hpp"
#include "boomdamp/ipc/protocol.hpp"
#include "boomdamp/safety/fault.hpp"
#include "boomdamp/server/command.hpp"
#include "boomdamp/server/commissioning.hpp"
#include "boomdamp/server/connection.hpp"
#include "boomdamp/server/pending.hpp"
#include "boomdamp/server/status.hpp"
#include "boomdamp/server/telemetry_json.hpp"
#include "boomdamp/store/reader.hpp"

namespace boomdamp::server {

using nlohmann::json;
using store::copy_text;
namespace safety = boomdamp::safety;
namespace control = boomdamp::control;

namespace {

constexpr std::uint64_t kNsPerS = 1'000'000'000ULL;
constexpr std::uint64_t kNsPerMs = 1'000'000ULL;
constexpr std::uint64_t kCloseFlushNs = 1 * kNsPerS;
constexpr std::size_t kChunkBytes =
    std::size_t{48} * 1024;  // session_data rows per frame, well below 64 KiB
constexpr std::size_t kReadBudget =
    std::size_t{256} * 1024;  // per client and poll round: nobody starves others
constexpr std::size_t kReadChunk = 16384;
// Commands of one client waiting for their reply (the loop, the store's commit): at this many the
// daemon stops reading that client until replies have gone out. A client that pipelines
// thousands of commands then waits on its own socket; the others' telemetry and replies do not
// (without it, a backlog of 2000 delayed another client's telemetry by 0.3-0.45 s: tests/faults).
constexpr std::size_t kMaxPendingPerClient = 64;

std::uint64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * kNsPerS + static_cast<std::uint64_t>(ts.tv_nsec);
}

std::string errno_text() { return std::strerror(errno); }

std::string param_name(const control::ParamSpec& s) {
  return std::string(s.section) + "." + std::string(s.key);
}

}  // namespace

// Everything the IPC thread owns.
struct IpcServer::Impl {
  struct SessionStream {
    std::int64_t request_id = 0;
    std::vector<std::unique_ptr<store::SessionReader::Cursor>> cursors;
    std::size_t index = 0;
    json rows_sent = json::object();
  };

  // A connection (the socket, its framing and send queue) and what the protocol knows of it.
  struct Client {
    Client(int fd, std::size_t queue_limit) : conn(fd, queue_limit) {}
    ClientConnection conn;
    std::uint64_t id = 0;
    bool tcp = false;
    std::string peer;  // "uid 1000 gid 1000 pid 42" or "127.0.0.1:5555"
    PeerCredentials cred;
    ipc::Role role = ipc::Role::kNone;
    bool welcomed = false;
    std::string name = "?";
    std::uint64_t connected_ns = 0;
    bool subscribed = false;
    double rate_hz = ipc::kDefaultSubscribeRateHz;
    double next_tel_t_s = 0;
    std::unique_ptr<SessionStream> stream;
  };

  std::map<std::uint64_t, std::unique_ptr<Client>> clients;
  std::uint64_t next_client_id = 1;
  std::uint64_t next_loop_request = 1;
  PendingReplies pending;
  control::ControllerParams params{};  // the set the daemon runs with (as last written)
  // The valve adaptation's estimate last logged (event valve_adapted, kept by the store).
  control::ValveAdaptation adaptation_logged;
  std::uint64_t adaptation_logged_ns = 0;
  std::uint64_t params_written_gen = 0;
  bool params_dirty = false;  // a change waits for the RT thread to take the previous one
  std::uint64_t jog_owner = 0;
  double jog_rate = 0;
  std::array<std::uint64_t, 4> faults{};
  std::uint64_t last_store_gen = ~0ULL;
  store::StoreHealth store_health;
  std::unique_ptr<store::SessionReader> reader;
  Commissioning commissioning;
  loop::TelemetrySample last_sample{};  // the newest: the sensors a test's plan starts from
  ServerStats stats;
  mutable std::mutex stats_mutex;
  ServerStats stats_copy;  // guarded by stats_mutex, for other threads
};

IpcServer::IpcServer(const daemon::DaemonConfig& config, loop::DaemonLoop& loop,
                     store::SessionStore& store, std::uint64_t t0_ns, std::string daemon_version)
    : config_(config),
      loop_(loop),
      store_(store),
      t0_ns_(t0_ns),
      version_(std::move(daemon_version)),
      impl_(std::make_unique<Impl>()) {
  impl_->params = config.controller;
}

IpcServer::~IpcServer() { stop(); }

void IpcServer::notify() noexcept {
  if (wake_fd_ < 0) return;
  const std::uint64_t one = 1;
  [[maybe_unused]] const ssize_t n = ::write(wake_fd_, &one, sizeof one);
}

ServerStats IpcServer::stats() const {
  std::lock_guard lock(impl_->stats_mutex);
  return impl_->stats_copy;
}

void IpcServer::listen() {
  roles_ = resolve_role_map(config_.ipc, system_group_lookup, &warnings_);
  wake_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (wake_fd_ < 0) throw std::runtime_error("eventfd: " + errno_text());
  store_.set_commit_notify_fd(wake_fd_);

  // The socket's group: who may reach the socket at all.
  std::optional<gid_t> group;
  if (!config_.ipc.socket_group.empty()) {
    if (auto g = system_group_lookup(config_.ipc.socket_group)) {
      group = static_cast<gid_t>(*g);
    } else {
      warnings_.push_back("ipc.socket_group '" + config_.ipc.socket_group +
                          "' does not exist; the socket keeps the daemon's group");
    }
  } else {
    for (const std::string& n : config_.ipc.operator_groups) {
      if (auto g = system_group_lookup(n)) {
        group = static_cast<gid_t>(*g);
        break;
      }
    }
  }

  const std::string& path = config_.ipc.socket_path;
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path.empty() || path.front() != '/' || path.size() >= sizeof addr.sun_path) {
    throw std::runtime_error("ipc.socket_path '" + path +
                             "' must be an absolute path of < 108 bytes");
  }
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  const std::filesystem::path dir = std::filesystem::path(path).parent_path();
  // Only a directory this daemon creates gets 0750 and the socket group: an existing one (systemd's
  // RuntimeDirectory=, or a shared one such as /tmp) is never touched.
  std::error_code ec;
  if (!std::filesystem::exists(dir, ec)) {
    std::filesystem::create_directories(dir.parent_path(), ec);
    if (::mkdir(dir.c_str(), 0750) != 0 && errno != EEXIST) {
      throw std::runtime_error("cannot create " + dir.string() + ": " + errno_text());
    }
    ::chmod(dir.c_str(), 0750);  // mkdir's mode is filtered by the umask
    if (group && ::chown(dir.c_str(), static_cast<uid_t>(-1), *group) != 0) {
      warnings_.push_back("cannot give " + dir.string() + " group " + std::to_string(*group) +
                          ": " + errno_text());
    }
  }

  // A socket file left by a daemon that died is removed; one somebody answers on is not ours.
  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode)) throw std::runtime_error(path + " exists and is not a socket");
    const int probe = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    const bool answered =
        ::connect(probe, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0;
    ::close(probe);
    if (answered) throw std::runtime_error("another boomdampd is serving on " + path);
    ::unlink(path.c_str());
  }
  unix_fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (unix_fd_ < 0) throw std::runtime_error("socket: " + errno_text());
  if (::bind(unix_fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    throw std::runtime_error("cannot bind " + path + ": " + errno_text());
  }
  ::chmod(path.c_str(), 0660);
  if (group && ::chown(path.c_str(), static_cast<uid_t>(-1), *group) != 0) {
    warnings_.push_back("cannot give " + path + " group " + std::to_string(*group) + ": " +
                        errno_text());
  }
  if (::listen(unix_fd_, 16) != 0) throw std::runtime_error("listen " + path + ": " + errno_text());

  if (!config_.ipc.tcp_listen.empty()) {
    const std::string& hp = config_.ipc.tcp_listen;
    const auto colon = hp.rfind(':');
    std::string host = hp.substr(0, colon);
    if (host.size() > 2 && host.front() == '[') host = host.substr(1, host.size() - 2);
    const int port = std::stoi(hp.substr(colon + 1));
    sockaddr_storage ss{};
    socklen_t len = 0;
    int family = AF_INET;
    if (auto* a4 = reinterpret_cast<sockaddr_in*>(&ss);
        ::inet_pton(AF_INET, host.c_str(), &a4->sin_addr) == 1) {
      a4->sin_family = AF_INET;
      a4->sin_port = htons(static_cast<std::uint16_t>(port));
      len = sizeof(sockaddr_in);
    } else {
      auto* a6 = reinterpret_cast<sockaddr_in6*>(&ss);
      if (::inet_pton(AF_INET6, host.c_str(), &a6->sin6_addr) != 1) {
        throw std::runtime_error("ipc.tcp_listen: bad address '" + host + "'");
      }
      a6->sin6_family = AF_INET6;
      a6->sin6_port = htons(static_cast<std::uint16_t>(port));
      len = sizeof(sockaddr_in6);
      family = AF_INET6;
    }
    tcp_fd_ = ::socket(family, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    const int one = 1;
    ::setsockopt(tcp_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (::bind(tcp_fd_, reinterpret_cast<const sockaddr*>(&ss), len) != 0) {
      throw std::runtime_error("cannot listen on tcp " + hp + ": " + errno_text());
    }
    if (::listen(tcp_fd_, 16) != 0)
      throw std::runtime_error("listen tcp " + hp + ": " + errno_text());
  }
}

void IpcServer::start() {
  if (thread_.joinable() || unix_fd_ < 0) return;
  thread_ = std::thread([this] {
    pthread_setname_np(pthread_self(), "boomdamp-ipc");
    run();
  });
}

void IpcServer::stop() {
  if (thread_.joinable()) {
    stop_.store(true);
    notify();
    thread_.join();
  }
  impl_->clients.clear();  // closes their sockets
  if (unix_fd_ >= 0) {
    ::close(unix_fd_);
    ::unlink(config_.ipc.socket_path.c_str());
    unix_fd_ = -1;
  }
  if (tcp_fd_ >= 0) ::close(tcp_fd_);
  tcp_fd_ = -1;
  store_.set_commit_notify_fd(-1);
  if (wake_fd_ >= 0) ::close(wake_fd_);
  wake_fd_ = -1;
}

// ------------------------------------------------------------------------------------------------
// The IPC thread: the poll loop, and carrying out what the parts decide (command.hpp decides a
// command, pending.hpp when its reply may go, connection.hpp moves the bytes, telemetry_json.hpp
// writes the telemetry).

void IpcServer::run() {
  Impl& im = *impl_;
  // What the loop starts from (restored from the store) is not news.
  im.adaptation_logged = valve_adaptation_of(loop_.status());
  im.adaptation_logged_ns = mono_ns();
  using Client = Impl::Client;
  using Action = CommandDecision::Action;
  loop::Requests& req = loop_.requests();
  const loop::LoopStatus& status = loop_.status();
  const double telemetry_rate_hz = config_.telemetry.rate_hz;
  const std::size_t queue_limit = config_.ipc.client_queue_bytes;
  const std::uint64_t stuck_ns =
      static_cast<std::uint64_t>(config_.ipc.client_stuck_timeout_ms) * kNsPerMs;
  const auto tcp_role = ipc::role_from_name(config_.ipc.tcp_role).value_or(ipc::Role::kOperator);

  auto t_s_of = [&](std::uint64_t t_ns) {
    return (static_cast<double>(t_ns) - static_cast<double>(t0_ns_)) * 1e-9;
  };

  // ---- sending ----
  auto close_with_error = [&](Client& c, std::string_view code, const std::string& text) {
    c.conn.send(ipc::make_error(code, text));
    c.conn.close_after_flush(mono_ns());
  };
  auto broadcast = [&](const json& body) {
    json m = body;
    m["v"] = ipc::kProtocolVersion;
    m["type"] = ipc::msg::kEvent;
    for (auto& [id, c] : im.clients) {
      if (c->subscribed && !c->conn.closing() && c->conn.has_room(512)) c->conn.send(m);
    }
  };

  // ---- audit ----
  auto who_of = [&](const Client& c) {
    store::Who w;
    w.present = true;
    w.uid = c.cred.uid;
    w.gid = c.cred.gid;
    w.pid = c.cred.pid;
    w.role = c.role;
    store::copy_text(w.client, c.name);
    return w;
  };
  // Queues an event for the store and shows it to subscribers. Returns its sequence number, or 0
  // when it could not be queued (store disabled or ring full).
  auto audit = [&](store::EventRow e) -> std::uint64_t {
    if (e.t_ns == 0) e.t_ns = mono_ns();
    broadcast(store::event_json(e, t0_ns_));
    const auto seq = store_.push_ipc_event(e);
    return seq.value_or(0);
  };
  auto audit_event = [&](const char* kind, const store::Who& who, std::string_view name,
                         std::string_view reason, std::string_view detail) {
    store::EventRow e;
    copy_text(e.kind, kind);
    copy_text(e.name, name);
    copy_text(e.reason, reason);
    copy_text(e.detail, detail);
    e.who = who;
    return audit(e);
  };
  // A refusal: audited, and sent once the store has it.
  auto refuse = [&](Client& c, std::int64_t id, std::string_view cmd, std::string_view code,
                    const std::string& text) {
    ++im.stats.commands_refused;
    const store::Who who = who_of(c);
    AuditSeq seq;
    seq.add(audit_event("command_refused", who, cmd, text, code));
    im.pending.add_reply(c.id, id, std::string(cmd), who, ipc::make_refusal(id, code, text), seq,
                         mono_ns());
    store_.flush_soon();
  };

  auto status_json = [&](const Client& c) {
    // Fresh: the cached copy only follows the store's ok/failing transitions.
    const store::StoreHealth sh = store_.health();
    json params = json::object();
    for (const control::ParamSpec& s : control::kParamSpecs)
      params[param_name(s)] = im.params.*(s.field);
    json j = loop_status_json(status);
    j.update(json{
        {"version", version_},
        {"faults", fault_names(im.faults)},
        {"fault_details", fault_details(im.faults)},
        {"uptime_s", t_s_of(mono_ns())},
        {"role", ipc::role_name(c.role)},
        {"params", params},
        {"jog_rate_m_s", im.jog_rate},
        {"clients", im.clients.size()},
        {"telemetry_rate_hz", telemetry_rate_hz},
        {"store", store_health_json(sh, store_.session_id())},
        {"ipc", ipc_stats_json(im.stats)},
        {"valve_adaptation", valve_adaptation_json(status, im.params)},
    });
    // The pump, the pose and the schedule (issue 18) as the last telemetry sample has them.
    j.update(machine_json(im.last_sample, im.params));
    j["schedule"]["table"] = schedule_table_json(im.params.schedule, config_.schedule_names);
    return j;
  };

  // ---- parameters ----
  // Writes im.params to the RT thread when it has taken the previous set; else later.
  auto write_params = [&] {
    if (req.params_pending.load(std::memory_order_acquire)) {
      im.params_dirty = true;
      return;
    }
    req.params = im.params;
    req.params_pending.store(true, std::memory_order_release);
    ++im.params_written_gen;
    im.params_dirty = false;
  };

  // ---- sessions from the store ----
  auto start_session_stream = [&](Client& c, const CommandDecision& d) {
    const auto info = im.reader->session(d.session_id);
    if (!info) {
      refuse(c, d.id, d.cmd, ipc::code::kInvalid, "no session " + std::to_string(d.session_id));
      return;
    }
    const auto counts = im.reader->counts(d.session_id);
    const std::int64_t stride =
        d.session_telemetry
            ? std::max<std::int64_t>(
                  1, (counts.telemetry + d.session_max_rows - 1) / d.session_max_rows)
            : 0;
    auto stream = std::make_unique<Impl::SessionStream>();
    stream->request_id = d.id;
    stream->cursors.push_back(im.reader->events(d.session_id));
    stream->cursors.push_back(im.reader->kpis(d.session_id));
    if (d.session_telemetry) stream->cursors.push_back(im.reader->telemetry(d.session_id, stride));
    c.stream = std::move(stream);
    c.conn.send(ipc::make_reply(
        d.id,
        {{"session", *info},
         {"counts",
          {{"events", counts.events}, {"telemetry", counts.telemetry}, {"kpis", counts.kpis}}},
         {"telemetry_stride", stride}}));
  };

  // ---- commands: decided by decide_command(), carried out here ----
  auto handle_command = [&](Client& c, const json& m) {
    CommandContext ctx;
    ctx.role = c.role;
    ctx.params = im.params;
    ctx.state = static_cast<safety::State>(status.state.load(std::memory_order_relaxed));
    ctx.jog_rate_m_s = im.jog_rate;
    ctx.telemetry_rate_hz = telemetry_rate_hz;
    ctx.store_enabled = store_.enabled();
    ctx.streaming = c.stream != nullptr;
    ctx.commission_running = im.commissioning.running != commission::TestKind::kNone;
    if (im.commissioning.suggestion && im.commissioning.suggestion->ok) {
      ctx.commission_suggestion = std::pair{im.commissioning.suggestion->c_N_per_m,
                                            im.commissioning.suggestion->d_Ns_per_m};
    }
    if (im.commissioning.valve && im.commissioning.valve->ok) {
      ctx.commission_valve_hysteresis =
          commission::proposed_valve_hysteresis(*im.commissioning.valve);
    }
    CommandDecision d = decide_command(m, ctx);
    if (d.counted) ++im.stats.commands;
    const store::Who who = who_of(c);
    auto audit_rows = [&] {
      AuditSeq seq;
      for (store::EventRow& e : d.audit) {
        e.who = who;
        seq.add(audit(e));
      }
      return seq;
    };
    auto heartbeat = [&] {
      req.heartbeat_ns.store(mono_ns(), std::memory_order_relaxed);
      req.heartbeat_seen.store(true, std::memory_order_release);
    };
    switch (d.action) {
      case Action::kProtocolError:
        ++im.stats.protocol_errors;
        c.conn.send(ipc::make_error(d.code, d.text));
        return;
      case Action::kRefuse:
        refuse(c, d.id, d.cmd, d.code, d.text);
        return;
      case Action::kLoopRequest: {
        const AuditSeq seq = audit_rows();
        // The loop answers this very request (by id) from the cycle that took it.
        loop::LoopRequest lr;
        lr.id = im.next_loop_request++;
        lr.request = d.request;
        if (!loop_.request_queue().push(lr)) {
          refuse(c, d.id, d.cmd, ipc::code::kRefused,
                 "the control loop is not taking requests (its queue is full)");
          return;
        }
        im.pending.add_loop_request(c.id, d.id, d.cmd, who, d.request, lr.id, seq, mono_ns());
        return;
      }
      case Action::kParams: {
        const AuditSeq seq = audit_rows();
        im.params = d.params;
        write_params();
        if (d.commission_apply) {
          auto row = std::make_unique<store::CommissioningRow>(
              apply_row(im.commissioning, who, d.params.c_N_per_m, d.params.d_Ns_per_m,
                        d.params.valve_hysteresis));
          row->t_ns = mono_ns();
          store_.push_commissioning(std::move(row));
        }
        im.pending.add_params(c.id, d.id, d.cmd, who, std::move(d.reply),
                              im.params_written_gen + (im.params_dirty ? 1 : 0), seq, mono_ns());
        return;
      }
      case Action::kReply:
        if (d.heartbeat) heartbeat();
        if (d.jog_rate_m_s) {
          // After its heartbeat (release): the loop reads the rate first (daemon_loop.cpp).
          req.jog_rate_m_s.store(*d.jog_rate_m_s, std::memory_order_release);
          im.jog_rate = *d.jog_rate_m_s;
          im.jog_owner = *d.jog_rate_m_s != 0 ? c.id : 0;
        }
        if (d.subscribe_hz) {
          c.subscribed = true;
          c.rate_hz = *d.subscribe_hz;
          c.next_tel_t_s = 0;
        }
        if (d.unsubscribe) c.subscribed = false;
        audit_rows();  // a jog's start or stop: not waited for
        c.conn.send(d.reply);
        return;
      case Action::kStatus:
        c.conn.send(ipc::make_reply(d.id, {{"status", status_json(c)}}));
        return;
      case Action::kCommission:
        switch (d.commission_op) {
          case CommandDecision::CommissionOp::kStart: {
            // The plan is written whole before the flag, and only while the loop has none
            // pending (it reads the plan in the cycle that sees the flag).
            if (req.test_pending.load(std::memory_order_acquire)) {
              refuse(c, d.id, d.cmd, ipc::code::kRefused, "a test start is still pending");
              return;
            }
            const loop::TelemetrySample& s = im.last_sample;
            control::Measurements now;
            now.rod_force_N = s.rod_force_N;
            now.piston_position_m = s.piston_position_m;
            now.supply_pressure_Pa = s.supply_pressure_Pa;
            now.pressure_A_Pa = s.pressure_A_Pa;
            now.pressure_B_Pa = s.pressure_B_Pa;
            const commission::ValveFit* measured =
                im.commissioning.valve && im.commissioning.valve->ok ? &*im.commissioning.valve
                                                                     : nullptr;
            const commission::TestPlan plan =
                commission::make_plan(d.commission_kind, im.params, now, measured);
            req.test_plan = plan;
            req.test_hold_ns.store(mono_ns(), std::memory_order_release);
            im.commissioning.running = d.commission_kind;
            im.commissioning.expect_starts =
                static_cast<std::uint32_t>(
                    status.test_starts_state.load(std::memory_order_acquire) >> 8) +
                1;
            im.commissioning.who = who;
            req.test_pending.store(true, std::memory_order_release);
            audit_rows();
            c.conn.send(ipc::make_reply(
                d.id, {{"started", commission::kind_name(d.commission_kind)},
                       {"piston_travel_max_m", plan.piston_travel_max_m},
                       {"piston_speed_max_m_s", plan.piston_speed_max_m_s},
                       {"hold_timeout_s", static_cast<double>(loop::kTestHoldTimeoutNs) * 1e-9}}));
            return;
          }
          case CommandDecision::CommissionOp::kHold:
            req.test_hold_ns.store(mono_ns(), std::memory_order_release);
            c.conn.send(ipc::make_reply(d.id));
            return;
          case CommandDecision::CommissionOp::kStop:
            req.test_stop.store(true, std::memory_order_release);
            audit_rows();
            c.conn.send(ipc::make_reply(d.id));
            return;
          case CommandDecision::CommissionOp::kDiscard: {
            auto row =
                std::make_unique<store::CommissioningRow>(discard_row(im.commissioning, who));
            row->t_ns = mono_ns();
            store_.push_commissioning(std::move(row));
            im.commissioning.valve.reset();
            im.commissioning.boom.reset();
            im.commissioning.suggestion.reset();
            im.commissioning.boom_pose.reset();
            im.commissioning.last = "discarded";
            audit_rows();
            c.conn.send(ipc::make_reply(d.id, {{"discarded", true}}));
            return;
          }
          case CommandDecision::CommissionOp::kShow:
            c.conn.send(
                ipc::make_reply(d.id, {{"commission", commission_json(im.commissioning, status)}}));
            return;
        }
        return;
      case Action::kSessions:
      case Action::kSession:
        try {
          if (!im.reader) im.reader = std::make_unique<store::SessionReader>(store_.path());
          if (d.action == Action::kSessions) {
            c.conn.send(
                ipc::make_reply(d.id, {{"sessions", im.reader->sessions(d.sessions_limit)}}));
          } else {
            start_session_stream(c, d);
          }
        } catch (const store::StoreError& e) {
          im.reader.reset();
          refuse(c, d.id, d.cmd, ipc::code::kRefused,
                 std::string("session store unavailable: ") + e.what());
        }
        return;
    }
  };

  auto handle_hello = [&](Client& c, const json& m) {
    const auto cl = m.find("client");
    c.name = (cl != m.end() && cl->is_string()) ? cl->get<std::string>() : "?";
    if (c.tcp) {
      const auto tok = m.find("token");
      const std::string presented =
          (tok != m.end() && tok->is_string()) ? tok->get<std::string>() : "";
      if (!token_matches(presented, config_.ipc.tcp_token)) {
        ++im.stats.clients_refused;
        audit_event("client_refused", who_of(c), "hello",
                    presented.empty() ? "no token" : "wrong token", c.peer);
        close_with_error(
            c, ipc::error_code::kUnauthorized,
            presented.empty() ? "a TCP client must send \"token\" in its hello" : "wrong token");
        return;
      }
      c.role = tcp_role;
    } else {
      c.role = map_role(c.cred, roles_);
    }
    if (c.role == ipc::Role::kNone) {
      ++im.stats.clients_refused;
      const std::string why = c.peer +
                              " has no role on this daemon (not in ipc.operator_groups, "
                              "technician_groups, operator_uids or technician_uids)";
      audit_event("client_refused", who_of(c), "hello", why, "");
      close_with_error(c, ipc::error_code::kUnauthorized, why);
      return;
    }
    c.welcomed = true;
    ++im.stats.clients_accepted;
    json table = json::array();
    for (const control::ParamSpec& s : control::kParamSpecs) {
      table.push_back(
          {{"name", param_name(s)},
           {"value", im.params.*(s.field)},
           {"default", s.default_value},
           {"min", s.min},
           {"max", s.max},
           {"unit", s.unit},
           {"access", s.access == control::Access::kTechnician ? "technician" : "operator"},
           {"description", s.description}});
    }
    const std::int64_t session = store_.session_id();
    c.conn.send(json{
        {"v", ipc::kProtocolVersion},
        {"type", ipc::msg::kWelcome},
        {"role", ipc::role_name(c.role)},
        {"daemon_version", version_},
        {"protocol", ipc::kProtocolVersion},
        {"session_id", session > 0 ? json(session) : json(nullptr)},
        {"telemetry_rate_hz", telemetry_rate_hz},
        {"client_id", c.id},
        {"params", table},
        {"schedule", schedule_table_json(config_.controller.schedule, config_.schedule_names)}});
    audit_event("client_connected", who_of(c), "", "", c.peer);
  };

  auto handle_frame = [&](Client& c, ipc::FrameDecoder::Result& r) {
    using S = ipc::FrameDecoder::Status;
    if (r.status == S::kBadLength) {
      ++im.stats.protocol_errors;
      close_with_error(c, ipc::error_code::kProtocol, r.error);
      return;
    }
    if (r.status == S::kBadFrame) {
      ++im.stats.protocol_errors;
      // Another protocol version: say which one we speak, and part (nothing else can follow).
      const auto v = r.message.is_object() ? r.message.find("v") : r.message.end();
      if (r.message.is_object() && v != r.message.end() && v->is_number_integer() &&
          v->get<std::int64_t>() != ipc::kProtocolVersion) {
        close_with_error(c, ipc::error_code::kVersion, r.error);
      } else {
        c.conn.send(ipc::make_error(ipc::error_code::kProtocol, r.error));
      }
      return;
    }
    const json& m = r.message;
    const std::string type = m["type"].get<std::string>();
    if (!c.welcomed) {
      if (type == ipc::msg::kHello) {
        handle_hello(c, m);
      } else {
        ++im.stats.protocol_errors;
        close_with_error(c, ipc::error_code::kProtocol, "send a hello first (got '" + type + "')");
      }
      return;
    }
    if (type == ipc::msg::kCommand) {
      handle_command(c, m);
    } else if (type == ipc::msg::kHello) {
      ++im.stats.protocol_errors;
      c.conn.send(ipc::make_error(ipc::error_code::kProtocol, "hello was already received"));
    } else {
      ++im.stats.protocol_errors;
      c.conn.send(
          ipc::make_error(ipc::error_code::kProtocol, "unknown message type '" + type + "'"));
    }
  };

  auto accept_on = [&](int lfd, bool tcp) {
    for (;;) {
      sockaddr_storage ss{};
      socklen_t len = sizeof ss;
      const int fd =
          ::accept4(lfd, reinterpret_cast<sockaddr*>(&ss), &len, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (fd < 0) return;
      auto c = std::make_unique<Client>(fd, queue_limit);
      c->id = im.next_client_id++;
      c->tcp = tcp;
      c->connected_ns = mono_ns();
      if (!tcp) {
        ucred cr{};
        socklen_t cl = sizeof cr;
        if (::getsockopt(fd, SOL_SOCKET, SO_PEERCRED, &cr, &cl) == 0) {
          c->cred.uid = cr.uid;
          c->cred.gid = cr.gid;
          c->cred.pid = cr.pid;
        }
        // Supplementary groups of the peer at connect time (Linux >= 4.13).
        std::vector<gid_t> groups(64);
        socklen_t gl = static_cast<socklen_t>(groups.size() * sizeof(gid_t));
        if (::getsockopt(fd, SOL_SOCKET, SO_PEERGROUPS, groups.data(), &gl) != 0 &&
            errno == ERANGE) {
          groups.resize(gl / sizeof(gid_t));
          ::getsockopt(fd, SOL_SOCKET, SO_PEERGROUPS, groups.data(), &gl);
        }
        groups.resize(gl / sizeof(gid_t));
        for (const gid_t g : groups) c->cred.groups.push_back(g);
        c->peer = "uid " + std::to_string(c->cred.uid) + " gid " + std::to_string(c->cred.gid) +
                  " pid " + std::to_string(c->cred.pid);
      } else {
        char host[INET6_ADDRSTRLEN] = "?";
        int port = 0;
        if (ss.ss_family == AF_INET) {
          const auto* a = reinterpret_cast<const sockaddr_in*>(&ss);
          ::inet_ntop(AF_INET, &a->sin_addr, host, sizeof host);
          port = ntohs(a->sin_port);
        } else if (ss.ss_family == AF_INET6) {
          const auto* a = reinterpret_cast<const sockaddr_in6*>(&ss);
          ::inet_ntop(AF_INET6, &a->sin6_addr, host, sizeof host);
          port = ntohs(a->sin6_port);
        }
        c->peer = std::string(host) + ":" + std::to_string(port);
        const int one = 1;
        ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
      }
      Client& ref = *c;
      im.clients.emplace(c->id, std::move(c));
      if (static_cast<int>(im.clients.size()) > config_.ipc.max_clients) {
        ++im.stats.clients_refused;
        audit_event("client_refused", who_of(ref), "", "too many clients", ref.peer);
        close_with_error(
            ref, ipc::error_code::kBusy,
            "boomdampd serves at most " + std::to_string(config_.ipc.max_clients) + " clients");
      }
    }
  };

  auto readable = [&](const Client& c) {
    return !c.conn.closing() && !c.conn.dead() && im.pending.waiting(c.id) < kMaxPendingPerClient;
  };
  // Frames already received, as far as the client's backlog of unanswered commands allows.
  auto decode_buffered = [&](Client& c) {
    while (readable(c)) {
      auto r = c.conn.next_frame();
      if (r.status == ipc::FrameDecoder::Status::kNeedMore) break;
      handle_frame(c, r);
    }
  };
  auto read_client = [&](Client& c) {
    std::size_t budget = kReadBudget;
    while (budget > 0 && readable(c)) {
      std::size_t got = 0;
      if (c.conn.read_some(kReadChunk, &got) != ClientConnection::ReadResult::kData) return;
      budget -= std::min(budget, got);
      decode_buffered(c);
    }
  };

  auto drop_client = [&](std::uint64_t id) {
    const auto it = im.clients.find(id);
    if (it == im.clients.end()) return;
    if (im.jog_owner == id) {
      // The jogging panel is gone: the spring base must not keep moving on its last command.
      req.jog_rate_m_s.store(0.0, std::memory_order_relaxed);
      req.jog_stop.store(true, std::memory_order_release);
      im.jog_rate = 0;
      im.jog_owner = 0;
      audit_event("command", who_of(*it->second), "jog", "client disconnected", "stop");
    }
    if (it->second->welcomed)
      audit_event("client_disconnected", who_of(*it->second), "", "", it->second->peer);
    im.clients.erase(it);  // closes the socket
  };

  // ---- telemetry fan-out ----
  auto send_telemetry = [&](const HubItem& h) {
    const loop::TelemetrySample& s = h.sample;
    const double t_s = t_s_of(s.t_ns);
    const std::uint64_t now = mono_ns();
    json base;  // built on first use: nobody subscribed, nothing to build
    for (auto& [id, cp] : im.clients) {
      Client& c = *cp;
      if (!c.subscribed || c.conn.closing() || c.conn.dead()) continue;
      const double period = 1.0 / c.rate_hz;
      if (t_s + 0.5 / telemetry_rate_hz < c.next_tel_t_s) continue;
      c.next_tel_t_s = std::max(c.next_tel_t_s + period, t_s + 0.5 * period);
      if (!c.conn.admit(2048, now)) {
        ++im.stats.telemetry_skipped;
        continue;
      }
      if (base.is_null()) {
        TelemetryContext tc;
        tc.t0_ns = t0_ns_;
        tc.now_ns = now;
        tc.wake_p50_ns = h.wake_p50_ns;
        tc.wake_p99_ns = h.wake_p99_ns;
        tc.cycles = status.cycles.load(std::memory_order_relaxed);
        tc.overruns = status.overruns.load(std::memory_order_relaxed);
        tc.sensors_ready = status.sensors_ready.load(std::memory_order_relaxed);
        tc.params = &im.params;
        tc.store_ok = im.store_health.ok;
        tc.store_error = im.store_health.error;
        const control::ValveAdaptation va = valve_adaptation_of(status);
        tc.valve_null_shift = va.null_shift();
        tc.valve_dead_band_shift = va.dead_band_shift();
        tc.valve_excited_s = va.excited_positive_s + va.excited_negative_s;
        const json commissioning = commission_summary_json(im.commissioning, status);
        tc.commissioning = &commissioning;
        base = telemetry_json(s, h.kpi, tc);
      }
      base["skipped"] = c.conn.skipped();
      c.conn.send(base);
      ++im.stats.telemetry_sent;
    }
  };

  // ---- pending replies ----
  // The loop's answer to one damping/ack request, after the events of the cycle that took it.
  auto on_outcome = [&](const HubItem& h) {
    const PendingReplies::Answer a = im.pending.on_outcome(h.outcome, h.store_events, mono_ns());
    if (a.entry == nullptr) return;
    if (a.refused) {
      ++im.stats.commands_refused;
      a.entry->audit.add(
          audit_event("command_refused", a.entry->who, a.entry->cmd, a.text, ipc::code::kRefused));
    }
    store_.flush_soon();
  };
  auto process_pending = [&] {
    if (im.params_dirty) write_params();
    const std::uint64_t now = mono_ns();
    if (!req.params_pending.load(std::memory_order_acquire) &&
        im.pending.on_params_taken(im.params_written_gen, now)) {
      store_.flush_soon();
    }
    StoreProgress progress;
    progress.ok = store_.enabled() && store_.ok();
    progress.ipc_committed = store_.committed_ipc_events();
    progress.hub_committed = store_.committed_hub_events();
    for (PendingReplies::Ready& r : im.pending.take_ready(progress, now)) {
      if (const auto c = im.clients.find(r.client); c != im.clients.end())
        c->second->conn.send(r.reply);
    }
  };

  auto stream_sessions = [&](Client& c) {
    Impl::SessionStream& s = *c.stream;
    try {
      for (int chunks = 0;
           chunks < 4 && c.conn.queued_bytes() < queue_limit / 2 && s.index < s.cursors.size();
           ++chunks) {
        auto& cur = *s.cursors[s.index];
        json rows = cur.next_rows(kChunkBytes);
        if (!rows.empty()) {
          c.conn.send(json{{"v", ipc::kProtocolVersion},
                           {"type", ipc::msg::kSessionData},
                           {"id", s.request_id},
                           {"table", cur.table()},
                           {"columns", cur.columns()},
                           {"rows", std::move(rows)}});
        }
        if (cur.done()) {
          s.rows_sent[cur.table()] = cur.rows();
          ++s.index;
        }
      }
    } catch (const store::StoreError& e) {
      c.conn.send(ipc::make_error(ipc::error_code::kProtocol,
                                  std::string("session read failed: ") + e.what()));
      s.index = s.cursors.size();
    }
    if (s.index >= s.cursors.size()) {
      c.conn.send(json{{"v", ipc::kProtocolVersion},
                       {"type", ipc::msg::kSessionEnd},
                       {"id", s.request_id},
                       {"rows", s.rows_sent}});
      c.stream.reset();
    }
  };

  // The valve adaptation's estimate, when it has moved: an event for the technician, and the
  // store's copy the daemon starts from next time (main.cpp). At most every
  // kAdaptationLogInterval_ns while running; at the stop whatever moved since the last one, so
  // that the next start has the newest.
  auto log_adaptation = [&](bool at_stop) {
    if (!(im.params.valve_adapt_time_constant_s > 0)) return;
    const control::ValveAdaptation a = valve_adaptation_of(status);
    const std::uint64_t t = mono_ns();
    if (!adaptation_worth_logging(
            im.adaptation_logged, a,
            at_stop ? kAdaptationLogInterval_ns : t - im.adaptation_logged_ns)) {
      return;
    }
    store::EventRow e;
    e.t_ns = t;
    copy_text(e.kind, "valve_adapted");
    copy_text(e.name, "valve_adaptation");
    e.has_values = true;
    e.old_value = im.adaptation_logged.null_shift();
    e.new_value = a.null_shift();
    copy_text(e.detail, control::format_valve_adaptation(
                            a, control::valve_curve_hash(im.params.valve_curve)));
    audit(e);
    im.adaptation_logged = a;
    im.adaptation_logged_ns = t;
  };

  // ---- the loop ----
  std::vector<pollfd> fds;
  std::vector<std::uint64_t> fd_client;
  while (!stop_.load()) {
    fds.clear();
    fd_client.clear();
    fds.push_back({wake_fd_, POLLIN, 0});
    fds.push_back({unix_fd_, POLLIN, 0});
    if (tcp_fd_ >= 0) fds.push_back({tcp_fd_, POLLIN, 0});
    const std::size_t first_client = fds.size();
    for (auto& [id, c] : im.clients) {
      // Not read while its backlog is full (decode_buffered below resumes it).
      const bool backlog_full = im.pending.waiting(id) >= kMaxPendingPerClient;
      short ev = (c->conn.closing() || backlog_full) ? 0 : POLLIN;
      if (c->conn.wants_write()) ev |= POLLOUT;
      fds.push_back({c->conn.fd(), ev, 0});
      fd_client.push_back(id);
    }
    // Pending replies and streams are checked at least every 5 ms; everything else wakes us.
    const int timeout_ms = (im.pending.empty() && !im.params_dirty) ? 50 : 5;
    const int rc = ::poll(fds.data(), fds.size(), timeout_ms);
    if (rc < 0 && errno != EINTR) break;
    if (fds[0].revents & POLLIN) {
      std::uint64_t v;
      [[maybe_unused]] const ssize_t n = ::read(wake_fd_, &v, sizeof v);
    }
    if (fds[1].revents & POLLIN) accept_on(unix_fd_, false);
    if (tcp_fd_ >= 0 && (fds[2].revents & POLLIN)) accept_on(tcp_fd_, true);
    for (std::size_t i = first_client; i < fds.size(); ++i) {
      const auto it = im.clients.find(fd_client[i - first_client]);
      if (it == im.clients.end()) continue;
      Client& c = *it->second;
      if (fds[i].revents & (POLLERR | POLLNVAL)) c.conn.mark_dead();
      if (fds[i].revents & POLLOUT) c.conn.flush();
      // A peer that hung up with its backlog full cannot take the replies: gone (else POLLHUP,
      // which poll reports whatever is asked, would spin this thread until the backlog clears).
      if ((fds[i].revents & POLLHUP) && im.pending.waiting(c.id) >= kMaxPendingPerClient)
        c.conn.mark_dead();
      if (fds[i].revents & (POLLIN | POLLHUP)) read_client(c);
    }

    // What the hub brought.
    const std::uint64_t gen = store_.health_generation();
    if (gen != im.last_store_gen) {
      const bool was_ok = im.store_health.ok;
      im.last_store_gen = gen;
      im.store_health = store_.health();
      if (was_ok && !im.store_health.ok) {
        store::EventRow e;
        e.t_ns = mono_ns();
        copy_text(e.kind, "store_error");
        copy_text(e.reason, im.store_health.error);
        broadcast(store::event_json(e, t0_ns_));
      } else if (!was_ok && im.store_health.ok) {
        store::EventRow e;
        e.t_ns = mono_ns();
        copy_text(e.kind, "store_recovered");
        broadcast(store::event_json(e, t0_ns_));
      }
    }
    HubItem h;
    int budget = 2000;  // bounded: the hub cannot keep this thread from serving its clients
    while (budget-- > 0 && hub_.pop(h)) {
      switch (h.kind) {
        case HubItem::Kind::kTelemetry:
          im.faults = h.sample.faults;
          im.last_sample = h.sample;
          send_telemetry(h);
          break;
        case HubItem::Kind::kEvent:
          broadcast(store::event_json(h.event, t0_ns_));
          break;
        case HubItem::Kind::kOutcome:
          on_outcome(h);
          break;
      }
    }
    process_pending();

    log_adaptation(false);

    // A commissioning test the loop has ended: its record is complete (test_state is stored
    // with release after it), analysed here, its result kept for `show` and logged.
    if (im.commissioning.running != commission::TestKind::kNone) {
      const std::uint64_t word = status.test_starts_state.load(std::memory_order_acquire);
      const auto st = static_cast<commission::TestState>(word & 0xFF);
      if ((word >> 8) >= im.commissioning.expect_starts &&
          (st == commission::TestState::kDone || st == commission::TestState::kAborted)) {
        const char* kind = commission::kind_name(im.commissioning.running);
        const store::Who who = im.commissioning.who;
        const std::string detail =
            analyse_test(im.commissioning, loop_.test_signal(), im.params, im.last_sample.machine);
        auto row = std::make_unique<store::CommissioningRow>(
            commissioning_row(im.commissioning, loop_.test_signal(), im.params));
        row->t_ns = mono_ns();
        store_.push_commissioning(std::move(row));
        audit_event("commissioning", who, kind,
                    st == commission::TestState::kDone ? "done" : "aborted", detail);
      }
    }

    // Housekeeping: handshakes that never come, clients that stopped reading, closes.
    const std::uint64_t now = mono_ns();
    std::vector<std::uint64_t> gone;
    for (auto& [id, cp] : im.clients) {
      Client& c = *cp;
      if (!c.conn.dead() && c.stream && !c.conn.closing()) stream_sessions(c);
      decode_buffered(c);
      if (!c.welcomed && !c.conn.closing() &&
          now - c.connected_ns > static_cast<std::uint64_t>(ipc::kHelloTimeoutMs) * kNsPerMs) {
        ++im.stats.protocol_errors;
        close_with_error(c, ipc::error_code::kTimeout,
                         "no hello within " + std::to_string(ipc::kHelloTimeoutMs) + " ms");
      }
      const std::uint64_t blocked = c.conn.blocked_since();
      if (!c.conn.dead() && blocked != 0 && now - blocked > stuck_ns) {
        ++im.stats.clients_dropped;
        char why[96];
        std::snprintf(why, sizeof why,
                      "did not read for %.1f s (queue %zu bytes, %llu telemetry skipped)",
                      static_cast<double>(now - blocked) * 1e-9, c.conn.queued_bytes(),
                      static_cast<unsigned long long>(c.conn.skipped()));
        audit_event("client_dropped", who_of(c), "", why, c.peer);
        c.conn.mark_dead();
      }
      if (!c.conn.dead() && c.conn.queued_bytes() > 4 * queue_limit) {
        // Replies it never reads: bounded memory.
        ++im.stats.clients_dropped;
        char why[96];
        std::snprintf(why, sizeof why, "did not read its replies (queue %zu bytes)",
                      c.conn.queued_bytes());
        audit_event("client_dropped", who_of(c), "", why, c.peer);
        c.conn.mark_dead();
      }
      if (c.conn.closing() &&
          (!c.conn.wants_write() || now - c.conn.closing_since() > kCloseFlushNs))
        c.conn.mark_dead();
      if (c.conn.dead()) gone.push_back(id);
    }
    for (const std::uint64_t id : gone) drop_client(id);
    {
      std::lock_guard lock(im.stats_mutex);
      im.stats_copy = im.stats;
    }
  }
  log_adaptation(true);
  // Replies still waiting get what is known: the daemon is stopping.
  for (PendingReplies::Ready& r : im.pending.take_all()) {
    if (const auto c = im.clients.find(r.client); c != im.clients.end())
      c->second->conn.send(r.reply);
  }
  for (auto& [id, c] : im.clients) {
    if (c->welcomed) audit_event("client_disconnected", who_of(*c), "", "daemon stopping", c->peer);
  }
}

void IpcSink::on_event(const loop::LoggedEvent& /*e*/, const store::EventRow& row) {
  HubItem item;
  item.kind = HubItem::Kind::kEvent;
  item.event = row;
  ipc_.push(item);
}

void IpcSink::on_telemetry(const hub::TelemetryItem& t) {
  HubItem item;
  item.kind = HubItem::Kind::kTelemetry;
  item.sample = t.sample;
  item.kpi = t.kpi;
  item.wake_p50_ns = t.wake_p50_ns;
  item.wake_p99_ns = t.wake_p99_ns;
  ipc_.push(item);
}

void IpcSink::on_outcome(const loop::RequestOutcome& outcome) {
  HubItem item;
  item.kind = HubItem::Kind::kOutcome;
  item.outcome = outcome;
  item.store_events = store_.hub_events_pushed();
  ipc_.push(item);
}

}  // namespace boomdamp::server
