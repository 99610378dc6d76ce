#include "boomdamp/server/server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <grp.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <deque>
#include <filesystem>
#include <map>
#include <mutex>
#include <stdexcept>

#include "boomdamp/control/params.hpp"
#include "boomdamp/ipc/protocol.hpp"
#include "boomdamp/safety/fault.hpp"
#include "boomdamp/server/param_check.hpp"
#include "boomdamp/server/status.hpp"
#include "boomdamp/store/reader.hpp"

namespace boomdamp::server {

using nlohmann::json;
using store::copy_text;
namespace safety = boomdamp::safety;
namespace control = boomdamp::control;

namespace {

constexpr std::uint64_t kNsPerS = 1'000'000'000ULL;
constexpr std::uint64_t kNsPerMs = 1'000'000ULL;
constexpr std::uint64_t kPersistTimeoutNs = 2 * kNsPerS;
constexpr std::uint64_t kCloseFlushNs = 1 * kNsPerS;
constexpr std::size_t kChunkBytes =
    std::size_t{48} * 1024;  // session_data rows per frame, well below 64 KiB
constexpr std::size_t kReadBudget =
    std::size_t{256} * 1024;  // per client and poll round: nobody starves others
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

const char* state_text(std::uint8_t s) { return safety::state_name(static_cast<safety::State>(s)); }
const char* sensor_lost_text(std::uint8_t g) {
  return safety::sensor_group_name(static_cast<safety::SensorGroup>(g));
}

json finite_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json fault_names(const std::array<std::uint64_t, 4>& words) {
  json out = json::array();
  for (const safety::FaultInfo& f : safety::kFaultTable) {
    const auto c = safety::fault_code(f.fault);
    if ((words[c / 64] >> (c % 64)) & 1U) out.push_back(f.name);
  }
  return out;
}

// The active conditions as the cab display shows them: most important first (those that latch the
// valve to neutral and block re-engaging, then the transients that pause damping, then those that
// stop motion, then warnings; by code
// within a class), each with its class and the operator's sentence. The first fault the
// supervisor latched may be long cleared while another is active: this says which block now.
json fault_details(const std::array<std::uint64_t, 4>& words) {
  json out = json::array();
  const auto class_name = [](safety::FaultClass c) {
    switch (c) {
      case safety::FaultClass::kLatching:
        return "latching";
      case safety::FaultClass::kTransient:
        return "transient";
      case safety::FaultClass::kMotionStop:
        return "motion_stop";
      case safety::FaultClass::kWarning:
        return "warning";
    }
    return "latching";
  };
  for (const safety::FaultClass c :
       {safety::FaultClass::kLatching, safety::FaultClass::kTransient,
        safety::FaultClass::kMotionStop, safety::FaultClass::kWarning}) {
    for (const safety::FaultInfo& f : safety::kFaultTable) {
      const auto code = safety::fault_code(f.fault);
      if (f.fault_class != c || ((words[code / 64] >> (code % 64)) & 1U) == 0) continue;
      out.push_back({{"name", f.name}, {"class", class_name(c)}, {"action", f.action}});
    }
  }
  return out;
}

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

  struct Client {
    int fd = -1;
    std::uint64_t id = 0;
    bool tcp = false;
    std::string peer;  // "uid 1000 gid 1000 pid 42" or "127.0.0.1:5555"
    PeerCredentials cred;
    ipc::Role role = ipc::Role::kNone;
    bool welcomed = false;
    std::string name = "?";
    ipc::FrameDecoder decoder;
    std::deque<std::string> out;
    std::size_t out_bytes = 0, out_offset = 0;
    bool closing = false;  // close once the queue is flushed (or after kCloseFlushNs)
    std::uint64_t closing_since = 0;
    bool dead = false;
    std::uint64_t connected_ns = 0;
    bool subscribed = false;
    double rate_hz = ipc::kDefaultSubscribeRateHz;
    double next_tel_t_s = 0;
    std::uint64_t skipped = 0;
    std::uint64_t blocked_since = 0;  // queue full since (0: not full)
    std::size_t pending = 0;          // its entries in Impl::pending
    std::unique_ptr<SessionStream> stream;
  };

  enum class Want : std::uint8_t { kDampingOn, kDampingOff, kAck, kParams, kNothing };

