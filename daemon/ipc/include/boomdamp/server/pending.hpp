// Replies that wait: "acknowledged means stored". A reply to damping / ack / set / set_param, or a
// refusal of any command, goes out once (1) the control loop has answered the request (its outcome
// by id, or the parameter set taken at a cycle boundary) and (2) the session store has committed
// the command's audit rows and every event the hub had handed it by then. A store that is failing
// or takes longer than kTimeoutNs lets the reply go with "persisted": false; a loop that does not
// answer within kTimeoutNs is a refusal. The clock is passed in: tests/ipc/pending_test.cpp walks
// every path without sleeping.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "boomdamp/loop/daemon_loop.hpp"
#include "boomdamp/safety/supervisor.hpp"
#include "boomdamp/store/records.hpp"

namespace boomdamp::server {

// The store's sequence numbers of a command's audit rows: the reply waits for the highest. A row
// the store could not queue (0) means the reply cannot claim "persisted".
struct AuditSeq {
  std::uint64_t seq = 0;
  bool failed = false;
  void add(std::uint64_t s) {
    if (s == 0) failed = true;
    if (s > seq) seq = s;
  }
};

// How far the store is: what a waiting reply is measured against.
struct StoreProgress {
  bool ok = true;                   // enabled and not failing
  std::uint64_t ipc_committed = 0;  // SessionStore::committed_ipc_events()
  std::uint64_t hub_committed = 0;  // SessionStore::committed_hub_events()
};

class PendingReplies {
 public:
  static constexpr std::uint64_t kTimeoutNs = 2'000'000'000ULL;

  enum class Awaits : std::uint8_t { kStore, kLoopOutcome, kParamsTaken };
  // The implicit move of std::string and json is noexcept:
  // NOLINTNEXTLINE(bugprone-exception-escape)
  struct Entry {
    std::uint64_t client = 0;
    std::int64_t id = 0;  // the command's id
    std::string cmd;
    store::Who who;
    Awaits awaits = Awaits::kStore;
    bool loop_done = false;  // the loop has answered (kStore: from the start)
    safety::Request request = safety::Request::kDampingOn;  // kLoopOutcome
    std::uint64_t loop_request = 0;                         // kLoopOutcome: the loop's id
    std::uint64_t params_gen = 0;                           // kParamsTaken
    nlohmann::json reply;                                   // once loop_done
    AuditSeq audit;             // the command's rows in the store's IPC stream
    std::uint64_t hub_seq = 0;  // the hub's events handed to the store when the loop answered
    std::uint64_t deadline_ns = 0;
  };
  struct Ready {
    std::uint64_t client = 0;
    nlohmann::json reply;  // with "persisted"
  };
  // The loop's answer to a damping / ack request, as on_outcome() filled it in.
  struct Answer {
    Entry* entry = nullptr;  // nullptr: no reply waits for that request id
    bool refused = false;
    std::string text;  // refused: the refusal's words, to audit as command_refused
  };

  // A reply known now (a refusal) that only waits for its audit row to be stored.
  void add_reply(std::uint64_t client, std::int64_t id, std::string cmd, const store::Who& who,
                 nlohmann::json reply, AuditSeq audit, std::uint64_t now_ns);
  // damping / ack: waits for the loop's outcome of `loop_request`.
  void add_loop_request(std::uint64_t client, std::int64_t id, std::string cmd,
                        const store::Who& who, safety::Request request, std::uint64_t loop_request,
                        AuditSeq audit, std::uint64_t now_ns);
  // set / set_param: `reply` once the loop has taken parameter generation `params_gen`.
  void add_params(std::uint64_t client, std::int64_t id, std::string cmd, const store::Who& who,
                  nlohmann::json reply, std::uint64_t params_gen, AuditSeq audit,
                  std::uint64_t now_ns);

  // The loop's outcome for one request; `hub_events` is how many events the hub had handed the
  // store when it brought the outcome (the reply waits for them too). The store gets another
  // kTimeoutNs from now.
  Answer on_outcome(const loop::RequestOutcome& o, std::uint64_t hub_events, std::uint64_t now_ns);
  // The loop has taken every parameter set up to generation `gen`. True when a reply was waiting
  // for it (the store should commit soon).
  bool on_params_taken(std::uint64_t gen, std::uint64_t now_ns);

  // The replies that can go now, in the order their commands came.
  std::vector<Ready> take_ready(const StoreProgress& store, std::uint64_t now_ns);
  // The daemon is stopping: every reply the loop has answered, "persisted": false; the rest
  // (never answered) dropped.
  std::vector<Ready> take_all();

  bool empty() const { return entries_.empty(); }
  std::size_t size() const { return entries_.size(); }
  // How many replies one client waits for (the server stops reading it at a limit).
  std::size_t waiting(std::uint64_t client) const;

 private:
  // What every entry has: who waits, for what, and until when.
  static Entry entry(std::uint64_t client, std::int64_t id, std::string cmd, const store::Who& who,
                     Awaits awaits, AuditSeq audit, std::uint64_t now_ns);
  void add(Entry e);
  void forget(std::uint64_t client);

  std::deque<Entry> entries_;
  std::map<std::uint64_t, std::size_t> per_client_;
};

}  // namespace boomdamp::server
