#include "boomdamp/sim/schedule.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>

#include "boomdamp/sim/commission.hpp"
#include "boomdamp/sim/plant.hpp"
#include "parallel.hpp"

namespace boomdamp::sim {

namespace {

// One point per pose x fill of the grid, in the grid's order, `jobs` at a time: each with the
// plant at that pose and fill, named, and its pose as the inclinometers read it held there by
// the oil columns; `point` fills in the rest. The first error of any point is rethrown.
template <typename PointFn>
std::vector<SchedulePointResult> for_each_point(const PlantConfig& plant, const EnvelopeGrid& grid,
                                                int jobs, const PointFn& point) {
  struct Job {
    const EnvelopePose* pose;
    bool filled;
  };
  std::vector<Job> todo;
  for (const EnvelopePose& pose : grid.poses) {
    for (const bool filled : grid.filled) todo.push_back({&pose, filled});
  }
  std::vector<SchedulePointResult> out(todo.size());
  std::vector<std::exception_ptr> errors(todo.size());
  parallel_for(todo.size(), jobs, [&](std::size_t i) {
    try {
      const PlantConfig p = envelope_plant(plant, grid, *todo[i].pose, todo[i].filled);
      SchedulePointResult& r = out[i];
      r.pose = todo[i].pose->name;
      r.filled = todo[i].filled;
      const Plant held(p);
      r.inclination_deg = arm_inclinations_deg(p, held.truth().hinge_angle_rad);
      point(p, r);
    } catch (...) {
      errors[i] = std::current_exception();
    }
  });
  for (const std::exception_ptr& e : errors) {
    if (e) std::rethrow_exception(e);
  }
  return out;
}

}  // namespace

std::vector<SchedulePointResult> tune_schedule(const PlantConfig& plant, const EnvelopeGrid& grid,
                                               const ScheduleTuneOptions& opt) {
  return for_each_point(plant, grid, opt.jobs, [&](const PlantConfig& p, SchedulePointResult& r) {
    r.first_mode_hz = analyse_blocked(p).frequencies_hz.at(0);
    const TuneResult t = tune_realised(p, opt.loop, opt.c_min_N_per_m, opt.c_max_N_per_m,
                                       opt.d_min_Ns_per_m, opt.d_max_Ns_per_m);
    r.c_N_per_m = t.c_N_per_m;
    r.d_Ns_per_m = t.d_Ns_per_m;
    r.settle_estimate_s = t.settle_time_estimate_s;
    const ModalResult fixed =
        analyse_realised(p, opt.fixed_c_N_per_m, opt.fixed_d_Ns_per_m, opt.loop);
    r.fixed_stable = fixed.max_real_part_1_s < 0;
    r.fixed_settle_estimate_s = 3.0 / fixed.slowest_decay_rate_1_s;
  });
}

std::vector<SchedulePointResult> commission_schedule(const PlantConfig& plant,
                                                     const EnvelopeGrid& grid,
                                                     const CommissionScheduleOptions& opt) {
  return for_each_point(plant, grid, opt.jobs, [&](const PlantConfig& p, SchedulePointResult& r) {
    CommissionOptions co;
    co.config_path = opt.config_path;
    const CommissionResult c = run_commission(p, co);
    r.modes_hz = c.boom.frequencies_hz;
    r.first_mode_hz = r.modes_hz.empty() ? 0.0 : r.modes_hz.front();
    if (!c.boom_ran || c.boom_run.state != "done") {
      r.outcome = "boom test " + (c.boom_ran ? c.boom_run.state + ": " + c.boom_run.abort_reason
                                             : std::string("not run"));
    } else if (!c.suggestion.ok) {
      r.outcome = "no suggestion: " + c.suggestion.reason;
    } else {
      r.c_N_per_m = c.suggestion.c_N_per_m;
      r.d_Ns_per_m = c.suggestion.d_Ns_per_m;
      r.settle_estimate_s = c.suggestion.predicted_settle_s;
    }
  });
}

std::string schedule_toml(const std::vector<SchedulePointResult>& points, const std::string& how,
                          ScheduleMethod method) {
  std::string s;
  char buf[256];
  const bool commissioned = method == ScheduleMethod::kCommissioned;
  if (commissioned) {
    s += "# Pose-scheduled c and d (issue 18 §2), commissioned in lockstep by\n#   " + how + "\n";
    s += "# At each pose and fill: the daemon's valve and boom tests and its suggestion, what\n"
         "# `boomdampctl commission point` prints there (no plant model in the numbers).\n";
  } else {
    s += "# Pose-scheduled c and d (issue 18 §2), made on the model by\n#   " + how + "\n";
    s += "# At each pose and fill: the realised loop's best (c, d) inside [limits] (the box the\n"
         "# stability analysis over the uncertainty set allows), d not below the fixed d unless\n"
         "# --below-fixed-d.\n";
  }
  s += "# Between the points the daemon weighs them by inverse distance in the arms'\n"
       "# inclinations; without BOOM_POSE it uses the fixed c, d of [spring_damper].\n";
  s += "[schedule]\nenabled = 1\n";
  for (const SchedulePointResult& p : points) {
    if (p.outcome != "done") {
      std::snprintf(buf, sizeof buf, "\n# %s, line %s: left out (%s)\n", p.pose.c_str(),
                    p.filled ? "full" : "empty", p.outcome.c_str());
      s += buf;
      continue;
    }
    if (commissioned) {
      std::string modes;
      for (const double f : p.modes_hz) {
        std::snprintf(buf, sizeof buf, "%s%.3f", modes.empty() ? "" : " ", f);
        modes += buf;
      }
      std::snprintf(buf, sizeof buf,
                    "\n[[schedule.point]]\nname = \"%s, line %s\"  # modes %s Hz, predicted settle "
                    "%.2f s\n",
                    p.pose.c_str(), p.filled ? "full" : "empty", modes.c_str(),
                    p.settle_estimate_s);
    } else {
      std::snprintf(buf, sizeof buf,
                    "\n[[schedule.point]]\nname = \"%s, line %s\"  # f1 %.3f Hz, model settle "
                    "%.2f s (fixed c, d: %.2f s)\n",
                    p.pose.c_str(), p.filled ? "full" : "empty", p.first_mode_hz,
                    p.settle_estimate_s, p.fixed_settle_estimate_s);
    }
    s += buf;
    std::snprintf(buf, sizeof buf, "inclination_deg = [%.2f, %.2f, %.2f, %.2f]\n",
                  p.inclination_deg[0], p.inclination_deg[1], p.inclination_deg[2],
                  p.inclination_deg[3]);
    s += buf;
    s += std::string("line = \"") + (p.filled ? "full" : "empty") + "\"\n";
    std::snprintf(buf, sizeof buf, "c_N_per_m = %.4g\nd_Ns_per_m = %.4g\n", p.c_N_per_m,
                  p.d_Ns_per_m);
    s += buf;
  }
  return s;
}

}  // namespace boomdamp::sim
