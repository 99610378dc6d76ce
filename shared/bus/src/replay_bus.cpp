// replay:FILE[?speed=N]: a candump log as a bus. The whole log is read and parsed at open(), so
// receive() only compares the clock with a precomputed schedule.
//
// Frame i is due at open_time + (t_i - t_0) / speed on CLOCK_MONOTONIC; speed=0 makes every frame
// due at once. A timestamp earlier than its predecessor (a hand-merged log) is treated as equal to
// it, so the schedule never runs backwards. rx_time_ns is the scheduled time (the receive time for
// speed=0), which keeps the frames' spacing exact however late receive() is called. Remote and
// error frames in the log are skipped; lines that do not start with '(' are ignored, as canplayer
// does; any other line that does not parse fails open() with its line number.
//
// After the last frame receive() returns kDown: a recording does not come back. send() accepts and
// counts frames and throws them away, so a daemon can run against a recording unchanged.
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "boomdamp/bus/candump.hpp"
#include "bus_internal.hpp"

namespace boomdamp::bus::detail {
namespace {

struct ScheduledFrame {
  can::Frame frame;
  std::uint64_t offset_ns;  // after open, already divided by the speed
};

class ReplayBus final : public Bus {
 public:
  ReplayBus(std::vector<ScheduledFrame> frames, std::string name, bool as_fast_as_possible)
      : frames_(std::move(frames)),
        name_(std::move(name)),
        as_fast_as_possible_(as_fast_as_possible),
        start_ns_(monotonic_now_ns()) {}

  BusStatus send(const can::Frame& frame) override {
    if (!is_valid_frame(frame)) {
      tx_dropped_.add();
      return BusStatus::kError;
    }
    tx_.add();
    return BusStatus::kOk;
  }

  BusStatus receive(TimedFrame& out) override {
    const std::uint64_t now = monotonic_now_ns();
    for (int i = 0; i < 64; ++i) {
      if (next_ >= frames_.size()) return BusStatus::kDown;
      const ScheduledFrame& f = frames_[next_];
      const std::uint64_t due = start_ns_ + f.offset_ns;
      if (due > now) return BusStatus::kWouldBlock;
      ++next_;
      if (!filter_.accepts(f.frame.id)) continue;
      out.frame = f.frame;
      out.rx_time_ns = as_fast_as_possible_ ? now : due;
      rx_.add();
      return BusStatus::kOk;
    }
    return BusStatus::kWouldBlock;
  }

  int fd() const override { return -1; }

  bool wait_readable(int timeout_ms) override {
    if (next_ >= frames_.size()) return true;  // receive() has news: kDown
    const std::uint64_t due = start_ns_ + frames_[next_].offset_ns;
    const std::uint64_t now = monotonic_now_ns();
    if (due <= now) return true;
    if (timeout_ms < 0) {
      sleep_until_ns(due);
      return true;
    }
    const std::uint64_t limit = now + static_cast<std::uint64_t>(timeout_ms) * 1'000'000ULL;
    sleep_until_ns(std::min(due, limit));
    return due <= limit;
  }

  std::string_view name() const override { return name_; }

  BusStats stats() const override {
    BusStats s;
    s.tx = tx_.get();
    s.rx = rx_.get();
    s.tx_dropped = tx_dropped_.get();
    return s;
  }

  void set_filters(std::span<const std::uint32_t> ids) override { filter_.set(ids); }

 private:
  std::vector<ScheduledFrame> frames_;
  std::string name_;
  bool as_fast_as_possible_;
  std::uint64_t start_ns_;
  std::size_t next_ = 0;
  IdFilter filter_;
  Counter tx_, rx_, tx_dropped_;
};

double parse_speed(const std::string& url, std::string_view text) {
  double speed = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), speed);
  if (text.empty() || ec != std::errc{} || end != text.data() + text.size() ||
      !std::isfinite(speed) || (speed != 0 && speed < 1e-3) || speed < 0) {
    throw BusError(url + ": bad speed '" + std::string(text) +
                   "' (expected 0 = as fast as possible, or a factor >= 0.001)");
  }
  return speed;
}

}  // namespace

std::unique_ptr<Bus> open_replay(std::string_view url, std::string_view spec) {
  const std::string u(url);
  std::string_view path = spec;
  double speed = 1.0;
  if (const auto q = spec.rfind('?'); q != std::string_view::npos) {
    path = spec.substr(0, q);
    const std::string_view option = spec.substr(q + 1);
    if (option.substr(0, 6) != "speed=") {
      throw BusError(u + ": unknown option '" + std::string(option) + "' (expected ?speed=N)");
    }
    speed = parse_speed(u, option.substr(6));
  }
  if (path.empty()) throw BusError(u + ": expected replay:FILE[?speed=N]");

  const std::string file(path);
  // Owned, so an exception (bad_alloc) while reading cannot leak them.
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> in(std::fopen(file.c_str(), "re"),
                                                           &std::fclose);
  if (!in) throw BusError(u + ": " + errno_text("cannot open " + file, errno));
  std::vector<ScheduledFrame> frames;
  std::string name;
  std::uint64_t first_ns = 0;
  std::uint64_t last_ns = 0;
  bool have_first = false;
  std::size_t line_number = 0;
  char* raw = nullptr;  // POSIX getline(): any line length
  const std::unique_ptr<char*, void (*)(char**)> raw_owner(&raw, [](char** p) { std::free(*p); });
  std::size_t capacity = 0;
  ssize_t length = 0;
  std::string error;
  while (error.empty() && (length = getline(&raw, &capacity, in.get())) >= 0) {
    ++line_number;
    const std::string_view line(raw, static_cast<std::size_t>(length));
    if (line.empty() || line[0] != '(') continue;
    const auto parsed = parse_candump_line(line);
    if (!parsed) {
      std::string shown(line.substr(0, line.find_first_of("\r\n")));
      if (shown.size() > 80) shown = shown.substr(0, 80) + "...";
      error = "line " + std::to_string(line_number) + ": not a candump log line: '" + shown + "'";
      break;
    }
    if (!have_first) {
      have_first = true;
      first_ns = last_ns = parsed->time_ns;
      name = is_valid_iface_name(parsed->iface) ? std::string(parsed->iface) : "replay";
    }
    last_ns = std::max(last_ns, parsed->time_ns);
    if (parsed->remote || parsed->error_frame) continue;
    const double offset_ns = speed == 0 ? 0.0 : static_cast<double>(last_ns - first_ns) / speed;
    if (offset_ns > 1e18) {
      error = "line " + std::to_string(line_number) + ": more than 30 years after the first line";
      break;
    }
    frames.push_back({parsed->frame, static_cast<std::uint64_t>(std::llround(offset_ns))});
  }
  const bool read_error = std::ferror(in.get()) != 0;
  const int err = errno;
  if (!error.empty()) throw BusError(u + ": " + error);
  if (read_error) throw BusError(u + ": " + errno_text("reading " + file, err));
  if (name.empty()) name = "replay";
  return std::make_unique<ReplayBus>(std::move(frames), std::move(name), speed == 0);
}

}  // namespace boomdamp::bus::detail
