// Sensors of the C-cylinder as the machine has them: an incremental position encoder (quantised),
// strain gauges on the rod (offset + noise; they see the rod force, not p_A*A_A - p_B*A_B), and
// pressure transducers (noise). Each samples at its own rate and holds its value in between.
#pragma once

#include <optional>
#include <random>

#include "boomdamp/sim/plant.hpp"

namespace boomdamp::sim {

struct SensorReadings {
  double piston_position_m = 0;
  double rod_force_N = 0;
  double supply_pressure_Pa = 0;
  double pressure_A_Pa = 0;
  double pressure_B_Pa = 0;
};

class Sensors {
 public:
  explicit Sensors(const SensorConfig& config);
  // Samples every sensor whose period has elapsed at time t_s. `force_override_N` replaces the
  // strain-gauge signal on the bench, where a voltage source stands in for the force sensor.
  void update(double t_s, const Truth& truth, std::optional<double> force_override_N = {});
  const SensorReadings& readings() const { return out_; }

 private:
  SensorConfig cfg_;
  SensorReadings out_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  double next_position_s_ = 0, next_force_s_ = 0, next_pressure_s_ = 0;
};

}  // namespace boomdamp::sim
