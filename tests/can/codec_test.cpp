// Unit tests of the table-driven codec. Known vectors are computed by hand (bit layout) or taken
// from the CRC catalogue / AUTOSAR CRC library specification (CRC-8 SAE J1850), never from the
// code under test.
#include "boomdamp/can/codec.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string_view>
#include <tuple>
#include <type_traits>
#include <vector>

namespace boomdamp::can {
namespace {

using Bytes = std::array<std::uint8_t, 8>;

std::vector<std::uint8_t> ascii(std::string_view s) { return {s.begin(), s.end()}; }

// ---- CRC ----------------------------------------------------------------------------------------

TEST(Crc8J1850, CatalogueCheckValue) {
  // reveng CRC catalogue, CRC-8/SAE-J1850: check = 0x4b over "123456789".
  EXPECT_EQ(crc8_j1850(ascii("123456789")), 0x4B);
  static_assert(
      crc8_j1850(std::array<std::uint8_t, 9>{'1', '2', '3', '4', '5', '6', '7', '8', '9'}) == 0x4B);
}

TEST(Crc8J1850, AutosarVectors) {
  // AUTOSAR SWS CRC Library, CRC8 (SAE J1850) check values.
  struct Vector {
    std::vector<std::uint8_t> data;
    std::uint8_t crc;
  };
  const std::vector<Vector> vectors{
      {{0x00, 0x00, 0x00, 0x00}, 0x59},
      {{0xF2, 0x01, 0x83}, 0x37},
      {{0x0F, 0xAA, 0x00, 0x55}, 0x79},
      {{0x00, 0xFF, 0x55, 0x11}, 0xB8},
      {{0x33, 0x22, 0x55, 0xAA, 0xBB, 0xCC, 0xDD, 0xEE, 0xFF}, 0xCB},
      {{0x92, 0x6B, 0x55}, 0x8C},
      {{0xFF, 0xFF, 0xFF, 0xFF}, 0x74},
  };
  for (const Vector& v : vectors) EXPECT_EQ(crc8_j1850(v.data), v.crc);
}

TEST(Crc8J1850, IncrementalEqualsOneShot) {
  const auto data = ascii("123456789");
  const std::uint8_t reg = crc8_j1850_update(kCrc8J1850Init, std::span(data).first(4));
  EXPECT_EQ(crc8_j1850_update(reg, std::span(data).subspan(4)) ^ kCrc8J1850XorOut, 0x4B);
}

TEST(FrameCrc, CoversIdLittleEndianThenBytes1To7) {
  Frame frame{0x100, 8, {0xEE, 0x05, 0x6A, 0x18, 0xFF, 0xFF, 0x0F, 0x00}};
  // id 0x100 -> 00 01, then bytes 1..7; byte 0 (the CRC slot itself) is not covered.
  EXPECT_EQ(frame_crc(frame), crc8_j1850(std::vector<std::uint8_t>{0x00, 0x01, 0x05, 0x6A, 0x18,
                                                                   0xFF, 0xFF, 0x0F, 0x00}));
  const std::uint8_t crc = frame_crc(frame);
  frame.data[0] = 0x12;
  EXPECT_EQ(frame_crc(frame), crc);
  frame.id = 0x101;
  EXPECT_NE(frame_crc(frame), crc);
}

// ---- Bit layout ---------------------------------------------------------------------------------

TEST(Bits, IntelLayoutAcrossBytes) {
  Bytes data{};
  insert_bits(data, 12, 20, 0xABCDE);
  // Bit 12 is bit 4 of byte 1: low nibble E goes to byte 1's high nibble, then CD, then AB.
  EXPECT_EQ(data, (Bytes{0x00, 0xE0, 0xCD, 0xAB, 0, 0, 0, 0}));
  EXPECT_EQ(extract_bits(data, 12, 20), 0xABCDEU);
  insert_bits(data, 8, 4, 0x7);  // neighbour bits untouched
  EXPECT_EQ(data, (Bytes{0x00, 0xE7, 0xCD, 0xAB, 0, 0, 0, 0}));
  insert_bits(data, 12, 20, 0xFFFFFFFF);  // excess bits of the value are dropped
  EXPECT_EQ(data, (Bytes{0x00, 0xF7, 0xFF, 0xFF, 0, 0, 0, 0}));
  insert_bits(data, 0, 64, 0x0123456789ABCDEFULL);
  EXPECT_EQ(data, (Bytes{0xEF, 0xCD, 0xAB, 0x89, 0x67, 0x45, 0x23, 0x01}));
  EXPECT_EQ(extract_bits(data, 0, 64), 0x0123456789ABCDEFULL);
}

TEST(Bits, SignedRawSignExtends) {
  const SignalDesc& force = kCylStateSignals[3];  // ROD_FORCE 32|20@1-
  Bytes data{};
  insert_bits(data, 32, 20, 0xFFFFF);
  EXPECT_EQ(unpack_raw(data, force), -1);
  insert_bits(data, 32, 20, 0x80000);
  EXPECT_EQ(unpack_raw(data, force), -524288);
  insert_bits(data, 32, 20, 0x7FFFF);
  EXPECT_EQ(unpack_raw(data, force), 524287);
  EXPECT_EQ(raw_min(force), -524288);
  EXPECT_EQ(raw_max(force), 524287);
}

// The two frames below are worked out by hand from the DBC; the CRC from the J1850 definition.
TEST(Encode, CylStateMatchesHandComputedBytes) {
  // piston 1.0 m -> raw 100000 = 0x186A0 at bits 12..31; force -1 N -> 0xFFFFF at bits 32..51;
  // counter 5 at bits 8..11. CRC over 00 01 | 05 6A 18 FF FF 0F 00 = 0x7B.
  const Frame f = encode(CylState{.piston_position_m = 1.0, .rod_force_N = -1.0}, 5);
  EXPECT_EQ(f.id, 0x100U);
  EXPECT_EQ(f.len, 8);
  EXPECT_EQ(f.data, (Bytes{0x7B, 0x05, 0x6A, 0x18, 0xFF, 0xFF, 0x0F, 0x00}));
}

TEST(Encode, ValveCmdMatchesHandComputedBytes) {
  // enable 1 at bit 12, counter 15 -> byte 1 = 0x1F; command -0.5 -> raw -16384 = 0xC000.
  // CRC over 80 00 | 1F 00 C0 00 00 00 00 = 0xD5.
  const Frame f = encode(ValveCmd{.valve_enable = 1, .valve_command = -0.5}, 15);
  EXPECT_EQ(f.id, 0x080U);
  EXPECT_EQ(f.data, (Bytes{0xD5, 0x1F, 0x00, 0xC0, 0x00, 0x00, 0x00, 0x00}));
}

TEST(Encode, CounterIsTakenModulo16) {
  const CylPressures p{.supply_pressure_Pa = 1e6, .pressure_a_Pa = 2e6, .pressure_b_Pa = 3e6};
  for (unsigned c = 0; c < 256; ++c) {
    std::uint8_t counter = 0xAA;
    CylPressures out;
    ASSERT_EQ(decode(encode(p, static_cast<std::uint8_t>(c)), out, &counter), DecodeStatus::kOk);
    EXPECT_EQ(counter, c % 16);
  }
}

// ---- Physical <-> raw ---------------------------------------------------------------------------

TEST(PhysicalToRaw, RoundsHalfAwayFromZero) {
  const SignalDesc& cmd = kValveCmdSignals[3];  // factor 2^-15, exact halves representable
  const double q = cmd.factor;
  EXPECT_EQ(physical_to_raw(cmd, 1.4 * q).raw, 1);
  EXPECT_EQ(physical_to_raw(cmd, 1.5 * q).raw, 2);
  EXPECT_EQ(physical_to_raw(cmd, -1.5 * q).raw, -2);
  EXPECT_EQ(physical_to_raw(cmd, -1.4 * q).raw, -1);
  EXPECT_EQ(physical_to_raw(cmd, 1.5 * q).status, PackStatus::kOk);
}

TEST(PhysicalToRaw, SaturatesToRawRange) {
  const SignalDesc& pos = kCylStateSignals[2];  // PISTON_POSITION 20 bit unsigned, 1e-5 m
  EXPECT_EQ(physical_to_raw(pos, 20.0).raw, 1048575);
  EXPECT_EQ(physical_to_raw(pos, 20.0).status, PackStatus::kSaturated);
  EXPECT_EQ(physical_to_raw(pos, -0.001).raw, 0);
  EXPECT_EQ(physical_to_raw(pos, -0.001).status, PackStatus::kSaturated);
  EXPECT_EQ(physical_to_raw(pos, 1e308).raw, 1048575);  // overflows to inf inside: still clipped
  EXPECT_EQ(physical_to_raw(pos, -1e308).raw, 0);
  // Half a step past the top still rounds onto the top: rounding, not saturation.
  EXPECT_EQ(physical_to_raw(pos, 10.485754).raw, 1048575);
  EXPECT_EQ(physical_to_raw(pos, 10.485754).status, PackStatus::kOk);
}

TEST(PhysicalToRaw, NonFiniteSendsZeroAndSaysSo) {
  const SignalDesc& cmd = kValveCmdSignals[3];
  for (const double bad :
       {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
        -std::numeric_limits<double>::infinity()}) {
    const RawValue r = physical_to_raw(cmd, bad);
    EXPECT_EQ(r.raw, 0);
    EXPECT_EQ(r.status, PackStatus::kNotFinite);
  }
}

TEST(Encode, ReportsSaturatedAndNonFiniteFields) {
  EncodeReport report;
  const Frame f =
      encode(CylState{.piston_position_m = std::nan(""), .rod_force_N = 1e9}, 0, &report);
  EXPECT_EQ(report.non_finite_mask, std::uint64_t{1} << 2);  // PISTON_POSITION is signal 2
  EXPECT_EQ(report.saturated_mask, std::uint64_t{1} << 3);   // ROD_FORCE is signal 3
  EXPECT_FALSE(report.ok());
  CylState out;
  ASSERT_EQ(decode(f, out), DecodeStatus::kOk);
  EXPECT_EQ(out.piston_position_m, 0.0);
  EXPECT_EQ(out.rod_force_N, 524287.0);

  const Frame g = encode(ValveStatus{.valve_state = 200, .spool_position = -3.0}, 0, &report);
  EXPECT_EQ(report.saturated_mask, (std::uint64_t{1} << 2) | (std::uint64_t{1} << 3));
  EXPECT_EQ(report.non_finite_mask, 0U);
  ValveStatus status;
  ASSERT_EQ(decode(g, status), DecodeStatus::kOk);
  EXPECT_EQ(status.valve_state, 15);
  EXPECT_EQ(status.spool_position, -1.0);

  encode(ValveCmd{.valve_enable = 1, .valve_command = 0.5}, 0, &report);
  EXPECT_TRUE(report.ok());
}

// ---- Decode rejections --------------------------------------------------------------------------

class DecodeRejects : public ::testing::Test {
 protected:
  const CylState sentinel_{.piston_position_m = -123.0, .rod_force_N = -456.0};
  const Frame good_ = encode(CylState{.piston_position_m = 0.5, .rod_force_N = 1000.0}, 3);

