// The HMI's application state: everything the screens show, filled by the IPC client (or by a
// scene fixture), and the operator's intents turned into commands for the daemon. No ImGui and no
// clock in here: every call that depends on time gets `now_s` (the HMI's monotonic clock), so
// tests and snapshots advance time by hand.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "boomdamp/ipc/protocol.hpp"
#include "session_data.hpp"
#include "time_series.hpp"
#include "tune.hpp"

namespace boomdamp::hmi {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

const char* DampingStateName(DampingState s);  // "STANDBY", "DAMPING", "FAULT", "UNKNOWN"
// Accepts the daemon's spelling in any case ("standby", "DAMPING", ...).
DampingState ParseDampingState(const std::string& s);

// The daemon's roles (ipc::role_name() names them); a connected HMI is an operator or a
// technician, never kNone (the daemon refuses a client without a role before its welcome).
using Role = ipc::Role;
enum class Screen : std::uint8_t { kOperator, kTechnician };
// The technician screen on a small display: one page at a time (on a wide one, all at once).
// kSchedule: the pose schedule in the sessions' place (both screen sizes; only when the daemon has
// a schedule).
enum class TechPage : std::uint8_t { kLimits, kSettings, kSessions, kSchedule };

enum class LinkPhase : std::uint8_t {
  kConnecting,  // no welcome yet since start: nothing to show
  kConnected,   // welcome received; telemetry may or may not be flowing
  kLost,        // was connected, or the last attempt failed; the client retries with backoff
};

struct LinkStatus {
  LinkPhase phase = LinkPhase::kConnecting;
  std::string socket_path;
  std::string last_error;      // why the last connection or attempt ended
  double next_retry_s = kNaN;  // HMI clock
  double changed_s = kNaN;     // when phase last changed
  int attempts = 0;            // since the last successful welcome
};

// One row of the daemon's parameter table as the welcome message carries it.
struct ParamEntry {
  std::string name;  // "section.key", the daemon's spelling
  double value = kNaN;
  double min = kNaN;
  double max = kNaN;
  std::string unit;
  bool technician_only = false;
  std::string description;

