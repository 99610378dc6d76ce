// candump log lines: parse, format, round trip, rejection of malformed input, a mutation fuzz, the
// writer, and interoperability with the can-utils tools installed here.
#include "boomdamp/bus/candump.hpp"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "test_util.hpp"

namespace boomdamp::bus {
namespace {

using test::make_frame;
using test::same_frame;

std::string format(std::uint64_t t, std::string_view iface, const can::Frame& f) {
  std::array<char, kMaxCandumpLineLength> buf{};
  const std::size_t n = format_candump_line(buf, t, iface, f);
  return std::string(buf.data(), n);
}

// ---- Parsing ---------------------------------------------------------------------------------

TEST(CandumpParse, StandardFrame) {
  const auto l = parse_candump_line("(1700000000.123456) vcan0 100#0011223344556677");
  ASSERT_TRUE(l);
  EXPECT_EQ(l->time_ns, 1'700'000'000'123'456'000ULL);
  EXPECT_EQ(l->iface, "vcan0");
  EXPECT_TRUE(
      same_frame(l->frame, make_frame(0x100, {0, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77})));
  EXPECT_FALSE(l->remote);
  EXPECT_FALSE(l->error_frame);
}

TEST(CandumpParse, ExtendedEmptyLowercaseAndSeparators) {
  auto l = parse_candump_line("(1700000000.000001) can1 12345678#DEADBEEF\n");
  ASSERT_TRUE(l);
  EXPECT_EQ(l->frame.id, 0x12345678U | kExtendedIdFlag);
  EXPECT_EQ(l->frame.len, 4);
  EXPECT_EQ(l->time_ns, 1'700'000'000'000'001'000ULL);

  l = parse_candump_line("(1700000000.000001) can1 00000123#\r\n");
  ASSERT_TRUE(l);
  EXPECT_EQ(l->frame.id, 0x123U | kExtendedIdFlag) << "8 digits mean extended, even if small";
  EXPECT_EQ(l->frame.len, 0);

  l = parse_candump_line("(0000000000.000000) x 7ff#deadbeef");
  ASSERT_TRUE(l);
  EXPECT_TRUE(same_frame(l->frame, make_frame(0x7FF, {0xDE, 0xAD, 0xBE, 0xEF})));

  l = parse_candump_line("(1.000000) vcan0 123#11.22.33.44.55.66.77.88");  // lib.c's separator
  ASSERT_TRUE(l);
  EXPECT_TRUE(
      same_frame(l->frame, make_frame(0x123, {0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88})));
  EXPECT_EQ(l->time_ns, 1'000'000'000ULL);
}

TEST(CandumpParse, RemoteErrorDirectionAndLen8Dlc) {
  auto l = parse_candump_line("(1700000000.123456) vcan0 123#R");
  ASSERT_TRUE(l);
  EXPECT_TRUE(l->remote);
  EXPECT_EQ(l->frame.len, 0);
  l = parse_candump_line("(1700000000.123456) vcan0 12345678#R5");
  ASSERT_TRUE(l);
  EXPECT_TRUE(l->remote);
  EXPECT_EQ(l->frame.len, 5);
  EXPECT_EQ(l->frame.id, 0x12345678U | kExtendedIdFlag);

  l = parse_candump_line("(1700000000.123456) vcan0 20000004#0004000000000000");
  ASSERT_TRUE(l);
  EXPECT_TRUE(l->error_frame);
  EXPECT_EQ(l->frame.id, 0x20000004U);
  EXPECT_EQ(l->frame.data[1], 0x04);

  // asc2log (and newer candump -x) append the direction; canplayer ignores it.
  l = parse_candump_line("(1797147272.693847) can0 100#0011223344556677 R");
  ASSERT_TRUE(l);
  EXPECT_EQ(l->frame.len, 8);
  l = parse_candump_line("(1797147272.893847) can0 123#R T\n");
  ASSERT_TRUE(l);
  EXPECT_TRUE(l->remote);

  l = parse_candump_line("(1.000000) can0 123#1122334455667788_C");
  ASSERT_TRUE(l);
  EXPECT_EQ(l->frame.len, 8);
}

TEST(CandumpParse, RejectsMalformedLines) {
  const std::string t = "(1700000000.123456) vcan0 ";
  const std::vector<std::string> bad = {
      "",
      "(",
      "()",
      "(1700000000.123456)",
      "(1700000000.123456) vcan0",
      t,
      t + "100",
      t + "#00",
      "1700000000.123456 vcan0 100#00",   // no parentheses
      "(1700000000.123456)vcan0 100#00",  // no blank after the time
      "(1700000000.123456) vcan0100#00",  // no blank after the interface
      "(1700000000.12345) vcan0 100#00",  // 5 decimals
      "(1700000000.1234567) vcan0 100#00",
      "(1700000000) vcan0 100#00",
      "(.123456) vcan0 100#00",
      "(17000x0000.123456) vcan0 100#00",
      "(-1.123456) vcan0 100#00",
      "(99999999999999999999.999999) vcan0 100#00",  // overflows u64 ns
      "(18446744074.000000) vcan0 100#00",           // just over
      "(1700000000.123456) averyveryverylongname 100#00",
      t + "10#00",         // 2 digits
      t + "1000#00",       // 4 digits
      t + "1234567#00",    // 7 digits
      t + "123456789#00",  // 9 digits
      t + "800#00",        // > 0x7FF with 3 digits
      t + "40000000#00",   // RTR flag in an 8-digit id
      t + "80000000#00",   // EFF flag in an 8-digit id
      t + "E0000000#00",
      t + "100#0",
      t + "100#001",
      t + "100#GG",
      t + "100#0G",
      t + "100#001122334455667788",  // 9 bytes
      t + "100##1001122",            // CAN FD
      t + "100##0",
      t + "100#.00",
      t + "100#00.",
      t + "100#00..11",
      t + "100#00x",
      t + "100#R9",
      t + "100#RR",
      t + "100#R00",
      t + "100#0011_C",              // len8 dlc needs 8 bytes
      t + "100#1122334455667788_8",  // and DLC 9..F
      t + "100#1122334455667788_",
      t + "20000004#R",
      t + "100#00" + std::string(1, '\0'),
      t + "100 #00",
      t + "100#00\x01",
      "(1700000000.123456) vcan0 100#00\n\n(1700000000.123456) vcan0 100#00",
  };
  for (const auto& line : bad) EXPECT_FALSE(parse_candump_line(line)) << "accepted: " << line;
}

// Sample lines in the forms the can-utils documentation and lib.h comments give.
TEST(CandumpParse, AcceptsCanUtilsDocumentedForms) {
  for (const char* line : {
           "(1436509052.249713) vcan0 44C#2FAB5D3F2BC54A05",
           "(1436509052.250413) vcan0 13E#",
           "(1436509052.251167) vcan0 1B0#2A70E7",
           "(1436509052.258391) vcan0 0E6#3F5C6E0A44D27C5F",
           "(1436509052.266201) vcan0 17CCD5F2#BD32",
           "(0000000000.000000) can0 5A1#11.2233.44556677.88",
           "(1578488016.113924) can0 123#R",
           "(1578488016.113924) can0 12345678#R",
           "(1578488016.113924) can0 00000123#11223344",
           "(1578488016.113924) can0 32345678#112233",
       }) {
    EXPECT_TRUE(parse_candump_line(line)) << line;
  }
}

// ---- Formatting ------------------------------------------------------------------------------

TEST(CandumpFormat, MatchesCandumpOutput) {
  EXPECT_EQ(format(1'700'000'000'123'456'000ULL, "vcan0",
                   make_frame(0x100, {0x00, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77})),
            "(1700000000.123456) vcan0 100#0011223344556677\n");
  EXPECT_EQ(format(1'000'001'999ULL, "can0", make_frame(0x1, {0xAB})),
            "(0000000001.000001) can0 001#AB\n");  // truncated to µs, %010 seconds, 3-digit id
  EXPECT_EQ(format(0, "can0", make_frame(0x123 | kExtendedIdFlag, {})),
            "(0000000000.000000) can0 00000123#\n");
  EXPECT_EQ(
      format(18'446'744'073'709'551'615ULL, "udp42000",
             make_frame(kExtendedIdFlag | kExtendedIdMask, {0xFF, 0, 0xFF, 0, 0xFF, 0, 0xFF, 0})),
      "(18446744073.709551) udp42000 1FFFFFFF#FF00FF00FF00FF00\n");
}

TEST(CandumpFormat, RefusesWhatWouldNotParse) {
  std::array<char, kMaxCandumpLineLength> buf{};
  const can::Frame ok = make_frame(0x1, {1});
  EXPECT_EQ(format_candump_line(buf, 0, "", ok), 0U);
  EXPECT_EQ(format_candump_line(buf, 0, "a b", ok), 0U);
  EXPECT_EQ(format_candump_line(buf, 0, "sixteen_chars_xx", ok), 0U);
  EXPECT_EQ(format_candump_line(buf, 0, "can0", make_frame(0x800, {})), 0U);
  can::Frame nine = ok;
  nine.len = 9;
  EXPECT_EQ(format_candump_line(buf, 0, "can0", nine), 0U);
  std::array<char, 10> small{};
  EXPECT_EQ(format_candump_line(small, 0, "can0", ok), 0U);
  EXPECT_EQ(small, (std::array<char, 10>{})) << "wrote into a buffer that was too small";
}

TEST(CandumpFormat, RandomFramesRoundTrip) {
  std::mt19937_64 rng(12345);
  for (int i = 0; i < 20'000; ++i) {
    can::Frame f{};
    const bool ext = (rng() & 1) != 0;
    f.id = ext ? (static_cast<std::uint32_t>(rng()) & kExtendedIdMask) | kExtendedIdFlag
               : static_cast<std::uint32_t>(rng()) & kStandardIdMask;
    f.len = static_cast<std::uint8_t>(rng() % 9);
    for (auto& b : f.data) b = static_cast<std::uint8_t>(rng());
    const std::uint64_t t = (rng() % 10'000'000'000'000'000ULL) / 1000 * 1000;  // µs resolution
    const std::string line = format(t, "vcan0", f);
    const auto back = parse_candump_line(line);
    ASSERT_TRUE(back) << line;
    EXPECT_EQ(back->time_ns, t);
    EXPECT_EQ(back->iface, "vcan0");
    ASSERT_TRUE(same_frame(back->frame, f)) << line;
    for (std::size_t k = back->frame.len; k < 8; ++k) ASSERT_EQ(back->frame.data[k], 0);
  }
}

// Mutations of valid lines and random bytes: never a crash, and whatever is accepted is a sane
// frame that formats back to an accepted line with the same content.
TEST(CandumpParse, MutationFuzzKeepsInvariants) {
  std::mt19937_64 rng(777);
  const std::vector<std::string> seeds = {
      "(1700000000.123456) vcan0 100#0011223344556677",
      "(1700000000.123456) can1 12345678#DEADBEEF", "(1700000000.123456) vcan0 123#R5",
      "(1700000000.123456) vcan0 20000004#0004000000000000", "(1.000000) x 7FF#11.22 R"};
  const std::string alphabet = "0123456789ABCDEFabcdefRr#.() _\t\r\nxG-";
  std::uint64_t accepted = 0;
  for (int i = 0; i < 200'000; ++i) {
    std::string s = seeds[rng() % seeds.size()];
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits; ++e) {
      const std::size_t at = s.empty() ? 0 : rng() % s.size();
      switch (rng() % 4) {
        case 0:
          if (!s.empty()) s[at] = alphabet[rng() % alphabet.size()];
          break;
        case 1:
          if (!s.empty()) s.erase(at, 1);
          break;
        case 2:
          s.insert(at, 1, alphabet[rng() % alphabet.size()]);
          break;
        default:
          if (!s.empty()) s[at] = static_cast<char>(rng());
          break;
      }
    }
    if (i % 10 == 0) {  // plain random bytes too
      s.resize(rng() % 80);
      for (char& ch : s) ch = static_cast<char>(rng());
    }
    const auto l = parse_candump_line(s);
    if (!l) continue;
    ++accepted;
    ASSERT_LE(l->frame.len, 8) << s;
    ASSERT_FALSE(l->iface.empty());
    ASSERT_GE(l->iface.data(), s.data());
    ASSERT_LE(l->iface.data() + l->iface.size(), s.data() + s.size());
    if (l->remote || l->error_frame) continue;
    ASSERT_TRUE(is_valid_frame(l->frame)) << s;
    const std::string again = format(l->time_ns, l->iface, l->frame);
    if (again.empty()) continue;  // an interface name the writer will not produce
    const auto l2 = parse_candump_line(again);
    ASSERT_TRUE(l2) << again;
    ASSERT_TRUE(same_frame(l2->frame, l->frame)) << s;
    ASSERT_EQ(l2->time_ns, l->time_ns);
  }
  EXPECT_GT(accepted, 1000U) << "the fuzz hardly reached the accepting paths";
}

// ---- Writer ----------------------------------------------------------------------------------

TEST(CandumpWriter, WritesWallClockLinesThatParse) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  CandumpWriter w(f);
  const std::uint64_t mono = monotonic_now_ns();
  ASSERT_TRUE(w.write("vcan0", {make_frame(0x10, {1, 2}), mono}));
  ASSERT_TRUE(w.write("vcan0", {make_frame(0x11, {}), mono + 1'500'000}));
  ASSERT_TRUE(w.write_raw("can9", make_frame(0x12, {3}), 42'000'000'000ULL));
  EXPECT_FALSE(w.write("bad name", {make_frame(0x10, {}), mono}));
  EXPECT_EQ(w.lines_written(), 3U);
  ASSERT_TRUE(w.flush());
  std::rewind(f);
  char line[128];
  std::vector<LogLine> lines;
  std::vector<std::string> texts;
  while (std::fgets(line, sizeof(line), f) != nullptr) texts.emplace_back(line);
  std::fclose(f);
  ASSERT_EQ(texts.size(), 3U);
  for (const auto& t : texts) {
    const auto l = parse_candump_line(t);
    ASSERT_TRUE(l) << t;
    lines.push_back(*l);
  }
  timespec now{};
  clock_gettime(CLOCK_REALTIME, &now);
  const auto wall_s = static_cast<std::uint64_t>(now.tv_sec);
  EXPECT_NEAR(static_cast<double>(lines[0].time_ns / 1'000'000'000ULL), static_cast<double>(wall_s),
              5.0)
      << "timestamps should be wall-clock like candump's";
  EXPECT_EQ(lines[1].time_ns - lines[0].time_ns, 1'500'000U);
  EXPECT_EQ(lines[2].time_ns, 42'000'000'000ULL);
  EXPECT_EQ(texts[2], "(0000000042.000000) can9 012#03\n");
}

// ---- can-utils interop -----------------------------------------------------------------------

bool have_program(const char* name) {
  const std::string cmd = std::string("command -v ") + name + " >/dev/null 2>&1";
  return std::system(cmd.c_str()) == 0;
}

std::string run(const std::string& cmd, int& exit_code) {
  std::string out;
  std::FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) {
    exit_code = -1;
    return out;
  }
  char buf[4096];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof(buf), p)) > 0) out.append(buf, n);
  const int status = pclose(p);
  exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return out;
}

std::vector<can::Frame> interop_frames() {
  return {make_frame(0x100, {0x00, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77}),
          make_frame(0x7FF, {}),
          make_frame(0x001, {0xAB}),
          make_frame(kExtendedIdFlag | 0x12345678, {0xDE, 0xAD, 0xBE, 0xEF}),
          make_frame(kExtendedIdFlag | 0x7, {1, 2, 3}),
          make_frame(0x321, {0xFF, 0xFE, 0xFD, 0xFC, 0xFB})};
}

std::string our_log() {
  std::string log;
  std::uint64_t t = 1'700'000'000'000'000'000ULL;
  for (const auto& f : interop_frames()) {
    log += format(t, "vcan0", f);
    t += 10'000'000;
  }
  return log;
}

// log2long decodes a log with can-utils' own parser (parse_canframe): our lines must read back as
// the frames we wrote.
TEST(CandumpInterop, Log2LongReadsOurLog) {
  if (!have_program("log2long")) GTEST_SKIP() << "can-utils log2long not installed";
  test::TempFile log(our_log());
  int code = 0;
  const std::string out = run("log2long < " + log.path(), code);
  ASSERT_EQ(code, 0);
  const auto lines = test::split_lines(out);
  const auto frames = interop_frames();
  ASSERT_EQ(lines.size(), frames.size()) << out;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    // "(1700000000.000000)  vcan0       100   [8]  00 11 22 ..."
    std::istringstream in(lines[i]);
    std::string stamp, iface, id, len;
    in >> stamp >> iface >> id >> len;
    EXPECT_EQ(iface, "vcan0");
    EXPECT_EQ(std::stoul(id, nullptr, 16), frames[i].id & kExtendedIdMask) << lines[i];
    EXPECT_EQ(len, "[" + std::to_string(frames[i].len) + "]") << lines[i];
    for (std::size_t k = 0; k < frames[i].len; ++k) {
      std::string byte;
      in >> byte;
      EXPECT_EQ(std::stoul(byte, nullptr, 16), frames[i].data[k]) << lines[i];
    }
  }
}

// log2asc then asc2log: the second produces candump log lines written by can-utils itself
// (with a direction suffix); ours must parse them back to the same frames.
TEST(CandumpInterop, ParsesLinesWrittenByAsc2log) {
  if (!have_program("log2asc") || !have_program("asc2log")) {
    GTEST_SKIP() << "can-utils log2asc/asc2log not installed";
  }
  test::TempFile log(our_log());
  test::TempFile asc;
  int code = 0;
  run("log2asc -I " + log.path() + " -O " + asc.path() + " vcan0 2>/dev/null", code);
  ASSERT_EQ(code, 0);
  const std::string out = run("asc2log -I " + asc.path() + " 2>/dev/null", code);
  ASSERT_EQ(code, 0);
  const auto lines = test::split_lines(out);
  const auto frames = interop_frames();
  ASSERT_EQ(lines.size(), frames.size()) << out;
  std::uint64_t first = 0;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto l = parse_candump_line(lines[i]);
    ASSERT_TRUE(l) << "can-utils wrote a line we reject: " << lines[i];
    EXPECT_TRUE(same_frame(l->frame, frames[i])) << lines[i];
    if (i == 0) first = l->time_ns;
    EXPECT_EQ(l->time_ns - first, i * 10'000'000ULL) << "relative timing kept";
  }
}

}  // namespace
}  // namespace boomdamp::bus
