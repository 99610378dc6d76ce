// Helpers for the bus tests: frames, bounded waits, unique UDP buses, temporary files.
#pragma once

#include <gtest/gtest.h>
#include <sys/random.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "boomdamp/bus/bus.hpp"

namespace boomdamp::bus::test {

inline can::Frame make_frame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
  can::Frame f{id, static_cast<std::uint8_t>(bytes.size()), {}};
  std::size_t i = 0;
  for (const std::uint8_t b : bytes) f.data[i++] = b;
  return f;
}

// A frame carrying a 32-bit sequence number in bytes 0..3, to check order and loss.
inline can::Frame seq_frame(std::uint32_t id, std::uint32_t seq) {
  return make_frame(id,
                    {static_cast<std::uint8_t>(seq), static_cast<std::uint8_t>(seq >> 8),
                     static_cast<std::uint8_t>(seq >> 16), static_cast<std::uint8_t>(seq >> 24)});
}

inline std::uint32_t seq_of(const can::Frame& f) {
  return std::uint32_t{f.data[0]} | std::uint32_t{f.data[1]} << 8 | std::uint32_t{f.data[2]} << 16 |
         std::uint32_t{f.data[3]} << 24;
}

// Equal as CAN frames: id, length and the first `len` bytes (bytes past len are not on the wire).
inline bool same_frame(const can::Frame& a, const can::Frame& b) {
  if (a.id != b.id || a.len != b.len) return false;
  for (std::size_t i = 0; i < a.len && i < 8; ++i) {
    if (a.data[i] != b.data[i]) return false;
  }
  return true;
}

inline std::string describe(const can::Frame& f) {
  char buf[64];
  int n = std::snprintf(buf, sizeof(buf), "%X[%u]", f.id, f.len);
  for (std::size_t i = 0; i < f.len && i < 8; ++i) {
    n += std::snprintf(buf + n, sizeof(buf) - static_cast<std::size_t>(n), " %02X", f.data[i]);
  }
  return buf;
}

// Receives one frame, waiting up to timeout_ms in total. Bounded however the bus behaves.
inline BusStatus receive_within(Bus& bus, TimedFrame& out, int timeout_ms) {
  const std::uint64_t deadline = monotonic_now_ns() + std::uint64_t(timeout_ms) * 1'000'000ULL;
  while (true) {
    const BusStatus st = bus.receive(out);
    if (st != BusStatus::kWouldBlock) return st;
    const std::uint64_t now = monotonic_now_ns();
    if (now >= deadline) return BusStatus::kWouldBlock;
    const auto left_ms = static_cast<int>((deadline - now) / 1'000'000ULL) + 1;
    bus.wait_readable(left_ms < 20 ? left_ms : 20);
  }
}

// Drains everything that arrives within quiet_ms; returns the frames.
inline std::vector<TimedFrame> drain(Bus& bus, int quiet_ms) {
  std::vector<TimedFrame> frames;
  TimedFrame tf{};
  for (int i = 0; i < 1'000'000; ++i) {
    if (receive_within(bus, tf, quiet_ms) != BusStatus::kOk) break;
    frames.push_back(tf);
  }
  return frames;
}

inline std::uint64_t random_u64() {
  std::uint64_t v = 0;
  if (getrandom(&v, sizeof(v), 0) != sizeof(v)) std::abort();
  return v;
}

// A multicast bus no other test run on this host uses: random group in 239.255.0.0/16 (bound to
// the group, so other groups on the same port do not mix in) and random port.
inline std::string unique_multicast_url() {
  const std::uint64_t r = random_u64();
  const unsigned a = static_cast<unsigned>(r & 0xFF);
  const unsigned b = static_cast<unsigned>((r >> 8) & 0xFF) | 1;  // never .0
  const unsigned port = 20000 + static_cast<unsigned>((r >> 16) % 40000);
  return "udp:239.255." + std::to_string(a) + "." + std::to_string(b) + ":" + std::to_string(port);
}

inline std::string unique_unicast_url() {
  const unsigned port = 20000 + static_cast<unsigned>(random_u64() % 40000);
  return "udp:127.0.0.1:" + std::to_string(port);
}

// A file in the test's temp dir, removed by the destructor.
class TempFile {
 public:
  explicit TempFile(const std::string& contents = "") {
    const char* dir = std::getenv("TMPDIR");
    std::string pattern = std::string(dir != nullptr ? dir : "/tmp") + "/boomdamp-bus-XXXXXX";
    std::vector<char> buf(pattern.begin(), pattern.end());
    buf.push_back('\0');
    const int fd = mkstemp(buf.data());
    if (fd < 0) std::abort();
    close(fd);
    path_ = buf.data();
    std::ofstream(path_) << contents;
  }
  ~TempFile() { std::remove(path_.c_str()); }
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;
  const std::string& path() const { return path_; }
  std::string read() const {
    std::ifstream in(path_);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }

 private:
  std::string path_;
};

inline std::vector<std::string> split_lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

}  // namespace boomdamp::bus::test
