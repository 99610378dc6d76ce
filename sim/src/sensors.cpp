#include "boomdamp/sim/sensors.hpp"

#include <cmath>

namespace boomdamp::sim {

Sensors::Sensors(const SensorConfig& config) : cfg_(config), rng_(config.seed) {}

void Sensors::update(double t_s, const Truth& truth, std::optional<double> force_override_N) {
  // A tiny tolerance so that a sample due exactly at t_s is not pushed to the next call.
  constexpr double kEps = 1e-9;
  if (t_s + kEps >= next_position_s_) {
    const double res = cfg_.position_resolution_m;
    out_.piston_position_m = std::floor(truth.piston_position_m / res + 0.5) * res;
    next_position_s_ += 1.0 / cfg_.position_rate_hz;
    if (next_position_s_ < t_s) next_position_s_ = t_s + 1.0 / cfg_.position_rate_hz;
  }
  if (t_s + kEps >= next_force_s_) {
    const double f = force_override_N ? *force_override_N : truth.rod_force_N;
    out_.rod_force_N = f + cfg_.force_offset_N + cfg_.force_noise_N * normal_(rng_);
    next_force_s_ += 1.0 / cfg_.force_rate_hz;
    if (next_force_s_ < t_s) next_force_s_ = t_s + 1.0 / cfg_.force_rate_hz;
  }
  if (t_s + kEps >= next_pressure_s_) {
    const double n = cfg_.pressure_noise_Pa;
    out_.supply_pressure_Pa = truth.p0_Pa + n * normal_(rng_);
    out_.pressure_A_Pa = truth.p_A_Pa + n * normal_(rng_);
    out_.pressure_B_Pa = truth.p_B_Pa + n * normal_(rng_);
    next_pressure_s_ += 1.0 / cfg_.pressure_rate_hz;
    if (next_pressure_s_ < t_s) next_pressure_s_ = t_s + 1.0 / cfg_.pressure_rate_hz;
  }
}

}  // namespace boomdamp::sim
