#include "boomdamp/commission/analysis.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>

#include "boomdamp/control/controller.hpp"

namespace boomdamp::commission {
namespace {

constexpr double kPi = std::numbers::pi;

// ---- Valve ----

// Steps slower than this teach nothing about the edge: the seals' stick-slip, the leakage and
// the encoder's 10 um make their speed a guess.
constexpr double kFitMinSpeed_m_s = 0.001;

EdgeLine fit_edge(std::span<const StepResult> steps, int sweep, const control::ControllerParams& p,
                  std::vector<ValvePoint>& points) {
  const double sign = (sweep == 0 || sweep == 3) ? 1.0 : -1.0;
  const bool rising = sweep <= 1;
  // The steps of the sweep in order; the fit takes the run of moving steps at its open end: a
  // rising sweep's after its last still step, a falling sweep's before its first. A step that
  // moved inside the dead band (the boom still swinging from the sweep before) is not the valve.
  std::vector<const StepResult*> sw;
  std::vector<std::size_t> at;  // each one's index in `points`
  for (std::size_t i = 0; i < steps.size(); ++i) {
    if (steps[i].sweep != sweep) continue;
    sw.push_back(&steps[i]);
    at.push_back(i);
  }
  std::size_t lo = 0, hi = sw.size();
  for (std::size_t i = 0; i < sw.size(); ++i) {
    const bool still = sign * sw[i]->velocity_m_s < kFitMinSpeed_m_s;
    if (rising && still) lo = i + 1;
    if (!rising && still) {
      hi = i;
      break;
    }
  }
  // Only the run next to the edge whose speed grows steadily away from it: a counterbalance
  // valve cracking open can overshoot the first step beyond the edge (it reads faster than the
  // next), and a falling sweep's first steps only take up the valve's play (the spool turns
  // back, the metering edge stays): their speed stays at the top's.
  const auto speed = [&](std::size_t i) { return sign * sw[i]->velocity_m_s; };
  if (rising && lo < hi) {
    std::size_t k = hi;
    while (k > lo + 1 && speed(k - 2) < speed(k - 1)) --k;
    lo = k - 1;
  } else if (lo < hi) {
    double top = 0;
    for (std::size_t i = lo; i < hi; ++i) top = std::max(top, speed(i));
    std::size_t k = hi;
    while (k > lo + 1 && speed(k - 2) > speed(k - 1) && speed(k - 2) < 0.85 * top) --k;
    lo = k - 1;
  }
  double n = 0, su = 0, so = 0, suu = 0, suo = 0;
  for (std::size_t i = lo; i < hi; ++i) {
    const StepResult& r = *sw[i];
    control::Measurements m;
    m.supply_pressure_Pa = r.supply_pressure_Pa;
    m.pressure_A_Pa = r.pressure_A_Pa;
    m.pressure_B_Pa = r.pressure_B_Pa;
    const double o = control::opening_for_velocity(p, r.velocity_m_s, m);
    if (!std::isfinite(o)) continue;
    points[at[i]].used = true;
    n += 1;
    su += r.command;
    so += o;
    suu += r.command * r.command;
    suo += r.command * o;
  }
  EdgeLine e;
  e.points = static_cast<int>(n);
  const double den = n * suu - su * su;
  if (n < 2 || !(den > 0)) return e;
  e.slope = (n * suo - su * so) / den;
  if (!(e.slope > 0)) return e;
  const double intercept = (so - e.slope * su) / n;
  e.edge = -intercept / e.slope;
  e.ok = std::isfinite(e.edge);
  return e;
}

// ---- Polynomials in s (scaled: sigma = s / w_ref), ascending coefficients ----
using Poly = std::vector<double>;

Poly mul(const Poly& a, const Poly& b) {
  Poly r(a.size() + b.size() - 1, 0.0);
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (std::size_t j = 0; j < b.size(); ++j) r[i + j] += a[i] * b[j];
  }
  return r;
}

Poly add(const Poly& a, const Poly& b, double wa = 1, double wb = 1) {
  Poly r(std::max(a.size(), b.size()), 0.0);
  for (std::size_t i = 0; i < a.size(); ++i) r[i] += wa * a[i];
  for (std::size_t i = 0; i < b.size(); ++i) r[i] += wb * b[i];
  return r;
}

// The roots of sum_i p[i] x^i (a zero constant term is a root at 0).
std::vector<std::complex<double>> roots(Poly p) {
  double scale = 0;
  for (double x : p) scale = std::max(scale, std::abs(x));
  std::vector<std::complex<double>> out;
  if (!(scale > 0)) return out;
  while (!p.empty() && std::abs(p.back()) <= 1e-12 * scale) p.pop_back();
  std::size_t zeros = 0;
  while (zeros < p.size() && std::abs(p[zeros]) <= 1e-15 * scale) ++zeros;
  for (std::size_t k = 0; k < zeros; ++k) out.emplace_back(0.0, 0.0);
  p.erase(p.begin(), p.begin() + static_cast<long>(zeros));
  if (p.size() < 2) return out;
  const auto n = static_cast<Eigen::Index>(p.size() - 1);
  Eigen::MatrixXd comp = Eigen::MatrixXd::Zero(n, n);
  for (Eigen::Index k = 0; k < n; ++k)
    comp(0, k) = -p[static_cast<std::size_t>(n - 1 - k)] / p.back();
  for (Eigen::Index k = 1; k < n; ++k) comp(k, k - 1) = 1.0;
  Eigen::EigenSolver<Eigen::MatrixXd> es(comp, false);
  for (Eigen::Index i = 0; i < n; ++i) out.push_back(es.eigenvalues()(i));
  return out;
}

// Eq. 9's band: the roots a knock rings at (the model knows nothing above its modes).
constexpr double kBandTop_hz = 15.0;

// ---- The record, decimated ----
struct Block {
  double t = 0, force = 0, position = 0;
  Phase phase = Phase::kIdle;
  bool uniform = true;  // every sample of the block in the same phase
};

std::vector<Block> decimate(std::span<const RecordSample> rec, std::size_t D) {
  std::vector<Block> out;
  for (std::size_t i = 0; i + D <= rec.size(); i += D) {
    Block b;
    for (std::size_t k = i; k < i + D; ++k) {
      b.t += rec[k].t_s;
      b.force += rec[k].force_N;
      b.position += rec[k].position_m;
      if (rec[k].phase != rec[i].phase) b.uniform = false;
    }
    const double inv = 1.0 / static_cast<double>(D);
    b.t *= inv;
    b.force *= inv;
    b.position *= inv;
    b.phase = static_cast<Phase>(rec[i + D - 1].phase);
    out.push_back(b);
  }
  return out;
}

}  // namespace

