// boomdamp-canplayer: plays a candump log onto any bus in the log's own rhythm, like can-utils'
// canplayer does onto SocketCAN.
//
//   boomdamp-canplayer FILE --bus URL [--speed N]
//
// The timing is the replay: bus's (frames due at (t - t_first) / speed after start), so the tool
// and the transport cannot disagree about it. All interfaces of the log go to the one bus.
#include <getopt.h>
#include <signal.h>
#include <time.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <string_view>

#include "boomdamp/bus/bus.hpp"

namespace {

volatile sig_atomic_t g_stop = 0;

void on_signal(int) { g_stop = 1; }

// A full transmit queue is retried for this long before the player gives up.
constexpr int kSendRetryMs = 1000;

void usage(std::FILE* out) {
  std::fprintf(out,
               "Usage: boomdamp-canplayer FILE --bus URL [--speed N]\n"
               "Plays a candump log (candump -L / -l format) onto a bus.\n"
               "\n"
               "  FILE               the log: lines (time) iface ID#DATA\n"
               "  -b, --bus URL      socketcan:IFACE | udp:ADDR:PORT | loopback[:NAME]\n"
               "  -s, --speed N      time scale: 2 = twice as fast, 0 = as fast as possible\n"
               "                     (default 1)\n"
               "  -h, --help         show this help\n"
               "\n"
               "Exit status: 0 when the log was played, 1 on an error, 2 on bad usage.\n");
}

}  // namespace

int main(int argc, char** argv) {
  const char* bus_url = nullptr;
  std::string speed = "1";
  const option long_options[] = {{"bus", required_argument, nullptr, 'b'},
                                 {"speed", required_argument, nullptr, 's'},
                                 {"help", no_argument, nullptr, 'h'},
                                 {nullptr, 0, nullptr, 0}};
  int opt = 0;
  while ((opt = getopt_long(argc, argv, "b:s:h", long_options, nullptr)) != -1) {
    switch (opt) {
      case 'b':
        bus_url = optarg;
        break;
      case 's': {
        // Checked here for a usage error; the replay: URL checks the range again.
        double value = 0;
        const std::string_view s(optarg);
        const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
        if (s.empty() || ec != std::errc{} || end != s.data() + s.size() || !std::isfinite(value) ||
            value < 0) {
          std::fprintf(stderr, "boomdamp-canplayer: --speed wants a number >= 0, not '%s'\n",
                       optarg);
          return 2;
        }
        speed = optarg;
        break;
      }
      case 'h':
        usage(stdout);
        return 0;
      default:
        usage(stderr);
        return 2;
    }
  }
  if (optind + 1 != argc || bus_url == nullptr) {
    std::fprintf(stderr, "boomdamp-canplayer: expected a log FILE and --bus URL\n");
    usage(stderr);
    return 2;
  }

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  if (sigaction(SIGINT, &sa, nullptr) != 0 || sigaction(SIGTERM, &sa, nullptr) != 0) {
    std::perror("boomdamp-canplayer: sigaction");
    return 1;
  }

  std::unique_ptr<boomdamp::bus::Bus> out;
  std::unique_ptr<boomdamp::bus::Bus> log;
  try {
    // The output first: the schedule starts when the replay opens, and should not include the
    // time it takes to set up the output.
    out = boomdamp::bus::open_bus(bus_url);
    // Our "?speed=" is the last '?', so a '?' inside the file name stays part of it.
    log = boomdamp::bus::open_bus(std::string("replay:") + argv[optind] + "?speed=" + speed);
  } catch (const boomdamp::bus::BusError& e) {
    std::fprintf(stderr, "boomdamp-canplayer: %s\n", e.what());
    return 1;
  }

  boomdamp::bus::TimedFrame tf{};
  while (g_stop == 0) {
    // Short waits, so that a signal is noticed during a long gap in the log.
    log->wait_readable(100);
    const boomdamp::bus::BusStatus st = log->receive(tf);
    if (st == boomdamp::bus::BusStatus::kDown) break;  // end of the log
    if (st != boomdamp::bus::BusStatus::kOk) continue;
    boomdamp::bus::BusStatus sent = out->send(tf.frame);
    for (int retry = 0; sent == boomdamp::bus::BusStatus::kWouldBlock && retry < kSendRetryMs;
         ++retry) {
      const timespec one_ms{0, 1'000'000};
      nanosleep(&one_ms, nullptr);
      sent = out->send(tf.frame);
    }
    if (sent != boomdamp::bus::BusStatus::kOk) {
      std::fprintf(stderr, "boomdamp-canplayer: %s: send failed: %s%s\n", bus_url,
                   std::string(boomdamp::bus::to_string(sent)).c_str(),
                   sent == boomdamp::bus::BusStatus::kWouldBlock ? " (queue full for 1 s)" : "");
      return 1;
    }
  }
  return 0;
}