  std::string Section() const;  // text before the first '.', or "" if none
  std::string Key() const;      // text after it
};

// The operator's c and d limits, as the daemon reports them (limits telemetry or its table).
struct Limits {
  double c_min_N_per_m = kNaN;
  double c_max_N_per_m = kNaN;
  double d_min_Ns_per_m = kNaN;
  double d_max_Ns_per_m = kNaN;
  bool Known() const;
};

// The daemon's live KPIs (telemetry's kpi). decay_time_s and damping_ratio mean something only
// when valid (a free decay); otherwise reason says why, in the daemon's words ("calm", ...).
struct Kpis {
  double amplitude_N = kNaN;
  double decay_time_s = kNaN;
  double damping_ratio = kNaN;
  bool valid = false;
  std::string reason;
};
// The reason in plain words for the KPI panel ("calm: no swing to measure").
const char* KpiReasonText(const std::string& reason);

// One telemetry message as the IPC client decoded it; a field the message did not carry stays
// One active fault as the daemon ranks them (telemetry's fault_details): most important first.
struct FaultDetail {
  std::string name;
  std::string fault_class;  // "latching" (holds the valve, blocks re-engaging) | "transient"
                            // (pauses damping: HOLD) | "motion_stop" | "warning"
  std::string action;       // the operator's sentence
};

// The daemon's valve adaptation (issue 16 SS3), as telemetry's `valve_adaptation` says.
struct ValveAdaptationInfo {
  bool enabled = false, applied = false;
  double null_shift = 0, dead_band_shift = 0;  // command units; + = wider dead band, per side
  double excited_s = 0;                        // the time it has learned from
};

// The daemon's commissioning (issue 17), as telemetry's `commissioning` says.
struct CommissioningInfo {
  std::string running = "none";  // the test the daemon started and has not analysed: valve, boom
  std::string state = "idle";    // the loop's test: idle, running, done, aborted
  double progress = 0;           // 0..1
  std::string last;              // "valve done", "boom aborted: speed_bound", "" = none yet
  std::optional<double> dead_band, offset, hysteresis;  // the last valve test's
  std::vector<double> modes_hz;                         // the last boom test's
  std::optional<double> suggested_c_N_per_m, suggested_d_Ns_per_m, predicted_settle_s;
};

// The technician's commissioning wizard (issue 17): the step the panel shows. UI state only: the
// daemon knows the tests and their results, not which step a display is on.
enum class WizardStep : std::uint8_t { kValve = 0, kBoom = 1, kSuggest = 2 };

// The machine's work around the C-joint (issue 18), as telemetry's `pump`, `pose` and `schedule`
// say. States: "absent" (never heard: a machine without them), "ok", "lost" (heard, now not).
struct MachineInfo {
  std::string pump_state = "absent";
  bool pumping = false, line_filled = false;
  double strokes = 0, delivery_rate_m3_h = 0;
  std::string pose_state = "absent";
  std::array<double, 4> inclination_deg{};  // arms A-D to the horizontal
  bool schedule_enabled = false, schedule_active = false;
  // Where the boom is in the schedule: each point's share of its (c, d) at this pose (empty
  // without a pose), and that (c, d), whether the schedule is switched on or not.
  std::vector<double> schedule_weights;
  std::optional<double> schedule_c_N_per_m, schedule_d_Ns_per_m;
};

// One of the config's [[schedule.point]]s, as the welcome lists them (issue 18 §2).
struct SchedulePointInfo {
  std::string name;                         // "" when the config gives none
  std::array<double, 4> inclination_deg{};  // arms A-D
  std::string line = "any";                 // "full", "empty", "any"
  double c_N_per_m = 0, d_Ns_per_m = 0;
};

// empty and leaves the model's value as it was.
struct Telemetry {
  std::optional<double> rod_force_N;
  std::optional<double> piston_position_m;
  std::optional<double> piston_velocity_m_s;
  std::optional<double> v_set_m_s;
  std::optional<double> valve_command;
  std::optional<DampingState> state;
  std::optional<std::vector<std::string>> faults;  // active conditions, by name
  std::optional<std::string> first_fault;          // "" = none
  std::optional<std::string> fault_action;
  std::optional<std::string> hold_cause;   // "" = none
  std::optional<std::string> sensor_lost;  // "" = none, "strain_gauges", "pressures" (DEGRADED)
  std::optional<std::vector<FaultDetail>> fault_details;  // absent from an older daemon
  std::optional<double> c_N_per_m;
  std::optional<double> d_Ns_per_m;
  std::optional<Limits> limits;
  std::optional<double> spring_base_m;
  std::optional<bool> sensors_ready;
  std::optional<double> data_age_ms;
  std::optional<Kpis> kpi;
  std::optional<double> loop_overruns;  // from `loop`, shown to the technician
  std::optional<double> loop_period_max_ms;
  std::optional<ValveAdaptationInfo> valve_adaptation;  // absent from an older daemon
  std::optional<CommissioningInfo> commissioning;       // absent from an older daemon
  std::optional<MachineInfo> machine;                   // absent from an older daemon
};

struct Alarm {
  std::string name;
  std::string action;  // the daemon's sentence when it was the first fault; may be empty
  double raised_s = kNaN;
  double cleared_s = kNaN;  // NaN while active
  // A transient that cleared without latching (the daemon paused and resumed by itself): kept in
  // the list for a minute as history, nothing to acknowledge.
  bool transient = false;
  bool NeedsAck() const { return !Active() && !transient; }
  bool Active() const { return cleared_s != cleared_s; }
};

struct Command {
  enum class Kind : std::uint8_t {
    kDamping,    // on
    kSet,        // name = "c_N_per_m" | "d_Ns_per_m", value
    kSetParam,   // name = "section.key", value
    kJog,        // value = spring-base rate, m/s (0 = stop)
    kHeartbeat,  // while a jog is held
    kAck,
    kSessions,
    kSession,     // session_id
    kCommission,  // name = "valve" | "boom" | "hold" | "stop" | "apply" | "discard"
  };
  Command() = default;
  explicit Command(Kind k) : kind(k) {}
  Kind kind = Kind::kHeartbeat;
  std::uint64_t id = 0;
  std::string name;
  double value = 0;
  bool on = false;
  std::int64_t session_id = 0;
};

// What the daemon answered to a command the operator should hear back about.
struct Feedback {
  bool pending = true;
  bool ok = false;
  std::string text;   // the daemon's error when refused
  double t_s = kNaN;  // sent, then answered
};

class AppModel {
 public:
  // The HMI's own judgement (the daemon enforces its limits; these only decide what we show).
  struct Config {
    double history_s = 30;            // force plot window
    double trend_s = 600;             // ... and its long trend (the last 10 minutes)
    double motion_history_s = 10;     // velocity / v_set plot window
    double stale_after_s = 0.5;       // no telemetry for this long: not live
    double max_data_age_ms = 250;     // the daemon's own sensor data older than this: not live
    double heartbeat_period_s = 0.1;  // while a jog is held
    double feedback_show_s = 8;       // a refusal stays on screen this long
    double band_fraction = 0.05;      // the band around the static load: +-5 % of it
    double c_step_N_per_m = 50e3;     // one stepper tap
    double d_step_Ns_per_m = 50e3;
    double jog_rate_default_m_s = 0.05;  // if the welcome's table has no spring_base rate
  };