double proposed_valve_hysteresis(const ValveFit& fit) noexcept {
  const control::ParamSpec* s = control::find_param("valve.valve_hysteresis");
  return std::clamp(fit.hysteresis, s->min, s->max);
}

ValveFit fit_valve(std::span<const StepResult> steps, const control::ControllerParams& p) {
  ValveFit f;
  f.points.reserve(steps.size());
  for (const StepResult& r : steps) {
    control::Measurements m;
    m.supply_pressure_Pa = r.supply_pressure_Pa;
    m.pressure_A_Pa = r.pressure_A_Pa;
    m.pressure_B_Pa = r.pressure_B_Pa;
    const double o = control::opening_for_velocity(p, r.velocity_m_s, m);
    f.points.push_back({r.command, std::isfinite(o) ? o : 0.0, r.velocity_m_s, r.sweep, false});
  }
  for (int s = 0; s < 4; ++s) f.lines[s] = fit_edge(steps, s, p, f.points);
  static const char* const kSweep[4] = {"+ rising", "- rising", "- falling", "+ falling"};
  for (int s = 0; s < 4; ++s) {
    if (!f.lines[s].ok) {
      f.reason = std::string("the valve did not open measurably on the ") + kSweep[s] + " sweep (" +
                 std::to_string(f.lines[s].points) +
                 " steps moved the piston; 2 are needed): raise command_max, or check the valve";
      return f;
    }
  }
  f.edge_positive = 0.5 * (f.lines[0].edge + f.lines[3].edge);
  f.edge_negative = 0.5 * (f.lines[1].edge + f.lines[2].edge);
  if (!(f.edge_positive > f.edge_negative)) {
    f.reason = "the measured edges overlap (the P->A edge below the A->T edge): not a valve curve";
    return f;
  }
  // Rising on + approaches the edge from below: the play lags, the edge reads high by half the
  // hysteresis; falling reads low. On - the other way round.
  f.hysteresis = 0.5 * ((f.lines[0].edge - f.lines[3].edge) + (f.lines[2].edge - f.lines[1].edge));
  f.offset = 0.5 * (f.edge_positive + f.edge_negative);
  f.dead_band = 0.5 * (f.edge_positive - f.edge_negative);
  f.gain_positive = 0.5 * (f.lines[0].slope + f.lines[3].slope) * (1.0 - f.dead_band);
  f.gain_negative = 0.5 * (f.lines[1].slope + f.lines[2].slope) * (1.0 - f.dead_band);
  control::ValveAdaptation a;
  a.shift_positive = f.edge_positive - control::invert_valve_curve(p.valve_curve, 1e-9, 0.0);
  a.shift_negative = f.edge_negative - control::invert_valve_curve(p.valve_curve, -1e-9, 0.0);
  f.curve = control::proposed_valve_curve(p.valve_curve, a);
  f.ok = true;
  return f;
}

