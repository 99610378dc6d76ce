// The power the C-cylinder puts into the boom above the boom's first modes: the evidence that tells
// the loop's own oscillation from the boom's.
//
// Why power, not frequency. loop_oscillation must catch the valve loop oscillating (a slow spool,
// a d too low, soft oil: 6.5-20 Hz) and must not catch the boom ringing on its own. On a real boom
// both live in the same band: the default plant's third mode is at 6.9-7.5 Hz depending on the
// pose, the spool at 8-20 Hz. Pumping rings that third mode at every stroke switch (15-20 kN of
// rod force at 7 Hz, off as on), and v_set follows it with more reversals than the monitor allows,
// so counting reversals alone stopped the damping at the pumping resonance of half the poses
// (README, "Pumping across the envelope"). What differs is who drives the oscillation. A mode
// forced by the pump and damped by the element gives the element energy: the rod force opposes
// the piston's motion, F.v < 0 on average. An oscillation the loop sustains is driven by the
// element: only net power into the boom keeps a mode going against its own damping, F.v > 0. That
// is passivity, the paper's own argument, checked where the loop's lag can break it.
//
// How. The rod force and the piston position of each CYL_STATE frame (one frame: the same instant)
// go through the same high-pass (two second-order Butterworth sections), so the filter shifts both
// alike and their relative phase - the sign of the power - is kept; the velocity is the filtered
// position's difference (half a frame of lag: 1.4 deg at 8 Hz). Power F_h.v_h and its magnitude are
// averaged over time_s. The ratio mean(F_h v_h) / mean(|F_h v_h|) is -1 for a pure damper, +1 for
// a pure source, about 0 for a spring or noise. Measured in the lockstep: the 45 deg pose pumped
// at its first mode, damping on, -0.96 to -0.98 over the 5 s before the old monitor fired; the
// 8 Hz spool with c = 6e6, d = 3e5 (knock), +0.5 to +0.95 while it grew.
//
// Pure, RT-safe (no allocation, no branches on anything but the inputs).
#pragma once

#include <cmath>

namespace boomdamp::safety {

class ElementPower {
 public:
  // highpass_hz above the modes the law damps; period_s the frames' period; time_s the averaging.
  void configure(double highpass_hz, double period_s, double time_s) noexcept {
    period_s_ = period_s;
    alpha_ = period_s / time_s;
    // Bilinear transform of s^2 / (s^2 + s w/Q + w^2), prewarped, Q = 1/sqrt(2).
    const double k = std::tan(3.141592653589793 * highpass_hz * period_s);
    const double q = 0.7071067811865476;
    const double n = 1 / (1 + k / q + k * k);
    b0_ = n;
    b1_ = -2 * n;
    b2_ = n;
    a1_ = 2 * (k * k - 1) * n;
    a2_ = (1 - k / q + k * k) * n;
    reset();
  }

  // Forget everything: the next sample starts the filters at rest at that value.
  void reset() noexcept {
    started_ = false;
    mean_W_ = 0;
    mean_abs_W_ = 0;
  }

  // One frame: rod force (N, + pushing the boom) and piston position (m, + extending).
  void step(double force_N, double position_m) noexcept {
    if (!started_) {
      started_ = true;
      f1_ = f2_ = y1_ = y2_ = Section{};
      force0_ = force_N;
      position0_ = position_m;
      last_y_ = 0;
      return;
    }
    const double fh = run(f2_, run(f1_, force_N - force0_));
    const double yh = run(y2_, run(y1_, position_m - position0_));
    const double vh = (yh - last_y_) / period_s_;
    last_y_ = yh;
    const double p = fh * vh;
    mean_W_ += alpha_ * (p - mean_W_);
    mean_abs_W_ += alpha_ * (std::abs(p) - mean_abs_W_);
  }

  double mean_W() const noexcept { return mean_W_; }          // + into the boom
  double mean_abs_W() const noexcept { return mean_abs_W_; }  // how much is moving at all
  // -1 the element only takes, +1 it only gives; 0 without motion.
  double ratio() const noexcept { return mean_abs_W_ > 0 ? mean_W_ / mean_abs_W_ : 0.0; }

 private:
  struct Section {
    double x1 = 0, x2 = 0, y1 = 0, y2 = 0;
  };
  double run(Section& s, double x) const noexcept {
    const double y = b0_ * x + b1_ * s.x1 + b2_ * s.x2 - a1_ * s.y1 - a2_ * s.y2;
    s.x2 = s.x1;
    s.x1 = x;
    s.y2 = s.y1;
    s.y1 = y;
    return y;
  }

  double period_s_ = 0.002, alpha_ = 0.004;
  double b0_ = 0, b1_ = 0, b2_ = 0, a1_ = 0, a2_ = 0;
  Section f1_, f2_, y1_, y2_;
  double force0_ = 0, position0_ = 0, last_y_ = 0;
  double mean_W_ = 0, mean_abs_W_ = 0;
  bool started_ = false;
};

}  // namespace boomdamp::safety
