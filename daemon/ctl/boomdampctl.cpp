// boomdampctl: boomdampd from the command line, over the IPC protocol
// (shared/ipc/include/boomdamp/ipc/protocol.hpp).
//
//   boomdampctl [--socket PATH | --tcp HOST:PORT --token T] COMMAND
//     status [--json]                 state, faults, parameters, store
//     watch [--rate HZ] [--count N] [--for S] [--json]   telemetry and events until Ctrl-C
//     damping on|off
//     set c=N d=N                     either or both (c_N_per_m / d_Ns_per_m)
//     set-param NAME=VALUE            any parameter of the table, e.g. limits.c_max_N_per_m=7e6
//     jog RATE --for SECONDS          spring-base rate in m/s, heartbeats every 50 ms, then 0
//     ack
//     sessions [--limit N]
//     session N [--csv FILE] [--json]
//
// Exit codes: 0 done, 1 refused by the daemon (its reason is printed), 2 bad usage,
// 3 cannot connect or protocol error.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "boomdamp/ipc/client.hpp"
#include "boomdamp/ipc/protocol.hpp"

#ifndef BOOMDAMP_VERSION
#define BOOMDAMP_VERSION "dev"
#endif

namespace {

using nlohmann::json;
namespace ipc = boomdamp::ipc;

constexpr int kExitRefused = 1, kExitUsage = 2, kExitConnect = 3;

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

// A refusal: print the daemon's reason, exit 1.
int refused(const json& reply) {
  const std::string code = reply.value("code", std::string("refused"));
  const std::string error = reply.value("error", std::string("?"));
  if (code == ipc::code::kRefused) {
    std::fprintf(stderr, "boomdampctl: refused: %s\n", error.c_str());
  } else {
    std::fprintf(stderr, "boomdampctl: refused (%s): %s\n", code.c_str(), error.c_str());
  }
  return kExitRefused;
}

// The first word on the command line that is not an option or an option's value.
std::string first_command_word(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--socket" || a == "--tcp" || a == "--token") {
      ++i;
      continue;
    }
    if (a.rfind('-', 0) == 0) continue;
    return a;
  }
  return "";
}

// The name nearest to `word` by edit distance, if it is near enough to be a typo.
std::string nearest(const std::string& word, const std::vector<std::string>& names) {
  std::string best;
  std::size_t best_d = std::string::npos;
  for (const std::string& n : names) {
    std::vector<std::size_t> row(n.size() + 1);
    for (std::size_t j = 0; j <= n.size(); ++j) row[j] = j;
    for (std::size_t i = 1; i <= word.size(); ++i) {
      std::size_t diag = row[0];
      row[0] = i;
      for (std::size_t j = 1; j <= n.size(); ++j) {
        const std::size_t up = row[j];
        row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (word[i - 1] == n[j - 1] ? 0 : 1)});
        diag = up;
      }
    }
    if (row[n.size()] < best_d) {
      best_d = row[n.size()];
      best = n;
    }
  }
  return best_d <= std::max<std::size_t>(2, word.size() / 3) ? best : "";
}

// Counts as integers ("91252 cycles"), not in the compact style of limits ("9.1252e4").
std::string count(const json& v) {
  if (v.is_number_integer()) return std::to_string(v.get<std::int64_t>());
  if (v.is_number()) return std::to_string(std::llround(v.get<double>()));
  return v.is_null() ? "-" : v.dump();
}

std::string num(const json& v) {
  if (v.is_number()) return ipc::format_number(v.get<double>());
  if (v.is_null()) return "-";
  if (v.is_string()) return v.get<std::string>();
  return v.dump();
}

