// A DaemonLoop on an in-process loopback bus with a scripted sensor/valve node on the other end,
// stepped by hand: time is passed in, nothing sleeps.
#pragma once

#include <memory>
#include <string>

#include "boomdamp/bus/bus.hpp"
#include "boomdamp/can/codec.hpp"
#include "boomdamp/daemon/config.hpp"
#include "boomdamp/loop/daemon_loop.hpp"

namespace boomdamp::test {

class LoopRig {
 public:
  // `edit` changes the repository's config before the loop is built.
  explicit LoopRig(const std::string& name, void (*edit)(daemon::DaemonConfig&) = nullptr)
      : cfg_(daemon::load_daemon_config(std::string(BOOMDAMP_ASSETS) + "/config/boomdampd.toml")),
        daemon_bus_(bus::open_bus("loopback:" + name)),
        node_(bus::open_bus("loopback:" + name)) {
    if (edit != nullptr) edit(cfg_);
    loop_ = std::make_unique<loop::DaemonLoop>(cfg_, *daemon_bus_, t_ns_);
    loop_->set_stamp_with_cycle_time(true);
  }

  // One 2 ms tick: the node sends its frames (unless silenced), the daemon runs a cycle, the node
  // reads the daemon's command.
  void tick() {
    t_ns_ += 2'000'000;
    if (sensors_on) {
      can::CylState cs{0.75 + 1e-5 * (tick_ % 7),
                       force_N + 300.0 * (static_cast<double>((tick_ * 7919) % 11) - 5) / 5};
      can::CylPressures cp{30e6 + 1e3 * (tick_ % 5), 10.05e6 + 1e3 * (tick_ % 3),
                           3e6 + 1e3 * (tick_ % 4)};
      node_->send(can::encode(cs, counter_));
      node_->send(can::encode(cp, counter_));
      if (tick_ % 5 == 0) {
        can::ValveStatus vs{
            static_cast<std::uint8_t>(last_enable ? can::ValveStatus::kValveStateActive
                                                  : can::ValveStatus::kValveStateNeutral),
            0.0, 0};
        node_->send(can::encode(vs, status_counter_++));
      }
      ++counter_;
    }
    // The pump controller and the inclinometers, every 20 ms, when the machine has them.
    if (pump_on && tick_ % 10 == 0) node_->send(can::encode(pump, pump_counter_++));
    if (pose_on && tick_ % 10 == 0) node_->send(can::encode(pose, pose_counter_++));
    loop_->cycle(t_ns_, 10'000, false);
    bus::TimedFrame tf;
    while (node_->receive(tf) == bus::BusStatus::kOk) {
      can::ValveCmd vc{};
      if (can::decode(tf.frame, vc) == can::DecodeStatus::kOk) {
        last_enable = vc.valve_enable != 0;
        last_command = vc.valve_command;
        ++commands;
      }
    }
    ++tick_;
  }
  void ticks(int n) {
    for (int i = 0; i < n; ++i) tick();
  }

  loop::DaemonLoop& loop() { return *loop_; }
  const daemon::DaemonConfig& config() const { return cfg_; }
  std::uint64_t now_ns() const { return t_ns_; }

  bool sensors_on = true;
  bool pump_on = false, pose_on = false;
  can::PumpState pump{};
  can::BoomPose pose{};
  double force_N = 170e3;
  bool last_enable = false;
  double last_command = 0;
  int commands = 0;

 private:
  std::uint64_t t_ns_ = 1'000'000'000;
  daemon::DaemonConfig cfg_;
  std::unique_ptr<bus::Bus> daemon_bus_, node_;
  std::unique_ptr<loop::DaemonLoop> loop_;
  std::uint8_t counter_ = 0, status_counter_ = 0, pump_counter_ = 0, pose_counter_ = 0;
  std::uint64_t tick_ = 0;
};

}  // namespace boomdamp::test
