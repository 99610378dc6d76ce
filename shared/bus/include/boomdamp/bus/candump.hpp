// can-utils' log format, so that our recordings replay with canplayer and candump's with ours:
//
//   (1700000000.123456) vcan0 100#0011223344556677
//   (1700000000.123456) vcan0 12345678#DEADBEEF          extended id: 8 hex digits
//   (1700000000.123456) vcan0 123#R                      remote request (R5: with DLC 5)
//   (1700000000.123456) vcan0 20000004#0004000000000000  error frame (CAN_ERR_FLAG in the id)
//
// That is what `candump -L` prints and `candump -l` writes to its file. Newer can-utils may add a
// direction token (" R"/" T", as asc2log does) after the frame; it is accepted and ignored, as
// canplayer does. CAN FD lines ("123##1...") are not classic frames and are rejected.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <optional>
#include <span>
#include <string_view>

#include "boomdamp/bus/bus.hpp"
#include "boomdamp/can/codec.hpp"

namespace boomdamp::bus {

struct LogLine {
  std::uint64_t time_ns = 0;  // the timestamp as written (µs resolution), seconds * 1e9 + ns
  std::string_view iface;     // points into the parsed line
  can::Frame frame{};         // id with kExtendedIdFlag for 8-digit ids; for an error frame the
                              // id keeps CAN_ERR_FLAG (0x20000000) and the class bits
  bool remote = false;        // RTR frame: frame.len is its DLC, data all zero
  bool error_frame = false;   // CAN_ERR_FLAG set in an 8-digit id
};

inline constexpr std::uint32_t kErrorFrameFlag = 0x2000'0000U;  // CAN_ERR_FLAG

// Parses one line (a trailing "\n" or "\r\n" is allowed). Returns nullopt for anything that is not
// a well-formed classic-CAN log line: wrong timestamp (it must have exactly 6 decimals, as
// canplayer reads them as microseconds), empty or spaced interface, id not 3 or 8 hex digits or out
// of range, odd or non-hex data, more than 8 bytes, CAN FD. Never throws, never reads outside
// `line`, no allocation: fuzz-safe.
std::optional<LogLine> parse_candump_line(std::string_view line) noexcept;

// The longest line format_candump_line() can produce, without the '\0'.
// "(" 11-digit seconds "." 6 decimals ")", space, interface, space, id, '#', data, newline.
inline constexpr std::size_t kMaxCandumpLineLength =
    (1 + 11 + 1 + 6 + 1) + 1 + 15 + 1 + 8 + 1 + 16 + 1;

// Formats `(SSSSSSSSSS.UUUUUU) IFACE ID#DATA\n` into `out` (no '\0' is written) and returns the
// length, or 0 if `out` is too small or the interface is not 1..15 characters of [A-Za-z0-9_.-].
// Data frames only: the frame must satisfy is_valid_frame(). No allocation: usable on any thread.
std::size_t format_candump_line(std::span<char> out, std::uint64_t time_ns, std::string_view iface,
                                const can::Frame& frame) noexcept;

// Writes candump -L lines to a stdio stream (not owned). For non-RT threads: the stream's locking
// and buffering are stdio's. Received TimedFrames carry CLOCK_MONOTONIC times; the writer adds the
// CLOCK_REALTIME - CLOCK_MONOTONIC offset taken once at construction, so the log has wall-clock
// timestamps like candump's and the gaps between lines are exactly the monotonic ones.
class CandumpWriter {
 public:
  explicit CandumpWriter(std::FILE* out);

  // False on an I/O error (errno set by stdio) or a frame/interface that cannot be formatted.
  bool write(std::string_view iface, const TimedFrame& frame);
  // time_ns as it should appear in the log (e.g. a LogLine's).
  bool write_raw(std::string_view iface, const can::Frame& frame, std::uint64_t time_ns);
  bool flush();

  std::uint64_t lines_written() const { return lines_; }

 private:
  std::FILE* out_;
  std::int64_t realtime_minus_monotonic_ns_;
  std::uint64_t lines_ = 0;
};

}  // namespace boomdamp::bus
