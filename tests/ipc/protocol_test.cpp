// Framing and the envelope of the IPC protocol: what a decoder makes of well-formed, malformed,
// oversized and truncated input, byte by byte.
#include "boomdamp/ipc/protocol.hpp"

#include <gtest/gtest.h>

#include <string>

#include "boomdamp/control/params.hpp"

namespace ipc = boomdamp::ipc;
using nlohmann::json;
using Status = ipc::FrameDecoder::Status;

namespace {

std::string header(std::uint32_t n) {
  std::string h(4, '\0');
  for (int i = 0; i < 4; ++i) h[i] = static_cast<char>((n >> (8 * i)) & 0xFF);
  return h;
}

std::string raw_frame(const std::string& payload) {
  return header(static_cast<std::uint32_t>(payload.size())) + payload;
}

}  // namespace

TEST(Framing, HeaderIsLittleEndianLength) {
  const std::string f = ipc::encode_payload("{\"v\":1}");
  ASSERT_EQ(f.size(), 4u + 7u);
  EXPECT_EQ(f.substr(0, 4), std::string("\x07\x00\x00\x00", 4));
  EXPECT_EQ(f.substr(4), "{\"v\":1}");
}

TEST(Framing, RoundTripFedOneByteAtATime) {
  std::string stream;
  for (int i = 0; i < 5; ++i) stream += ipc::encode_frame(ipc::make_command(i, "status"));
  ipc::FrameDecoder d;
  int got = 0;
  for (char c : stream) {
    d.feed(&c, 1);
    for (auto r = d.next(); r.status != Status::kNeedMore; r = d.next()) {
      ASSERT_EQ(r.status, Status::kMessage) << r.error;
      EXPECT_EQ(r.message["id"], got);
      EXPECT_EQ(r.message["cmd"], "status");
      ++got;
    }
  }
  EXPECT_EQ(got, 5);
  EXPECT_EQ(d.buffered(), 0u);
}

TEST(Framing, TruncatedHeaderAndPayloadWaitForTheRest) {
  const std::string f = ipc::encode_frame(ipc::make_hello("t", "1"));
  ipc::FrameDecoder d;
  d.feed(f.data(), 3);
  EXPECT_EQ(d.next().status, Status::kNeedMore);
  d.feed(f.data() + 3, 10);
  EXPECT_EQ(d.next().status, Status::kNeedMore);
  d.feed(f.data() + 13, f.size() - 13);
  const auto r = d.next();
  ASSERT_EQ(r.status, Status::kMessage);
  EXPECT_EQ(r.message["type"], "hello");
}

TEST(Framing, LargestFrameIsAcceptedOneMoreIsNot) {
  // A JSON string padded to exactly kMaxMessageBytes.
  std::string payload = "{\"v\":1,\"type\":\"x\",\"pad\":\"";
  payload += std::string(ipc::kMaxMessageBytes - payload.size() - 2, 'a') + "\"}";
  ASSERT_EQ(payload.size(), ipc::kMaxMessageBytes);
  ipc::FrameDecoder d;
  const std::string f = ipc::encode_payload(payload);
  d.feed(f.data(), f.size());
  EXPECT_EQ(d.next().status, Status::kMessage);

  EXPECT_THROW(ipc::encode_payload(payload + " "), ipc::ProtocolError);
  ipc::FrameDecoder big;
  const std::string h = header(ipc::kMaxMessageBytes + 1);
  big.feed(h.data(), h.size());
  const auto r = big.next();
  EXPECT_EQ(r.status, Status::kBadLength);
  EXPECT_NE(r.error.find("65537"), std::string::npos) << r.error;
  // Broken for good: nothing after a bad length can be trusted to start a frame.
  const std::string good = ipc::encode_frame(ipc::make_hello("t", "1"));
  big.feed(good.data(), good.size());
  EXPECT_EQ(big.next().status, Status::kBadLength);
  EXPECT_TRUE(big.broken());
}

TEST(Framing, ZeroLengthIsABadLength) {
  ipc::FrameDecoder d;
  const std::string h = header(0);
  d.feed(h.data(), h.size());
  EXPECT_EQ(d.next().status, Status::kBadLength);
  EXPECT_THROW(ipc::encode_payload(""), ipc::ProtocolError);
}

TEST(Framing, HugeLengthDoesNotAllocateOrWait) {
  ipc::FrameDecoder d;
  const std::string h = header(0xFFFFFFFFu);
  d.feed(h.data(), h.size());
  EXPECT_EQ(d.next().status, Status::kBadLength);
  EXPECT_EQ(d.buffered(), 0u);
}

TEST(Framing, BadJsonIsSkippedAndTheNextFrameDecodes) {
  ipc::FrameDecoder d;
  const std::string s = raw_frame("{\"v\":1,") + raw_frame("\xff\xfe") +
                        raw_frame("{\"v\":1,\"type\":\"bad\xc3\x28\"}") +
                        ipc::encode_frame(ipc::make_command(7, "ack"));
  d.feed(s.data(), s.size());
  auto r = d.next();
  EXPECT_EQ(r.status, Status::kBadFrame);
  EXPECT_EQ(r.error, "message is not valid UTF-8 JSON");
  EXPECT_EQ(d.next().status, Status::kBadFrame);  // not UTF-8 at all
  EXPECT_EQ(d.next().status, Status::kBadFrame);  // ill-formed UTF-8 inside a string
  r = d.next();
  ASSERT_EQ(r.status, Status::kMessage);
  EXPECT_EQ(r.message["id"], 7);
  EXPECT_FALSE(d.broken());
}