TestPlan make_plan(TestKind kind, const control::ControllerParams& p,
                   const control::Measurements& now, const ValveFit* measured) {
  // The pulse's peak speed: a ringdown of ~20x the strain gauges' noise on the default boom, and
  // the piston's ring on its oil column (up to ~2.5x the peak) inside the speed bound.
  constexpr double kPulseSpeed_m_s = 0.006;
  TestPlan plan;
  plan.kind = kind;
  set_compression(plan, p, now.piston_position_m);
  const double o_pos = control::opening_for_velocity(p, kPulseSpeed_m_s, now);
  const double o_neg = control::opening_for_velocity(p, -kPulseSpeed_m_s, now);
  if (measured != nullptr && measured->ok) {
    plan.return_edge_positive = measured->edge_positive;
    plan.return_edge_negative = measured->edge_negative;
    const double span = 1 - measured->dead_band;
    plan.pulse_command_positive = measured->edge_positive + o_pos * span / measured->gain_positive;
    plan.pulse_command_negative = measured->edge_negative + o_neg * span / measured->gain_negative;
  } else {
    plan.return_edge_positive = control::invert_valve_curve(p.valve_curve, 1e-9, 0.0);
    plan.return_edge_negative = control::invert_valve_curve(p.valve_curve, -1e-9, 0.0);
    plan.pulse_command_positive = control::invert_valve_curve(p.valve_curve, o_pos, 0.0);
    plan.pulse_command_negative = control::invert_valve_curve(p.valve_curve, o_neg, 0.0);
  }
  const auto clamp = [&](double x, double lo, double hi) {
    return std::isfinite(x) ? std::clamp(x, lo, hi) : 0.0;
  };
  plan.return_edge_positive = clamp(plan.return_edge_positive, 0.0, plan.command_max);
  plan.return_edge_negative = clamp(plan.return_edge_negative, -plan.command_max, 0.0);
  plan.pulse_command_positive = clamp(plan.pulse_command_positive, 0.0, plan.command_max);
  plan.pulse_command_negative = clamp(plan.pulse_command_negative, -plan.command_max, 0.0);
  return plan;
}