std::string wall_text(const json& unix_s) {
  if (!unix_s.is_number()) return "-";
  const auto t = static_cast<std::time_t>(unix_s.get<double>());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

bool parse_double(const std::string& s, double& out) {
  char* end = nullptr;
  out = std::strtod(s.c_str(), &end);
  return !s.empty() && end != nullptr && *end == '\0' && std::isfinite(out);
}

// The pump's and the pose's part of a telemetry line (issue 18): nothing on a machine without
// them, "lost" once heard and gone.
std::string machine_text(const json& m) {
  std::string out;
  char buf[160];
  const json pump = m.value("pump", json::object());
  const std::string ps = pump.value("state", "absent");
  if (ps == "ok") {
    std::snprintf(buf, sizeof buf, "  pump %s %.0f m3/h #%d%s",
                  pump.value("pumping", false) ? "on" : "off",
                  pump.value("delivery_rate_m3_h", 0.0), pump.value("strokes", 0),
                  pump.value("line_filled", false) ? " full" : "");
    out += buf;
  } else if (ps == "lost") {
    out += "  pump lost";
  }
  const json pose = m.value("pose", json::object());
  const std::string qs = pose.value("state", "absent");
  if (qs == "ok" && pose.contains("inclination_deg") && pose["inclination_deg"].size() == 4) {
    const json& a = pose["inclination_deg"];
    std::snprintf(buf, sizeof buf, "  pose %.1f/%.1f/%.1f/%.1f deg", a[0].get<double>(),
                  a[1].get<double>(), a[2].get<double>(), a[3].get<double>());
    out += buf;
  } else if (qs == "lost") {
    out += "  pose lost";
  }
  return out;
}

std::string event_text(const json& e) {
  std::string s = e.value("kind", std::string("?"));
  for (const char* k : {"from", "to", "fault", "request", "reason", "cmd", "name", "detail"}) {
    if (e.contains(k) && !e[k].is_null()) s += std::string(" ") + k + "=" + num(e[k]);
  }
  if (e.contains("old")) s += " old=" + num(e["old"]) + " new=" + num(e["new"]);
  if (e.contains("who")) {
    const json& w = e["who"];
    s += " who=" + w.value("role", std::string("?")) + "(uid " + num(w["uid"]) + ")";
  }
  return s;
}

void print_status(const json& st) {
  std::printf("state        %s\n", st.value("state", "?").c_str());
  const std::string first = st.value("first_fault", "none");
  if (first != "none") {
    std::printf("first fault  %s: %s\n", first.c_str(), st.value("fault_action", "").c_str());
  }
  std::string faults;
  for (const auto& f : st["faults"]) faults += (faults.empty() ? "" : ", ") + f.get<std::string>();
  std::printf("faults       %s\n", faults.empty() ? "none" : faults.c_str());
  std::printf("sensors      %s\n", st.value("sensors_ready", false) ? "ready" : "not ready");
  const json& p = st["params"];
  std::printf("c, d         %s N/m, %s N*s/m\n", num(p["spring_damper.c_N_per_m"]).c_str(),
              num(p["spring_damper.d_Ns_per_m"]).c_str());
  std::printf("limits       c [%s, %s] N/m, d [%s, %s] N*s/m\n",
              num(p["limits.c_min_N_per_m"]).c_str(), num(p["limits.c_max_N_per_m"]).c_str(),
              num(p["limits.d_min_Ns_per_m"]).c_str(), num(p["limits.d_max_Ns_per_m"]).c_str());
  std::printf("loop         %s cycles, %s overruns, up %.1f s\n", count(st["cycles"]).c_str(),
              count(st["overruns"]).c_str(), st.value("uptime_s", 0.0));
  if (st.contains("valve")) {
    const json& v = st["valve"];
    const int state = v.value("state", 0), code = v.value("fault_code", 0);
    std::printf("valve        %s, fault code %d%s\n",
                state == 0 ? "neutral" : (state == 1 ? "active" : (state == 2 ? "FAULT" : "?")),
                code, code == 0 ? "" : " (the valve's own code: see its data sheet)");
  }
  if (st.contains("valve_adaptation")) {
    // Issue 16 SS3: what the technician reads to judge the bench's curve against this valve.
    const json& a = st["valve_adaptation"];
    if (!a.value("enabled", false)) {
      std::printf("valve adapt  off\n");
    } else {
      std::printf(
          "valve adapt  null %+.4f, dead band %+.4f per side (edges %+.4f / %+.4f), "
          "learned over %.0f / %.0f s, %s\n",
          a.value("null_shift", 0.0), a.value("dead_band_shift", 0.0),
          a.value("shift_negative", 0.0), a.value("shift_positive", 0.0),
          a.value("excited_negative_s", 0.0), a.value("excited_positive_s", 0.0),
          a.value("applied", false) ? "applied" : "not applied (proposed only)");
      std::string cmd;
      for (const auto& v : a["proposed_valve_curve"]["command"]) {
        char b[32];
        std::snprintf(b, sizeof b, "%s%.4f", cmd.empty() ? "" : ", ", v.get<double>());
        cmd += b;
      }
      std::printf("             proposed [valve_curve] command = [%s]\n", cmd.c_str());
    }
  }
  if (st.contains("pump") || st.contains("pose")) {
    // Issue 18: what the daemon hears of the pump and the inclinometers, and the schedule.
    const std::string m = machine_text(st);
    std::printf("machine      %s\n", m.empty() ? "no pump or inclinometer heard" : m.c_str() + 2);
  }
  if (st.contains("schedule")) {
    const json& sc = st["schedule"];
    std::printf("schedule     %s, %d points%s\n", sc.value("enabled", false) ? "on" : "off",
                sc.value("points", 0),
                sc.value("active", false) ? ", c and d from the pose now" : "");
    // Where the boom is in it: the point with the largest share, and the (c, d) at this pose.
    const json weights = sc.value("weights", json::array());
    const json table = sc.value("table", json::array());
    const json at = sc.value("at_pose", json());
    if (!weights.empty() && weights.size() == table.size() && at.is_object()) {
      std::size_t k = 0;
      for (std::size_t i = 1; i < weights.size(); ++i) {
        if (weights[i].get<double>() > weights[k].get<double>()) k = i;
      }
      std::string name = table[k].value("name", std::string());
      if (name.empty()) name = "point " + std::to_string(k + 1);
      std::printf("             here: nearest \"%s\" (%.0f %%), c %.4g N/m, d %.4g N*s/m\n",
                  name.c_str(), 100 * weights[k].get<double>(), at.value("c_N_per_m", 0.0),
                  at.value("d_Ns_per_m", 0.0));
    }
  }
  const json& s = st["store"];
  if (!s.value("enabled", false)) {
    std::printf("store        off\n");
  } else {
    std::printf(
        "store        %s, session %s, %s rows, %s dropped (%s)\n",
        s.value("ok", false) ? "ok" : ("FAILING: " + s.value("error", std::string())).c_str(),
        count(s["session_id"]).c_str(), count(s["rows_written"]).c_str(),
        count(s["dropped"]).c_str(), s.value("path", "").c_str());
  }
  std::printf("clients      %s (you: %s)\n", count(st["clients"]).c_str(),
              st.value("role", "?").c_str());
}

// The proposed [valve_curve] as TOML, with where it comes from; "" while neither edge has learned
// anything (1 s of motion through it; an edge not learned stays where the config has it).
std::string proposed_curve_toml(const json& a) {
  if (a.value("excited_positive_s", 0.0) < 1.0 && a.value("excited_negative_s", 0.0) < 1.0) {
    return "";
  }
  const auto list = [](const json& v) {
    std::string out;
    for (const auto& x : v) {
      char b[32];
      std::snprintf(b, sizeof b, "%s%.6g", out.empty() ? "" : ", ", x.get<double>());
      out += b;
    }
    return out;
  };
  char head[400];
  std::snprintf(
      head, sizeof head,
      "# Proposed by boomdampd's valve adaptation: the config's curve with its dead-band\n"
      "# edges where this valve has them (null %+.4f, dead band %+.4f per side; learned\n"
      "# over %.0f s through the A->T edge and %.0f s through the P->A edge). Check it\n"
      "# against the bench sheet, then replace the config's [valve_curve] with it.\n",
      a.value("null_shift", 0.0), a.value("dead_band_shift", 0.0),
      a.value("excited_negative_s", 0.0), a.value("excited_positive_s", 0.0));
  const json& c = a["proposed_valve_curve"];
  return std::string(head) + "[valve_curve]\ncommand = [" + list(c["command"]) + "]\nopening = [" +
         list(c["opening"]) + "]\n";
}

// `commission`: a test runs while this process holds its hold-to-run control (a hold every
// 100 ms); its progress every second; at its end the daemon's analysis.
void print_commission(const json& c, const std::string& action) {
  const json& t = c["test"];
  std::printf("last test: %s (now %s %s)\n", c.value("last", "").c_str(),
              t.value("kind", "").c_str(), t.value("state", "").c_str());
  if (action != "suggest" && c["valve"].is_object()) {
    const json& v = c["valve"];
    if (v.value("ok", false)) {
      std::printf(
          "valve: dead band %.4f  null %+.4f  hysteresis %.4f  gains %.3f (P->A) %.3f (A->T)\n",
          v.value("valve_dead_band", 0.0), v.value("valve_offset", 0.0),
          v.value("valve_hysteresis", 0.0), v.value("valve_gain_positive", 0.0),
          v.value("valve_gain_negative", 0.0));
      std::string cmd, open;
      for (const auto& x : v["proposed_valve_curve"]["command"])
        cmd += (cmd.empty() ? "" : ", ") + num(x);
      for (const auto& x : v["proposed_valve_curve"]["opening"])
        open += (open.empty() ? "" : ", ") + num(x);
      std::printf(
          "  proposed [valve_curve]: command = [%s]\n                          opening = [%s]\n",
          cmd.c_str(), open.c_str());
      // The play, for [valve] valve_hysteresis: measured on this valve, where the config's 0 is
      // one value for every valve (README, "Robust damping"). `apply` sets it.
      std::printf("  proposed [valve] valve_hysteresis = %.4f (set by apply)\n",
                  v.value("proposed_valve_hysteresis", 0.0));
    } else {
      std::printf("valve: not measured: %s\n", v.value("reason", "").c_str());
    }
  }
  if (action != "suggest" && c["boom"].is_object()) {
    const json& b = c["boom"];
    if (b.value("ok", false)) {
      std::string f;
      for (std::size_t i = 0; i < b["identified_frequencies_hz"].size(); ++i) {
        char x[48];
        std::snprintf(x, sizeof x, "%s%.3f Hz (zeta %.3f)", i ? ", " : "",
                      b["identified_frequencies_hz"][i].get<double>(),
                      b["identified_damping_ratios"][i].get<double>());
        f += x;
      }
      std::printf("boom: %s; fit %.3f\n", f.c_str(), b.value("fit_quality", 0.0));
    } else {
      std::printf("boom: not identified: %s\n", b.value("reason", "").c_str());
    }
  }
  if (c["suggestion"].is_object()) {
    const json& g = c["suggestion"];
    if (g.value("ok", false)) {
      std::printf(
          "suggested: c %s N/m, d %s N*s/m: settles in %.2f s (decay %.2f 1/s; now %.2f)%s\n",
          num(g["suggested_c_N_per_m"]).c_str(), num(g["suggested_d_Ns_per_m"]).c_str(),
          g.value("predicted_settle_s", 0.0), g.value("decay_rate_1_s", 0.0),
          g.value("current_decay_rate_1_s", 0.0),
          g.value("on_limit", false) ? " - on a limit" : "");
    } else {
      std::printf("no suggestion: %s\n", g.value("reason", "").c_str());
    }
  } else if (action == "suggest") {
    std::printf("no suggestion: run `boomdampctl commission boom` first\n");
  }
}

// `commission point`: the last boom test's suggestion at the pose the boom stood in, as a
// [[schedule.point]] of the daemon config (issue 18 SS2): commissioning at a few poses - folded,
// horizontal, steep; the line empty and full - is how a pump gets its schedule without a plant
// file. Refused without a suggestion, or when the inclinometers were not heard at the test.
int commission_point(const json& c, const std::string& name) {
  const json g = c.value("suggestion", json());
  const json pose = c.value("boom_pose", json());
  if (!g.is_object() || !g.value("ok", false)) {
    std::fprintf(stderr, "boomdampctl: no suggestion: run `boomdampctl commission boom` first\n");
    return kExitRefused;
  }
  if (!pose.is_object() || !pose.contains("inclination_deg") ||
      pose["inclination_deg"].size() != 4) {
    std::fprintf(stderr,
                 "boomdampctl: the boom test had no pose (no fresh BOOM_POSE from the "
                 "inclinometers): a schedule point needs one\n");
    return kExitRefused;
  }
  const json& a = pose["inclination_deg"];
  const std::string line = pose.value("line", "unknown");
  char inc[96];
  std::snprintf(inc, sizeof inc, "%.2f, %.2f, %.2f, %.2f", a[0].get<double>(), a[1].get<double>(),
                a[2].get<double>(), a[3].get<double>());
  std::string modes;
  if (c.contains("boom") && c["boom"].is_object()) {
    for (const auto& f : c["boom"].value("identified_frequencies_hz", json::array())) {
      char b[16];
      std::snprintf(b, sizeof b, "%s%.3f", modes.empty() ? "" : " ", f.get<double>());
      modes += b;
    }
  }
  const std::string label = name.empty() ? std::string("commissioned at ") + inc + " deg" : name;
  std::printf("[[schedule.point]]\n");
  std::printf("name = \"%s\"  # boomdampctl commission point: modes %s Hz, settle %.2f s\n",
              label.c_str(), modes.c_str(), g.value("predicted_settle_s", 0.0));
  std::printf("inclination_deg = [%s]\n", inc);
  // No pump heard: the point holds for either fill (the config's "any").
  std::printf("line = \"%s\"\n", line == "full" || line == "empty" ? line.c_str() : "any");
  std::printf("c_N_per_m = %.4g\n", g.value("suggested_c_N_per_m", 0.0));
  std::printf("d_Ns_per_m = %.4g\n", g.value("suggested_d_Ns_per_m", 0.0));
  return 0;
}

int commission_main(ipc::Connection& conn, const std::string& action, bool as_json,
                    const std::string& point_name) {
  if (action == "stop" || action == "discard") {
    const json r = conn.command(ipc::cmd::kCommission, {{"action", action}});
    if (!r.value("ok", false)) return refused(r);
    if (action == "discard") std::printf("discarded: the results are forgotten, apply refused\n");
    return 0;
  }
  if (action == "apply") {
    const json r = conn.command(ipc::cmd::kCommission, {{"action", "apply"}});
    if (!r.value("ok", false)) return refused(r);
    std::printf("applied: c %s N/m, d %s N*s/m", num(r["c_N_per_m"]).c_str(),
                num(r["d_Ns_per_m"]).c_str());
    if (r.contains("valve_hysteresis")) {
      std::printf(", valve_hysteresis %s", num(r["valve_hysteresis"]).c_str());
    }
    std::printf("\n");
    return 0;
  }
  const auto show = [&] {
    const json r = conn.command(ipc::cmd::kCommission, {{"action", "show"}});
    if (!r.value("ok", false)) throw ipc::ProtocolError(r.value("error", "show refused"));
    return r["commission"];
  };
  if (action == "point") return commission_point(show(), point_name);
  if (action == "show" || action == "suggest") {
    const json c = show();
    if (as_json) {
      std::printf("%s\n", c.dump(2).c_str());
    } else {
      print_commission(c, action);
    }
    return 0;
  }
  json r = conn.command(ipc::cmd::kCommission, {{"action", action}});
  if (!r.value("ok", false)) return refused(r);
  std::printf(
      "%s test started: hold on (Ctrl-C stops it, valve held); piston travel <= %s m, "
      "speed <= %s m/s\n",
      action.c_str(), num(r["piston_travel_max_m"]).c_str(),
      num(r["piston_speed_max_m_s"]).c_str());
  auto next = std::chrono::steady_clock::now();
  int tick = 0;
  json c;
  for (;;) {
    if (g_stop.load()) {
      conn.command(ipc::cmd::kCommission, {{"action", "stop"}});
      std::fprintf(stderr, "boomdampctl: commission: stopped, valve held\n");
      return kExitRefused;
    }
    next += std::chrono::milliseconds(100);
    std::this_thread::sleep_until(next);
    conn.send_command(ipc::cmd::kCommission, {{"action", "hold"}});
    if (!conn.read_available()) throw ipc::ProtocolError("boomdampd closed the connection");
    while (auto m = conn.pop_message()) {
      if (m->value("type", "") != ipc::msg::kReply) continue;
      if (!m->value("ok", true)) return refused(*m);
      if (m->contains("commission")) c = (*m)["commission"];
    }
    // The daemon's view every second: the test's state, and the analysis once it has ended.
    if (++tick % 10 == 0) conn.send_command(ipc::cmd::kCommission, {{"action", "show"}});
    if (c.is_object() && c.value("running", "") == "none") break;
    if (c.is_object() && tick % 10 == 1) {
      std::printf("  %s %3.0f %%\n", c["test"].value("state", "").c_str(),
                  100 * c["test"].value("progress", 0.0));
      std::fflush(stdout);
    }
  }
  c = show();
  if (as_json) {
    std::printf("%s\n", c.dump(2).c_str());
  } else {
    print_commission(c, action);
  }
  return c.value("last", "").find("done") != std::string::npos ? 0 : kExitRefused;
}

}  // namespace