  AppModel();
  explicit AppModel(const Config& config);

  // ---- from the IPC client ----
  void OnConnecting(const std::string& socket_path, double now_s);
  void OnWelcome(Role role, std::vector<ParamEntry> params, double now_s);
  void OnDisconnected(const std::string& reason, double next_retry_s, double now_s);
  void OnTelemetry(const Telemetry& t, double now_s);
  void OnReply(std::uint64_t id, bool ok, const std::string& error, double now_s);
  void OnParamValue(const std::string& name, double value);
  void OnSessions(std::vector<SessionSummary> sessions, double now_s);
  void OnSession(SessionData session, double now_s);
  void OnTune(TuneStatus status);
  // The welcome's schedule points (after OnWelcome; a daemon without a schedule sends none).
  void OnSchedule(std::vector<SchedulePointInfo> points);

  // ---- what the views read ----
  const Config& config() const { return config_; }
  const LinkStatus& link() const { return link_; }
  Role role() const { return role_; }
  bool welcomed() const { return welcomed_; }
  // Live = connected, telemetry fresh, the daemon's sensors ready and its data young. Anything
  // else is drawn greyed, with the reason.
  bool Live(double now_s) const;
  // Connected and telemetry fresh: the daemon's state, faults and answers are current (its sensor
  // values may still be stale, e.g. in a sensor-timeout FAULT).
  bool LinkLive(double now_s) const;
  std::string NotLiveReason(double now_s) const;
  // Age of the newest data: time since the last telemetry plus the daemon's own data age.
  double DataAge_s(double now_s) const;
  double last_telemetry_s() const { return last_telemetry_s_; }

  DampingState state() const { return state_; }
  const std::string& first_fault() const { return first_fault_; }
  const std::string& fault_action() const { return fault_action_; }
  // In HOLD: the transient that paused damping ("" otherwise).
  const std::string& hold_cause() const { return hold_cause_; }
  // In DEGRADED (and a STANDBY that would start it): "strain_gauges" or "pressures"; else "".
  const std::string& sensor_lost() const { return sensor_lost_; }
  const std::vector<std::string>& active_faults() const { return faults_; }
  const std::vector<FaultDetail>& fault_details() const { return fault_details_; }
  // The most important active fault that holds the valve and blocks re-engaging (the daemon's
  // ranking), or nullptr: then FAULT is only waiting for an acknowledgement of a cleared cause.
  // Without fault_details (an older daemon) the latched first fault if it is still active.
  const FaultDetail* BlockingFault() const;
  bool has_fault_details() const { return have_fault_details_; }
  const std::vector<Alarm>& alarms() const { return alarms_; }
  bool HasUnacknowledged() const;