  void ExpectRejected(const Frame& f, DecodeStatus expected) {
    CylState out = sentinel_;
    std::uint8_t counter = 99;
    EXPECT_EQ(decode(f, out, &counter), expected);
    EXPECT_EQ(out.piston_position_m, sentinel_.piston_position_m) << "out written on rejection";
    EXPECT_EQ(out.rod_force_N, sentinel_.rod_force_N);
    EXPECT_EQ(counter, 99) << "counter written on rejection";
  }
};

TEST_F(DecodeRejects, GoodFrameDecodes) {
  CylState out = sentinel_;
  std::uint8_t counter = 99;
  ASSERT_EQ(decode(good_, out, &counter), DecodeStatus::kOk);
  EXPECT_EQ(out.piston_position_m, 0.5);
  EXPECT_EQ(out.rod_force_N, 1000.0);
  EXPECT_EQ(counter, 3);
}

TEST_F(DecodeRejects, WrongId) {
  Frame f = good_;
  f.id = kValveCmdDesc.id;
  ExpectRejected(f, DecodeStatus::kWrongId);
}

TEST_F(DecodeRejects, WrongLength) {
  for (std::uint8_t len : {0, 1, 7}) {
    Frame f = good_;
    f.len = len;
    ExpectRejected(f, DecodeStatus::kWrongLength);
  }
}

TEST_F(DecodeRejects, EverySingleBitFlipFailsTheCrc) {
  for (unsigned bit = 0; bit < 64; ++bit) {
    Frame f = good_;
    f.data[bit / 8] = static_cast<std::uint8_t>(f.data[bit / 8] ^ (1U << (bit % 8)));
    ExpectRejected(f, DecodeStatus::kBadChecksum);
  }
}

TEST(Decode, CrcCatchesAFrameRelabelledToAnotherIdOfTheSameLength) {
  Frame f = encode(CylState{.piston_position_m = 0.5, .rod_force_N = 1000.0}, 3);
  f.id = kCylPressuresDesc.id;
  CylPressures out;
  EXPECT_EQ(decode(f, out), DecodeStatus::kBadChecksum);
}

// ---- Round trips for every message --------------------------------------------------------------

template <class Msg, class F>
void for_each_field(F&& f) {
  std::apply([&](const auto&... field) { (f(field), ...); }, MessageTraits<Msg>::kFields);
}

// Physical value the signal can actually carry nearest to `physical`.
double representable(const SignalDesc& s, double physical) {
  const double a = raw_to_physical(s, raw_min(s));
  const double b = raw_to_physical(s, raw_max(s));
  return std::clamp(physical, std::min(a, b), std::max(a, b));
}

template <class Msg>
class RoundTrip : public ::testing::Test {};

using AllMessages = ::testing::Types<CylState, CylPressures, ValveCmd, ValveStatus, DaemonHeartbeat,
                                     PumpState, BoomPose>;
static_assert(std::is_same_v<std::tuple<CylState, CylPressures, ValveCmd, ValveStatus,
                                        DaemonHeartbeat, PumpState, BoomPose>,
                             AllMessageTypes>,
              "a message was added to the DBC: add it to AllMessages here");
TYPED_TEST_SUITE(RoundTrip, AllMessages);

enum class Pick { kMin, kMax, kZero, kRandom };

template <class Msg>
void CheckRoundTrip(Pick pick, std::mt19937_64& rng) {
  const MessageDesc& desc = MessageTraits<Msg>::kDesc;
  Msg in{};
  std::vector<double> want(desc.signals.size(), 0.0);
  for_each_field<Msg>([&](const auto& field) {
    const SignalDesc& s = desc.signals[field.signal_index];
    double v = 0.0;
    switch (pick) {
      case Pick::kMin:
        v = s.min;
        break;
      case Pick::kMax:
        v = s.max;
        break;
      case Pick::kZero:
        v = std::clamp(0.0, s.min, s.max);
        break;
      case Pick::kRandom:
        v = std::uniform_real_distribution<double>(s.min, s.max)(rng);
        break;
    }
    using T = std::remove_cvref_t<decltype(in.*field.member)>;
    if constexpr (std::is_integral_v<T>) v = std::round(v);
    in.*field.member = static_cast<T>(v);
    want[field.signal_index] = v;
  });
  const std::uint8_t counter_in = static_cast<std::uint8_t>(rng() % 16);
  const Frame f = encode(in, counter_in);
  ASSERT_EQ(f.id, desc.id);
  ASSERT_EQ(f.len, desc.dlc);
  Msg out{};
  std::uint8_t counter = 0xFF;
  ASSERT_EQ(decode(f, out, &counter), DecodeStatus::kOk);
  EXPECT_EQ(counter, counter_in);
  for_each_field<Msg>([&](const auto& field) {
    const SignalDesc& s = desc.signals[field.signal_index];
    const double got = static_cast<double>(out.*field.member);
    const double asked = want[field.signal_index];
    // Within one quantum of what was asked (DBC max of a Q15 signal is one step past raw max) and
    // within half a quantum of the nearest value the signal can carry.
    EXPECT_LE(std::abs(got - asked), std::abs(s.factor)) << s.name << " asked " << asked;
    EXPECT_LE(std::abs(got - representable(s, asked)), 0.5 * std::abs(s.factor) * (1 + 1e-9))
        << s.name << " asked " << asked;
  });
}

TYPED_TEST(RoundTrip, MinMaxZero) {
  std::mt19937_64 rng(1);
  for (Pick p : {Pick::kMin, Pick::kMax, Pick::kZero}) CheckRoundTrip<TypeParam>(p, rng);
}

TYPED_TEST(RoundTrip, RandomValuesWithinAQuantum) {
  std::mt19937_64 rng(20240613);
  for (int i = 0; i < 2000; ++i) CheckRoundTrip<TypeParam>(Pick::kRandom, rng);
}

TYPED_TEST(RoundTrip, UnusedBitsAreZero) {
  const MessageDesc& desc = MessageTraits<TypeParam>::kDesc;
  std::uint64_t used = 0;
  for (const SignalDesc& s : desc.signals) used |= bit_mask(s.bit_length) << s.start_bit;
  // All bits set in every field's raw value: anything leaking outside a signal shows up.
  TypeParam in{};
  for_each_field<TypeParam>([&](const auto& field) {
    const SignalDesc& s = desc.signals[field.signal_index];
    in.*field.member = static_cast<std::remove_cvref_t<decltype(in.*field.member)>>(
        raw_to_physical(s, s.is_signed ? -1 : raw_max(s)));
  });
  EXPECT_EQ(load_le64(encode(in, 15).data) & ~used, 0U);
}

// ---- Table --------------------------------------------------------------------------------------

TEST(Table, FindMessageByIdAndEveryEntryValid) {
  for (const MessageDesc* desc : kAllMessages) {
    EXPECT_EQ(find_message(desc->id), desc);
    EXPECT_TRUE(is_valid_message(*desc)) << desc->name;
  }
  EXPECT_EQ(find_message(0x7FF), nullptr);
}

TEST(Table, ValidatorRejectsBrokenEntries) {
  constexpr std::array<SignalDesc, 3> overlap{{
      {"X_CRC", 0, 8, false, 1.0, 0.0, 0.0, 255.0, ""},
      {"X_COUNTER", 8, 4, false, 1.0, 0.0, 0.0, 15.0, ""},
      {"A", 11, 4, false, 1.0, 0.0, 0.0, 15.0, ""},
  }};
  static_assert(!is_valid_message({"X", 0x10, 8, 10, 50, 1, 0, overlap}));
  constexpr std::array<SignalDesc, 3> crc_not_byte0{{
      {"X_CRC", 8, 8, false, 1.0, 0.0, 0.0, 255.0, ""},
      {"X_COUNTER", 0, 4, false, 1.0, 0.0, 0.0, 15.0, ""},
      {"A", 16, 4, false, 1.0, 0.0, 0.0, 15.0, ""},
  }};
  static_assert(!is_valid_message({"X", 0x10, 8, 10, 50, 1, 0, crc_not_byte0}));
  constexpr std::array<SignalDesc, 3> ok{{
      {"X_CRC", 0, 8, false, 1.0, 0.0, 0.0, 255.0, ""},
      {"X_COUNTER", 8, 4, false, 1.0, 0.0, 0.0, 15.0, ""},
      {"A", 12, 4, false, 1.0, 0.0, 0.0, 15.0, ""},
  }};
  static_assert(is_valid_message({"X", 0x10, 8, 10, 50, 1, 0, ok}));
  static_assert(!is_valid_message({"X", 0x10, 1, 10, 50, 1, 0, ok}));   // does not fit 1 byte
  static_assert(!is_valid_message({"X", 0x10, 8, 10, 5, 1, 0, ok}));    // timeout < period
  static_assert(!is_valid_message({"X", 0x800, 8, 10, 50, 1, 0, ok}));  // not an 11-bit id
  SUCCEED();
}

}  // namespace
}  // namespace boomdamp::can