TEST(Envelope, NeedsAnObjectWithVersionAndType) {
  auto check = [](const std::string& payload) {
    ipc::FrameDecoder d;
    const std::string f = raw_frame(payload);
    d.feed(f.data(), f.size());
    return d.next();
  };
  EXPECT_EQ(check("[1,2]").error, "message must be a JSON object");
  EXPECT_EQ(check("{\"type\":\"hello\"}").error, "message lacks the integer field \"v\"");
  EXPECT_EQ(check("{\"v\":\"1\",\"type\":\"hello\"}").error,
            "message lacks the integer field \"v\"");
  EXPECT_EQ(check("{\"v\":1}").error, "message lacks the string field \"type\"");
  const auto v2 = check("{\"v\":2,\"type\":\"hello\"}");
  EXPECT_EQ(v2.status, Status::kBadFrame);
  EXPECT_EQ(v2.error, "protocol version 2 not supported; this daemon speaks version 1");
  EXPECT_EQ(v2.message["v"], 2);  // kept, so that the daemon can tell a version mismatch apart
}

TEST(Builders, MessagesCarryVersionAndType) {
  const json h = ipc::make_hello("boomdamp-hmi", "0.1.0", "tok");
  EXPECT_EQ(h["v"], 1);
  EXPECT_EQ(h["type"], "hello");
  EXPECT_EQ(h["token"], "tok");
  EXPECT_FALSE(ipc::make_hello("a", "b").contains("token"));
  const json c = ipc::make_command(3, "set", {{"c_N_per_m", 1e6}});
  EXPECT_EQ(c["cmd"], "set");
  EXPECT_EQ(c["args"]["c_N_per_m"], 1e6);
  const json r = ipc::make_refusal(3, ipc::code::kForbidden, "no");
  EXPECT_EQ(r["ok"], false);
  EXPECT_EQ(r["code"], "forbidden");
  EXPECT_EQ(ipc::make_reply(3)["ok"], true);
  EXPECT_EQ(ipc::make_error(ipc::error_code::kBusy, "x")["type"], "error");
}

TEST(Builders, InvalidUtf8InAStringIsReplacedNotThrown) {
  json m = ipc::make_error("protocol", std::string("bad \xff byte"));
  std::string f;
  ASSERT_NO_THROW(f = ipc::encode_frame(m));
  ipc::FrameDecoder d;
  d.feed(f.data(), f.size());
  EXPECT_EQ(d.next().status, Status::kMessage);
}

TEST(Numbers, CompactLimitsForMessages) {
  EXPECT_EQ(ipc::format_number(9e6), "9e6");
  EXPECT_EQ(ipc::format_number(3e5), "3e5");
  EXPECT_EQ(ipc::format_number(6e6), "6e6");
  EXPECT_EQ(ipc::format_number(1.2e6), "1.2e6");
  EXPECT_EQ(ipc::format_number(930000), "9.3e5");
  EXPECT_EQ(ipc::format_number(0.15), "0.15");
  EXPECT_EQ(ipc::format_number(-0.05), "-0.05");
  EXPECT_EQ(ipc::format_number(7), "7");
  EXPECT_EQ(ipc::format_number(1e-4), "1e-4");
  EXPECT_EQ(ipc::format_number(1.8e-6), "1.8e-6");
  EXPECT_EQ(ipc::format_number(0), "0");
}

TEST(Roles, Names) {
  EXPECT_STREQ(ipc::role_name(ipc::Role::kTechnician), "technician");
  EXPECT_EQ(ipc::role_from_name("operator"), ipc::Role::kOperator);
  EXPECT_FALSE(ipc::role_from_name("admin"));
}

TEST(SocketPath, DefaultsFollowTheEnvironment) {
  ::setenv("RUNTIME_DIRECTORY", "/run/boomdamp", 1);
  EXPECT_EQ(ipc::default_socket_path(), "/run/boomdamp/boomdampd.sock");
  ::unsetenv("RUNTIME_DIRECTORY");
  ::setenv("XDG_RUNTIME_DIR", "/run/user/1000", 1);
  EXPECT_EQ(ipc::default_socket_path(), "/run/user/1000/boomdamp/boomdampd.sock");
  ::unsetenv("XDG_RUNTIME_DIR");
  EXPECT_EQ(ipc::default_socket_path(), "/run/boomdamp/boomdampd.sock");
  ::setenv("BOOMDAMP_SOCKET", "/tmp/x.sock", 1);
  EXPECT_EQ(ipc::client_socket_path(), "/tmp/x.sock");
  ::unsetenv("BOOMDAMP_SOCKET");
  // The user's runtime dir has no daemon: the client falls back to the service's socket.
  ::setenv("XDG_RUNTIME_DIR", "/nonexistent-runtime", 1);
  EXPECT_EQ(ipc::client_socket_path(), "/run/boomdamp/boomdampd.sock");
  ::unsetenv("XDG_RUNTIME_DIR");
}

// Issue 21, item 4: a client's parameter names come from the protocol, and each is the daemon's.
TEST(ParamNames, EveryNameAClientUsesIsInTheDaemonsTable) {
  for (const char* name : boomdamp::ipc::param::kAll) {
    bool found = false;
    for (const boomdamp::control::ParamSpec& s : boomdamp::control::kParamSpecs) {
      found = found || std::string(s.section) + "." + std::string(s.key) == name;
    }
    EXPECT_TRUE(found) << name;
  }
}