BoomFit identify_boom(std::span<const RecordSample> rec) {
  BoomFit fit;
  if (rec.size() < 100) {
    fit.reason = "the record is too short";
    return fit;
  }
  const double dt = (rec.back().t_s - rec.front().t_s) / static_cast<double>(rec.size() - 1);
  if (!(dt > 0)) {
    fit.reason = "the record has no time";
    return fit;
  }
  // 50 Hz: the first modes (0.5-10 Hz) well inside, the block mean as the anti-alias filter.
  const auto D = static_cast<std::size_t>(std::max(1.0, std::round(0.02 / dt)));
  const double T = dt * static_cast<double>(D);
  fit.sample_time_s = T;
  const std::vector<Block> blocks = decimate(rec, D);

  // A boom test begins at rest (the test signal waited for it): a record without is not one.
  const auto rest_blocks = std::count_if(blocks.begin(), blocks.end(), [](const Block& b) {
    return b.phase == Phase::kRest && b.uniform;
  });
  if (rest_blocks < 10) {
    fit.reason = "no rest before the excitation in the record";
    return fit;
  }
  // The strain gauges' noise from sample-to-sample differences (a boom swinging below 10 Hz adds
  // little to them; a boom still swinging from an earlier test is no noise), as it is left in the
  // decimated record's blocks.
  {
    double n = 0, sdd = 0;
    for (std::size_t i = 1; i < rec.size(); ++i) {
      const double d = rec[i].force_N - rec[i - 1].force_N;
      n += 1;
      sdd += d * d;
    }
    fit.noise_N = std::sqrt(sdd / (2 * n) / static_cast<double>(D));
  }

  // The ringdowns: the valve held, from 0.3 s after it closed (spool and counterbalance valves).
  const auto skip = static_cast<std::size_t>(std::ceil(0.3 / T));
  struct Segment {
    std::size_t begin, end;  // blocks
    double mean;
  };
  std::vector<Segment> segs;
  for (std::size_t i = 0; i < blocks.size();) {
    if (blocks[i].phase != Phase::kRingdown || !blocks[i].uniform) {
      ++i;
      continue;
    }
    std::size_t j = i;
    while (j < blocks.size() && blocks[j].phase == Phase::kRingdown && blocks[j].uniform) ++j;
    if (j - i > skip + static_cast<std::size_t>(3.0 / T)) {
      Segment s{i + skip, j, 0};
      for (std::size_t k = s.begin; k < s.end; ++k) s.mean += blocks[k].force;
      s.mean /= static_cast<double>(s.end - s.begin);
      segs.push_back(s);
    }
    i = j;
  }
  if (segs.empty()) {
    fit.reason = "no ringdown of 3 s or more with the valve held in the record";
    return fit;
  }
  for (const Segment& s : segs) {
    for (std::size_t k = s.begin; k < s.end; ++k) {
      fit.force_swing_N = std::max(fit.force_swing_N, std::abs(blocks[k].force - s.mean));
    }
  }
  if (fit.force_swing_N < 20.0 * std::max(fit.noise_N, 10.0)) {
    fit.reason = "too little excitation: the ringdown's force swings " +
                 std::to_string(static_cast<int>(fit.force_swing_N)) + " N against a noise of " +
                 std::to_string(static_cast<int>(fit.noise_N)) + " N (20x needed)";
    return fit;
  }

  // ---- ERA on the ringdowns' force ----
  std::size_t shortest = blocks.size();
  for (const Segment& s : segs) shortest = std::min(shortest, s.end - s.begin);
  const std::size_t r = std::min<std::size_t>(50, shortest / 3);
  std::size_t cols = 0;
  for (const Segment& s : segs) cols += s.end - s.begin - r;
  Eigen::MatrixXd H0(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(cols));
  Eigen::MatrixXd H1(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(cols));
  {
    Eigen::Index c = 0;
    for (const Segment& s : segs) {
      for (std::size_t j = s.begin; j + r < s.end; ++j, ++c) {
        for (std::size_t i = 0; i < r; ++i) {
          H0(static_cast<Eigen::Index>(i), c) = blocks[j + i].force - s.mean;
          H1(static_cast<Eigen::Index>(i), c) = blocks[j + i + 1].force - s.mean;
        }
      }
    }
  }
  Eigen::BDCSVD<Eigen::MatrixXd> svd(H0, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::Index order = std::min<Eigen::Index>(12, static_cast<Eigen::Index>(r) - 1);
  const Eigen::VectorXd sv = svd.singularValues().head(order);
  Eigen::Index m = 0;
  while (m < order && sv(m) > 1e-9 * sv(0)) ++m;
  const Eigen::VectorXd isq = sv.head(m).cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd Ar =
      isq.asDiagonal() * (svd.matrixU().leftCols(m).transpose() * H1 * svd.matrixV().leftCols(m)) *
      isq.asDiagonal();
  Eigen::EigenSolver<Eigen::MatrixXd> es(Ar, false);
  struct Mode {
    std::complex<double> z;
    double f_hz, zeta, amp;
  };
  std::vector<Mode> modes;
  for (Eigen::Index i = 0; i < es.eigenvalues().size(); ++i) {
    const std::complex<double> z = es.eigenvalues()(i);
    if (z.imag() <= 0 || std::abs(z) < 1e-6) continue;
    const std::complex<double> lam = std::log(z) / T;
    const double w = std::abs(lam), f = w / (2 * kPi), zeta = -lam.real() / w;
    if (f < 0.1 || f > 0.3 / T || zeta > 0.6 || zeta < -0.05) continue;
    modes.push_back({z, f, zeta, 0});
  }
  if (modes.empty()) {
    fit.reason = "the ringdown shows no oscillation between 0.1 Hz and " +
                 std::to_string(static_cast<int>(0.3 / T)) + " Hz";
    return fit;
  }
  // Amplitudes: least squares of the ringdowns on the modes' free responses (a cosine and a
  // sine per mode and segment, and the segment's level).
  const auto amplitudes = [&](const std::vector<Mode>& ms, std::vector<double>* model,
                              std::vector<double>* amps) {
    std::size_t rows = 0;
    for (const Segment& s : segs) rows += s.end - s.begin;
    const std::size_t per = 2 * ms.size() + 1;
    Eigen::MatrixXd X = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(rows),
                                              static_cast<Eigen::Index>(per * segs.size()));
    Eigen::VectorXd yv(static_cast<Eigen::Index>(rows));
    Eigen::Index row = 0;
    for (std::size_t si = 0; si < segs.size(); ++si) {
      const Segment& s = segs[si];
      for (std::size_t k = s.begin; k < s.end; ++k, ++row) {
        const double n = static_cast<double>(k - s.begin);
        for (std::size_t mi = 0; mi < ms.size(); ++mi) {
          const std::complex<double> zk = std::pow(ms[mi].z, n);
          X(row, static_cast<Eigen::Index>(si * per + 2 * mi)) = zk.real();
          X(row, static_cast<Eigen::Index>(si * per + 2 * mi + 1)) = zk.imag();
        }
        X(row, static_cast<Eigen::Index>(si * per + per - 1)) = 1.0;
        yv(row) = blocks[k].force - s.mean;
      }
    }
    const Eigen::VectorXd coef = X.colPivHouseholderQr().solve(yv);
    const Eigen::VectorXd fitted = X * coef;
    if (amps) {
      amps->assign(ms.size(), 0.0);
      for (std::size_t si = 0; si < segs.size(); ++si) {
        for (std::size_t mi = 0; mi < ms.size(); ++mi) {
          const double cr = coef(static_cast<Eigen::Index>(si * per + 2 * mi));
          const double ci = coef(static_cast<Eigen::Index>(si * per + 2 * mi + 1));
          (*amps)[mi] = std::max((*amps)[mi], std::hypot(cr, ci));
        }
      }
    }
    if (model) model->assign(fitted.data(), fitted.data() + fitted.size());
    const double sst = yv.squaredNorm(), ssr = (yv - fitted).squaredNorm();
    return sst > 0 ? 1.0 - ssr / sst : 0.0;
  };
  std::vector<double> amps;
  amplitudes(modes, nullptr, &amps);
  const double top = *std::max_element(amps.begin(), amps.end());
  // A mode counts if it stands out of the noise and is not a sliver of the largest.
  std::vector<Mode> kept;
  for (std::size_t i = 0; i < modes.size(); ++i) {
    if (amps[i] >= std::max(3.0 * fit.noise_N, 0.01 * top)) {
      modes[i].amp = amps[i];
      kept.push_back(modes[i]);
    }
  }
  std::sort(kept.begin(), kept.end(), [](const Mode& a, const Mode& b) { return a.f_hz < b.f_hz; });
  std::vector<double> model;
  amplitudes(kept, &model, &amps);
  fit.fit_quality = amplitudes(kept, &model, &amps);
  for (std::size_t i = 0; i < kept.size(); ++i) {
    fit.frequencies_hz.push_back(kept[i].f_hz);
    fit.damping_ratios.push_back(kept[i].zeta);
    fit.amplitudes_N.push_back(amps[i]);
  }
  {
    std::size_t row = 0;
    for (const Segment& s : segs) {
      for (std::size_t k = s.begin; k < s.end; ++k, ++row) {
        fit.t_s.push_back(blocks[k].t);
        fit.force_N.push_back(blocks[k].force);
        fit.force_model_N.push_back(s.mean + model[row]);
      }
    }
  }

  // ---- The oil columns' stiffness: the piston's position against the force, valve held ----
  {
    double sff = 0, sfy = 0;
    for (const Segment& s : segs) {
      double ym = 0;
      for (std::size_t k = s.begin; k < s.end; ++k) ym += blocks[k].position;
      ym /= static_cast<double>(s.end - s.begin);
      for (std::size_t k = s.begin; k < s.end; ++k) {
        const double df = blocks[k].force - s.mean, dy = blocks[k].position - ym;
        sff += df * df;
        sfy += df * dy;
      }
    }
    fit.oil_stiffness_N_per_m = sfy < 0 ? -sff / sfy : 0.0;
  }

  if (!(fit.oil_stiffness_N_per_m > 0)) {
    fit.reason = "the piston did not give way to the force with the valve held (no oil stiffness)";
    return fit;
  }

  // ---- H(s): the force's answer to the valve's oil, the ringdown's poles fixed ----
  // The raw record (every cycle): the oil let in, y_flow = y + F / k_oil, from its first value;
  // per mode, its forced answer (x1 = u / (s^2 + 2 zeta w s + w^2) and s x1, RK4 on u
  // interpolated linearly) and its free one from the record's start (the boom may still swing
  // from a test before); the direct term, a level and a drift.
  {
    const double k = fit.oil_stiffness_N_per_m;
    const std::size_t N = rec.size(), nm = kept.size();
    const auto ncols = static_cast<Eigen::Index>(1 + 4 * nm + 2);
    Eigen::MatrixXd X(static_cast<Eigen::Index>(N), ncols);
    Eigen::VectorXd yv(static_cast<Eigen::Index>(N));
    const double F0 = rec.front().force_N;
    const auto u_at = [&](std::size_t i) {
      return rec[i].position_m - rec.front().position_m + (rec[i].force_N - F0) / k;
    };
    std::vector<double> x(2 * nm, 0.0);
    std::vector<double> w(nm), z(nm);
    std::vector<std::complex<double>> lam(nm);
    for (std::size_t j = 0; j < nm; ++j) {
      w[j] = 2 * kPi * kept[j].f_hz;
      z[j] = kept[j].zeta;
      lam[j] = std::log(kept[j].z) / T;
    }
    for (std::size_t i = 0; i < N; ++i) {
      const auto row = static_cast<Eigen::Index>(i);
      const double u = u_at(i);
      if (i > 0) {
        const double u0 = u_at(i - 1), h = dt;
        for (std::size_t j = 0; j < nm; ++j) {
          const auto f = [&](double a, double b, double uu, double& da, double& db) {
            da = b;
            db = uu - 2 * z[j] * w[j] * b - w[j] * w[j] * a;
          };
          double a = x[2 * j], b = x[2 * j + 1];
          double k1a, k1b, k2a, k2b, k3a, k3b, k4a, k4b;
          f(a, b, u0, k1a, k1b);
          f(a + 0.5 * h * k1a, b + 0.5 * h * k1b, 0.5 * (u0 + u), k2a, k2b);
          f(a + 0.5 * h * k2a, b + 0.5 * h * k2b, 0.5 * (u0 + u), k3a, k3b);
          f(a + h * k3a, b + h * k3b, u, k4a, k4b);
          x[2 * j] = a + h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a);
          x[2 * j + 1] = b + h / 6 * (k1b + 2 * k2b + 2 * k3b + k4b);
        }
      }
      const double t = rec[i].t_s - rec.front().t_s;
      X(row, 0) = u;
      for (std::size_t j = 0; j < nm; ++j) {
        const auto c = static_cast<Eigen::Index>(1 + 4 * j);
        X(row, c) = x[2 * j];
        X(row, c + 1) = x[2 * j + 1];
        const std::complex<double> e = std::exp(lam[j] * t);
        X(row, c + 2) = e.real();
        X(row, c + 3) = e.imag();
      }
      X(row, ncols - 2) = 1.0;
      X(row, ncols - 1) = t;
      yv(row) = rec[i].force_N - F0;
    }
    // Columns scaled to unit norm: u is millimetres, x1 is u / w^2, the free terms are 1.
    Eigen::VectorXd scale = X.colwise().norm().transpose();
    for (Eigen::Index c = 0; c < ncols; ++c) {
      if (scale(c) > 0) X.col(c) /= scale(c);
    }
    Eigen::VectorXd th = X.colPivHouseholderQr().solve(yv);
    const double sst = (yv.array() - yv.mean()).matrix().squaredNorm();
    const double ssr = (yv - X * th).squaredNorm();
    fit.model_fit_quality = sst > 0 ? 1.0 - ssr / sst : 0.0;
    for (Eigen::Index c = 0; c < ncols; ++c) {
      if (scale(c) > 0) th(c) /= scale(c);
    }
    fit.direct_stiffness_N_per_m = th(0);
    fit.residue_alpha.resize(nm);
    fit.residue_beta.resize(nm);
    for (std::size_t j = 0; j < nm; ++j) {
      fit.residue_alpha[j] = th(static_cast<Eigen::Index>(1 + 4 * j));
      fit.residue_beta[j] = th(static_cast<Eigen::Index>(2 + 4 * j));
    }
  }
  fit.ok = true;
  return fit;
}

