#include "boomdamp/bus/udp_datagram.hpp"

#include <algorithm>

#include "boomdamp/bus/bus.hpp"

namespace boomdamp::bus::udp_wire {
namespace {

template <class T>
void put_le(std::span<std::uint8_t, kDatagramSize> out, std::size_t at, T v) {
  for (std::size_t i = 0; i < sizeof(T); ++i) {
    out[at + i] = static_cast<std::uint8_t>(static_cast<std::uint64_t>(v) >> (8 * i));
  }
}

template <class T>
T get_le(std::span<const std::uint8_t> in, std::size_t at) {
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i) v |= std::uint64_t{in[at + i]} << (8 * i);
  return static_cast<T>(v);
}

}  // namespace

void encode(const Datagram& d, std::span<std::uint8_t, kDatagramSize> out) noexcept {
  std::fill(out.begin(), out.end(), std::uint8_t{0});
  std::copy(kMagic.begin(), kMagic.end(), out.begin());
  out[4] = kVersion;
  out[5] = 0;  // flags
  out[6] = d.frame.len;
  out[7] = 0;  // reserved
  put_le(out, 8, d.sender_id);
  put_le(out, 16, d.sequence);
  put_le(out, 20, d.frame.id);
  const std::size_t len = std::min<std::size_t>(d.frame.len, 8);
  for (std::size_t i = 0; i < len; ++i) out[24 + i] = d.frame.data[i];
  put_le(out, 32, d.send_time_ns);
}

std::optional<Datagram> decode(std::span<const std::uint8_t> bytes) noexcept {
  if (bytes.size() != kDatagramSize) return std::nullopt;
  if (!std::equal(kMagic.begin(), kMagic.end(), bytes.begin())) return std::nullopt;
  if (bytes[4] != kVersion) return std::nullopt;
  Datagram d{};
  d.frame.len = bytes[6];
  d.sender_id = get_le<std::uint64_t>(bytes, 8);
  d.sequence = get_le<std::uint32_t>(bytes, 16);
  d.frame.id = get_le<std::uint32_t>(bytes, 20);
  if (!is_valid_frame(d.frame)) return std::nullopt;
  // Only the first len bytes are payload: a sender's garbage past them must not leak into a frame
  // (the codec's CRC covers only 1..len-1).
  for (std::size_t i = 0; i < d.frame.len; ++i) d.frame.data[i] = bytes[24 + i];
  d.send_time_ns = get_le<std::uint64_t>(bytes, 32);
  return d;
}

}  // namespace boomdamp::bus::udp_wire
