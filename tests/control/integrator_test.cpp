// Issue 22 §1: the multirate integrator against the RK4 reference, through the daemon's loop,
// on the README's scenarios, on the nominal plant and on two corners of the uncertainty set,
// damping off and on.
//
// A figure is held to 1 % only where the reference itself has converged: RK4 at half its step
// agrees with RK4 within 0.5 %. Figures that hang on a single threshold crossing of a stick-slip
// (the knock's 5 % settle with damping on: the README's bimodal 1.4/1.9 s) do not converge in RK4
// either. Held: every converged figure on the nominal plant, and every damping-off figure on the
// corners. Printed, not held: the corners' damping-on figures, where the multirate integrator
// does not yet agree (the 18 kN seals' shake, the soft oil's pumping): why RK4 stays the default.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "boomdamp/sim/lockstep.hpp"
#include "boomdamp/sim/plant.hpp"
#include "boomdamp/sim/scenario.hpp"
#include "boomdamp/sim/uncertainty.hpp"

namespace boomdamp::sim {
namespace {

const std::string kAssets = BOOMDAMP_ASSETS;

struct Figures {
  double settle_s, decay_1_s, force_N, tip_rms_m;
};

Figures run(PlantConfig plant, Integrator integrator, double rk4_step_s, const Scenario& sc,
            bool damping, RunOptions opt) {
  plant.integrator = integrator;
  plant.time_step_s = rk4_step_s;
  opt.damping = damping;
  opt.config_path = kAssets + "/config/boomdampd.toml";
  const RunResult r = run_lockstep(plant, sc, opt);
  EXPECT_EQ(r.integrator, integrator == Integrator::kRk4 ? "rk4" : "multirate");
  return {r.decay.settle_time_s, r.decay.decay_rate_1_s, r.decay.force_amplitude_N, r.tip.rms_m};
}

double rel(double a, double b) { return std::abs(a - b) / std::max(std::abs(b), 1e-12); }

TEST(Integrator, MultirateAgreesWithTheRk4ReferenceWhereTheReferenceConverges) {
  const PlantConfig nominal = load_plant(kAssets + "/plants/default.toml");
  const UncertaintySet set = load_uncertainty(kAssets + "/plants/uncertainty.toml");
  struct Case {
    std::string name;
    PlantConfig plant;
    RunOptions opt;
  };
  std::vector<Case> cases{{"nominal", nominal, {}}};
  // The seals at 3 % of the force (RK4's step cut to 87 us there) and the softest oil column.
  for (const Corner& c : corner_design(set)) {
    if (c.name != "coulomb_friction_N:high" && c.name != "oil_bulk_modulus_Pa:low") continue;
    Case k{c.name, nominal, {}};
    apply_corner(set, c, k.plant, k.opt);
    cases.push_back(k);
  }
  ASSERT_EQ(cases.size(), 3u);
  int compared = 0, unconverged = 0, corner_gaps = 0;
  for (const Case& k : cases) {
    for (const char* name : {"tip-impulse", "tip-shake", "pumping-resonant", "pump-start"}) {
      const Scenario sc = load_scenario(kAssets + "/scenarios/" + name + ".toml");
      for (const bool damping : {false, true}) {
        const double h = k.plant.time_step_s;
        const Figures ref = run(k.plant, Integrator::kRk4, h, sc, damping, k.opt);
        const Figures half = run(k.plant, Integrator::kRk4, h / 2, sc, damping, k.opt);
        const Figures fast = run(k.plant, Integrator::kMultirate, h, sc, damping, k.opt);
        const double Figures::*keys[] = {&Figures::settle_s, &Figures::decay_1_s, &Figures::force_N,
                                         &Figures::tip_rms_m};
        const char* labels[] = {"settle_s", "decay_1_s", "force_N", "tip_rms_m"};
        for (int i = 0; i < 4; ++i) {
          const double r = ref.*keys[i], r2 = half.*keys[i], f = fast.*keys[i];
          const std::string where = k.name + " " + name + (damping ? " on " : " off ") + labels[i];
          std::printf("%-52s rk4 %.5g  rk4/2 %.5g  multirate %.5g (%+.2f %%)\n", where.c_str(), r,
                      r2, f, 100 * (f - r) / r);
          if (rel(r2, r) > 0.005) {
            EXPECT_TRUE(damping) << where << ": RK4 does not converge on a damping-off figure";
            ++unconverged;
            continue;
          }
          if (damping && k.name != "nominal") {
            if (rel(f, r) >= 0.01) ++corner_gaps;
            continue;
          }
          ++compared;
          EXPECT_LT(rel(f, r), 0.01) << where << ": rk4 " << r << ", multirate " << f;
        }
      }
    }
  }
  std::printf(
      "held %d figures to 1 %%; %d where RK4 does not converge; corners, damping on: %d "
      "off by 1 %% or more\n",
      compared, unconverged, corner_gaps);
  // Every damping-off figure (3 plants x 4 scenarios x 4) and 8 of the nominal's 16 damping-on.
  EXPECT_GE(compared, 48 + 8);
}

// A valve opened wide into a hose with air in it: the hose's pressure rise steepens as the air
// compresses, an eigenvalue near +1/h that a 1 ms step got wrong (the hose fell to -33 MPa and
// the piston never moved) until the step halves on its error estimate.
TEST(Integrator, AWideOpenValveMovesThePistonAsRk4Does) {
  PlantConfig p = load_plant(kAssets + "/plants/default.toml");
  double stroke_m[2];
  for (int k = 0; k < 2; ++k) {
    p.integrator = k ? Integrator::kMultirate : Integrator::kRk4;
    Plant plant(p);
    PlantInputs in;
    in.valve_enable = true;
    in.valve_command = 0.5;
    for (int i = 0; i < 1500; ++i) plant.step(0.002, in);
    stroke_m[k] = plant.truth(false).piston_position_m - 0.75;
    if (k) {
      EXPECT_GT(plant.step_halvings(), 0);
    }
  }
  EXPECT_GT(stroke_m[0], 0.2);
  EXPECT_NEAR(stroke_m[1], stroke_m[0], 0.01 * stroke_m[0]);
}

TEST(Integrator, TheFileChoosesAndRk4StaysTheReference) {
  PlantConfig p = load_plant(kAssets + "/plants/default.toml");
  EXPECT_EQ(p.integrator, Integrator::kRk4);
  EXPECT_EQ(Plant(p).integrator(), Integrator::kRk4);
  EXPECT_DOUBLE_EQ(Plant(p).step_s(), p.time_step_s);
  p.integrator = Integrator::kMultirate;
  EXPECT_EQ(Plant(p).integrator(), Integrator::kMultirate);
  EXPECT_DOUBLE_EQ(Plant(p).step_s(), p.fast_step_s);
  std::ifstream file(kAssets + "/plants/default.toml");
  const std::string text((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  EXPECT_EQ(parse_plant("integrator = \"multirate\"\n" + text, "inline").integrator,
            Integrator::kMultirate);
  EXPECT_THROW(parse_plant("integrator = \"euler\"\n" + text, "inline"), std::exception);
  EXPECT_EQ(parse_integrator("rk4"), Integrator::kRk4);
  EXPECT_EQ(parse_integrator("multirate"), Integrator::kMultirate);
  EXPECT_FALSE(parse_integrator("euler").has_value());
  // The bench and the ideal element keep RK4 (their own fine steps).
  PlantOptions bench;
  bench.bench = true;
  EXPECT_EQ(Plant(load_plant(kAssets + "/plants/default.toml"), bench).integrator(),
            Integrator::kRk4);
}

}  // namespace
}  // namespace boomdamp::sim
