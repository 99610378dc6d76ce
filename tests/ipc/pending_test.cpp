// The replies that wait (issue 21, item 2): "acknowledged means stored", with the clock passed
// in. A reply waits for the loop's answer and for the store; a store that fails or is slow lets
// it go unpersisted; a loop that never answers is a refusal; nothing waits longer than 2 s.
#include "boomdamp/server/pending.hpp"

#include <gtest/gtest.h>

#include "boomdamp/ipc/protocol.hpp"

using boomdamp::loop::RequestOutcome;
using boomdamp::safety::Refusal;
using boomdamp::safety::Request;
using boomdamp::safety::State;
using boomdamp::server::AuditSeq;
using boomdamp::server::PendingReplies;
using boomdamp::server::StoreProgress;
namespace ipc = boomdamp::ipc;

namespace {

constexpr std::uint64_t kMs = 1'000'000ULL;
constexpr std::uint64_t kT0 = 1'000 * kMs;

AuditSeq seq(std::uint64_t s) {
  AuditSeq a;
  a.add(s);
  return a;
}

StoreProgress store(std::uint64_t ipc_done, std::uint64_t hub_done, bool ok = true) {
  return {ok, ipc_done, hub_done};
}

RequestOutcome outcome(std::uint64_t id, bool accepted, State state, Refusal why = Refusal::kNone) {
  RequestOutcome o;
  o.id = id;
  o.accepted = accepted;
  o.reason = why;
  o.state = static_cast<std::uint8_t>(state);
  return o;
}

}  // namespace

TEST(PendingReplies, ADampingReplyWaitsForTheLoopThenForTheStore) {
  PendingReplies p;
  p.add_loop_request(3, 41, "damping", {}, Request::kDampingOn, 17, seq(5), kT0);
  EXPECT_EQ(p.waiting(3), 1U);
  EXPECT_TRUE(p.take_ready(store(100, 100), kT0 + kMs).empty()) << "the loop has not answered";
  // Another request's outcome is not this one's.
  EXPECT_EQ(p.on_outcome(outcome(16, true, State::kDamping), 10, kT0 + kMs).entry, nullptr);
  const auto a = p.on_outcome(outcome(17, true, State::kDamping), 10, kT0 + 2 * kMs);
  ASSERT_NE(a.entry, nullptr);
  EXPECT_FALSE(a.refused);
  // The command's row (5) is stored, the cycle's events (10) are not yet.
  EXPECT_TRUE(p.take_ready(store(5, 9), kT0 + 3 * kMs).empty());
  const auto ready = p.take_ready(store(5, 10), kT0 + 4 * kMs);
  ASSERT_EQ(ready.size(), 1U);
  EXPECT_EQ(ready[0].client, 3U);
  EXPECT_EQ(ready[0].reply["id"], 41);
  EXPECT_EQ(ready[0].reply["ok"], true);
  EXPECT_EQ(ready[0].reply["state"], "damping");
  EXPECT_EQ(ready[0].reply["persisted"], true);
  EXPECT_TRUE(p.empty());
  EXPECT_EQ(p.waiting(3), 0U);
}

TEST(PendingReplies, TheSupervisorsRefusalIsTheReply) {
  PendingReplies p;
  p.add_loop_request(1, 8, "damping", {}, Request::kDampingOn, 2, seq(1), kT0);
  const auto a =
      p.on_outcome(outcome(2, false, State::kStandby, Refusal::kSensorsNotReady), 0, kT0);
  ASSERT_NE(a.entry, nullptr);
  ASSERT_TRUE(a.refused);
  EXPECT_NE(a.text.find("damping on refused by the supervisor: sensors_not_ready"),
            std::string::npos)
      << a.text;
  a.entry->audit.add(2);  // the server audits the refusal: the reply waits for that row too
  EXPECT_TRUE(p.take_ready(store(1, 0), kT0).empty());
  const auto ready = p.take_ready(store(2, 0), kT0);
  ASSERT_EQ(ready.size(), 1U);
  EXPECT_EQ(ready[0].reply["ok"], false);
  EXPECT_EQ(ready[0].reply["code"], ipc::code::kRefused);
  EXPECT_EQ(ready[0].reply["reason"], "sensors_not_ready");
  EXPECT_EQ(ready[0].reply["state"], "standby");
  EXPECT_EQ(ready[0].reply["persisted"], true);

  // An ack's refusal says it was the ack.
  p.add_loop_request(1, 9, "ack", {}, Request::kAck, 3, seq(3), kT0);
  const auto b = p.on_outcome(outcome(3, false, State::kFault, Refusal::kCauseActive), 0, kT0);
  EXPECT_EQ(b.text.rfind("ack refused by the supervisor: cause_active", 0), 0U) << b.text;
}