double closed_loop_decay_rate(const BoomFit& fit, double c, double d) {
  const std::size_t nm = fit.frequencies_hz.size();
  if (nm == 0 || fit.residue_alpha.size() != nm || !(fit.oil_stiffness_N_per_m > 0)) return 0;
  // In sigma = s / w_ref: H = N / D, D the modes' quadratics, N = h_inf D + sum (alpha_j +
  // beta_j s) D / quad_j; Z + c + d s = 0 with Z = k H / (k - H) is k N + (c + d s)(k D - N) = 0.
  const double wr = 2 * kPi * fit.frequencies_hz.front();
  const double k = fit.oil_stiffness_N_per_m;
  std::vector<Poly> quad(nm);
  for (std::size_t j = 0; j < nm; ++j) {
    const double wj = 2 * kPi * fit.frequencies_hz[j] / wr;
    quad[j] = {wj * wj, 2 * fit.damping_ratios[j] * wj, 1.0};
  }
  Poly D = {1.0};
  for (const Poly& q : quad) D = mul(D, q);
  Poly N = add(D, Poly{}, fit.direct_stiffness_N_per_m, 0);
  for (std::size_t j = 0; j < nm; ++j) {
    Poly rest = {1.0};
    for (std::size_t i = 0; i < nm; ++i) {
      if (i != j) rest = mul(rest, quad[i]);
    }
    // alpha + beta s = alpha + beta wr sigma, over the quadratic scaled by wr^2.
    const Poly num = {fit.residue_alpha[j] / (wr * wr), fit.residue_beta[j] / wr};
    N = add(N, mul(num, rest));
  }
  const Poly element = {c, d * wr};
  const Poly P = add(mul(N, Poly{k}), mul(element, add(D, N, k, -1.0)));
  double slowest = 1e300;
  for (const std::complex<double> r : roots(P)) {
    const std::complex<double> sr = r * wr;
    if (std::abs(sr) > 2 * kPi * kBandTop_hz) continue;
    slowest = std::min(slowest, -sr.real());
  }
  return slowest == 1e300 ? 0.0 : slowest;
}