// A function-try-block: anything unexpected ends with its message and exit 1, not an abort.
int main(int argc, char** argv) try {
  CLI::App app{"boomdampctl: control and inspect boomdampd"};
  app.require_subcommand(1);
  std::string socket_path, tcp, token;
  app.add_option("--socket", socket_path,
                 "boomdampd's Unix socket (default: $BOOMDAMP_SOCKET, "
                 "$XDG_RUNTIME_DIR/boomdamp/boomdampd.sock, /run/boomdamp/boomdampd.sock)");
  app.add_option("--tcp", tcp, "Connect over TCP instead (HOST:PORT, needs --token)");
  app.add_option("--token", token, "Token for the TCP listener ([ipc] tcp_token)");

  bool status_json = false;
  auto* status = app.add_subcommand("status", "State, faults, parameters, store");
  status->add_flag("--json", status_json, "The daemon's status object as JSON");

  double watch_rate = 10, watch_for = 0;
  int watch_count = 0;
  auto* watch = app.add_subcommand("watch", "Print telemetry and events until Ctrl-C");
  watch->add_option("--rate", watch_rate, "Telemetry lines per second")->capture_default_str();
  watch->add_option("--count", watch_count, "Stop after this many telemetry lines");
  watch->add_option("--for", watch_for, "Stop after this many seconds");
  bool watch_json = false;
  watch->add_flag("--json", watch_json,
                  "Each telemetry and event message as it came, one JSON object per line");

  std::string on_off;
  auto* damping = app.add_subcommand("damping", "Damping on or off");
  damping->add_option("state", on_off, "on | off")->required()->check(CLI::IsMember({"on", "off"}));

  std::vector<std::string> set_args;
  auto* set =
      app.add_subcommand("set", "Set the virtual spring c and/or damper d: set c=9e5 d=1.2e6");
  set->add_option("assignments", set_args, "c=N_per_m d=Ns_per_m")->required();

  std::string set_param_arg;
  auto* set_param =
      app.add_subcommand("set-param", "Set any parameter: set-param limits.c_max_N_per_m=7e6");
  set_param->add_option("assignment", set_param_arg, "NAME=VALUE")->required();

  double jog_rate = 0, jog_for = 0;
  auto* jog = app.add_subcommand("jog", "Move the spring base at RATE m/s for --for seconds");
  jog->add_option("rate", jog_rate, "m/s")->required();
  jog->add_option("--for", jog_for, "Seconds")->required()->check(CLI::Range(0.0, 600.0));

  auto* ack = app.add_subcommand("ack", "Acknowledge faults");

  std::string curve_out;
  auto* valve_curve = app.add_subcommand(
      "valve-curve", "The [valve_curve] the valve adaptation proposes, as TOML for the config");
  valve_curve->add_option("--out", curve_out, "Write it to this file (default: stdout)");

  std::string commission_action;
  bool commission_json_out = false;
  auto* commission = app.add_subcommand(
      "commission",
      "Commissioning (technicians): valve | boom run a test while this holds its hold-to-run "
      "control (Ctrl-C stops it, valve held); show | suggest print the results; apply sets the "
      "suggested c, d (and the valve test's play as [valve] valve_hysteresis); discard forgets the "
      "results; point prints the suggestion at the test's "
      "pose as a [[schedule.point]]; stop ends a test");
  commission
      ->add_option("action", commission_action,
                   "valve | boom | show | suggest | apply | discard | point | stop")
      ->required()
      ->check(
          CLI::IsMember({"valve", "boom", "show", "suggest", "apply", "discard", "point", "stop"}));
  std::string commission_point_name;
  commission->add_option("--name", commission_point_name,
                         "point: the schedule point's name (default: its inclinations)");
  commission->add_flag("--json", commission_json_out, "Print the results as JSON");

  int sessions_limit = 50;
  auto* sessions = app.add_subcommand("sessions", "List recorded sessions, newest first");
  sessions->add_option("--limit", sessions_limit, "How many")
      ->check(CLI::Range(1, ipc::kMaxSessionsListed));

  std::int64_t session_id = 0;
  std::string csv_path;
  bool session_json = false;
  auto* session = app.add_subcommand("session", "One session: events, KPIs, telemetry");
  session->add_option("id", session_id, "Session id (see sessions)")->required();
  session->add_option("--csv", csv_path, "Write the session's telemetry to this CSV file");
  session->add_flag("--json", session_json, "Everything as one JSON object");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // A mistyped command: name it and the nearest one, rather than "a subcommand is required".
    if (const std::string typo = first_command_word(argc, argv); !typo.empty()) {
      std::vector<std::string> names;
      for (const CLI::App* sc : app.get_subcommands({})) names.push_back(sc->get_name());
      if (std::find(names.begin(), names.end(), typo) == names.end()) {
        const std::string near = nearest(typo, names);
        std::fprintf(stderr, "boomdampctl: unknown command '%s'%s (see --help)\n", typo.c_str(),
                     near.empty() ? "" : ("; did you mean '" + near + "'?").c_str());
        return kExitUsage;
      }
    }
    std::fprintf(stderr, "boomdampctl: %s (see --help)\n", e.what());
    return kExitUsage;
  }

  // Validate the arguments before connecting: bad usage is 2, whatever the daemon's state.
  json set_body = json::object();
  if (set->parsed()) {
    for (const std::string& a : set_args) {
      const auto eq = a.find('=');
      double v = 0;
      const std::string k = eq == std::string::npos ? a : a.substr(0, eq);
      if (eq == std::string::npos || !parse_double(a.substr(eq + 1), v)) {
        std::fprintf(stderr, "boomdampctl: set: '%s' is not KEY=NUMBER\n", a.c_str());
        return kExitUsage;
      }
      if (k == "c" || k == "c_N_per_m") {
        set_body["c_N_per_m"] = v;
      } else if (k == "d" || k == "d_Ns_per_m") {
        set_body["d_Ns_per_m"] = v;
      } else {
        std::fprintf(stderr, "boomdampctl: set: unknown key '%s' (c or d)\n", k.c_str());
        return kExitUsage;
      }
    }
  }
  json set_param_body;
  if (set_param->parsed()) {
    const auto eq = set_param_arg.find('=');
    double v = 0;
    if (eq == std::string::npos || eq == 0 || !parse_double(set_param_arg.substr(eq + 1), v)) {
      std::fprintf(stderr, "boomdampctl: set-param: '%s' is not NAME=NUMBER\n",
                   set_param_arg.c_str());
      return kExitUsage;
    }
    set_param_body = {{"name", set_param_arg.substr(0, eq)}, {"value", v}};
  }
  if (!std::isfinite(jog_rate)) return kExitUsage;
  if (!tcp.empty() && token.empty()) {
    std::fprintf(stderr, "boomdampctl: --tcp needs --token\n");
    return kExitUsage;
  }

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  for (int s : {SIGINT, SIGTERM}) sigaction(s, &sa, nullptr);

  try {
    ipc::Connection conn =
        tcp.empty() ? ipc::Connection::connect_unix(socket_path.empty() ? ipc::client_socket_path()
                                                                        : socket_path)
                    : ipc::Connection::connect_tcp(tcp);
    const json welcome = conn.hello("boomdampctl", BOOMDAMP_VERSION, token);

    if (status->parsed()) {
      const json r = conn.command(ipc::cmd::kStatus);
      if (!r.value("ok", false)) return refused(r);
      if (status_json) {
        std::printf("%s\n", r["status"].dump(2).c_str());
      } else {
        print_status(r["status"]);
      }
      return 0;
    }

    if (valve_curve->parsed()) {
      const json r = conn.command(ipc::cmd::kStatus);
      if (!r.value("ok", false)) return refused(r);
      const json a = r["status"].value("valve_adaptation", json::object());
      if (!a.value("enabled", false)) {
        std::fprintf(stderr,
                     "boomdampctl: valve-curve: the valve adaptation is off "
                     "([valve_adaptation] time_constant_s = 0)\n");
        return kExitRefused;
      }
      const std::string toml = proposed_curve_toml(a);
      if (toml.empty()) {
        std::fprintf(stderr,
                     "boomdampctl: valve-curve: nothing learned yet (an edge needs 1 s "
                     "of damped motion through it; learned %.1f / %.1f s)\n",
                     a.value("excited_negative_s", 0.0), a.value("excited_positive_s", 0.0));
        return kExitRefused;
      }
      if (curve_out.empty()) {
        std::fputs(toml.c_str(), stdout);
      } else {
        std::ofstream f(curve_out);
        f << toml;
        if (!f) {
          std::fprintf(stderr, "boomdampctl: valve-curve: cannot write %s\n", curve_out.c_str());
          return kExitRefused;
        }
        std::printf("wrote %s\n", curve_out.c_str());
      }
      return 0;
    }

    if (commission->parsed()) {
      return commission_main(conn, commission_action, commission_json_out, commission_point_name);
    }

    if (damping->parsed() || ack->parsed()) {
      const json r = damping->parsed() ? conn.command(ipc::cmd::kDamping, {{"on", on_off == "on"}})
                                       : conn.command(ipc::cmd::kAck);
      if (!r.value("ok", false)) return refused(r);
      std::printf(
          "state %s%s\n", r.value("state", "?").c_str(),
          r.value("persisted", true) ? "" : " (not yet stored: the session store is failing)");
      return 0;
    }

    if (set->parsed() || set_param->parsed()) {
      const json r = set->parsed() ? conn.command(ipc::cmd::kSet, set_body)
                                   : conn.command(ipc::cmd::kSetParam, set_param_body);
      if (!r.value("ok", false)) return refused(r);
      if (set->parsed()) {
        std::printf("c %s N/m, d %s N*s/m\n", num(r["c_N_per_m"]).c_str(),
                    num(r["d_Ns_per_m"]).c_str());
      } else {
        std::printf("%s: %s -> %s\n", r.value("name", "?").c_str(), num(r["old"]).c_str(),
                    num(r["value"]).c_str());
      }
      return 0;
    }

    if (jog->parsed()) {
      json r = conn.command(ipc::cmd::kJog, {{"rate_m_s", jog_rate}});
      if (!r.value("ok", false)) return refused(r);
      const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(jog_for);
      auto next = std::chrono::steady_clock::now();
      int status_code = 0;
      while (!g_stop.load() && std::chrono::steady_clock::now() < until) {
        next += std::chrono::milliseconds(50);
        std::this_thread::sleep_until(next);
        conn.send_command(ipc::cmd::kHeartbeat);
        // Replies are read as they come, without waiting for each one.
        if (!conn.read_available()) throw ipc::ProtocolError("boomdampd closed the connection");
        while (auto m = conn.pop_message()) {
          if (m->value("type", "") == ipc::msg::kReply && !m->value("ok", true))
            status_code = refused(*m);
        }
        if (status_code != 0) break;
      }
      r = conn.command(ipc::cmd::kJog, {{"rate_m_s", 0.0}});
      if (!r.value("ok", false)) return refused(r);
      std::printf("jogged at %s m/s for %.2f s\n", ipc::format_number(jog_rate).c_str(), jog_for);
      return status_code;
    }

    if (watch->parsed()) {
      json r = conn.command(ipc::cmd::kSubscribe, {{"rate_hz", watch_rate}});
      if (!r.value("ok", false)) return refused(r);
      const auto until =
          std::chrono::steady_clock::now() + std::chrono::duration<double>(watch_for);
      int lines = 0;
      if (!watch_json) {
        std::printf("%9s %-8s %11s    %8s    %11s    %6s  %10s  %s\n", "t_s", "state", "force_N",
                    "y_m", "v_set_m_s", "u", "ampl_N", "zeta");
      }
      std::fflush(stdout);
      while (!g_stop.load()) {
        if (watch_for > 0 && std::chrono::steady_clock::now() >= until) break;
        const auto m = conn.wait_message(100);
        if (!m) continue;
        const std::string type = m->value("type", "");
        if (watch_json && (type == ipc::msg::kTelemetry || type == ipc::msg::kEvent)) {
          std::printf("%s\n", m->dump().c_str());
          std::fflush(stdout);
          if (type == ipc::msg::kTelemetry && watch_count > 0 && ++lines >= watch_count) break;
          continue;
        }
        if (type == ipc::msg::kTelemetry) {
          const json& k = (*m)["kpi"];
          std::printf(
              "%9.3f %-8s F %9.0f N  y %.4f m  v_set %+.4f m/s  u %+.3f  amp %6.0f N  zeta "
              "%s%s%s\n",
              m->value("t_s", 0.0), m->value("state", "?").c_str(), m->value("rod_force_N", 0.0),
              m->value("piston_position_m", 0.0), m->value("v_set_m_s", 0.0),
              m->value("valve_command", 0.0), k.value("amplitude_N", 0.0),
              num(k["damping_ratio"]).c_str(),
              (*m)["store"].value("ok", true) ? "" : "  STORE FAILING", machine_text(*m).c_str());
          std::fflush(stdout);
          if (watch_count > 0 && ++lines >= watch_count) break;
        } else if (type == ipc::msg::kEvent) {
          std::printf("%9.3f event %s\n", m->value("t_s", 0.0), event_text(*m).c_str());
          std::fflush(stdout);
        }
      }
      return 0;
    }

    if (sessions->parsed()) {
      const json r = conn.command(ipc::cmd::kSessions, {{"limit", sessions_limit}});
      if (!r.value("ok", false)) return refused(r);
      std::printf("%6s  %-20s  %-20s  %-7s  %-8s  %s\n", "id", "started", "ended", "end", "version",
                  "machine");
      for (const json& s : r["sessions"]) {
        std::printf("%6s  %-20s  %-20s  %-7s  %-8s  %s\n", num(s["id"]).c_str(),
                    wall_text(s["started_unix_s"]).c_str(), wall_text(s["ended_unix_s"]).c_str(),
                    s["end_reason"].is_null() ? "open" : s["end_reason"].get<std::string>().c_str(),
                    num(s["daemon_version"]).c_str(), num(s["machine_id"]).c_str());
      }
      return 0;
    }

    if (session->parsed()) {
      const bool want_telemetry = !csv_path.empty();
      json args{{"id", session_id}, {"telemetry", want_telemetry}};
      const json r = conn.command(ipc::cmd::kSession, args, 10000);
      if (!r.value("ok", false)) return refused(r);
      std::ofstream csv;
      if (want_telemetry) {
        csv.open(csv_path);
        if (!csv) {
          std::fprintf(stderr, "boomdampctl: cannot write %s\n", csv_path.c_str());
          return kExitUsage;
        }
      }
      json events = json::array(), kpis = json::array();
      bool csv_header = false;
      std::int64_t telemetry_rows = 0;
      for (;;) {
        const auto m = conn.wait_message(10000);
        if (!m) throw ipc::ProtocolError("the session's data stopped coming");
        const std::string type = m->value("type", "");
        if (m->value("id", std::int64_t{-1}) != r["id"].get<std::int64_t>()) continue;
        if (type == ipc::msg::kSessionEnd) break;
        if (type != ipc::msg::kSessionData) continue;
        const json& cols = (*m)["columns"];
        const std::string table = m->value("table", "");
        for (const json& row : (*m)["rows"]) {
          if (table == "telemetry") {
            if (!csv_header) {
              for (std::size_t i = 0; i < cols.size(); ++i)
                csv << (i ? "," : "") << cols[i].get<std::string>();
              csv << "\n";
              csv_header = true;
            }
            for (std::size_t i = 0; i < row.size(); ++i) {
              csv << (i ? "," : "");
              if (row[i].is_string()) {
                csv << row[i].get<std::string>();
              } else if (!row[i].is_null()) {
                csv << row[i].dump();
              }
            }
            csv << "\n";
            ++telemetry_rows;
            continue;
          }
          json obj = json::object();
          for (std::size_t i = 0; i < cols.size() && i < row.size(); ++i)
            obj[cols[i].get<std::string>()] = row[i];
          (table == "events" ? events : kpis).push_back(std::move(obj));
        }
      }
      if (session_json) {
        std::printf("%s\n", json{{"session", r["session"]},
                                 {"counts", r["counts"]},
                                 {"events", events},
                                 {"kpis", kpis}}
                                .dump(2)
                                .c_str());
        return 0;
      }
      const json& s = r["session"];
      std::printf("session %s  %s .. %s  %s  daemon %s  config %s  machine %s\n",
                  num(s["id"]).c_str(), wall_text(s["started_unix_s"]).c_str(),
                  wall_text(s["ended_unix_s"]).c_str(),
                  s["end_reason"].is_null() ? "open" : s["end_reason"].get<std::string>().c_str(),
                  num(s["daemon_version"]).c_str(), num(s["config_hash"]).c_str(),
                  num(s["machine_id"]).c_str());
      for (const json& e : events) {
        std::string text = e.value("kind", "?");
        for (const char* k :
             {"state_from", "state_to", "fault", "request", "name", "reason", "detail"}) {
          if (!e[k].is_null()) text += std::string(" ") + k + "=" + num(e[k]);
        }
        if (!e["old_value"].is_null() || !e["new_value"].is_null()) {
          text += " old=" + num(e["old_value"]) + " new=" + num(e["new_value"]);
        }
        if (!e["who_role"].is_null())
          text += " who=" + num(e["who_role"]) + "(uid " + num(e["who_uid"]) + ")";
        std::printf("  %9.3f %s\n", e.value("t_s", 0.0), text.c_str());
      }
      for (const json& k : kpis) {
        std::printf("  damping %.2f..%.2f s: amplitude max %s N, end %s N, decay %s s, zeta %s\n",
                    k.value("start_t_s", 0.0), k.value("end_t_s", 0.0),
                    num(k["amplitude_max_N"]).c_str(), num(k["amplitude_end_N"]).c_str(),
                    num(k["decay_time_s"]).c_str(), num(k["damping_ratio"]).c_str());
      }
      if (want_telemetry)
        std::printf("  %lld telemetry rows -> %s\n", static_cast<long long>(telemetry_rows),
                    csv_path.c_str());
      return 0;
    }
    (void)welcome;
  } catch (const ipc::ProtocolError& e) {
    std::fprintf(stderr, "boomdampctl: %s\n", e.what());
    return kExitConnect;
  } catch (const nlohmann::json::exception& e) {
    std::fprintf(stderr, "boomdampctl: unexpected message from boomdampd: %s\n", e.what());
    return kExitConnect;
  }
  return kExitUsage;
} catch (const std::exception& e) {
  std::fprintf(stderr, "boomdampctl: fatal: %s\n", e.what());
  return 1;
}
