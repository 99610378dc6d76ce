#include "boomdamp/sim/plant_config.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

#include "boomdamp/toml_reader.hpp"
#include "pose_reader.hpp"

namespace boomdamp::sim {

int PlantConfig::cylinder_link() const {
  if (!cylinder) return -1;
  for (size_t i = 0; i < links.size(); ++i) {
    if (links[i].name == cylinder->joint) return static_cast<int>(i);
  }
  return -1;
}

std::array<double, 4> arm_inclinations_deg(const PlantConfig& plant, double hinge_angle_rad) {
  std::array<double, 4> out{};
  const int cyl = plant.cylinder_link();
  double absolute_deg = 0;
  for (std::size_t i = 0; i < out.size(); ++i) {
    if (i < plant.links.size()) {
      absolute_deg += static_cast<int>(i) == cyl ? hinge_angle_rad * 180.0 / std::numbers::pi
                                                 : plant.links[i].joint_angle_deg;
    }
    out[i] = absolute_deg;
  }
  return out;
}

double PipelineConfig::area_m2() const {
  return std::numbers::pi / 4 * inner_diameter_m * inner_diameter_m;
}

double PipelineConfig::concrete_kg_m() const { return concrete_density_kg_m3 * area_m2(); }

double PipelineConfig::added_mass_per_length_kg_m() const {
  if (in_link_mass) return filled ? 0.0 : -concrete_kg_m();
  return wall_mass_kg_m + (filled ? concrete_kg_m() : 0.0);
}

double PlantConfig::line_length_m() const {
  double l = pipeline.value_or(PipelineConfig{}).end_hose_length_m;
  for (const LinkConfig& k : links) l += k.length_m;
  return l;
}

double PlantConfig::link_mass_per_length_kg_m(size_t link) const {
  const double m = links.at(link).mass_per_length_kg_m;
  return pipeline ? m + pipeline->added_mass_per_length_kg_m() : m;
}

double cylinder_stroke_m(const CylinderConfig& c, double hinge_angle_rad) {
  // The same geometry as Plant::linkage(), in the inner link's frame (the stroke does not depend on
  // the inner link's own angle).
  const LinkageConfig& lk = c.linkage;
  constexpr double kDeg = std::numbers::pi / 180.0;
  const double b1 = lk.base_angle_deg * kDeg, b2 = hinge_angle_rad + lk.rod_angle_deg * kDeg;
  const double dx = lk.rod_arm_m * std::cos(b2) - lk.base_arm_m * std::cos(b1);
  const double dz = lk.rod_arm_m * std::sin(b2) - lk.base_arm_m * std::sin(b1);
  return std::hypot(dx, dz) - lk.retracted_length_m;
}

Pose parse_pose_arg(std::string_view text) {
  Pose pose;
  std::string s(text);
  for (size_t start = 0; start <= s.size() && !s.empty();) {
    const size_t comma = std::min(s.find(',', start), s.size());
    const std::string part = s.substr(start, comma - start);
    start = comma + 1;
    const size_t eq = part.find('=');
    const std::string name = eq == std::string::npos ? "" : part.substr(0, eq);
    double deg = 0;
    size_t used = 0;
    bool ok = !name.empty();
    if (ok) {
      try {
        deg = std::stod(part.substr(eq + 1), &used);
      } catch (const std::exception&) {
        ok = false;
      }
      ok = ok && used == part.size() - eq - 1 && std::isfinite(deg) && std::abs(deg) <= 180;
    }
    if (!ok) {
      throw ConfigError("--pose: '" + part +
                        "' must be LINK=DEGREES with |DEGREES| <= 180 (A=40,B=-20,C=0,D=-10)");
    }
    pose.push_back({name, deg});
  }
  if (pose.empty()) throw ConfigError("--pose: empty (A=40,B=-20,C=0,D=-10)");
  return pose;
}

Pose merge_pose(Pose base, const Pose& over) {
  for (const JointAngle& j : over) {
    auto it = std::find_if(base.begin(), base.end(),
                           [&](const JointAngle& b) { return b.link == j.link; });
    if (it != base.end()) {
      it->deg = j.deg;
    } else {
      base.push_back(j);
    }
  }
  return base;
}

void apply_pose(PlantConfig& plant, const Pose& pose, const std::string& source) {
  const int cyl = plant.cylinder_link();
  for (const JointAngle& j : pose) {
    auto it = std::find_if(plant.links.begin(), plant.links.end(),
                           [&](const LinkConfig& l) { return l.name == j.link; });
    if (it == plant.links.end()) {
      throw ConfigError(source + ": pose '" + j.link + "_deg': the plant has no link named '" +
                        j.link + "'");
    }
    if (static_cast<int>(it - plant.links.begin()) == cyl) {
      const CylinderConfig& c = *plant.cylinder;
      const double y = cylinder_stroke_m(c, j.deg * std::numbers::pi / 180.0);
      if (!(y >= 0 && y <= c.stroke_m)) {
        std::ostringstream m;
        m << source << ": pose '" << j.link << "_deg' = " << j.deg << " puts the " << j.link
          << "-cylinder at stroke " << y << " m, outside 0.." << c.stroke_m << " m";
        throw ConfigError(m.str());
      }
    }
    it->joint_angle_deg = j.deg;
  }
}

namespace {

LinkConfig read_link(TableReader& r) {
  LinkConfig l;
  l.name = r.require_string("name");
  l.length_m = r.require_double("length_m", 0.1, 100);
  l.mass_per_length_kg_m = r.require_double("mass_per_length_kg_m", 0.01, 1e5);
  l.bending_stiffness_N_m2 = r.require_double("bending_stiffness_N_m2", 1, 1e13);
  l.axial_stiffness_N = r.get_double("axial_stiffness_N", 20.0 * l.bending_stiffness_N_m2, 1, 1e16);
  l.joint_angle_deg = r.require_double("joint_angle_deg", -180, 180);
  if (r.has("joint_stiffness_N_m_per_rad")) {
    l.joint_stiffness_N_m_per_rad = r.require_double("joint_stiffness_N_m_per_rad", 1, 1e14);
  }
  l.elements = static_cast<int>(r.get_int("elements", 0, 1, 200));
  r.finish();
  return l;
}

void read_cylinder(TableReader& r, CylinderConfig& c) {
  c.joint = r.require_string("joint");
  c.piston_area_m2 = r.require_double("piston_area_m2", 1e-4, 1);
  c.area_ratio = r.require_double("area_ratio", 1.0001, 20);
  c.stroke_m = r.require_double("stroke_m", 0.05, 10);
  c.dead_volume_A_m3 = r.get_double("dead_volume_A_m3", c.dead_volume_A_m3, 1e-6, 1);
  c.dead_volume_B_m3 = r.get_double("dead_volume_B_m3", c.dead_volume_B_m3, 1e-6, 1);
  c.oil_bulk_modulus_Pa = r.require_double("oil_bulk_modulus_Pa", 1e7, 1e10);
  c.valve_flow_coefficient = r.require_double("valve_flow_coefficient", 1e-10, 1e-2);
  c.supply_pressure_Pa = r.require_double("supply_pressure_Pa", 1e5, 1e8);
  c.tank_pressure_Pa = r.require_double("tank_pressure_Pa", 0, 5e6);
  c.relief_pressure_Pa = r.get_double("relief_pressure_Pa", c.relief_pressure_Pa, 1e6, 1e8);
  c.relief_flow_gain_m3_s_Pa =
      r.get_double("relief_flow_gain_m3_s_Pa", c.relief_flow_gain_m3_s_Pa, 1e-14, 1e-6);
  c.laminar_pressure_Pa = r.get_double("laminar_pressure_Pa", c.laminar_pressure_Pa, 1e2, 5e6);
  c.leakage_m3_s_Pa = r.get_double("leakage_m3_s_Pa", c.leakage_m3_s_Pa, 0, 1e-9);
  c.initial_pressure_B_Pa = r.get_double("initial_pressure_B_Pa", c.initial_pressure_B_Pa, 0, 1e8);
  c.coulomb_friction_N = r.get_double("coulomb_friction_N", c.coulomb_friction_N, 0, 1e6);
  c.stribeck_friction_N = r.get_double("stribeck_friction_N", c.stribeck_friction_N, 0, 1e6);
  c.stribeck_velocity_m_s = r.get_double("stribeck_velocity_m_s", c.stribeck_velocity_m_s, 1e-5, 1);
  c.viscous_friction_Ns_per_m =
      r.get_double("viscous_friction_Ns_per_m", c.viscous_friction_Ns_per_m, 0, 1e8);
  c.friction_smoothing_m_s =
      r.get_double("friction_smoothing_m_s", c.friction_smoothing_m_s, 1e-5, 1);
  c.end_stop_stiffness_N_m =
      r.get_double("end_stop_stiffness_N_m", c.end_stop_stiffness_N_m, 1e4, 1e11);
  c.spool_natural_frequency_hz =
      r.get_double("spool_natural_frequency_hz", c.spool_natural_frequency_hz, 0.5, 500);
  c.spool_damping_ratio = r.get_double("spool_damping_ratio", c.spool_damping_ratio, 0.05, 5);
  c.spool_max_rate_1_s = r.get_double("spool_max_rate_1_s", c.spool_max_rate_1_s, 0, 1e4);
  c.air_fraction = r.get_double("air_fraction", c.air_fraction, 0, 0.2);
  c.air_polytropic_exponent =
      r.get_double("air_polytropic_exponent", c.air_polytropic_exponent, 1, 1.4);
  c.supply_flow_max_m3_s = r.get_double("supply_flow_max_m3_s", c.supply_flow_max_m3_s, 0, 1);
  c.supply_volume_m3 = r.get_double("supply_volume_m3", c.supply_volume_m3, 1e-5, 1);
  c.supply_time_constant_s =
      r.get_double("supply_time_constant_s", c.supply_time_constant_s, 1e-4, 10);
  c.supply_pressure_droop_Pa =
      r.get_double("supply_pressure_droop_Pa", c.supply_pressure_droop_Pa, 1e3, 1e7);
  c.supply_leakage_m3_s_Pa =
      r.get_double("supply_leakage_m3_s_Pa", c.supply_leakage_m3_s_Pa, 0, 1e-9);
  if (c.supply_pressure_Pa <= c.tank_pressure_Pa) {
    r.fail("supply_pressure_Pa", "must be above tank_pressure_Pa");
  }
  if (c.relief_pressure_Pa <= c.supply_pressure_Pa) {
    r.fail("relief_pressure_Pa", "must be above supply_pressure_Pa");
  }

  TableReader lk = r.require_table("linkage");
  c.linkage.base_arm_m = lk.require_double("base_arm_m", 0.05, 10);
  c.linkage.base_angle_deg = lk.require_double("base_angle_deg", -360, 360);
  c.linkage.rod_arm_m = lk.require_double("rod_arm_m", 0.05, 10);
  c.linkage.rod_angle_deg = lk.require_double("rod_angle_deg", -360, 360);
  c.linkage.retracted_length_m = lk.require_double("retracted_length_m", 0.05, 20);
  lk.finish();

  if (auto vc = r.get_table("valve_curve")) {
    c.valve_curve.dead_band = vc->get_double("dead_band", c.valve_curve.dead_band, 0, 0.5);
    c.valve_curve.offset = vc->get_double("offset", c.valve_curve.offset, -0.2, 0.2);
    c.valve_curve.gain_positive =
        vc->get_double("gain_positive", c.valve_curve.gain_positive, 0.1, 3);
    c.valve_curve.gain_negative =
        vc->get_double("gain_negative", c.valve_curve.gain_negative, 0.1, 3);
    c.valve_curve.hysteresis = vc->get_double("hysteresis", c.valve_curve.hysteresis, 0, 0.2);
    vc->finish();
  }
  if (auto cb = r.get_table("counterbalance")) {
    CounterbalanceConfig& v = c.counterbalance;
    v.enabled = cb->get_bool("enabled", true);
    v.cracking_pressure_Pa =
        cb->get_double("cracking_pressure_Pa", v.cracking_pressure_Pa, 1e5, 1e8);
    v.pilot_ratio = cb->get_double("pilot_ratio", v.pilot_ratio, 0.5, 50);
    v.full_open_pressure_Pa =
        cb->get_double("full_open_pressure_Pa", v.full_open_pressure_Pa, 1e4, 5e7);
    v.flow_coefficient = cb->get_double("flow_coefficient", v.flow_coefficient, 1e-10, 1e-2);
    v.time_constant_s = cb->get_double("time_constant_s", v.time_constant_s, 1e-4, 1);
    v.check_cracking_pressure_Pa =
        cb->get_double("check_cracking_pressure_Pa", v.check_cracking_pressure_Pa, 1e3, 5e6);
    v.line_volume_m3 = cb->get_double("line_volume_m3", v.line_volume_m3, 1e-5, 1);
    v.neutral_bleed_m3_s_Pa =
        cb->get_double("neutral_bleed_m3_s_Pa", v.neutral_bleed_m3_s_Pa, 0, 1e-8);
    if (v.enabled && v.cracking_pressure_Pa >= c.relief_pressure_Pa) {
      cb->fail("cracking_pressure_Pa", "must be below the cylinder's relief_pressure_Pa");
    }
    cb->finish();
  }
  r.finish();
}

PlantConfig plant_from_table(const toml::table& root, const std::string& path) {
  TableReader r(root, path);
  PlantConfig p;
  p.file = path;
  p.name = r.get_string("name", "unnamed");
  p.gravity_m_s2 = r.require_double("gravity_m_s2", 0, 30);
  p.time_step_s = r.get_double("time_step_s", p.time_step_s, 1e-6, 1e-2);
  const std::string integrator = r.get_string("integrator", integrator_name(p.integrator));
  if (const auto i = parse_integrator(integrator)) {
    p.integrator = *i;
  } else {
    r.fail("integrator", "must be \"rk4\" or \"multirate\", not \"" + integrator + "\"");
  }
  p.fast_step_s = r.get_double("fast_step_s", p.fast_step_s, 1e-6, 1e-2);

  if (auto s = r.get_table("structure")) {
    StructureConfig& st = p.structure;
    st.elements_per_link = static_cast<int>(s->get_int("elements_per_link", 8, 4, 200));
    st.modal_damping_ratio = s->get_double("modal_damping_ratio", st.modal_damping_ratio, 0, 1);
    st.modal_cutoff_hz = s->get_double("modal_cutoff_hz", st.modal_cutoff_hz, 1, 1e5);
    st.max_modes = static_cast<int>(s->get_int("max_modes", st.max_modes, 1, 500));
    st.relinearise_deg = s->get_double("relinearise_deg", st.relinearise_deg, 0.01, 90);
    s->finish();
  }

  for (TableReader& lr : r.require_table_array("links")) p.links.push_back(read_link(lr));
  if (p.links.empty()) r.fail("links", "needs at least one link");

  TableReader tip = r.require_table("tip");
  p.tip_mass_kg = tip.require_double("mass_kg", 0, 1e5);
  tip.finish();

  if (auto cr = r.get_table("cylinder")) {
    CylinderConfig c;
    read_cylinder(*cr, c);
    p.cylinder = c;
    if (p.cylinder_link() < 1) {
      cr->fail("joint", "must name a link other than the first (the cylinder sits between two)");
    }
  }

  if (auto pr = r.get_table("pipeline")) {
    PipelineConfig l;
    l.inner_diameter_m = pr->get_double("inner_diameter_m", l.inner_diameter_m, 0.02, 0.5);
    l.wall_mass_kg_m = pr->require_double("wall_mass_kg_m", 0, 1e3);
    l.concrete_density_kg_m3 =
        pr->get_double("concrete_density_kg_m3", l.concrete_density_kg_m3, 500, 5000);
    l.filled = pr->get_bool("filled", l.filled);
    l.in_link_mass = pr->get_bool("in_link_mass", l.in_link_mass);
    l.end_hose_length_m = pr->get_double("end_hose_length_m", l.end_hose_length_m, 0, 20);
    l.dogleg_offset_m = pr->get_double("dogleg_offset_m", l.dogleg_offset_m, -2, 2);
    pr->finish();
    p.pipeline = l;
    for (size_t i = 0; i < p.links.size(); ++i) {
      if (p.link_mass_per_length_kg_m(i) <= 0) {
        pr->fail("in_link_mass",
                 "the empty line leaves link " + p.links[i].name +
                     " without mass (its mass_per_length_kg_m is below the concrete)");
      }
    }
  }

  // Last, so that the pose's C angle is checked against the cylinder just read.
  if (const Pose pose = read_pose_table(root, r); !pose.empty()) apply_pose(p, pose, path);

  if (auto sr = r.get_table("sensors")) {
    SensorConfig& s = p.sensors;
    s.position_resolution_m =
        sr->get_double("position_resolution_m", s.position_resolution_m, 1e-8, 1e-2);
    s.position_rate_hz = sr->get_double("position_rate_hz", s.position_rate_hz, 1, 1e5);
    s.force_noise_N = sr->get_double("force_noise_N", s.force_noise_N, 0, 1e5);
    s.force_offset_N = sr->get_double("force_offset_N", s.force_offset_N, -1e5, 1e5);
    s.force_rate_hz = sr->get_double("force_rate_hz", s.force_rate_hz, 1, 1e5);
    s.pressure_noise_Pa = sr->get_double("pressure_noise_Pa", s.pressure_noise_Pa, 0, 1e7);
    s.pressure_rate_hz = sr->get_double("pressure_rate_hz", s.pressure_rate_hz, 1, 1e5);
    s.seed = static_cast<unsigned>(sr->get_int("seed", s.seed, 0, 1LL << 31));
    sr->finish();
  }
  if (auto br = r.get_table("bench")) {
    p.bench.load_mass_kg = br->get_double("load_mass_kg", p.bench.load_mass_kg, 1, 1e5);
    p.bench.load_damping_Ns_per_m =
        br->get_double("load_damping_Ns_per_m", p.bench.load_damping_Ns_per_m, 0, 1e7);
    br->finish();
  }
  r.finish();
  return p;
}

}  // namespace

std::optional<Integrator> parse_integrator(std::string_view name) {
  if (name == "rk4") return Integrator::kRk4;
  if (name == "multirate" || name == "rosenbrock") return Integrator::kMultirate;
  return std::nullopt;
}

const char* integrator_name(Integrator i) { return i == Integrator::kRk4 ? "rk4" : "multirate"; }

PlantConfig load_plant(const std::string& path) {
  return plant_from_table(TableReader::parse_file(path), path);
}

PlantConfig parse_plant(std::string_view text, const std::string& name) {
  return plant_from_table(TableReader::parse_text(text, name), name);
}

}  // namespace boomdamp::sim
