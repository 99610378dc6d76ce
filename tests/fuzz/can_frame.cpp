// Fuzz target: classic CAN frames through the DBC codec (shared/can), as the daemon and the
// simulator receive them: check_frame() and decode<Msg>() for every message of the bus table, a
// decoded message re-encoded with its counter must decode to the same values, and the frames of
// one message id go through an RxMonitor whose counts must add up.
//
// Input, repeated per frame (11 bytes): selector, len, 8 data bytes, time step. Selector < 0xF0:
// the id of kAllMessages[selector % N] (so most frames reach the CRC check); else the id is
// 0x0F0..0x7FF-ish from the next bytes, to cover unknown ids.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <tuple>

#include "boomdamp/can/codec.hpp"
#include "boomdamp/can/rx_monitor.hpp"
#include "fuzz_check.hpp"

namespace can = boomdamp::can;

namespace {

template <class Msg>
bool same(const Msg& a, const Msg& b) {
  bool equal = true;
  std::apply([&](const auto&... f) { ((equal = equal && a.*f.member == b.*f.member), ...); },
             can::MessageTraits<Msg>::kFields);
  return equal;
}

// Returns the decode status this message type gives the frame.
template <class Msg>
can::DecodeStatus try_decode(const can::Frame& frame) {
  Msg msg{};
  std::uint8_t counter = 0xAA;
  const Msg untouched{};
  const can::DecodeStatus st = can::decode(frame, msg, &counter);
  if (st != can::DecodeStatus::kOk) {
    // A rejected frame never leaks half a message.
    FUZZ_CHECK(same(msg, untouched));
    FUZZ_CHECK(counter == 0xAA);
    return st;
  }
  FUZZ_CHECK(counter < 16);
  can::EncodeReport report;
  const can::Frame again = can::encode(msg, counter, &report);
  // Whatever was on the bus is representable: nothing saturates or turns non-finite.
  FUZZ_CHECK(report.ok());
  FUZZ_CHECK(can::check_frame(again, can::MessageTraits<Msg>::kDesc) == can::DecodeStatus::kOk);
  Msg back{};
  std::uint8_t counter_back = 0;
  FUZZ_CHECK(can::decode(again, back, &counter_back) == can::DecodeStatus::kOk);
  FUZZ_CHECK(same(msg, back));
  FUZZ_CHECK(counter_back == counter);
  return st;
}

template <class... Msgs>
void decode_all(const can::Frame& frame, std::tuple<Msgs...>*) {
  const can::MessageDesc* desc = can::find_message(frame.id);
  std::size_t not_this_id = 0;
  ((not_this_id += try_decode<Msgs>(frame) == can::DecodeStatus::kWrongId ? 1 : 0), ...);
  // Exactly the table entry for this id (if any) looks past the id.
  FUZZ_CHECK(not_this_id == sizeof...(Msgs) - (desc != nullptr ? 1 : 0));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  constexpr std::size_t kRecord = 11;
  const can::MessageDesc& monitored = *can::kAllMessages[size % can::kAllMessages.size()];
  can::RxMonitor monitor(monitored, 1'000'000'000ULL);
  std::uint64_t now_ns = 1'000'000'000ULL;
  std::uint32_t fed = 0;
  for (std::size_t at = 0; at + kRecord <= size; at += kRecord) {
    const std::uint8_t* r = data + at;
    can::Frame frame{};
    if (r[0] < 0xF0) {
      frame.id = can::kAllMessages[r[0] % can::kAllMessages.size()]->id;
    } else {
      frame.id = ((std::uint32_t{r[0]} & 0x0FU) << 8 | r[2]) & 0x7FFU;
    }
    frame.len = r[1];
    std::memcpy(frame.data.data(), r + 2, 8);
    decode_all(frame, static_cast<can::AllMessageTypes*>(nullptr));
    (void)can::frame_crc(frame);  // any len, including > 8

    // Time advances by 0..2.55 ms steps, sometimes a long silence.
    now_ns += r[10] == 0xFF ? 50'000'000ULL : std::uint64_t{r[10]} * 10'000ULL;
    std::uint8_t counter = 0;
    can::DecodeStatus st = can::check_frame(frame, monitored);
    if (st == can::DecodeStatus::kOk) {
      counter = static_cast<std::uint8_t>(
          can::unpack_raw(frame.data, monitored.signals[monitored.counter_signal]));
    }
    const can::RxEvent ev = monitor.on_frame(st, counter, now_ns);
    if (st != can::DecodeStatus::kWrongId) ++fed;
    if (ev == can::RxEvent::kAccepted) {
      FUZZ_CHECK(monitor.health(now_ns) == can::RxHealth::kFresh);
    }
    (void)monitor.poll_timeout(now_ns);
    if (r[1] == 0xEE) monitor.reset(now_ns);
  }
  const can::RxCounts& c = monitor.counts();
  FUZZ_CHECK(c.received == fed);
  FUZZ_CHECK(c.accepted + c.bad_crc + c.bad_counter + c.wrong_length == c.received);
  return 0;
}
