// Fuzz target: the IPC byte stream as boomdampd and its clients receive it (shared/ipc,
// protocol.hpp "Framing"). The input is split into reads of fuzzer-chosen sizes and fed to one
// FrameDecoder; every result is then handled the way daemon/ipc/src/server.cpp does before a
// command is dispatched (type, id, cmd, numbers through format_number), and every message is
// re-encoded and must decode to the same JSON.
//
// Input: byte 0 seeds the read sizes, the rest is the stream (length headers included).
#include <cstddef>
#include <cstdint>
#include <string>

#include "boomdamp/ipc/protocol.hpp"
#include "fuzz_check.hpp"

namespace ipc = boomdamp::ipc;
using nlohmann::json;

namespace {

// Walks a decoded message like the server reads arguments: strings are copied, numbers formatted
// for error messages; bounded depth (nlohmann's parser recursion is bounded by the 64 KiB frame).
void touch(const json& j, int depth) {
  if (depth > 64) return;
  if (j.is_number()) {
    (void)ipc::format_number(j.get<double>());
    if (j.is_number_integer()) (void)j.get<std::int64_t>();
  } else if (j.is_string()) {
    (void)ipc::role_from_name(j.get_ref<const std::string&>());
  } else if (j.is_structured()) {
    for (const auto& [key, value] : j.items()) {
      (void)key;
      touch(value, depth + 1);
    }
  }
}

void handle_message(const json& m) {
  FUZZ_CHECK(m.is_object());
  FUZZ_CHECK(ipc::check_envelope(m).empty());
  // The server reads "type" unchecked once the decoder said kMessage.
  const std::string type = m["type"].get<std::string>();
  if (type == ipc::msg::kCommand) {
    const auto id = m.find("id");
    const auto cmd = m.find("cmd");
    if (id != m.end() && id->is_number_integer() && cmd != m.end() && cmd->is_string()) {
      // What a refusal echoes back: the reply must be framable or replaced by an error.
      const json reply = ipc::make_refusal(id->get<std::int64_t>(), ipc::code::kInvalid,
                                           "unknown command '" + cmd->get<std::string>() + "'");
      try {
        (void)ipc::encode_frame(reply);
      } catch (const ipc::ProtocolError&) {
      }
    }
  }
  touch(m, 0);

  // Round trip: what we send is what the peer decodes.
  std::string frame;
  try {
    frame = ipc::encode_frame(m);
  } catch (const ipc::ProtocolError&) {
    return;  // re-encoded beyond 64 KiB (e.g. "1e2" grows to "100.0"): the sender's check
  }
  ipc::FrameDecoder again;
  again.feed(frame.data(), frame.size());
  const ipc::FrameDecoder::Result r = again.next();
  FUZZ_CHECK(r.status == ipc::FrameDecoder::Status::kMessage);
  FUZZ_CHECK(r.message == m);
  FUZZ_CHECK(again.buffered() == 0);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  std::uint32_t seed = data[0];
  const char* p = reinterpret_cast<const char*>(data + 1);
  std::size_t left = size - 1;
  ipc::FrameDecoder decoder;
  bool broken = false;
  while (left > 0 && !broken) {
    seed = seed * 1103515245U + 12345U;
    // Reads of 1 byte up to the whole rest: header and payload split anywhere.
    const std::size_t n = (seed >> 16) % 4 == 0 ? left : 1 + (seed >> 8) % left;
    decoder.feed(p, n);
    p += n;
    left -= n;
    for (;;) {
      ipc::FrameDecoder::Result r = decoder.next();
      if (r.status == ipc::FrameDecoder::Status::kNeedMore) break;
      if (r.status == ipc::FrameDecoder::Status::kBadLength) {
        FUZZ_CHECK(decoder.broken());
        FUZZ_CHECK(!r.error.empty());
        FUZZ_CHECK(decoder.next().status == ipc::FrameDecoder::Status::kBadLength);
        broken = true;
        break;
      }
      if (r.status == ipc::FrameDecoder::Status::kBadFrame) {
        FUZZ_CHECK(!r.error.empty());
        continue;
      }
      handle_message(r.message);
    }
    // Bounded memory: at most one partial frame (header + 64 KiB) plus the last read.
    FUZZ_CHECK(decoder.buffered() <= ipc::kHeaderBytes + ipc::kMaxMessageBytes + n);
  }
  return 0;
}
