// boomdamp-candump: records any bus in candump -L format, like can-utils' candump -L does for a
// SocketCAN interface, so the log replays with canplayer or boomdamp-canplayer.
//
//   boomdamp-candump URL [--out FILE] [--count N] [--duration S]
//
// Stops after N frames, after S seconds, on SIGINT/SIGTERM, or at the end of a replay: bus. Lines
// are flushed whenever the bus runs dry, so a killed recorder loses at most the current burst.
#include "boomdamp/bus/candump.hpp"

#include <getopt.h>
#include <signal.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string_view>

#include "boomdamp/bus/bus.hpp"

namespace {

volatile sig_atomic_t g_stop = 0;

void on_signal(int) { g_stop = 1; }

void usage(std::FILE* out) {
  std::fprintf(out,
               "Usage: boomdamp-candump URL [--out FILE] [--count N] [--duration S]\n"
               "Records the frames of a bus in candump -L format: (time) iface ID#DATA\n"
               "\n"
               "  URL                socketcan:IFACE | udp:ADDR:PORT | loopback[:NAME] |\n"
               "                     replay:FILE[?speed=N]\n"
               "  -o, --out FILE     write the log to FILE (default: standard output)\n"
               "  -n, --count N      stop after N frames\n"
               "  -d, --duration S   stop after S seconds (decimals allowed)\n"
               "  -h, --help         show this help\n"
               "\n"
               "Exit status: 0 when stopped by count, duration, a signal or the end of a replay;\n"
               "1 on an error; 2 on bad usage.\n");
}

template <class T>
bool parse_number(const char* text, T& value) {
  const std::string_view s(text);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
  return !s.empty() && ec == std::errc{} && end == s.data() + s.size();
}

}  // namespace

int main(int argc, char** argv) {
  const char* out_path = nullptr;
  std::uint64_t count = 0;  // 0: no limit
  double duration_s = 0;    // 0: no limit
  const option long_options[] = {{"out", required_argument, nullptr, 'o'},
                                 {"count", required_argument, nullptr, 'n'},
                                 {"duration", required_argument, nullptr, 'd'},
                                 {"help", no_argument, nullptr, 'h'},
                                 {nullptr, 0, nullptr, 0}};
  int opt = 0;
  while ((opt = getopt_long(argc, argv, "o:n:d:h", long_options, nullptr)) != -1) {
    switch (opt) {
      case 'o':
        out_path = optarg;
        break;
      case 'n':
        if (!parse_number(optarg, count) || count == 0) {
          std::fprintf(stderr, "boomdamp-candump: --count wants a whole number > 0, not '%s'\n",
                       optarg);
          return 2;
        }
        break;
      case 'd':
        if (!parse_number(optarg, duration_s) || !(duration_s > 0 && duration_s <= 1e9)) {
          std::fprintf(stderr, "boomdamp-candump: --duration wants seconds in (0, 1e9], not '%s'\n",
                       optarg);
          return 2;
        }
        break;
      case 'h':
        usage(stdout);
        return 0;
      default:
        usage(stderr);
        return 2;
    }
  }
  if (optind + 1 != argc) {
    std::fprintf(stderr, "boomdamp-candump: expected exactly one bus URL\n");
    usage(stderr);
    return 2;
  }
  const std::string_view url = argv[optind];
  const bool is_replay = url.substr(0, 7) == "replay:";

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  // No SA_RESTART: a signal must cut the wait short.
  if (sigaction(SIGINT, &sa, nullptr) != 0 || sigaction(SIGTERM, &sa, nullptr) != 0) {
    std::perror("boomdamp-candump: sigaction");
    return 1;
  }

  std::FILE* out = stdout;
  if (out_path != nullptr) {
    out = std::fopen(out_path, "w");
    if (out == nullptr) {
      std::fprintf(stderr, "boomdamp-candump: cannot create %s: %s\n", out_path,
                   std::strerror(errno));
      return 1;
    }
  }

  std::unique_ptr<boomdamp::bus::Bus> bus;
  try {
    bus = boomdamp::bus::open_bus(url);
  } catch (const boomdamp::bus::BusError& e) {
    std::fprintf(stderr, "boomdamp-candump: %s\n", e.what());
    return 1;
  }

  boomdamp::bus::CandumpWriter writer(out);
  const std::uint64_t start_ns = boomdamp::bus::monotonic_now_ns();
  const std::uint64_t end_ns =
      duration_s > 0 ? start_ns + static_cast<std::uint64_t>(duration_s * 1e9) : UINT64_MAX;
  bool reported_down = false;
  bool finished = false;
  int status = 0;
  while (g_stop == 0 && !finished) {
    const std::uint64_t now = boomdamp::bus::monotonic_now_ns();
    if (now >= end_ns) break;
    // Short waits, so the duration and signals are noticed even on a silent bus.
    const std::uint64_t left_ms = (end_ns - now) / 1'000'000 + 1;
    bus->wait_readable(static_cast<int>(left_ms < 100 ? left_ms : 100));
    boomdamp::bus::TimedFrame tf{};
    for (int burst = 0; burst < 10'000 && !finished; ++burst) {
      const boomdamp::bus::BusStatus st = bus->receive(tf);
      if (st == boomdamp::bus::BusStatus::kWouldBlock) break;
      if (st == boomdamp::bus::BusStatus::kOk) {
        reported_down = false;
        if (!writer.write(bus->name(), tf)) {
          std::perror("boomdamp-candump: write");
          return 1;
        }
        if (count != 0 && writer.lines_written() >= count) finished = true;
      } else if (st == boomdamp::bus::BusStatus::kBusOff) {
        std::fprintf(stderr, "boomdamp-candump: %.*s: bus-off\n",
                     static_cast<int>(bus->name().size()), bus->name().data());
      } else if (st == boomdamp::bus::BusStatus::kDown) {
        if (is_replay) {
          finished = true;  // end of the log
        } else if (!reported_down) {
          // Like candump: say so once and keep listening, the interface may come back.
          std::fprintf(stderr, "boomdamp-candump: %.*s: interface down\n",
                       static_cast<int>(bus->name().size()), bus->name().data());
          reported_down = true;
        }
        break;
      }
      // kError: an error frame or a bad read, already counted; the summary below reports it.
    }
    if (std::fflush(out) != 0) {
      std::perror("boomdamp-candump: write");
      return 1;
    }
  }

  const boomdamp::bus::BusStats s = bus->stats();
  if (s.rx_dropped != 0 || s.rx_errors != 0 || s.error_frames != 0) {
    std::fprintf(
        stderr,
        "boomdamp-candump: %llu frames; %llu dropped (receive queue full), %llu malformed, "
        "%llu error frames\n",
        static_cast<unsigned long long>(writer.lines_written()),
        static_cast<unsigned long long>(s.rx_dropped), static_cast<unsigned long long>(s.rx_errors),
        static_cast<unsigned long long>(s.error_frames));
  }
  if (out != stdout && std::fclose(out) != 0) {
    std::perror("boomdamp-candump: close");
    status = 1;
  }
  return status;
}
