#include "boomdamp/server/pending.hpp"

#include "boomdamp/ipc/protocol.hpp"

namespace boomdamp::server {

using nlohmann::json;

void PendingReplies::add(Entry e) {
  ++per_client_[e.client];
  entries_.push_back(std::move(e));
}

void PendingReplies::forget(std::uint64_t client) {
  const auto it = per_client_.find(client);
  if (it == per_client_.end()) return;
  if (--it->second == 0) per_client_.erase(it);
}

std::size_t PendingReplies::waiting(std::uint64_t client) const {
  const auto it = per_client_.find(client);
  return it == per_client_.end() ? 0 : it->second;
}

PendingReplies::Entry PendingReplies::entry(std::uint64_t client, std::int64_t id, std::string cmd,
                                            const store::Who& who, Awaits awaits, AuditSeq audit,
                                            std::uint64_t now_ns) {
  Entry e;
  e.client = client;
  e.id = id;
  e.cmd = std::move(cmd);
  e.who = who;
  e.awaits = awaits;
  e.audit = audit;
  e.deadline_ns = now_ns + kTimeoutNs;
  return e;
}

void PendingReplies::add_reply(std::uint64_t client, std::int64_t id, std::string cmd,
                               const store::Who& who, json reply, AuditSeq audit,
                               std::uint64_t now_ns) {
  Entry e = entry(client, id, std::move(cmd), who, Awaits::kStore, audit, now_ns);
  e.loop_done = true;
  e.reply = std::move(reply);
  add(std::move(e));
}

void PendingReplies::add_loop_request(std::uint64_t client, std::int64_t id, std::string cmd,
                                      const store::Who& who, safety::Request request,
                                      std::uint64_t loop_request, AuditSeq audit,
                                      std::uint64_t now_ns) {
  Entry e = entry(client, id, std::move(cmd), who, Awaits::kLoopOutcome, audit, now_ns);
  e.request = request;
  e.loop_request = loop_request;
  add(std::move(e));
}

void PendingReplies::add_params(std::uint64_t client, std::int64_t id, std::string cmd,
                                const store::Who& who, json reply, std::uint64_t params_gen,
                                AuditSeq audit, std::uint64_t now_ns) {
  Entry e = entry(client, id, std::move(cmd), who, Awaits::kParamsTaken, audit, now_ns);
  e.params_gen = params_gen;
  e.reply = std::move(reply);
  add(std::move(e));
}

PendingReplies::Answer PendingReplies::on_outcome(const loop::RequestOutcome& o,
                                                  std::uint64_t hub_events, std::uint64_t now_ns) {
  Answer a;
  for (Entry& e : entries_) {
    if (e.loop_done || e.awaits != Awaits::kLoopOutcome || e.loop_request != o.id) continue;
    e.loop_done = true;
    e.hub_seq = hub_events;
    e.deadline_ns = now_ns + kTimeoutNs;
    const char* state = safety::state_name(static_cast<safety::State>(o.state));
    a.entry = &e;
    if (o.accepted) {
      e.reply = ipc::make_reply(e.id, {{"state", state}});
      return a;
    }
    const std::string reason = safety::refusal_name(o.reason);
    a.refused = true;
    a.text = e.request == safety::Request::kAck         ? "ack"
             : e.request == safety::Request::kDampingOn ? "damping on"
                                                        : "damping off";
    a.text +=
        " refused by the supervisor: " + reason + " (" + safety::refusal_sentence(o.reason) + ")";
    json r = ipc::make_refusal(e.id, ipc::code::kRefused, a.text);
    r["reason"] = reason;
    r["state"] = state;
    e.reply = std::move(r);
    return a;
  }
  return a;
}

bool PendingReplies::on_params_taken(std::uint64_t gen, std::uint64_t now_ns) {
  bool any = false;
  for (Entry& e : entries_) {
    if (e.loop_done || e.awaits != Awaits::kParamsTaken || gen < e.params_gen) continue;
    e.loop_done = true;
    e.deadline_ns = now_ns + kTimeoutNs;
    any = true;
  }
  return any;
}

std::vector<PendingReplies::Ready> PendingReplies::take_ready(const StoreProgress& store,
                                                              std::uint64_t now_ns) {
  std::vector<Ready> out;
  for (auto it = entries_.begin(); it != entries_.end();) {
    Entry& e = *it;
    const bool timed_out = now_ns >= e.deadline_ns;
    if (!e.loop_done && !timed_out) {
      ++it;
      continue;
    }
    if (!e.loop_done) {
      // The loop did not take it in time (it is not running?): say so rather than guess.
      e.reply = ipc::make_refusal(e.id, ipc::code::kRefused,
                                  "the control loop did not take the request within 2 s");
      e.loop_done = true;
    }
    const bool committed = store.ipc_committed >= e.audit.seq && store.hub_committed >= e.hub_seq;
    if (store.ok && !e.audit.failed && !committed && !timed_out) {
      ++it;
      continue;
    }
    e.reply["persisted"] = store.ok && !e.audit.failed && committed;
    out.push_back({e.client, std::move(e.reply)});
    forget(e.client);
    it = entries_.erase(it);
  }
  return out;
}

std::vector<PendingReplies::Ready> PendingReplies::take_all() {
  std::vector<Ready> out;
  for (Entry& e : entries_) {
    if (!e.loop_done) continue;
    e.reply["persisted"] = false;
    out.push_back({e.client, std::move(e.reply)});
  }
  entries_.clear();
  per_client_.clear();
  return out;
}

}  // namespace boomdamp::server