Suggestion suggest_spring_damper(const BoomFit& fit, const control::ControllerParams& p) {
  Suggestion s;
  if (!fit.ok || fit.residue_alpha.empty()) {
    s.reason =
        "no boom model: " + (fit.reason.empty() ? std::string("identify first") : fit.reason);
    return s;
  }
  // Over the technician's limits, log-spaced, then a pattern search from the best grid point;
  // d from commissioning.suggest_d_min (the identified model is linear: its optimum lies on
  // d_min, and there the real loop, with its delay and the valve's dead band, rings after a
  // knock: 87 s to settle on the default plant at (9.7e5, 9e5), 1.47 s at (9.7e5, 1.2e6)).
  const double d_lo =
      std::min(std::max(p.d_min_Ns_per_m, p.suggest_d_min_Ns_per_m), p.d_max_Ns_per_m);
  const double lc0 = std::log(p.c_min_N_per_m), lc1 = std::log(p.c_max_N_per_m);
  const double ld0 = std::log(d_lo), ld1 = std::log(p.d_max_Ns_per_m);
  const auto rate = [&](double lc, double ld) {
    return closed_loop_decay_rate(fit, std::exp(lc), std::exp(ld));
  };
  constexpr int kGrid = 24;
  double best = -1e300, bc = lc0, bd = ld0;
  for (int i = 0; i < kGrid; ++i) {
    for (int j = 0; j < kGrid; ++j) {
      const double lc = lc0 + (lc1 - lc0) * i / (kGrid - 1);
      const double ld = ld0 + (ld1 - ld0) * j / (kGrid - 1);
      const double r = rate(lc, ld);
      if (r > best) best = r, bc = lc, bd = ld;
    }
  }
  double step_c = (lc1 - lc0) / (kGrid - 1), step_d = (ld1 - ld0) / (kGrid - 1);
  for (int it = 0; it < 60 && (step_c > 1e-4 || step_d > 1e-4); ++it) {
    bool moved = false;
    const double cand[4][2] = {{step_c, 0}, {-step_c, 0}, {0, step_d}, {0, -step_d}};
    for (const auto& dv : cand) {
      const double lc = std::clamp(bc + dv[0], lc0, lc1), ld = std::clamp(bd + dv[1], ld0, ld1);
      const double r = rate(lc, ld);
      if (r > best + 1e-9) best = r, bc = lc, bd = ld, moved = true;
    }
    if (!moved) step_c *= 0.5, step_d *= 0.5;
  }
  // exp(log(x)) may land an ulp outside a limit.
  s.c_N_per_m = std::clamp(std::exp(bc), p.c_min_N_per_m, p.c_max_N_per_m);
  s.d_Ns_per_m = std::clamp(std::exp(bd), d_lo, p.d_max_Ns_per_m);
  s.decay_rate_1_s = best;
  s.current_decay_rate_1_s = closed_loop_decay_rate(fit, p.c_N_per_m, p.d_Ns_per_m);
  const double tol = 0.01;
  s.on_limit = bc < lc0 + tol || bc > lc1 - tol || bd < ld0 + tol || bd > ld1 - tol;
  if (!(best > 0)) {
    s.reason = "no (c, d) inside the limits makes the identified model decay";
    return s;
  }
  s.predicted_settle_s = 3.0 / best;
  s.ok = true;
  return s;
}

}  // namespace boomdamp::commission
