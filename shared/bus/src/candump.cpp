// candump log lines: a hand-written parser (index checks only, no sscanf, no exceptions), so any
// byte string is either a LogLine or nullopt.
#include "boomdamp/bus/candump.hpp"

#include <cerrno>
#include <cstring>

#include "bus_internal.hpp"

namespace boomdamp::bus {
namespace {

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

bool is_space(char c) { return c == ' ' || c == '\t'; }

// A cursor over the line; every read is bounds-checked.
struct Cursor {
  std::string_view s;
  std::size_t i = 0;
  bool done() const { return i >= s.size(); }
  char peek() const { return done() ? '\0' : s[i]; }
  bool eat(char c) {
    if (done() || s[i] != c) return false;
    ++i;
    return true;
  }
  // Up to max_digits decimal digits into `value`, refusing overflow of uint64.
  bool decimal(std::size_t min_digits, std::size_t max_digits, std::uint64_t& value,
               std::size_t& digits) {
    value = 0;
    digits = 0;
    while (!done() && s[i] >= '0' && s[i] <= '9' && digits < max_digits) {
      const auto d = static_cast<std::uint64_t>(s[i] - '0');
      if (value > (UINT64_MAX - d) / 10) return false;
      value = value * 10 + d;
      ++i;
      ++digits;
    }
    return digits >= min_digits;
  }
};

}  // namespace

std::optional<LogLine> parse_candump_line(std::string_view line) noexcept {
  // Line ends: "\n", "\r\n"; canplayer ignores the rest of the line after the frame, and so do we
  // for whitespace-separated tokens (the direction flag of newer can-utils).
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.remove_suffix(1);
  Cursor c{line};
  LogLine out;

  // (SECONDS.MICROS)
  if (!c.eat('(')) return std::nullopt;
  std::uint64_t sec = 0, usec = 0;
  std::size_t digits = 0;
  if (!c.decimal(1, 20, sec, digits)) return std::nullopt;
  if (!c.eat('.')) return std::nullopt;
  if (!c.decimal(6, 6, usec, digits)) return std::nullopt;
  if (!c.eat(')')) return std::nullopt;
  if (sec > (UINT64_MAX - usec * 1000) / 1'000'000'000ULL) return std::nullopt;
  out.time_ns = sec * 1'000'000'000ULL + usec * 1000;

  // One or more blanks, the interface, one or more blanks.
  if (!is_space(c.peek())) return std::nullopt;
  while (is_space(c.peek())) ++c.i;
  const std::size_t iface_start = c.i;
  // Any printable non-blank ASCII: kernel interface names are freer than what we write.
  while (!c.done() && c.peek() > ' ' && c.peek() <= '~') ++c.i;
  out.iface = line.substr(iface_start, c.i - iface_start);
  if (out.iface.empty() || out.iface.size() > 15) return std::nullopt;
  if (!is_space(c.peek())) return std::nullopt;
  while (is_space(c.peek())) ++c.i;

  // ID: 3 hex digits (standard) or 8 (extended, or an error frame).
  const std::size_t id_start = c.i;
  std::uint32_t id = 0;
  while (!c.done() && hex_value(c.peek()) >= 0 && c.i - id_start < 8) {
    id = (id << 4) | static_cast<std::uint32_t>(hex_value(c.peek()));
    ++c.i;
  }
  const std::size_t id_digits = c.i - id_start;
  if (id_digits == 3) {
    if (id > kStandardIdMask) return std::nullopt;
    out.frame.id = id;
  } else if (id_digits == 8) {
    if ((id & kErrorFrameFlag) != 0) {
      // Error frames: CAN_ERR_FLAG plus class bits; EFF/RTR bits make no sense there.
      if ((id & ~(kErrorFrameFlag | kExtendedIdMask)) != 0) return std::nullopt;
      out.error_frame = true;
      out.frame.id = id;
    } else {
      if (id > kExtendedIdMask) return std::nullopt;
      out.frame.id = id | kExtendedIdFlag;
    }
  } else {
    return std::nullopt;
  }
  if (!c.eat('#')) return std::nullopt;
  if (c.peek() == '#') return std::nullopt;  // CAN FD ("123##1...")

  // DATA: "R" [dlc] for a remote request, else hex byte pairs, optionally '.'-separated.
  out.frame.len = 0;
  out.frame.data = {};
  if (c.peek() == 'R' || c.peek() == 'r') {
    if (out.error_frame) return std::nullopt;
    ++c.i;
    out.remote = true;
    if (!c.done() && c.peek() >= '0' && c.peek() <= '8') {
      out.frame.len = static_cast<std::uint8_t>(c.peek() - '0');
      ++c.i;
    }
  } else {
    bool after_dot = false;  // a '.' separates two bytes: never first, last or doubled
    while (!c.done() && !is_space(c.peek())) {
      if (c.peek() == '.') {
        if (out.frame.len == 0 || after_dot) return std::nullopt;
        after_dot = true;
        ++c.i;
        continue;
      }
      if (c.peek() == '_') break;  // len8_dlc suffix, checked below
      const int hi = hex_value(c.peek());
      if (hi < 0 || c.i + 1 >= line.size()) return std::nullopt;
      const int lo = hex_value(line[c.i + 1]);
      if (lo < 0 || out.frame.len >= 8) return std::nullopt;
      out.frame.data[out.frame.len++] = static_cast<std::uint8_t>((hi << 4) | lo);
      c.i += 2;
      after_dot = false;
    }
    if (after_dot) return std::nullopt;
    // Newer can-utils write a classic frame's DLC 9..15 (8 data bytes) as "_X"; we have no field
    // for it and keep the 8 bytes.
    if (c.peek() == '_') {
      ++c.i;
      const int dlc = hex_value(c.peek());
      if (out.frame.len != 8 || dlc < 9) return std::nullopt;
      ++c.i;
    }
  }

  // Whatever follows must be separated by a blank (e.g. " R" / " T" direction).
  if (!c.done() && !is_space(c.peek())) return std::nullopt;
  return out;
}

std::size_t format_candump_line(std::span<char> out, std::uint64_t time_ns, std::string_view iface,
                                const can::Frame& frame) noexcept {
  if (!detail::is_valid_iface_name(iface) || !is_valid_frame(frame)) return 0;
  // Formatted into a local buffer first, so `out` is untouched when it turns out too small.
  std::array<char, kMaxCandumpLineLength> buf{};
  std::size_t n = 0;
  const auto put = [&](char ch) { buf[n++] = ch; };
  const auto put_hex = [&](std::uint32_t v, int digits) {
    static constexpr char kHex[] = "0123456789ABCDEF";
    for (int d = digits - 1; d >= 0; --d) put(kHex[(v >> (4 * d)) & 0xFU]);
  };

  put('(');
  const std::uint64_t sec = time_ns / 1'000'000'000ULL;
  const std::uint64_t usec = (time_ns % 1'000'000'000ULL) / 1000;
  // At least 10 digits for the seconds, like candump's %010lu.
  std::array<char, 20> digits{};
  std::size_t nd = 0;
  std::uint64_t v = sec;
  do {
    digits[nd++] = static_cast<char>('0' + v % 10);
    v /= 10;
  } while (v != 0);
  while (nd < 10) digits[nd++] = '0';
  while (nd > 0) put(digits[--nd]);
  put('.');
  for (std::uint64_t div = 100000; div > 0; div /= 10)
    put(static_cast<char>('0' + usec / div % 10));
  put(')');
  put(' ');
  for (const char ch : iface) put(ch);
  put(' ');
  if ((frame.id & kExtendedIdFlag) != 0) {
    put_hex(frame.id & kExtendedIdMask, 8);
  } else {
    put_hex(frame.id, 3);
  }
  put('#');
  for (std::size_t i = 0; i < frame.len; ++i) put_hex(frame.data[i], 2);
  put('\n');
  if (n > out.size()) return 0;
  std::memcpy(out.data(), buf.data(), n);
  return n;
}

CandumpWriter::CandumpWriter(std::FILE* out)
    : out_(out),
      realtime_minus_monotonic_ns_(static_cast<std::int64_t>(detail::realtime_now_ns()) -
                                   static_cast<std::int64_t>(monotonic_now_ns())) {}

bool CandumpWriter::write(std::string_view iface, const TimedFrame& frame) {
  const auto t = static_cast<std::int64_t>(frame.rx_time_ns) + realtime_minus_monotonic_ns_;
  return write_raw(iface, frame.frame, t < 0 ? 0 : static_cast<std::uint64_t>(t));
}

bool CandumpWriter::write_raw(std::string_view iface, const can::Frame& frame,
                              std::uint64_t time_ns) {
  std::array<char, kMaxCandumpLineLength> line{};
  const std::size_t n = format_candump_line(line, time_ns, iface, frame);
  if (n == 0) {
    errno = EINVAL;
    return false;
  }
  if (std::fwrite(line.data(), 1, n, out_) != n) return false;
  ++lines_;
  return true;
}

bool CandumpWriter::flush() { return std::fflush(out_) == 0; }

}  // namespace boomdamp::bus