  const TimeSeries& force() const { return force_; }
  // The daemon's state over time, one sample per change (value: DampingState as a number; the link
  // lost is kUnknown): the force plot shades where damping engaged, paused or faulted.
  const TimeSeries& states() const { return states_; }
  const TimeSeries& velocity() const { return velocity_; }
  const TimeSeries& v_set() const { return v_set_; }
  double piston_position_m() const { return position_m_; }
  double piston_velocity_m_s() const { return velocity_m_s_; }
  double v_set_m_s() const { return v_set_now_m_s_; }
  double valve_command() const { return valve_command_; }
  double rod_force_N() const { return force_N_; }
  double spring_base_m() const { return spring_base_m_; }
  // How far the virtual spring is stretched, y0 - y: what the operator acts on when jogging (the
  // piston follows the spring base). At rest it is the load over c; y0 itself jumps on engage to
  // the piston plus that stretch, which read as a jump of the boom. NaN unless damping is engaged
  // (or paused): otherwise the daemon has no spring base.
  double SpringStretch_m() const;
  double stroke_m() const;  // from the table, or 1.5 m
  // Static load over the plot window (its mean) and the band half-width around it.
  bool StaticLoad(double now_s, double* static_N, double* band_N) const;

  double c_N_per_m() const { return c_N_per_m_; }
  double d_Ns_per_m() const { return d_Ns_per_m_; }
  // Telemetry's limits if it sent them, else the table's limits.c_min_N_per_m etc.
  Limits limits() const;
  const Kpis& kpis() const { return kpis_; }
  double loop_overruns() const { return loop_overruns_; }
  double loop_period_max_ms() const { return loop_period_max_ms_; }
  const std::optional<ValveAdaptationInfo>& valve_adaptation() const { return valve_adaptation_; }
  const std::optional<CommissioningInfo>& commissioning() const { return commissioning_; }
  const MachineInfo& machine() const { return machine_; }
  const std::vector<SchedulePointInfo>& schedule() const { return schedule_; }
  // A commissioning test's hold-to-run control (technicians): called every frame the control is
  // held. The first call starts the test ("valve" or "boom"); then a hold goes out every 100 ms,
  // which keeps the daemon's test running. Released (CommissionRelease) or not called for 300 ms
  // (the panel froze, the display died), the daemon holds the valve.
  void CommissionHeld(const std::string& test, double now_s);
  void CommissionRelease(double now_s);
  void CommissionApply(double now_s);
  // Forgets the daemon's results (it refuses apply until the next boom test; the store keeps
  // them, with the discard and who); the wizard starts again at its first step.
  void CommissionDiscard(double now_s);
  bool CommissionHolding() const { return !commission_held_.empty(); }
  // The wizard's step. It follows a test the daemon runs (started here or by boomdampctl), so
  // that the panel always shows the test that moves the boom.
  WizardStep wizard_step() const { return wizard_step_; }
  void WizardGo(WizardStep s) { wizard_step_ = s; }

  const std::vector<ParamEntry>& params() const { return params_; }
  const ParamEntry* FindParam(const std::string& name) const;
  // What the daemon takes for a parameter now: its declared [min, max], narrowed for c and d by
  // the operator's limits, and for a limit by the value it bounds (c_max may not fall below c).
  // `narrowed` says the table's range is not the whole story.
  struct Range {
    double lo = kNaN;
    double hi = kNaN;
    bool narrowed = false;
    bool Contains(double v) const { return v >= lo && v <= hi; }
  };
  Range AllowedRange(const ParamEntry& e) const;
  const TuneStatus& tune() const { return tune_; }
  const std::vector<SessionSummary>& sessions() const { return sessions_; }
  bool sessions_requested() const { return sessions_requested_; }
  const std::optional<SessionData>& session() const { return session_; }
  // The loaded session's episodes and what the report compares (nullptr without a session).
  const SessionAnalysis* session_analysis() const { return session_analysis_.get(); }
  std::int64_t selected_session() const { return selected_session_; }

  // Feedback for a control: "damping", "c", "d", "ack", "jog", "param:<name>", "sessions",
  // "session". nullptr if nothing recent.
  const Feedback* FeedbackFor(const std::string& purpose, double now_s) const;
  bool Pending(const std::string& purpose) const;

  int jog_direction() const { return jog_direction_; }
  bool jog_blocked() const { return jog_blocked_; }

