// loopback[:NAME]: an in-process bus for tests and the lockstep simulator.
//
// A hub per NAME has kLoopbackMaxMembers slots. Each slot, once used, owns one SPSC ring per
// possible sender slot, so every ring has exactly one producer (the sender's send()) and one
// consumer (the slot's receive()) and needs no CAS, no lock and no allocation. A frame sent is
// pushed into the ring of every other active member; a full ring drops that member's copy only
// (a slow receiver must not stall the bus, as on real CAN) and counts it in the ring, which the
// receiver adds to its rx_dropped. receive() merges the rings by send time so a member sees the
// frames of all senders in the order they were sent.
//
// Lifetime: rings are allocated when a slot is first used and freed only with the hub, which lives
// as long as any member holds it. So a sender that saw a member as active just before it left
// writes into valid memory; the next owner of that slot starts by skipping whatever is queued
// (head := tail) instead of resetting the ring, which would race with such a late producer.
#include <atomic>
#include <cstddef>
#include <map>
#include <mutex>
#include <new>
#include <string>

#include "bus_internal.hpp"

namespace boomdamp::bus::detail {
namespace {

// Avoids false sharing between the producer's and the consumer's index.
constexpr std::size_t kCacheLine = 64;

struct Ring {
  alignas(kCacheLine) std::atomic<std::uint64_t> tail{0};  // written by the producer
  std::atomic<std::uint64_t> dropped{0};                   // written by the producer
  alignas(kCacheLine) std::atomic<std::uint64_t> head{0};  // written by the consumer
  alignas(kCacheLine) std::array<TimedFrame, kLoopbackRingCapacity> slots{};

  // Producer side. Indices run freely; capacity is a power of two so `% capacity` is a mask.
  void push(const TimedFrame& f) noexcept {
    const std::uint64_t t = tail.load(std::memory_order_relaxed);
    if (t - head.load(std::memory_order_acquire) >= kLoopbackRingCapacity) {
      dropped.store(dropped.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
      return;
    }
    slots[t % kLoopbackRingCapacity] = f;
    tail.store(t + 1, std::memory_order_release);
  }
};
static_assert((kLoopbackRingCapacity & (kLoopbackRingCapacity - 1)) == 0);

struct RingSet {
  std::array<Ring, kLoopbackMaxMembers> from;  // from[j]: frames sent by slot j
};

struct Slot {
  std::atomic<bool> active{false};
  std::unique_ptr<RingSet> rings;  // set once under the registry mutex before the first activation
};

struct Hub {
  std::array<Slot, kLoopbackMaxMembers> slots;
  // One past the highest slot ever used, so send() and receive() do not scan unused slots.
  std::atomic<std::size_t> used{0};
};

std::mutex g_registry_mutex;
// weak_ptr: the hub dies with its last member, so a new bus with the same name starts empty.
std::map<std::string, std::weak_ptr<Hub>, std::less<>>& registry() {
  static std::map<std::string, std::weak_ptr<Hub>, std::less<>> map;
  return map;
}

class LoopbackBus final : public Bus {
 public:
  LoopbackBus(std::shared_ptr<Hub> hub, std::size_t slot, std::string name)
      : hub_(std::move(hub)), slot_(slot), name_(std::move(name)) {
    RingSet& mine = *hub_->slots[slot_].rings;
    for (std::size_t j = 0; j < kLoopbackMaxMembers; ++j) {
      Ring& r = mine.from[j];
      // Skip what a previous owner of this slot left unread; see the top of the file.
      r.head.store(r.tail.load(std::memory_order_acquire), std::memory_order_release);
      dropped_baseline_[j] = r.dropped.load(std::memory_order_relaxed);
    }
  }

  ~LoopbackBus() override {
    const std::lock_guard<std::mutex> lock(g_registry_mutex);
    hub_->slots[slot_].active.store(false, std::memory_order_release);
  }

  BusStatus send(const can::Frame& frame) override {
    if (!is_valid_frame(frame)) {
      tx_dropped_.add();
      return BusStatus::kError;
    }
    const TimedFrame tf{frame, monotonic_now_ns()};
    const std::size_t used = hub_->used.load(std::memory_order_acquire);
    for (std::size_t k = 0; k < used; ++k) {
      if (k == slot_) continue;
      Slot& s = hub_->slots[k];
      if (!s.active.load(std::memory_order_acquire)) continue;
      s.rings->from[slot_].push(tf);
    }
    tx_.add();
    return BusStatus::kOk;
  }

