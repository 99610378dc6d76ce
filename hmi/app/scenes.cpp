#include "scenes.hpp"

#include <cmath>
#include <cstdint>

namespace boomdamp::hmi {

namespace {

constexpr double kTelemetryRate_Hz = 50;
constexpr double kStaticForce_N = 170.5e3;  // README: the default plant's static C force
constexpr double kPi = 3.14159265358979323846;

// Deterministic noise (no <random>: its distributions differ between standard libraries).
class Noise {
 public:
  double Next() {  // uniform in [-1, 1]
    state_ = state_ * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(state_ >> 11) / static_cast<double>(1ULL << 52) - 1.0;
  }

 private:
  std::uint64_t state_ = 0x853c49e6748fea9bULL;
};

// The boom's force after a disturbance: undamped first mode (0.81 Hz, barely damped) until
// t_on_s, then the damped first mode (0.59 Hz, decay 1.9 1/s, README's figures).
struct Swing {
  double t_start_s;
  double amplitude_N;
  double t_on_s;  // damping engaged; +inf = never
  double Force(double t) const {
    if (t < t_start_s) return 0;
    const double f_off = 0.81, sigma_off = 0.041;
    if (t < t_on_s) {
      return amplitude_N * std::exp(-sigma_off * (t - t_start_s)) *
             std::sin(2 * kPi * f_off * (t - t_start_s));
    }
    const double a_on = amplitude_N * std::exp(-sigma_off * (t_on_s - t_start_s));
    const double phase_on = 2 * kPi * f_off * (t_on_s - t_start_s);
    return a_on * std::exp(-1.9 * (t - t_on_s)) *
           std::sin(phase_on + 2 * kPi * 0.59 * (t - t_on_s));
  }
  double Velocity(double t) const {  // piston velocity that goes with it, m/s
    if (t < t_on_s || t < t_start_s) return 0;
    return -Force(t) / 1.2e6;  // v_set = -(F - F_static)/d with the spring term small
  }
};

struct FeedOptions {
  Swing swing{0, 0, INFINITY};
  double t_from_s;
  double t_to_s;  // exclusive
  double position_m = 0.742;
  // As the daemon sets it on engage: the piston plus the static load's stretch F/c (183 mm).
  double spring_base_m = 0.742 + kStaticForce_N / 9.3e5;
  bool sensors_ready = true;
  double data_age_ms = 6;
  std::vector<std::string> faults;  // from t_fault_s on
  double t_fault_s = INFINITY;
  std::string first_fault;
  std::string fault_action;
  std::vector<FaultDetail> fault_details;  // as the daemon ranks the active faults
  // From this time on (>= t_fault_s) the active faults are these instead (a second cause).
  double t_second_s = INFINITY;
  std::vector<std::string> second_faults;
  std::vector<FaultDetail> second_details;
  bool force_stops_at_fault = false;  // a sensor timeout: no new force values
  bool hold = false;     // from t_fault_s on the daemon is in HOLD (a transient), not FAULT
  std::string degraded;  // from t_fault_s on DEGRADED without this sensor, damping going on
  Kpis kpi;
  std::optional<CommissioningInfo> commissioning;  // what the daemon's telemetry says of it
  std::optional<MachineInfo> machine;  // pump and pose (issue 18), if the machine has them
  // Active all along, outside a fault: warnings, which change no state.
  std::vector<std::string> warnings;
  std::vector<FaultDetail> warning_details;
};

void Feed(AppModel* m, const FeedOptions& o) {
  Noise noise;
  const double dt = 1.0 / kTelemetryRate_Hz;
  const auto n = static_cast<long>(std::llround((o.t_to_s - o.t_from_s) / dt));
  for (long i = 0; i < n; ++i) {
    const double t = o.t_from_s + static_cast<double>(i) * dt;
    const bool faulted = t >= o.t_fault_s;
    const bool degraded = faulted && !o.degraded.empty();
    const bool damping = t >= o.swing.t_on_s && (!faulted || degraded);
    Telemetry tm;
    if (!(faulted && o.force_stops_at_fault)) {
      // Strain-gauge noise, 3 sigma ~ 900 N (README).
      tm.rod_force_N = kStaticForce_N + o.swing.Force(t) + 300 * noise.Next();
      tm.piston_position_m = o.position_m + (damping ? o.swing.Force(t) / 9.3e5 * 0.2 : 0.0);
      const double v = damping ? o.swing.Velocity(t) : 0.0;
      tm.piston_velocity_m_s = v + 0.0004 * noise.Next();
      tm.v_set_m_s = v;
      tm.valve_command = damping ? v / 0.17 : 0.0;
      tm.data_age_ms = o.data_age_ms;
    } else {
      // The daemon keeps reporting; its newest sensor sample grows old.
      tm.data_age_ms = (t - o.t_fault_s) * 1e3 + 100;
    }
    tm.state = degraded  ? DampingState::kDegraded
               : faulted ? (o.hold ? DampingState::kHold : DampingState::kFault)
                         : (damping ? DampingState::kDamping : DampingState::kStandby);
    tm.sensor_lost = degraded ? o.degraded : "";
    tm.hold_cause = faulted && o.hold && !o.faults.empty() ? o.faults.front() : "";
    const bool second = faulted && t >= o.t_second_s;
    tm.faults = second ? o.second_faults : faulted ? o.faults : o.warnings;
    if (!o.fault_details.empty() || !o.second_details.empty() || !o.warning_details.empty()) {
      tm.fault_details = second ? o.second_details : faulted ? o.fault_details : o.warning_details;
    }
    tm.first_fault = faulted && !o.hold ? o.first_fault : "";
    tm.fault_action = faulted ? o.fault_action : "";
    tm.c_N_per_m = 9.3e5;
    tm.d_Ns_per_m = 1.2e6;
    tm.limits = Limits{3.0e5, 6.0e6, 7.0e5, 4.0e6};
    tm.spring_base_m = o.spring_base_m;
    tm.sensors_ready = !(faulted && o.force_stops_at_fault) && o.sensors_ready;
    tm.kpi = o.kpi;
    if (faulted && o.degraded.empty()) {
      // Damping stopped acting (HOLD, FAULT): the daemon's estimator starts afresh.
      tm.kpi->valid = false;
      tm.kpi->reason = "waiting";
    }
    tm.loop_overruns = 0;
    // What the default plant's valve teaches in a shift's work (lockstep, pumping-resonant:
    // null +0.0055, dead band +0.0022 against the bench curve).
    tm.valve_adaptation = ValveAdaptationInfo{true, false, 0.0055, 0.0022, 340};
    tm.commissioning = o.commissioning;
    tm.machine = o.machine;
    m->OnTelemetry(tm, t);
  }
}

// The pump at its 160 m3/h through a full line, the inclinometers heard at this pose.
MachineInfo PumpingFullLine(const std::array<double, 4>& inclination_deg) {
  MachineInfo mi;
  mi.pump_state = "ok";
  mi.pumping = true;
  mi.line_filled = true;
  mi.strokes = 118;
  mi.delivery_rate_m3_h = 160.2;
  mi.pose_state = "ok";
  mi.inclination_deg = inclination_deg;
  return mi;
}

void Connect(AppModel* m, Role role, double t_s) {
  m->OnConnecting("/run/boomdamp/boomdampd.sock", t_s);
  m->OnWelcome(role, FixtureParams(), t_s);
}

// The daemon's answer to everything in the outbox: refused, with its words.
void RefuseOutbox(AppModel* m, const std::string& reason, double t_s) {
  for (const Command& c : m->TakeOutbox()) m->OnReply(c.id, false, reason, t_s);
}

// Times relative to the scene's now (100 s).
constexpr double kNow = 100.0;

}  // namespace

std::vector<ParamEntry> FixtureParams() {
  struct Row {
    const char* name;
    double value, min, max;
    const char* unit;
    bool tech;
  };
  // The daemon's table with the defaults of assets/config/boomdampd.toml.
  const Row rows[] = {
      {"spring_damper.c_N_per_m", 9.3e5, 1e4, 1e8, "N/m", false},
      {"spring_damper.d_Ns_per_m", 1.2e6, 1e4, 1e8, "N*s/m", false},
      {"limits.c_min_N_per_m", 3.0e5, 1e4, 1e8, "N/m", true},
      {"limits.c_max_N_per_m", 6.0e6, 1e4, 1e8, "N/m", true},
      {"limits.d_min_Ns_per_m", 7.0e5, 1e4, 1e8, "N*s/m", true},
      {"limits.d_max_Ns_per_m", 4.0e6, 1e4, 1e8, "N*s/m", true},
      {"limits.max_piston_speed_m_s", 0.15, 0.001, 2, "m/s", true},
      {"limits.end_zone_m", 0.08, 0.001, 1, "m", true},
      {"spring_damper.parameter_slew_s", 0.5, 0, 10, "s", true},
      {"spring_base.jog_rate_max_m_s", 0.05, 0.001, 0.5, "m/s", true},
      {"spring_base.jog_accel_m_s2", 0.1, 0.001, 10, "m/s^2", true},
      {"cylinder.piston_area_m2", 0.0201, 1e-4, 1, "m^2", true},
      {"cylinder.area_ratio", 1.90, 1.0001, 20, "", true},
      {"cylinder.stroke_m", 1.5, 0.05, 10, "m", true},
      {"valve.valve_flow_coefficient", 1.8e-6, 1e-10, 1e-2, "m^3/(s*sqrt(Pa))", true},
      {"valve.tank_pressure_Pa", 0.3e6, 0, 5e6, "Pa", true},
      {"valve.min_pressure_drop_Pa", 0.5e6, 1e3, 1e7, "Pa", true},
      {"velocity_controller.integral_gain_1_per_s", 15, 0, 1000, "1/s", true},
      {"velocity_controller.integral_limit_m", 0.01, 0, 1, "m", true},
      {"velocity_controller.proportional_gain", 0.0, 0, 10, "", true},
      {"velocity_controller.lead_time_s", 0.012, 0, 0.1, "s", true},
      {"velocity_controller.velocity_filter_hz", 25, 1, 200, "Hz", true},
      {"velocity_controller.force_filter_hz", 20, 1, 250, "Hz", true},
      {"velocity_controller.opening_blend", 0.002, 0, 0.2, "", true},
      {"velocity_controller.pressure_side_B", 0, 0, 1, "", true},
  };
  std::vector<ParamEntry> out;
  for (const Row& r : rows) {
    ParamEntry e;
    e.name = r.name;
    e.value = r.value;
    e.min = r.min;
    e.max = r.max;
    e.unit = r.unit;
    e.technician_only = r.tech;
    out.push_back(e);
  }
  return out;
}

SessionData FixtureSession(std::int64_t id) {
  SessionData s;
  s.summary = {id, "2024-06-03 14:05", 150.0, "clean"};
  Noise noise;
  // 0-10 s calm, a knock at 10 s, undamped until 75 s; 75-80 s calm; a knock at 80 s with
  // damping on from 78 s.
  const Swing off{10, 60e3, INFINITY};
  const Swing on{80, 60e3, 80};
  const double dt = 0.02;
  for (int i = 0; i < 7500; ++i) {
    const double t = i * dt;
    const bool damping = t >= 78;
    const double f = t < 75 ? off.Force(t) : on.Force(t);
    s.samples.push_back({t, kStaticForce_N + f + 300 * noise.Next(), 0.742, 0, 0,
                         damping ? DampingState::kDamping : DampingState::kStandby});
  }
  s.kpis.push_back({78, 150, 60e3, 60e3, 0.8e3, 1.6, 0.15});
  s.events.push_back({78, "state_changed", "standby -> damping"});
  return s;
}

const std::vector<SceneSpec>& Scenes() {
  static const std::vector<SceneSpec> scenes = {
      {"standby", "connected, damping off, boom calm", 1280, 800, false, Role::kOperator},
      {"damping", "damping engaged on a swinging boom: the force decays", 1280, 800, false,
       Role::kOperator},
      {"hold_sensor_timeout",
       "position/force sensor silent for a moment: damping PAUSED (HOLD), resumes by itself", 1280,
       800, false, Role::kOperator},
      {"compact_hold", "800x480: damping paused by a sensor timeout", 800, 480, false,
       Role::kOperator},
      {"fault_sensor_timeout",
       "position/force sensor silent for longer than the 3 s hold: FAULT, sensor data greyed", 1280,
       800, false, Role::kOperator},
      {"degraded_gauges",
       "gauges and pressures disagree: DEGRADED, damping goes on with the force from the "
       "pressures",
       1280, 800, false, Role::kOperator},
      {"fault_valve", "valve reports a fault (and stops responding)", 1280, 800, false,
       Role::kOperator},
      {"fault_superseded",
       "FAULT tripped by corrupted frames, long cleared; now the force reading is stuck", 1280, 800,
       false, Role::kOperator},
      {"stale_link", "the daemon went away 3 s ago: everything greyed", 1280, 800, false,
       Role::kOperator},
      {"refused", "the daemon refused a c change and a damping request", 1280, 800, false,
       Role::kOperator},
      {"technician",
       "technician screen: limits, settings (c = 8e6 typed, refused with the daemon's reason), "
       "tuning, sessions",
       1280, 800, false, Role::kTechnician},
      {"commissioning",
       "technician screen without a plant file: the commissioning wizard's step 2, the valve "
       "measured, a boom test running",
       1280, 800, false, Role::kTechnician},
      {"commissioning_suggest",
       "the commissioning wizard's last step: the suggestion beside the c, d in use, DISCARD and "
       "APPLY",
       1280, 800, false, Role::kTechnician},
      {"technician_schedule",
       "technician screen while pumping at a 52 deg pose, the line full: the pose schedule (off) "
       "in "
       "the sessions' place, each point's share of its c, d here, and what it would set",
       1280, 800, false, Role::kTechnician},
      {"compact_tech_schedule", "800x480 technician: the schedule's page, the same pose", 800, 480,
       false, Role::kTechnician},
      {"compact_technician", "800x480 technician: the settings page, the same refusal", 800, 480,
       false, Role::kTechnician},
      {"compact_tech_sessions", "800x480 technician: the sessions page, a session loaded", 800, 480,
       false, Role::kTechnician},
      {"compact_damping", "800x480: damping engaged", 800, 480, false, Role::kOperator},
      {"pumping",
       "damping while pumping 160 m3/h through a 45 deg boom, the line full: the pump's state and "
       "the boom's pose beside the piston",
       1280, 800, false, Role::kOperator},
      {"compact_pumping",
       "800x480: the same with the inclinometers lost: a warning, damping goes on (the small "
       "screen has no piston panel)",
       800, 480, false, Role::kOperator},
      {"compact_fault", "800x480: sensor timeout fault", 800, 480, false, Role::kOperator},
      {"night_damping", "night theme: damping engaged", 1280, 800, true, Role::kOperator},
      {"trend",
       "the force's 10-minute trend: a swing damped after 40 s, a 30 s link outage (a gap), "
       "a shake damped at once, a valve fault",
       1280, 800, false, Role::kOperator},
  };
  return scenes;
}

bool BuildScene(const std::string& name, AppModel* m, SceneSpec* spec) {
  const SceneSpec* found = nullptr;
  for (const SceneSpec& s : Scenes()) {
    if (s.name == name) found = &s;
  }
  if (found == nullptr) return false;
  *spec = *found;
  const double t0 = kNow - 40;
  Connect(m, spec->role, t0);
  FeedOptions o;
  o.t_from_s = t0;
  o.t_to_s = kNow;
  const Kpis damped{2.1e3, 1.6, 0.14, true, "valid"};
  const std::string timeout_action =
      "Position/force sensor silent: damping paused, resumes by itself; if it lasts or repeats, "
      "check the sensor cable and its power, then acknowledge.";

  if (name == "standby") {
    o.swing = {kNow - 80, 9e3, INFINITY};
    // What the daemon says of it by now: a swing of 0.3 kN, under the 3 kN worth measuring.
    o.kpi = {340, NAN, NAN, false, "calm"};
    Feed(m, o);
  } else if (name == "pumping" || name == "compact_pumping") {
    // The 45 deg pose of assets/envelope/default.toml, what its inclinometers read.
    o.swing = {kNow - 29, 30e3, kNow - 17};
    o.kpi = damped;
    MachineInfo mi = PumpingFullLine({45.0, 15.0, 0.3, -30.0});
    mi.pose_state = name == "pumping" ? "ok" : "lost";
    o.machine = mi;
    if (name == "compact_pumping") {
      o.warnings = {"boom_pose_timeout"};
      o.warning_details = {{"boom_pose_timeout", "warning",
                            "Inclination sensors silent: damping goes on with the fixed c and d. "
                            "Check their cable."}};
    }
    Feed(m, o);
  } else if (name == "damping" || name == "compact_damping" || name == "night_damping") {
    o.swing = {kNow - 29, 55e3, kNow - 17};
    o.kpi = damped;
    Feed(m, o);
  } else if (name == "fault_sensor_timeout" || name == "compact_fault") {
    // Silent for 5.5 s: held for 3 s, then latched.
    o.swing = {kNow - 29, 55e3, kNow - 17};
    o.kpi = damped;
    o.t_fault_s = kNow - 2.5;
    o.faults = {"cyl_state_timeout"};
    o.fault_details = {{"cyl_state_timeout", "transient", timeout_action}};
    o.first_fault = "cyl_state_timeout";
    o.fault_action = timeout_action;
    o.force_stops_at_fault = true;
    Feed(m, o);
  } else if (name == "hold_sensor_timeout" || name == "compact_hold") {
    // Damping on a swinging boom; the sensor node went quiet 0.1 s ago (a stall).
    o.swing = {kNow - 8, 40e3, kNow - 6};
    o.kpi = damped;
    o.t_fault_s = kNow - 0.1;
    o.faults = {"cyl_state_timeout"};
    o.fault_details = {{"cyl_state_timeout", "transient", timeout_action}};
    o.hold = true;
    o.force_stops_at_fault = true;
    Feed(m, o);
  } else if (name == "degraded_gauges") {
    // Damping on a swinging boom; 6 s ago the gauges began to disagree with the pressures:
    // damping went on with the force from the pressures, and the swing still decays.
    o.swing = {kNow - 12, 40e3, kNow - 10};
    o.kpi = damped;
    o.t_fault_s = kNow - 6;
    o.faults = {"force_implausible"};
    o.fault_details = {{"force_implausible", "latching",
                        "Rod force and cylinder pressures disagree: damping goes on with the force "
                        "from the pressures. Check the strain gauges and pressure sensors, then "
                        "acknowledge."}};
    o.first_fault = "force_implausible";
    o.fault_action = o.fault_details[0].action;
    o.degraded = "strain_gauges";
    Feed(m, o);
  } else if (name == "fault_valve") {
    o.swing = {kNow - 29, 55e3, kNow - 17};
    o.t_fault_s = kNow - 4;
    o.faults = {"valve_fault", "valve_not_responding"};
    o.first_fault = "valve_fault";
    o.fault_action =
        "Valve reports a fault: read the valve's fault code, check its supply and cable, then "
        "acknowledge.";
    Feed(m, o);
  } else if (name == "fault_superseded") {
    // Corrupted frames tripped FAULT 40 s ago and cleared at once; nobody acknowledged, and the
    // force reading has been stuck for 10 s: the banner names what blocks now, not the first.
    const std::string checksum_action =
        "Position/force frames corrupted: check the sensor cable, connectors and bus termination, "
        "then acknowledge.";
    o.swing = {kNow - 80, 55e3, kNow - 70};
    o.kpi = damped;
    o.t_fault_s = kNow - 40;
    o.faults = {"cyl_state_bad_checksum"};
    o.fault_details = {{"cyl_state_bad_checksum", "latching", checksum_action}};
    o.first_fault = "cyl_state_bad_checksum";
    o.fault_action = checksum_action;
    o.t_to_s = kNow - 39.9;
    Feed(m, o);
    FeedOptions later = o;
    later.t_to_s = kNow;
    later.t_from_s = kNow - 39.9;
    later.t_second_s = kNow - 10;
    later.second_faults = {"force_frozen"};
    later.second_details = {
        {"force_frozen", "latching",
         "Rod force reading stuck: check the strain-gauge amplifier, then acknowledge."}};
    later.faults = {};
    later.fault_details = {};
    Feed(m, later);
    // The operator acknowledged 2 s ago; the daemon refused: the stuck reading is still there.
    m->Acknowledge(kNow - 2);
    RefuseOutbox(m,
                 "ack refused by the supervisor: cause_active (the cause is still present: "
                 "acknowledge once it has cleared)",
                 kNow - 1.9);
  } else if (name == "stale_link") {
    o.swing = {kNow - 29, 55e3, kNow - 17};
    o.kpi = damped;
    o.t_to_s = kNow - 3;
    Feed(m, o);
    m->OnDisconnected("connection reset by peer", kNow + 1.4, kNow - 3);
  } else if (name == "refused") {
    o.swing = {kNow - 80, 9e3, INFINITY};
    o.t_to_s = kNow - 1;
    Feed(m, o);
    m->RequestC(7.0e6, kNow - 1);  // the stepper clamps to 6e6 ...
    m->RequestDamping(true, kNow - 1);
    for (const Command& c : m->TakeOutbox()) {
      // ... and the daemon still says no (its limits changed under us, say).
      if (c.kind == Command::Kind::kSet) {
        m->OnReply(c.id, false, "c_N_per_m 6e6 outside [3e5, 4e6] N/m", kNow - 0.9);
      } else {
        m->OnReply(c.id, false,
                   "damping on refused by the supervisor: sensors_not_ready (not every sensor is "
                   "reporting yet: wait for the sensors)",
                   kNow - 0.9);
      }
    }
    o.t_from_s = kNow - 1;
    o.t_to_s = kNow;
    Feed(m, o);
  } else if (name == "trend") {
    m->force_trend = true;
    FeedOptions a = o;
    a.t_from_s = kNow - 600;
    a.t_to_s = kNow - 330;
    a.swing = {kNow - 560, 55e3, kNow - 520};
    a.kpi = damped;
    Feed(m, a);
    m->OnDisconnected("connection reset by peer", kNow - 329, kNow - 330);
    Connect(m, spec->role, kNow - 300);
    FeedOptions b = o;
    b.t_from_s = kNow - 300;
    b.t_to_s = kNow - 90;
    b.swing = {kNow - 250, 40e3, kNow - 250};
    b.kpi = damped;
    Feed(m, b);
    FeedOptions f = o;
    f.t_from_s = kNow - 90;
    f.swing = {kNow - 95, 0, kNow - 95};
    f.t_fault_s = kNow - 60;
    f.faults = {"valve_fault"};
    f.fault_details = {{"valve_fault", "latching",
                        "Valve reports a fault: read the valve's fault code, check its supply and "
                        "cable, then acknowledge."}};
    f.first_fault = "valve_fault";
    f.fault_action = f.fault_details[0].action;
    Feed(m, f);
  } else if (name == "commissioning" || name == "commissioning_suggest") {
    // The boom at rest, damping off: what `integration.commission` measured on the default
    // plant, the boom test 40 % through; or both tests done, on the wizard's last step.
    const bool suggest = name == "commissioning_suggest";
    CommissioningInfo ci;
    ci.running = suggest ? "none" : "boom";
    ci.state = suggest ? "done" : "running";
    ci.progress = suggest ? 1.0 : 0.4;
    ci.last = suggest ? "boom done" : "valve done";
    ci.dead_band = 0.0392;
    ci.offset = 0.0108;
    ci.hysteresis = 0.0088;
    ci.modes_hz = {0.812, 3.028};
    ci.suggested_c_N_per_m = 1.35e6;
    ci.suggested_d_Ns_per_m = 1.2e6;
    ci.predicted_settle_s = 1.14;
    if (suggest) ci.modes_hz.push_back(7.58);
    o.commissioning = ci;
    o.swing = {kNow + 10, 0, INFINITY};
    Feed(m, o);
    m->screen = Screen::kTechnician;
    if (suggest) m->WizardGo(WizardStep::kSuggest);
  } else if (name == "technician_schedule" || name == "compact_tech_schedule") {
    // The shipped config's [[schedule.point]]s (assets/config/boomdampd.toml).
    m->OnSchedule({{"folded, line empty", {50, -40, -70, -130}, "empty", 2.642e6, 1.2e6},
                   {"folded, line full", {50, -40, -70, -130}, "full", 8.429e5, 1.2e6},
                   {"horizontal, line empty", {0, 0, 0, 0}, "empty", 1.252e6, 1.2e6},
                   {"horizontal, line full", {0, 0, 0, 0}, "full", 1.23e6, 1.2e6},
                   {"30deg, line empty", {30, 15, 5, -15}, "empty", 1.346e6, 1.2e6},
                   {"30deg, line full", {30, 15, 5, -15}, "full", 1.346e6, 1.2e6},
                   {"45deg, line empty", {45, 15, 0, -30}, "empty", 1.31e6, 1.2e6},
                   {"45deg, line full", {45, 15, 0, -30}, "full", 1.298e6, 1.2e6},
                   {"60deg, line empty", {60, 15, -5, -45}, "empty", 1.23e6, 1.2e6},
                   {"60deg, line full", {60, 15, -5, -45}, "full", 1.208e6, 1.2e6},
                   {"tower, line empty", {75, 85, 105, 105}, "empty", 1.596e6, 1.2e6},
                   {"tower, line full", {75, 85, 105, 105}, "full", 1.526e6, 1.2e6}});
    o.swing = {kNow - 29, 30e3, kNow - 17};
    o.kpi = damped;
    MachineInfo mi = PumpingFullLine({52.0, 15.0, -2.0, -37.0});
    // What the daemon's schedule_weights() and schedule_values() give at this pose
    // (hmi_report_tests checks them against the daemon's code).
    mi.schedule_weights = {0.0027, 0.0029, 0.0091, 0.011,  0.0246, 0.0465,
                           0.0471, 0.4631, 0.0456, 0.3448, 0.0012, 0.0013};
    mi.schedule_c_N_per_m = 1.267e6;
    mi.schedule_d_Ns_per_m = 1.2e6;
    o.machine = mi;
    Feed(m, o);
    m->screen = Screen::kTechnician;
    m->tech_page = TechPage::kSchedule;
  } else if (name == "technician" || name == "compact_technician" ||
             name == "compact_tech_sessions") {
    o.swing = {kNow - 29, 55e3, kNow - 17};
    o.kpi = damped;
    Feed(m, o);
    m->screen = Screen::kTechnician;
    TuneStatus tune;
    tune.state = TuneState::kDone;
    tune.source = "assets/plants/default.toml";
    tune.suggestion = {930572.0, 813123.0, 3.034, 0.989};
    m->OnTune(tune);
    // The screen asked for the sessions when it opened, and the daemon answered.
    m->RequestSessions(kNow - 1);
    for (const Command& c : m->TakeOutbox()) m->OnReply(c.id, true, "", kNow - 0.9);
    m->OnSessions({{12, "2024-06-03 14:05", 150.0, "clean"},
                   {11, "2024-06-03 09:41", 3125.0, "clean"},
                   {10, "2024-06-02 16:12", 842.0, "aborted"}},
                  kNow - 0.9);
    m->OnSession(FixtureSession(12), kNow - 0.5);
    // The technician typed c = 8e6 in the settings editor and sent it: the limits say no.
    m->selected_param = "spring_damper.c_N_per_m";
    m->edit_param_SI = 8e6;
    m->RequestParamAsTyped("spring_damper.c_N_per_m", 8e6, kNow - 1.5);
    RefuseOutbox(m, "c_N_per_m 8e6 outside [3e5, 6e6] N/m", kNow - 1.4);
    if (name == "compact_technician") m->tech_page = TechPage::kSettings;
    if (name == "compact_tech_sessions") m->tech_page = TechPage::kSessions;
  }
  // Outbox content of a fixture goes nowhere.
  m->TakeOutbox();
  return true;
}

}  // namespace boomdamp::hmi