  // The implicit move of std::string and json is noexcept:
  // NOLINTNEXTLINE(bugprone-exception-escape)
  struct Pending {
    std::uint64_t client = 0;
    std::int64_t id = 0;
    std::string cmd;
    Want want = Want::kNothing;
    bool loop_done = false;          // the control loop has taken the request
    std::uint64_t loop_request = 0;  // damping/ack: the id the loop answers (0: none)
    std::uint64_t params_gen = 0;
    json reply;  // the reply once loop_done
    std::uint64_t ipc_seq = 0, hub_seq = 0;
    bool seq_failed = false;  // a record could not be queued: cannot claim "persisted"
    std::uint64_t deadline = 0;
    store::Who who;
  };

  std::map<std::uint64_t, std::unique_ptr<Client>> clients;
  std::uint64_t next_client_id = 1;
  std::uint64_t next_loop_request = 1;
  std::deque<Pending> pending;
  control::ControllerParams params{};  // the set the daemon runs with (as last written)
  std::uint64_t params_written_gen = 0, params_consumed_gen = 0;
  bool params_dirty = false;  // a change waits for the RT thread to take the previous one
  std::uint64_t jog_owner = 0;
  double jog_rate = 0;
  std::array<std::uint64_t, 4> faults{};
  std::uint64_t wake_p50_ns = 0, wake_p99_ns = 0;
  std::uint64_t last_store_gen = ~0ULL;
  store::StoreHealth store_health;
  std::unique_ptr<store::SessionReader> reader;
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
  thread_ = std::thread([this] { run(); });
}

void IpcServer::stop() {
  if (thread_.joinable()) {
    stop_.store(true);
    notify();
    thread_.join();
  }
  for (auto& [id, c] : impl_->clients) ::close(c->fd);
  impl_->clients.clear();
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
// The IPC thread. Written as one function with local helpers: the whole protocol on one page.

void IpcServer::run() {
  Impl& im = *impl_;
  using Client = Impl::Client;
  using Pending = Impl::Pending;
  using Want = Impl::Want;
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
  auto flush = [&](Client& c) {
    while (!c.out.empty() && !c.dead) {
      const std::string& f = c.out.front();
      const ssize_t n = ::send(c.fd, f.data() + c.out_offset, f.size() - c.out_offset,
                               MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n < 0) {
        if (errno == EINTR) continue;
        if (errno == EAGAIN || errno == EWOULDBLOCK) break;
        c.dead = true;
        break;
      }
      c.out_offset += static_cast<std::size_t>(n);
      c.out_bytes -= static_cast<std::size_t>(n);
      if (c.out_offset == f.size()) {
        c.out.pop_front();
        c.out_offset = 0;
      }
    }
    if (c.blocked_since != 0 && c.out_bytes <= queue_limit / 2) c.blocked_since = 0;
  };
  auto enqueue = [&](Client& c, const json& m) {
    if (c.dead) return;
    std::string frame;
    try {
      frame = ipc::encode_frame(m);
    } catch (const ipc::ProtocolError& e) {
      frame = ipc::encode_frame(ipc::make_error(
          ipc::error_code::kProtocol, std::string("internal: reply too large: ") + e.what()));
    }
    c.out_bytes += frame.size();
    c.out.push_back(std::move(frame));
    flush(c);
  };
  auto close_with_error = [&](Client& c, std::string_view code, const std::string& text) {
    enqueue(c, ipc::make_error(code, text));
    if (!c.closing) {
      c.closing = true;
      c.closing_since = mono_ns();
    }
  };
  auto broadcast = [&](const json& body) {
    json m = body;
    m["v"] = ipc::kProtocolVersion;
    m["type"] = ipc::msg::kEvent;
    for (auto& [id, c] : im.clients) {
      if (c->subscribed && !c->closing && c->out_bytes + 512 <= queue_limit) enqueue(*c, m);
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

  // ---- replies that wait for the store ----
  auto push_pending = [&](Pending p) {
    if (const auto c = im.clients.find(p.client); c != im.clients.end()) ++c->second->pending;
    im.pending.push_back(std::move(p));
  };
  auto wait_for_commit = [&](Pending p, json reply) {
    p.loop_done = true;
    p.reply = std::move(reply);
    p.deadline = mono_ns() + kPersistTimeoutNs;
    push_pending(std::move(p));
    store_.flush_soon();
  };
  auto refuse = [&](Client& c, std::int64_t id, std::string_view cmd, std::string_view code,
                    const std::string& text) {
    ++im.stats.commands_refused;
    Pending p;
    p.client = c.id;
    p.id = id;
    p.cmd = cmd;
    p.who = who_of(c);
    p.ipc_seq = audit_event("command_refused", p.who, cmd, text, code);
    p.seq_failed = p.ipc_seq == 0;
    json r = ipc::make_refusal(id, code, text);
    wait_for_commit(std::move(p), std::move(r));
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
    });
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
  // Applies a validated new set: audit every changed entry, hand it to the loop, reply when taken.
  auto apply_params = [&](Client& c, std::int64_t id, std::string_view cmd,
                          const control::ControllerParams& next, json reply) {
    Pending p;
    p.client = c.id;
    p.id = id;
    p.cmd = cmd;
    p.who = who_of(c);
    for (const control::ParamSpec& s : control::kParamSpecs) {
      const double before = im.params.*(s.field), after = next.*(s.field);
      if (before == after) continue;
      store::EventRow e;
      copy_text(e.kind, "param_changed");
      copy_text(e.name, param_name(s));
      e.has_values = true;
      e.old_value = before;
      e.new_value = after;
      e.who = p.who;
      const std::uint64_t seq = audit(e);
      if (seq == 0) p.seq_failed = true;
      p.ipc_seq = std::max(p.ipc_seq, seq);
    }
    im.params = next;
    write_params();
    p.want = Want::kParams;
    p.params_gen = im.params_written_gen + (im.params_dirty ? 1 : 0);
    p.reply = std::move(reply);
    p.deadline = mono_ns() + kPersistTimeoutNs;
    push_pending(std::move(p));
  };

  // ---- commands ----
  auto handle_command = [&](Client& c, const json& m) {
    const auto idp = m.find("id");
    if (idp == m.end() || !idp->is_number_integer()) {
      ++im.stats.protocol_errors;
      enqueue(c, ipc::make_error(ipc::error_code::kProtocol, "a command needs an integer \"id\""));
      return;
    }
    const std::int64_t id = idp->get<std::int64_t>();
    const auto cp = m.find("cmd");
    if (cp == m.end() || !cp->is_string()) {
      refuse(c, id, "?", ipc::code::kInvalid, "a command needs a string \"cmd\"");
      return;
    }
    const std::string cmd = cp->get<std::string>();
    ++im.stats.commands;
    std::string args_error;
    const json* args = ipc::command_args(m, &args_error);
    if (args == nullptr) {
      refuse(c, id, cmd, ipc::code::kInvalid, cmd + ": " + args_error);
      return;
    }
    const json& a = *args;
    const bool legacy_form = args == &m;  // arguments beside the envelope's fields
    auto number = [&](const char* key) -> std::optional<double> {
      const auto it = a.find(key);
      if (it == a.end() || !it->is_number()) return std::nullopt;
      return it->get<double>();
    };
    auto unknown_arg = [&](std::initializer_list<std::string_view> allowed) -> std::string {
      for (const auto& [k, v] : a.items()) {
        if (legacy_form && ipc::is_envelope_key(k)) continue;
        if (std::find(allowed.begin(), allowed.end(), k) == allowed.end()) return k;
      }
      return "";
    };
    auto heartbeat = [&] {
      req.heartbeat_ns.store(mono_ns(), std::memory_order_relaxed);
      req.heartbeat_seen.store(true, std::memory_order_release);
    };
    if (const std::string bad = [&]() -> std::string {
          if (cmd == ipc::cmd::kDamping) return unknown_arg({"on"});
          if (cmd == ipc::cmd::kSet) return unknown_arg({"c_N_per_m", "d_Ns_per_m"});
          if (cmd == ipc::cmd::kSetParam) return unknown_arg({"name", "value"});
          if (cmd == ipc::cmd::kJog) return unknown_arg({"rate_m_s"});
          if (cmd == ipc::cmd::kSubscribe) return unknown_arg({"rate_hz"});
          if (cmd == ipc::cmd::kSessions) return unknown_arg({"limit"});
          if (cmd == ipc::cmd::kSession) {
            return unknown_arg({"id", "session_id", "telemetry", "max_rows"});
          }
          return unknown_arg({});
        }();
        !bad.empty()) {
      refuse(c, id, cmd, ipc::code::kInvalid, cmd + ": unknown argument '" + bad + "'");
      return;
    }

    if (cmd == ipc::cmd::kDamping || cmd == ipc::cmd::kAck) {
      bool on = false;
      if (cmd == ipc::cmd::kDamping) {
        const auto it = a.find("on");
        if (it == a.end() || !it->is_boolean()) {
          refuse(c, id, cmd, ipc::code::kInvalid, "damping needs \"on\": true or false");
          return;
        }
        on = it->get<bool>();
      }
      Pending p;
      p.client = c.id;
      p.id = id;
      p.cmd = cmd;
      p.who = who_of(c);
      p.want = cmd == ipc::cmd::kAck ? Want::kAck : (on ? Want::kDampingOn : Want::kDampingOff);
      p.ipc_seq =
          audit_event("command", p.who, cmd, "", cmd == ipc::cmd::kAck ? "" : (on ? "on" : "off"));
      p.seq_failed = p.ipc_seq == 0;
      // The loop answers this very request (by id) from the cycle that took it.
      loop::LoopRequest lr;
      lr.id = im.next_loop_request++;
      lr.request = p.want == Want::kAck         ? safety::Request::kAck
                   : p.want == Want::kDampingOn ? safety::Request::kDampingOn
                                                : safety::Request::kDampingOff;
      if (!loop_.request_queue().push(lr)) {
        refuse(c, id, cmd, ipc::code::kRefused,
               "the control loop is not taking requests (its queue is full)");
        return;
      }
      p.loop_request = lr.id;
      p.deadline = mono_ns() + kPersistTimeoutNs;
      push_pending(std::move(p));
      return;
    }

    if (cmd == ipc::cmd::kSet) {
      const auto c_new = number("c_N_per_m"), d_new = number("d_Ns_per_m");
      if ((a.contains("c_N_per_m") && !c_new) || (a.contains("d_Ns_per_m") && !d_new) ||
          (!c_new && !d_new)) {
        refuse(c, id, cmd, ipc::code::kInvalid, "set needs a number c_N_per_m and/or d_Ns_per_m");
        return;
      }
      std::vector<ParamChange> changes;
      if (c_new) changes.push_back({control::find_param(ipc::param::kC), *c_new});
      if (d_new) changes.push_back({control::find_param(ipc::param::kD), *d_new});
      const ParamDecision d = check_param_changes(im.params, c.role, changes);
      if (!d.ok) {
        refuse(c, id, cmd, d.code, d.text);
        return;
      }
      const control::ControllerParams& next = d.next;
      apply_params(
          c, id, cmd, next,
          ipc::make_reply(id, {{"c_N_per_m", next.c_N_per_m}, {"d_Ns_per_m", next.d_Ns_per_m}}));
      return;
    }

    if (cmd == ipc::cmd::kSetParam) {
      const auto np = a.find("name");
      const auto value = number("value");
      if (np == a.end() || !np->is_string() || !value) {
        refuse(c, id, cmd, ipc::code::kInvalid,
               "set_param needs a string \"name\" and a number \"value\"");
        return;
      }
      const std::string name = np->get<std::string>();
      const control::ParamSpec* spec = control::find_param(name);
      if (spec == nullptr) {
        refuse(c, id, cmd, ipc::code::kInvalid, "unknown parameter '" + name + "'");
        return;
      }
      const ParamChange change{spec, *value};
      const ParamDecision d = check_param_changes(im.params, c.role, {&change, 1});
      if (!d.ok) {
        refuse(c, id, cmd, d.code, d.text);
        return;
      }
      const double old = im.params.*(spec->field);
      const control::ControllerParams& next = d.next;
      apply_params(c, id, cmd, next,
                   ipc::make_reply(id, {{"name", name}, {"old", old}, {"value", *value}}));
      return;
    }

    if (cmd == ipc::cmd::kJog) {
      const auto rate = number("rate_m_s");
      if (!rate) {
        refuse(c, id, cmd, ipc::code::kInvalid, "jog needs a number rate_m_s");
        return;
      }
      const double max = im.params.jog_rate_max_m_s;
      if (!(std::abs(*rate) <= max)) {
        refuse(
            c, id, cmd, ipc::code::kRefused,
            "rate_m_s " + ipc::format_number(*rate) + " outside " + range_text(-max, max, "m/s"));
        return;
      }
      // The spring base moves the boom only through the spring, i.e. while damping (DEGRADED
      // too): a jog in STANDBY, HOLD or FAULT would be taken and do nothing, and a panel would say
      // it moves. A stop (rate 0) is always taken.
      const auto state = static_cast<safety::State>(status.state.load(std::memory_order_relaxed));
      if (*rate != 0 && state != safety::State::kDamping && state != safety::State::kDegraded) {
        refuse(c, id, cmd, ipc::code::kRefused,
               std::string("the spring base moves only while damping (now ") +
                   state_text(static_cast<std::uint8_t>(state)) + ")");
        return;
      }
      heartbeat();
      const bool was = im.jog_rate != 0, is = *rate != 0;
      req.jog_rate_m_s.store(*rate, std::memory_order_relaxed);
      im.jog_rate = *rate;
      im.jog_owner = is ? c.id : 0;
      // Starts and stops are logged; the heartbeat-rate updates in between are not.
      if (was != is)
        audit_event("command", who_of(c), "jog", "",
                    is ? "start " + ipc::format_number(*rate) : "stop");
      enqueue(c, ipc::make_reply(id, {{"rate_m_s", *rate}}));
      return;
    }
    if (cmd == ipc::cmd::kHeartbeat) {
      heartbeat();
      enqueue(c, ipc::make_reply(id));
      return;
    }
    if (cmd == ipc::cmd::kSubscribe) {
      double rate = ipc::kDefaultSubscribeRateHz;
      if (a.contains("rate_hz")) {
        const auto r = number("rate_hz");
        if (!r || !(*r > 0)) {
          refuse(c, id, cmd, ipc::code::kInvalid, "rate_hz must be a number > 0");
          return;
        }
        rate = *r;
      }
      rate = std::min(rate, telemetry_rate_hz);
      c.subscribed = true;
      c.rate_hz = rate;
      c.next_tel_t_s = 0;
      enqueue(c, ipc::make_reply(id, {{"rate_hz", rate}}));
      return;
    }
    if (cmd == ipc::cmd::kUnsubscribe) {
      c.subscribed = false;
      enqueue(c, ipc::make_reply(id));
      return;
    }
    if (cmd == ipc::cmd::kStatus) {
      enqueue(c, ipc::make_reply(id, {{"status", status_json(c)}}));
      return;
    }
    if (cmd == ipc::cmd::kSessions || cmd == ipc::cmd::kSession) {
      if (!store_.enabled()) {
        refuse(c, id, cmd, ipc::code::kRefused,
               "the session store is disabled ([store] enabled = false)");
        return;
      }
      try {
        if (!im.reader) im.reader = std::make_unique<store::SessionReader>(store_.path());
        if (cmd == ipc::cmd::kSessions) {
          int limit = 50;
          if (a.contains("limit")) {
            const auto it = a.find("limit");
            if (!it->is_number_integer() || it->get<std::int64_t>() < 1 ||
                it->get<std::int64_t>() > ipc::kMaxSessionsListed) {
              refuse(c, id, cmd, ipc::code::kInvalid,
                     "limit must be an integer in [1, " + std::to_string(ipc::kMaxSessionsListed) +
                         "]");
              return;
            }
            limit = static_cast<int>(it->get<std::int64_t>());
          }
          enqueue(c, ipc::make_reply(id, {{"sessions", im.reader->sessions(limit)}}));
          return;
        }
        // In the older form "id" is the envelope's (the request's own id): only "session_id".
        auto sid = a.find("session_id");
        if (sid == a.end() && !legacy_form) sid = a.find("id");
        if (sid == a.end() || !sid->is_number_integer()) {
          refuse(c, id, cmd, ipc::code::kInvalid,
                 legacy_form ? "session needs an integer \"session_id\" (or \"args\": {\"id\": N})"
                             : "session needs an integer \"id\"");
          return;
        }
        bool with_telemetry = false;
        if (const auto t = a.find("telemetry"); t != a.end()) {
          if (!t->is_boolean()) {
            refuse(c, id, cmd, ipc::code::kInvalid, "\"telemetry\" must be true or false");
            return;
          }
          with_telemetry = t->get<bool>();
        }
        std::int64_t max_rows = 1'000'000;
        if (const auto t = a.find("max_rows"); t != a.end()) {
          if (!t->is_number_integer() || t->get<std::int64_t>() < 1) {
            refuse(c, id, cmd, ipc::code::kInvalid, "max_rows must be an integer >= 1");
            return;
          }
          max_rows = t->get<std::int64_t>();
        }
        if (c.stream) {
          refuse(c, id, cmd, ipc::code::kRefused,
                 "a session is still being sent on this connection");
          return;
        }
        const std::int64_t session = sid->get<std::int64_t>();
        const auto info = im.reader->session(session);
        if (!info) {
          refuse(c, id, cmd, ipc::code::kInvalid, "no session " + std::to_string(session));
          return;
        }
        const auto counts = im.reader->counts(session);
        const std::int64_t stride =
            with_telemetry ? std::max<std::int64_t>(1, (counts.telemetry + max_rows - 1) / max_rows)
                           : 0;
        auto stream = std::make_unique<Impl::SessionStream>();
        stream->request_id = id;
        stream->cursors.push_back(im.reader->events(session));
        stream->cursors.push_back(im.reader->kpis(session));
        if (with_telemetry) stream->cursors.push_back(im.reader->telemetry(session, stride));
        c.stream = std::move(stream);
        enqueue(c, ipc::make_reply(id, {{"session", *info},
                                        {"counts",
                                         {{"events", counts.events},
                                          {"telemetry", counts.telemetry},
                                          {"kpis", counts.kpis}}},
                                        {"telemetry_stride", stride}}));
      } catch (const store::StoreError& e) {
        im.reader.reset();
        refuse(c, id, cmd, ipc::code::kRefused,
               std::string("session store unavailable: ") + e.what());
      }
      return;
    }
    refuse(c, id, cmd, ipc::code::kInvalid, "unknown command '" + cmd + "'");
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
    enqueue(c, json{{"v", ipc::kProtocolVersion},
                    {"type", ipc::msg::kWelcome},
                    {"role", ipc::role_name(c.role)},
                    {"daemon_version", version_},
                    {"protocol", ipc::kProtocolVersion},
                    {"session_id", session > 0 ? json(session) : json(nullptr)},
                    {"telemetry_rate_hz", telemetry_rate_hz},
                    {"client_id", c.id},
                    {"params", table}});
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
        enqueue(c, ipc::make_error(ipc::error_code::kProtocol, r.error));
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
      enqueue(c, ipc::make_error(ipc::error_code::kProtocol, "hello was already received"));
    } else {
      ++im.stats.protocol_errors;
      enqueue(c,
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
      auto c = std::make_unique<Client>();
      c->fd = fd;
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

  // Frames already received, as far as the client's backlog of unanswered commands allows.
  auto decode_buffered = [&](Client& c) {
    while (!c.closing && !c.dead && c.pending < kMaxPendingPerClient) {
      auto r = c.decoder.next();
      if (r.status == ipc::FrameDecoder::Status::kNeedMore) break;
      handle_frame(c, r);
    }
  };
  auto read_client = [&](Client& c) {
    char buf[16384];
    std::size_t budget = kReadBudget;
    while (budget > 0 && !c.dead && !c.closing && c.pending < kMaxPendingPerClient) {
      const ssize_t n = ::recv(c.fd, buf, sizeof buf, MSG_DONTWAIT);
      if (n == 0) {
        c.dead = true;
        return;
      }
      if (n < 0) {
        if (errno == EINTR) continue;
        if (errno != EAGAIN && errno != EWOULDBLOCK) c.dead = true;
        return;
      }
      budget -= std::min(budget, static_cast<std::size_t>(n));
      c.decoder.feed(buf, static_cast<std::size_t>(n));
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
    ::close(it->second->fd);
    im.clients.erase(it);
  };

  // ---- telemetry fan-out ----
  auto send_telemetry = [&](const HubItem& h) {
    const loop::TelemetrySample& s = h.sample;
    const double t_s = t_s_of(s.t_ns);
    const std::uint64_t now = mono_ns();
    json base;  // built on first use: nobody subscribed, nothing to build
    for (auto& [id, cp] : im.clients) {
      Client& c = *cp;
      if (!c.subscribed || c.closing || c.dead) continue;
      const double period = 1.0 / c.rate_hz;
      if (t_s + 0.5 / telemetry_rate_hz < c.next_tel_t_s) continue;
      c.next_tel_t_s = std::max(c.next_tel_t_s + period, t_s + 0.5 * period);
      if (c.out_bytes + 2048 > queue_limit) {
        ++c.skipped;
        ++im.stats.telemetry_skipped;
        if (c.blocked_since == 0) c.blocked_since = now;
        continue;
      }
      if (base.is_null()) {
        const auto first = static_cast<safety::Fault>(s.first_fault);
        base = json{
            {"v", ipc::kProtocolVersion},
            {"type", ipc::msg::kTelemetry},
            {"t_s", t_s},
            {"rod_force_N", s.rod_force_N},
            {"piston_position_m", s.piston_position_m},
            {"piston_velocity_m_s", s.piston_velocity_m_s},
            {"v_set_m_s", s.v_set_m_s},
            {"valve_command", s.valve_command},
            {"valve_enable", s.valve_enable},
            {"supply_pressure_Pa", s.supply_pressure_Pa},
            {"pressure_A_Pa", s.pressure_A_Pa},
            {"pressure_B_Pa", s.pressure_B_Pa},
            {"spring_base_m", s.spring_base_m},
            {"state", state_text(s.state)},
            {"faults", fault_names(h.sample.faults)},
            {"fault_details", fault_details(h.sample.faults)},
            {"first_fault", safety::fault_name(first)},
            {"fault_action", safety::fault_action(first)},
            {"hold_cause", safety::fault_name(static_cast<safety::Fault>(s.hold_cause))},
            {"sensor_lost", sensor_lost_text(s.sensor_lost)},
            {"valve_fault_code", s.valve_fault_code},
            {"c_N_per_m", s.c_N_per_m},
            {"d_Ns_per_m", s.d_Ns_per_m},
            {"limits",
             {{"c_min_N_per_m", im.params.c_min_N_per_m},
              {"c_max_N_per_m", im.params.c_max_N_per_m},
              {"d_min_Ns_per_m", im.params.d_min_Ns_per_m},
              {"d_max_Ns_per_m", im.params.d_max_Ns_per_m}}},
            {"loop",
             {{"cycles", status.cycles.load(std::memory_order_relaxed)},
              {"overruns", status.overruns.load(std::memory_order_relaxed)},
              {"wake_p50_us", h.wake_p50_ns * 1e-3},
              {"wake_p99_us", h.wake_p99_ns * 1e-3}}},
            {"link",
             {{"sensors_ready", status.sensors_ready.load(std::memory_order_relaxed)},
              {"data_age_ms", now >= s.t_ns ? (now - s.t_ns) * 1e-6 : 0.0}}},
            {"kpi",
             {{"amplitude_N", h.kpi.amplitude_N},
              {"decay_time_s", h.kpi.valid ? finite_or_null(h.kpi.decay_time_s) : json(nullptr)},
              {"damping_ratio", h.kpi.valid ? finite_or_null(h.kpi.damping_ratio) : json(nullptr)},
              {"valid", h.kpi.valid},
              {"reason", hub::kpi_reason_name(h.kpi.reason)}}},
            {"store", {{"ok", im.store_health.ok}, {"error", im.store_health.error}}},
        };
      }
      base["skipped"] = c.skipped;
      enqueue(c, base);
      ++im.stats.telemetry_sent;
    }
  };

  // ---- pending replies ----
  // The loop's answer to one damping/ack request, after the events of the cycle that took it.
  auto on_outcome = [&](const HubItem& h) {
    const loop::RequestOutcome& o = h.outcome;
    for (Pending& p : im.pending) {
      if (p.loop_done || p.loop_request != o.id) continue;
      p.loop_done = true;
      p.hub_seq = h.store_events;
      p.deadline = mono_ns() + kPersistTimeoutNs;
      const char* st = state_text(o.state);
      if (!o.accepted) {
        const std::string reason = safety::refusal_name(o.reason);
        std::string text = p.want == Want::kAck
                               ? "ack"
                               : (p.want == Want::kDampingOn ? "damping on" : "damping off");
        text += " refused by the supervisor: ";
        text += reason;
        text += " (";
        text += safety::refusal_sentence(o.reason);
        text += ")";
        json r = ipc::make_refusal(p.id, ipc::code::kRefused, text);
        r["reason"] = reason;
        r["state"] = st;
        p.reply = std::move(r);
        ++im.stats.commands_refused;
        const std::uint64_t seq =
            audit_event("command_refused", p.who, p.cmd, text, ipc::code::kRefused);
        if (seq == 0) p.seq_failed = true;
        p.ipc_seq = std::max(p.ipc_seq, seq);
      } else {
        p.reply = ipc::make_reply(p.id, {{"state", st}});
      }
      store_.flush_soon();
      return;
    }
  };
  auto process_pending = [&] {
    if (im.params_dirty) write_params();
    if (!req.params_pending.load(std::memory_order_acquire))
      im.params_consumed_gen = im.params_written_gen;
    const std::uint64_t now = mono_ns();
    for (Pending& p : im.pending) {
      if (!p.loop_done && p.want == Want::kParams && im.params_consumed_gen >= p.params_gen) {
        p.loop_done = true;
        p.deadline = now + kPersistTimeoutNs;
        store_.flush_soon();
      }
    }
    const bool store_ok = store_.enabled() && store_.ok();
    const std::uint64_t ipc_done = store_.committed_ipc_events(),
                        hub_done = store_.committed_hub_events();
    for (auto it = im.pending.begin(); it != im.pending.end();) {
      Pending& p = *it;
      const bool timed_out = now >= p.deadline;
      if (!p.loop_done && !timed_out) {
        ++it;
        continue;
      }
      if (!p.loop_done) {
        // The loop did not take it in time (it is not running?): say so rather than guess.
        p.reply = ipc::make_refusal(p.id, ipc::code::kRefused,
                                    "the control loop did not take the request within 2 s");
        p.loop_done = true;
      }
      const bool committed = ipc_done >= p.ipc_seq && hub_done >= p.hub_seq;
      if (store_ok && !p.seq_failed && !committed && !timed_out) {
        ++it;
        continue;
      }
      p.reply["persisted"] = store_ok && !p.seq_failed && committed;
      if (const auto c = im.clients.find(p.client); c != im.clients.end()) {
        enqueue(*c->second, p.reply);
        --c->second->pending;
      }
      it = im.pending.erase(it);
    }
  };

  auto stream_sessions = [&](Client& c) {
    Impl::SessionStream& s = *c.stream;
    try {
      for (int chunks = 0;
           chunks < 4 && c.out_bytes < queue_limit / 2 && s.index < s.cursors.size(); ++chunks) {
        auto& cur = *s.cursors[s.index];
        json rows = cur.next_rows(kChunkBytes);
        if (!rows.empty()) {
          enqueue(c, json{{"v", ipc::kProtocolVersion},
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
      enqueue(c, ipc::make_error(ipc::error_code::kProtocol,
                                 std::string("session read failed: ") + e.what()));
      s.index = s.cursors.size();
    }
    if (s.index >= s.cursors.size()) {
      enqueue(c, json{{"v", ipc::kProtocolVersion},
                      {"type", ipc::msg::kSessionEnd},
                      {"id", s.request_id},
                      {"rows", s.rows_sent}});
      c.stream.reset();
    }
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
      short ev = (c->closing || c->pending >= kMaxPendingPerClient) ? 0 : POLLIN;
      if (!c->out.empty()) ev |= POLLOUT;
      fds.push_back({c->fd, ev, 0});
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
      if (fds[i].revents & (POLLERR | POLLNVAL)) c.dead = true;
      if (fds[i].revents & POLLOUT) flush(c);
      // A peer that hung up with its backlog full cannot take the replies: gone (else POLLHUP,
      // which poll reports whatever is asked, would spin this thread until the backlog clears).
      if ((fds[i].revents & POLLHUP) && c.pending >= kMaxPendingPerClient) c.dead = true;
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
          im.wake_p50_ns = h.wake_p50_ns;
          im.wake_p99_ns = h.wake_p99_ns;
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

    // Housekeeping: handshakes that never come, clients that stopped reading, closes.
    const std::uint64_t now = mono_ns();
    std::vector<std::uint64_t> gone;
    for (auto& [id, cp] : im.clients) {
      Client& c = *cp;
      if (!c.dead && c.stream && !c.closing) stream_sessions(c);
      decode_buffered(c);
      if (!c.welcomed && !c.closing &&
          now - c.connected_ns > static_cast<std::uint64_t>(ipc::kHelloTimeoutMs) * kNsPerMs) {
        ++im.stats.protocol_errors;
        close_with_error(c, ipc::error_code::kTimeout,
                         "no hello within " + std::to_string(ipc::kHelloTimeoutMs) + " ms");
      }
      if (!c.dead && c.blocked_since != 0 && now - c.blocked_since > stuck_ns) {
        ++im.stats.clients_dropped;
        char why[96];
        std::snprintf(why, sizeof why,
                      "did not read for %.1f s (queue %zu bytes, %llu telemetry skipped)",
                      (now - c.blocked_since) * 1e-9, c.out_bytes,
                      static_cast<unsigned long long>(c.skipped));
        audit_event("client_dropped", who_of(c), "", why, c.peer);
        c.dead = true;
      }
      if (!c.dead && c.out_bytes > 4 * queue_limit) {  // replies it never reads: bounded memory
        ++im.stats.clients_dropped;
        char why[96];
        std::snprintf(why, sizeof why, "did not read its replies (queue %zu bytes)", c.out_bytes);
        audit_event("client_dropped", who_of(c), "", why, c.peer);
        c.dead = true;
      }
      if (c.closing && (c.out.empty() || now - c.closing_since > kCloseFlushNs)) c.dead = true;
      if (c.dead) gone.push_back(id);
    }
    for (const std::uint64_t id : gone) drop_client(id);
    {
      std::lock_guard lock(im.stats_mutex);
      im.stats_copy = im.stats;
    }
  }
  // Replies still waiting get what is known: the daemon is stopping.
  for (Pending& p : im.pending) {
    if (const auto c = im.clients.find(p.client); c != im.clients.end() && p.loop_done) {
      p.reply["persisted"] = false;
      enqueue(*c->second, p.reply);
    }
  }
  im.pending.clear();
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