  BusStatus receive(TimedFrame& out) override {
    RingSet& mine = *hub_->slots[slot_].rings;
    const std::size_t used = hub_->used.load(std::memory_order_acquire);
    // Bounded: each pass either returns or consumes one frame that the filter rejected.
    for (std::size_t pass = 0; pass < 4 * kLoopbackRingCapacity; ++pass) {
      Ring* oldest = nullptr;
      std::uint64_t oldest_time = 0;
      for (std::size_t j = 0; j < used; ++j) {
        Ring& r = mine.from[j];
        const std::uint64_t h = r.head.load(std::memory_order_relaxed);
        if (h == r.tail.load(std::memory_order_acquire)) continue;
        const std::uint64_t t = r.slots[h % kLoopbackRingCapacity].rx_time_ns;
        if (oldest == nullptr || t < oldest_time) {
          oldest = &r;
          oldest_time = t;
        }
      }
      if (oldest == nullptr) return BusStatus::kWouldBlock;
      const std::uint64_t h = oldest->head.load(std::memory_order_relaxed);
      const TimedFrame f = oldest->slots[h % kLoopbackRingCapacity];
      oldest->head.store(h + 1, std::memory_order_release);
      if (filter_.accepts(f.frame.id)) {
        out = f;
        rx_.add();
        return BusStatus::kOk;
      }
    }
    return BusStatus::kWouldBlock;
  }

  int fd() const override { return -1; }

  bool wait_readable(int timeout_ms) override {
    // No fd to sleep on: poll the rings every 1 ms. Only tests and tools call this.
    const std::uint64_t deadline =
        timeout_ms < 0 ? UINT64_MAX
                       : monotonic_now_ns() + static_cast<std::uint64_t>(timeout_ms) * 1'000'000ULL;
    while (true) {
      if (has_pending()) return true;
      const std::uint64_t now = monotonic_now_ns();
      if (now >= deadline) return false;
      sleep_until_ns(std::min<std::uint64_t>(deadline, now + 1'000'000));
    }
  }

  std::string_view name() const override { return name_; }

  BusStats stats() const override {
    BusStats s;
    s.tx = tx_.get();
    s.rx = rx_.get();
    s.tx_dropped = tx_dropped_.get();
    const RingSet& mine = *hub_->slots[slot_].rings;
    for (std::size_t j = 0; j < kLoopbackMaxMembers; ++j) {
      s.rx_dropped += mine.from[j].dropped.load(std::memory_order_relaxed) - dropped_baseline_[j];
    }
    return s;
  }

  void set_filters(std::span<const std::uint32_t> ids) override { filter_.set(ids); }

 private:
  bool has_pending() const {
    const RingSet& mine = *hub_->slots[slot_].rings;
    for (const Ring& r : mine.from) {
      if (r.head.load(std::memory_order_relaxed) != r.tail.load(std::memory_order_acquire)) {
        return true;
      }
    }
    return false;
  }

  std::shared_ptr<Hub> hub_;
  std::size_t slot_;
  std::string name_;
  std::array<std::uint64_t, kLoopbackMaxMembers> dropped_baseline_{};
  IdFilter filter_;
  Counter tx_, rx_, tx_dropped_;
};

}  // namespace

std::unique_ptr<Bus> open_loopback(std::string_view url, std::string_view name) {
  if (!is_valid_iface_name(name)) {
    throw BusError(std::string(url) +
                   ": bad loopback name (1..15 characters from A-Z a-z 0-9 _ . -)");
  }
  const std::lock_guard<std::mutex> lock(g_registry_mutex);
  auto& map = registry();
  auto it = map.find(name);
  std::shared_ptr<Hub> hub = it == map.end() ? nullptr : it->second.lock();
  if (!hub) {
    hub = std::make_shared<Hub>();
    map.insert_or_assign(std::string(name), hub);
  }
  std::size_t slot = kLoopbackMaxMembers;
  for (std::size_t k = 0; k < kLoopbackMaxMembers; ++k) {
    if (!hub->slots[k].active.load(std::memory_order_relaxed)) {
      slot = k;
      break;
    }
  }
  if (slot == kLoopbackMaxMembers) {
    throw BusError(std::string(url) + ": bus full (at most " + std::to_string(kLoopbackMaxMembers) +
                   " members per loopback name)");
  }
  Slot& s = hub->slots[slot];
  if (!s.rings) s.rings = std::make_unique<RingSet>();
  auto bus = std::make_unique<LoopbackBus>(hub, slot, std::string(name));
  if (hub->used.load(std::memory_order_relaxed) < slot + 1) {
    hub->used.store(slot + 1, std::memory_order_release);
  }
  // Last: from here on senders push to this slot, into rings the constructor has already drained.
  s.active.store(true, std::memory_order_release);
  return bus;
}

}  // namespace boomdamp::bus::detail