  // ---- what the views want ----
  void RequestDamping(bool on, double now_s);
  // Clamped to the limits first: a stepper or slider never asks for what the daemon would refuse.
  void RequestC(double c_N_per_m, double now_s);
  void RequestD(double d_Ns_per_m, double now_s);
  // Clamped to the row's min/max.
  void RequestParam(const std::string& name, double value, double now_s);
  // As typed, unclamped: the daemon decides, and its refusal (with its reason) is the answer.
  void RequestParamAsTyped(const std::string& name, double value, double now_s);
  // Called every frame with the jog control's state: -1 retract, +1 extend, 0 released. Edges
  // become jog commands; while held, heartbeats go out every heartbeat_period_s (from Tick).
  void SetJogInput(int direction, double now_s);
  void Acknowledge(double now_s);
  void RequestSessions(double now_s);
  void SelectSession(std::int64_t id, double now_s);

  // Time-driven work: heartbeats, expiry of feedback. Call once per frame.
  void Tick(double now_s);
  std::vector<Command> TakeOutbox();

  // Bumped on every change a frame would show; the window backend redraws when it moves.
  std::uint64_t revision() const { return revision_; }

  // UI state that is not the daemon's (which screen, which session the plot shows).
  Screen screen = Screen::kOperator;
  TechPage tech_page = TechPage::kLimits;
  bool force_trend = false;     // the force plot shows trend_s instead of history_s
  std::string selected_param;   // the settings row the editor works on ("" = none)
  double edit_param_SI = kNaN;  // the editor's value, SI

 private:
  std::uint64_t Send(Command c, const std::string& purpose, double now_s);
  double JogRate_m_s() const;
  void StopJogLocally();
  void Touch() { ++revision_; }

  Config config_;
  LinkStatus link_;
  bool welcomed_ = false;
  Role role_ = Role::kOperator;
  std::vector<ParamEntry> params_;

  double last_telemetry_s_ = kNaN;
  bool sensors_ready_ = false;
  bool sensors_ready_known_ = false;  // a daemon that never says is taken as ready
  double data_age_ms_ = kNaN;

  DampingState state_ = DampingState::kUnknown;
  std::string first_fault_;
  std::string hold_cause_;
  std::string sensor_lost_;
  std::string fault_action_;
  std::vector<std::string> faults_;
  std::vector<FaultDetail> fault_details_;
  bool have_fault_details_ = false;
  FaultDetail first_fault_detail_;  // BlockingFault() without fault_details
  std::vector<Alarm> alarms_;

  TimeSeries force_;
  TimeSeries states_;
  TimeSeries velocity_;
  TimeSeries v_set_;
  double force_N_ = kNaN;
  double position_m_ = kNaN;
  double velocity_m_s_ = kNaN;
  double v_set_now_m_s_ = kNaN;
  double valve_command_ = kNaN;
  double spring_base_m_ = kNaN;
  double c_N_per_m_ = kNaN;
  double d_Ns_per_m_ = kNaN;
  Limits telemetry_limits_;
  Kpis kpis_;
  double loop_overruns_ = kNaN;
  std::optional<ValveAdaptationInfo> valve_adaptation_;
  std::optional<CommissioningInfo> commissioning_;
  MachineInfo machine_;
  std::vector<SchedulePointInfo> schedule_;
  std::string commission_held_;  // the test whose control is held ("" = none)
  WizardStep wizard_step_ = WizardStep::kValve;
  double commission_hold_sent_s_ = -1e9;
  double loop_period_max_ms_ = kNaN;

  TuneStatus tune_;
  std::vector<SessionSummary> sessions_;
  bool sessions_requested_ = false;
  std::optional<SessionData> session_;
  std::shared_ptr<const SessionAnalysis> session_analysis_;
  std::int64_t selected_session_ = -1;

  std::uint64_t next_id_ = 1;
  std::vector<Command> outbox_;
  struct InFlight {
    std::string purpose;
    Command command;
  };
  std::map<std::uint64_t, InFlight> in_flight_;
  std::map<std::string, Feedback> feedback_;

  int jog_direction_ = 0;
  bool jog_blocked_ = false;  // link lost while held: needs a release before it moves again
  double last_heartbeat_s_ = kNaN;

  std::uint64_t revision_ = 0;
};

}  // namespace boomdamp::hmi
