// boomdamp-can-encode: encodes a fixed set of physical values with the real codec and prints the
// frames in candump -L format, for check_with_canmatrix.py to decode with an independent DBC
// reader (and for canplayer, to put them on a vcan bus by hand).
//   boomdamp-can-encode           frames, one per line: (t) vcan0 ID#DATA
//   boomdamp-can-encode --table   the compiled-in message table as JSON, to compare with the DBC
//
// The cases are duplicated on purpose in check_with_canmatrix.py, keyed by DBC signal name: the
// two lists are written independently, so a field bound to the wrong signal shows up. Change both.
// Each message's counter starts at 14 so that the wrap 15 -> 0 is in the output.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string_view>

#include "boomdamp/can/codec.hpp"

namespace {

using namespace boomdamp::can;

std::uint64_t g_time_us = 0;

template <Message Msg>
void emit(const Msg& msg, std::uint8_t& counter) {
  const Frame f = encode(msg, counter++);
  std::printf("(%llu.%06llu) vcan0 %03X#", static_cast<unsigned long long>(g_time_us / 1'000'000),
              static_cast<unsigned long long>(g_time_us % 1'000'000), static_cast<unsigned>(f.id));
  for (std::size_t i = 0; i < f.len; ++i) std::printf("%02X", f.data[i]);
  std::printf("\n");
  g_time_us += 1000;
}

void print_frames() {
  const double nan = std::nan("");
  std::uint8_t c = 14;
  emit(CylState{.piston_position_m = 0.0, .rod_force_N = 0.0}, c);
  emit(CylState{.piston_position_m = 2.0, .rod_force_N = 500000.0}, c);
  emit(CylState{.piston_position_m = 0.0, .rod_force_N = -500000.0}, c);
  emit(CylState{.piston_position_m = 1.23456, .rod_force_N = -12345.4}, c);
  emit(CylState{.piston_position_m = 0.7071068, .rod_force_N = 98765.6}, c);
  emit(CylState{.piston_position_m = 20.0, .rod_force_N = 1e9}, c);  // saturate high
  emit(CylState{.piston_position_m = nan, .rod_force_N = -1e9}, c);  // NaN -> 0, saturate low

  c = 14;
  emit(CylPressures{.supply_pressure_Pa = 0.0, .pressure_a_Pa = 0.0, .pressure_b_Pa = 0.0}, c);
  emit(CylPressures{.supply_pressure_Pa = 60e6, .pressure_a_Pa = 60e6, .pressure_b_Pa = 60e6}, c);
  emit(CylPressures{.supply_pressure_Pa = 21e6, .pressure_a_Pa = 12.3456e6, .pressure_b_Pa = 0.5e6},
       c);
  emit(CylPressures{.supply_pressure_Pa = -5e5, .pressure_a_Pa = 7e7, .pressure_b_Pa = 65.535e6},
       c);

  c = 14;
  emit(ValveCmd{.valve_enable = 0, .valve_command = 0.0}, c);
  emit(ValveCmd{.valve_enable = 1, .valve_command = 1.0}, c);  // one step past raw max
  emit(ValveCmd{.valve_enable = 1, .valve_command = -1.0}, c);
  emit(ValveCmd{.valve_enable = 1, .valve_command = 0.123456}, c);
  emit(ValveCmd{.valve_enable = 1, .valve_command = -0.5}, c);
  emit(ValveCmd{.valve_enable = 1, .valve_command = nan}, c);

  c = 14;
  emit(ValveStatus{.valve_state = 0, .spool_position = 0.0, .valve_fault_code = 0}, c);
  emit(ValveStatus{.valve_state = 1, .spool_position = 0.25, .valve_fault_code = 0}, c);
  emit(ValveStatus{.valve_state = 2, .spool_position = -0.99, .valve_fault_code = 255}, c);
  emit(ValveStatus{.valve_state = 15, .spool_position = 0.5, .valve_fault_code = 17}, c);

  c = 14;
  emit(DaemonHeartbeat{.daemon_state = 0, .daemon_fault_code = 0, .loop_overruns = 0}, c);
  emit(DaemonHeartbeat{.daemon_state = 1, .daemon_fault_code = 0, .loop_overruns = 1234}, c);
  emit(DaemonHeartbeat{.daemon_state = 2, .daemon_fault_code = 42, .loop_overruns = 65535}, c);

  c = 14;
  emit(PumpState{.pumping = 0,
                 .line_filled = 0,
                 .stroke_count = 0,
                 .delivery_rate_m3_per_h = 0.0,
                 .concrete_pressure_Pa = 0.0},
       c);
  emit(PumpState{.pumping = 1,
                 .line_filled = 1,
                 .stroke_count = 255,
                 .delivery_rate_m3_per_h = 160.0,
                 .concrete_pressure_Pa = 8.5e6},
       c);
  emit(PumpState{.pumping = 1,
                 .line_filled = 0,
                 .stroke_count = 17,
                 .delivery_rate_m3_per_h = 1000.0,
                 .concrete_pressure_Pa = -1.0},  // saturate
       c);

  c = 14;
  emit(BoomPose{.inclination_a_deg = 0.0,
                .inclination_b_deg = 0.0,
                .inclination_c_deg = 0.0,
                .inclination_d_deg = 0.0},
       c);
  emit(BoomPose{.inclination_a_deg = 45.0,
                .inclination_b_deg = 12.35,
                .inclination_c_deg = -7.5,
                .inclination_d_deg = -90.0},
       c);
  emit(BoomPose{.inclination_a_deg = 180.0,
                .inclination_b_deg = -180.0,
                .inclination_c_deg = 300.0,
                .inclination_d_deg = -300.0},  // saturate
       c);
}

void print_json_string(std::string_view s) {
  std::putchar('"');
  for (const char ch : s) {
    if (ch == '"' || ch == '\\') std::putchar('\\');
    std::putchar(ch);
  }
  std::putchar('"');
}

void print_table() {
  std::printf("[\n");
  for (std::size_t m = 0; m < kAllMessages.size(); ++m) {
    const MessageDesc& d = *kAllMessages[m];
    std::printf("  {\"name\": ");
    print_json_string(d.name);
    std::printf(", \"id\": %u, \"dlc\": %u, \"period_ms\": %u, \"timeout_ms\": %u, ",
                static_cast<unsigned>(d.id), static_cast<unsigned>(d.dlc),
                static_cast<unsigned>(d.period_ms), static_cast<unsigned>(d.timeout_ms));
    std::printf("\"counter_signal\": ");
    print_json_string(d.signals[d.counter_signal].name);
    std::printf(", \"crc_signal\": ");
    print_json_string(d.signals[d.crc_signal].name);
    std::printf(", \"signals\": [\n");
    for (std::size_t i = 0; i < d.signals.size(); ++i) {
      const SignalDesc& s = d.signals[i];
      std::printf("    {\"name\": ");
      print_json_string(s.name);
      std::printf(
          ", \"start_bit\": %u, \"bit_length\": %u, \"is_signed\": %s, \"factor\": %.17g, "
          "\"offset\": %.17g, \"min\": %.17g, \"max\": %.17g, \"unit\": ",
          static_cast<unsigned>(s.start_bit), static_cast<unsigned>(s.bit_length),
          s.is_signed ? "true" : "false", s.factor, s.offset, s.min, s.max);
      print_json_string(s.unit);
      std::printf("}%s\n", i + 1 < d.signals.size() ? "," : "");
    }
    std::printf("  ]}%s\n", m + 1 < kAllMessages.size() ? "," : "");
  }
  std::printf("]\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 1) {
    print_frames();
  } else if (argc == 2 && std::strcmp(argv[1], "--table") == 0) {
    print_table();
  } else {
    std::fprintf(stderr, "usage: %s [--table]\n", argv[0]);
    return 2;
  }
  if (std::fflush(stdout) != 0) {
    std::perror("boomdamp-can-encode: stdout");
    return 1;
  }
  return 0;
}