TEST(PendingReplies, ALoopThatDoesNotAnswerIsARefusalAfterTwoSeconds) {
  PendingReplies p;
  p.add_loop_request(1, 5, "damping", {}, Request::kDampingOff, 9, seq(1), kT0);
  EXPECT_TRUE(p.take_ready(store(1, 0), kT0 + PendingReplies::kTimeoutNs - 1).empty());
  const auto ready = p.take_ready(store(1, 0), kT0 + PendingReplies::kTimeoutNs);
  ASSERT_EQ(ready.size(), 1U);
  EXPECT_EQ(ready[0].reply["ok"], false);
  EXPECT_NE(ready[0].reply["error"].get<std::string>().find("did not take the request within 2 s"),
            std::string::npos);
  // A late outcome finds nobody waiting.
  EXPECT_EQ(p.on_outcome(outcome(9, true, State::kStandby), 0, kT0 + 3'000 * kMs).entry, nullptr);
}

TEST(PendingReplies, AFailingOrSlowStoreLetsTheReplyGoUnpersisted) {
  PendingReplies p;
  // Failing: at once, persisted false.
  p.add_reply(1, 1, "set", {}, ipc::make_refusal(1, ipc::code::kInvalid, "x"), seq(4), kT0);
  auto ready = p.take_ready(store(0, 0, /*ok=*/false), kT0);
  ASSERT_EQ(ready.size(), 1U);
  EXPECT_EQ(ready[0].reply["persisted"], false);
  // A row the store could not queue: at once, persisted false.
  p.add_reply(1, 2, "set", {}, ipc::make_refusal(2, ipc::code::kInvalid, "x"), seq(0), kT0);
  ready = p.take_ready(store(0, 0), kT0);
  ASSERT_EQ(ready.size(), 1U);
  EXPECT_EQ(ready[0].reply["persisted"], false);
  // Slow: waits 2 s for the commit, then goes, persisted false.
  p.add_reply(1, 3, "set", {}, ipc::make_refusal(3, ipc::code::kInvalid, "x"), seq(7), kT0);
  EXPECT_TRUE(p.take_ready(store(6, 0), kT0 + 1'999 * kMs).empty());
  ready = p.take_ready(store(6, 0), kT0 + 2'000 * kMs);
  ASSERT_EQ(ready.size(), 1U);
  EXPECT_EQ(ready[0].reply["id"], 3);
  EXPECT_EQ(ready[0].reply["persisted"], false);
}

TEST(PendingReplies, AParameterReplyWaitsUntilTheLoopHasTakenItsSet) {
  PendingReplies p;
  p.add_params(2, 11, "set", {}, ipc::make_reply(11, {{"c_N_per_m", 1e6}}), 4, seq(8), kT0);
  p.add_params(2, 12, "set", {}, ipc::make_reply(12, {{"c_N_per_m", 2e6}}), 5, seq(9), kT0);
  EXPECT_EQ(p.waiting(2), 2U);
  EXPECT_FALSE(p.on_params_taken(3, kT0));
  EXPECT_TRUE(p.take_ready(store(100, 0), kT0).empty());
  EXPECT_TRUE(p.on_params_taken(4, kT0 + kMs));
  auto ready = p.take_ready(store(100, 0), kT0 + kMs);
  ASSERT_EQ(ready.size(), 1U);
  EXPECT_EQ(ready[0].reply["id"], 11);
  EXPECT_EQ(ready[0].reply["persisted"], true);
  EXPECT_TRUE(p.on_params_taken(5, kT0 + 2 * kMs));
  ready = p.take_ready(store(100, 0), kT0 + 2 * kMs);
  ASSERT_EQ(ready.size(), 1U);
  EXPECT_EQ(ready[0].reply["id"], 12);
}

TEST(PendingReplies, RepliesGoInTheOrderTheirCommandsCame) {
  PendingReplies p;
  for (int i = 0; i < 5; ++i) {
    p.add_reply(static_cast<std::uint64_t>(i % 2), i, "x", {}, ipc::make_reply(i),
                seq(static_cast<std::uint64_t>(i + 1)), kT0);
  }
  EXPECT_EQ(p.waiting(0), 3U);
  EXPECT_EQ(p.waiting(1), 2U);
  const auto ready = p.take_ready(store(5, 0), kT0);
  ASSERT_EQ(ready.size(), 5U);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(ready[static_cast<std::size_t>(i)].reply["id"], i);
}

TEST(PendingReplies, StoppingSendsWhatTheLoopHasAnswered) {
  PendingReplies p;
  p.add_reply(1, 1, "x", {}, ipc::make_reply(1), seq(50), kT0);
  p.add_loop_request(1, 2, "damping", {}, Request::kDampingOn, 3, seq(51), kT0);
  const auto all = p.take_all();
  ASSERT_EQ(all.size(), 1U) << "the unanswered damping request has no reply to give";
  EXPECT_EQ(all[0].reply["id"], 1);
  EXPECT_EQ(all[0].reply["persisted"], false);
  EXPECT_TRUE(p.empty());
  EXPECT_EQ(p.waiting(1), 0U);
}
