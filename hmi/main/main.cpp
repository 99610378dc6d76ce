// boomdamp-hmi: the operator's and the technician's screen for boomdampd.
//
//   boomdamp-hmi [--socket PATH]                  window (GLFW + OpenGL 3.3), live
//   boomdamp-hmi --headless --snapshot F.png      off-screen (EGL surfaceless), live
//   boomdamp-hmi --scene NAME [--headless --snapshot F.png]   a fixture state, no daemon
//   boomdamp-hmi report --db FILE --session N --out F.png     a session's report page
//   boomdamp-hmi report --db FILE --session N --json F.json   its figures (- for stdout)
//   boomdamp-hmi report --envelope F.json --out F.png      the pumping envelope's page
//   boomdamp-hmi report --db FILE --session N --commissioning --out F.png [--json F.json]
//                                                          the session's commissioning page
//
// One binary; the backend is chosen at start. Time is the monotonic clock when live and fixed in
// scenes (with a fixed frame delta), so that snapshots are reproducible.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <boomdamp/ipc/protocol.hpp>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <thread>

#include "app/commissioning_data.hpp"
#include "app/ipc_client.hpp"
#include "app/model.hpp"
#include "app/scenes.hpp"
#include "app/script.hpp"
#include "app/session_store.hpp"
#include "app/tune.hpp"
#include "backend/backend.hpp"
#include "backend/image_io.hpp"
#include "script_runner.hpp"
#include "ui.hpp"

#ifndef BOOMDAMP_FONT_DIR
#define BOOMDAMP_FONT_DIR "/usr/share/fonts/truetype/dejavu"
#endif
#ifndef BOOMDAMP_VERSION
#define BOOMDAMP_VERSION "dev"
#endif

namespace {

using namespace boomdamp::hmi;
using Clock = std::chrono::steady_clock;

// Fixed frame delta of scenes and snapshots (ImGui's animations and key repeat depend on it).
constexpr double kSceneFrameDelta_s = 1.0 / 30.0;

struct Options {
  std::string socket_path;
  bool headless = false;
  std::string snapshot;
  int frames = 0;
  std::string size;
  std::string scene;
  bool list_scenes = false;
  std::string theme;  // empty: the scene's (day when live)
  std::string role;
  std::string tune_file;
  std::string plant;
  std::string sim_path;
  std::string script;
  std::string targets;
  std::string font_dir = BOOMDAMP_FONT_DIR;
  double fps = 30;
  double duration_s = 0;
  bool verbose = false;
  // report
  std::string db;
  long long session = -1;
  std::string envelope;
  bool commissioning = false;
  std::string out;
  std::string json_out;
};

bool ParseSize(const std::string& s, int* w, int* h) {
  char x = 0;
  return std::sscanf(s.c_str(), "%d%c%d", w, &x, h) == 3 && (x == 'x' || x == 'X') && *w >= 320 &&
         *h >= 240 && *w <= 8192 && *h <= 8192;
}

double Seconds(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string SelfDir() {
  char buf[PATH_MAX];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return ".";
  std::string p(buf, static_cast<std::size_t>(n));
  const auto slash = p.rfind('/');
  return slash == std::string::npos ? "." : p.substr(0, slash);
}

bool WriteTargets(const std::string& path, const DrawnFrame& drawn) {
  nlohmann::json j;
  j["targets"] = nlohmann::json::array();
  for (const auto& t : drawn.targets) {
    j["targets"].push_back({{"name", t.name},
                            {"x0", t.x0},
                            {"y0", t.y0},
                            {"x1", t.x1},
                            {"y1", t.y1},
                            {"enabled", t.enabled}});
  }
  j["texts"] = drawn.texts;
  j["drawn_texts"] = nlohmann::json::array();
  for (const auto& t : drawn.drawn_texts) {
    j["drawn_texts"].push_back({{"text", t.text},
                                {"rect", {t.x0, t.y0, t.x1, t.y1}},
                                {"box", {t.bx0, t.by0, t.bx1, t.by1}},
                                {"split_word", t.split_word},
                                {"scrolls", t.scrolls},
                                {"label_of", t.label_of}});
  }
  std::ofstream out(path);
  out << j.dump(2) << "\n";
  return static_cast<bool>(out);
}

bool Snapshot(Backend& backend, const std::string& path) {
  std::string error;
  const Image img = backend.ReadPixels();
  if (!WritePng(path, img, &error)) {
    std::fprintf(stderr, "boomdamp-hmi: %s\n", error.c_str());
    return false;
  }
  return true;
}

std::unique_ptr<Backend> MakeBackend(bool headless, int w, int h, std::string* error) {
  BackendOptions bo;
  bo.width_px = w;
  bo.height_px = h;
  bo.title = "boomdamp";
  return headless ? MakeEglBackend(bo, error) : MakeGlfwBackend(bo, error);
}

// A report's figures as JSON: to `path`, or to stdout for "-".
bool WriteJson(const nlohmann::json& j, const std::string& path) {
  if (path == "-") {
    std::printf("%s\n", j.dump(2).c_str());
    return true;
  }
  std::ofstream f(path);
  f << j.dump(2) << "\n";
  if (!f) {
    std::fprintf(stderr, "boomdamp-hmi report: cannot write %s\n", path.c_str());
    return false;
  }
  return true;
}

// A report page off-screen into o.out, at --size (default 1600x1000) and --theme: `frame(ui,
// backend)` draws one frame of it, twice (ImGui lays a window out on its first frame); with
// --targets the frame's texts and targets too. 0, or the exit status.
template <class Frame>
int RenderPage(const Options& o, Frame frame) {
  int w = 1600, h = 1000;
  if (!o.size.empty() && !ParseSize(o.size, &w, &h)) {
    std::fprintf(stderr, "boomdamp-hmi report: --size must be WxH\n");
    return 2;
  }
  std::string error;
  Ui ui;
  ui.RecordTexts(!o.targets.empty());
  if (!ui.Init(w, h, o.theme == "night" ? Theme::kNight : Theme::kDay, o.font_dir, &error)) {
    std::fprintf(stderr, "boomdamp-hmi report: %s\n", error.c_str());
    return 1;
  }
  std::unique_ptr<Backend> backend = MakeBackend(true, w, h, &error);
  if (!backend) {
    std::fprintf(stderr, "boomdamp-hmi report: %s\n", error.c_str());
    return 1;
  }
  for (int i = 0; i < 2; ++i) frame(ui, *backend);
  if (!Snapshot(*backend, o.out)) return 1;
  if (!o.targets.empty() && !WriteTargets(o.targets, ui.drawn())) return 1;
  return 0;
}

// The report page's figures as JSON, for scripts (scripts/availability): the largest free decay
// off and on (session_data.hpp), their KPIs and ratios, computed by the same code that draws the
// page. NaN is null. "off"/"on" are null without an episode of that kind; with one but no free
// decay, "valid" is false and "reason" says why.
bool WriteReportJson(const SessionData& session, long long id, const std::string& path) {
  const auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
  const std::vector<Episode> eps = FindEpisodes(session.samples);
  const EpisodeComparison cmp = CompareEpisodes(session.samples, eps);
  const auto episode = [&](const Episode* e, const EpisodeKpis& k) {
    if (e == nullptr) return nlohmann::json();
    return nlohmann::json{{"t0_s", e->t0_s},
                          {"t1_s", e->t1_s},
                          {"valid", k.valid},
                          {"reason", k.reason},
                          {"decay_t0_s", num(k.decay_t0_s)},
                          {"decay_t1_s", num(k.decay_t1_s)},
                          {"static_force_N", num(k.static_force_N)},
                          {"amplitude_N", num(k.amplitude_N)},
                          {"swing_N", num(k.swing_N)},
                          {"band_N", num(k.band_N)},
                          {"settled", k.settled},
                          {"settle_time_s", num(k.settle_time_s)},
                          {"settle_estimate_s", num(k.settle_estimate_s)},
                          {"sigma_1_per_s", num(k.sigma_1_per_s)},
                          {"damping_ratio", num(k.damping_ratio)},
                          {"frequency_hz", num(k.frequency_hz)},
                          {"swings", k.swings},
                          {"from_episode_start", k.from_episode_start}};
  };
  std::size_t on_episodes = 0;
  for (const Episode& e : eps) on_episodes += e.damping_on ? 1 : 0;
  const nlohmann::json j{{"session", id},
                         {"samples", session.samples.size()},
                         {"episodes_on", on_episodes},
                         {"episodes_off", eps.size() - on_episodes},
                         {"off", episode(cmp.off, cmp.off_kpis)},
                         {"on", episode(cmp.on, cmp.on_kpis)},
                         {"amplitude_off_on", num(cmp.amplitude_off_on)},
                         {"settle_off_on", num(cmp.settle_off_on)},
                         {"settle_estimated", cmp.settle_estimated},
                         {"compared", cmp.why}};
  return WriteJson(j, path);
}

int RunReport(const Options& o) {
  SessionData session;
  std::string error;
  if (!ReadSessionFromDb(o.db, o.session, &session, &error)) {
    std::fprintf(stderr, "boomdamp-hmi report: %s\n", error.c_str());
    return 1;
  }
  if (!o.json_out.empty() && !WriteReportJson(session, o.session, o.json_out)) return 1;
  if (o.out.empty()) return 0;
  if (const int rc = RenderPage(
          o, [&](Ui& ui, Backend& b) { ui.ReportFrame(b, session, kSceneFrameDelta_s); })) {
    return rc;
  }
  std::printf("report of session %lld (%zu samples) written to %s\n", o.session,
              session.samples.size(), o.out.c_str());
  return 0;
}

int RunEnvelopeReport(const Options& o) {
  EnvelopeData envelope;
  std::string error;
  if (!ReadEnvelopeFile(o.envelope, &envelope, &error)) {
    std::fprintf(stderr, "boomdamp-hmi report: %s\n", error.c_str());
    return 1;
  }
  if (const int rc = RenderPage(
          o, [&](Ui& ui, Backend& b) { ui.EnvelopeFrame(b, envelope, kSceneFrameDelta_s); })) {
    return rc;
  }
  std::printf("envelope page (%zu points) written to %s\n", envelope.cells.size(), o.out.c_str());
  return 0;
}

// The commissioning page's figures as JSON, for scripts and tests: what the page shows, from the
// same reader. NaN is null.
nlohmann::json CommissioningReportJson(const CommissioningData& c) {
  const auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
  const auto test = [&](const CommissioningTest& t) {
    if (!t.present) return nlohmann::json();
    return nlohmann::json{{"t_s", num(t.t_s)},
                          {"outcome", t.outcome},
                          {"reason", t.reason},
                          {"who", t.who},
                          {"duration_s", num(t.duration_s)},
                          {"piston_travel_max_m", num(t.piston_travel_max_m)},
                          {"piston_speed_max_m_s", num(t.piston_speed_max_m_s)},
                          {"record_samples", t.record_samples},
                          {"aborted_after", t.aborted_after}};
  };
  const ValvePicture& v = c.valve;
  const BoomPicture& b = c.boom;
  std::size_t used = 0;
  for (bool u : v.used) used += u ? 1 : 0;
  return {{"session", c.session},
          {"rows", c.rows},
          {"valve_test", test(c.valve_test)},
          {"valve",
           {{"ok", v.ok},
            {"valve_dead_band", num(v.dead_band)},
            {"valve_offset", num(v.offset)},
            {"valve_hysteresis", num(v.hysteresis)},
            {"valve_gain_positive", num(v.gain_positive)},
            {"valve_gain_negative", num(v.gain_negative)},
            {"steps", v.command.size()},
            {"steps_fitted", used},
            {"edge_positive", num(v.edge_positive)},
            {"edge_negative", num(v.edge_negative)}}},
          {"boom_test", test(c.boom_test)},
          {"boom",
           {{"ok", b.ok},
            {"identified_frequencies_hz", b.frequencies_hz},
            {"identified_damping_ratios", b.damping_ratios},
            {"fit_quality", num(b.fit_quality)},
            {"model_fit_quality", num(b.model_fit_quality)},
            {"ringdown_samples", b.t_s.size()},
            {"suggested_c_N_per_m", num(b.c_N_per_m)},
            {"suggested_d_Ns_per_m", num(b.d_Ns_per_m)},
            {"predicted_settle_s", num(b.predicted_settle_s)}}},
          {"applied", c.applied},
          {"discarded", c.discarded},
          {"applied_c_N_per_m", num(c.applied_c_N_per_m)},
          {"applied_d_Ns_per_m", num(c.applied_d_Ns_per_m)}};
}

int RunCommissioningReport(const Options& o) {
  CommissioningData data;
  std::string error;
  if (!ReadCommissioningFromDb(o.db, o.session, &data, &error)) {
    std::fprintf(stderr, "boomdamp-hmi report: %s\n", error.c_str());
    return 1;
  }
  if (!o.json_out.empty() && !WriteJson(CommissioningReportJson(data), o.json_out)) return 1;
  if (o.out.empty()) return 0;
  if (const int rc = RenderPage(
          o, [&](Ui& ui, Backend& b) { ui.CommissioningFrame(b, data, kSceneFrameDelta_s); })) {
    return rc;
  }
  std::printf("commissioning page of session %lld (%d records) written to %s\n", o.session,
              data.rows, o.out.c_str());
  return 0;
}

int RunScene(const Options& o) {
  AppModel model;
  SceneSpec spec;
  if (!BuildScene(o.scene, &model, &spec)) {
    std::fprintf(stderr, "boomdamp-hmi: no scene '%s' (see --list-scenes)\n", o.scene.c_str());
    return 2;
  }
  int w = spec.width_px, h = spec.height_px;
  if (!o.size.empty() && !ParseSize(o.size, &w, &h)) {
    std::fprintf(stderr, "boomdamp-hmi: --size must be WxH (at least 320x240)\n");
    return 2;
  }
  Theme theme = spec.night ? Theme::kNight : Theme::kDay;
  if (o.theme == "night") theme = Theme::kNight;
  if (o.theme == "day" && !spec.night) theme = Theme::kDay;
  // The role is the daemon's word: a scene with another role gets another welcome.
  if (o.role == "technician" && spec.role != Role::kTechnician) {
    model.OnWelcome(Role::kTechnician, FixtureParams(), spec.now_s - 40);
    model.screen = Screen::kTechnician;
  } else if (o.role == "operator" && spec.role != Role::kOperator) {
    model.OnWelcome(Role::kOperator, FixtureParams(), spec.now_s - 40);
  }
  std::string error;
  Ui ui;
  ui.RecordTexts(!o.targets.empty());
  if (!ui.Init(w, h, theme, o.font_dir, &error)) {
    std::fprintf(stderr, "boomdamp-hmi: %s\n", error.c_str());
    return 1;
  }
  std::unique_ptr<Backend> backend = MakeBackend(o.headless, w, h, &error);
  if (!backend) {
    std::fprintf(stderr, "boomdamp-hmi: %s\n", error.c_str());
    return 1;
  }
  if (o.verbose) std::fprintf(stderr, "renderer: %s\n", backend->RendererInfo().c_str());
  // Time stands still in a scene; a few frames let ImGui settle its layout (tables, children).
  const int frames = o.frames > 0 ? o.frames : 3;
  if (o.headless || !o.snapshot.empty()) {
    for (int i = 0; i < frames; ++i) {
      ui.Frame(*backend, model, spec.now_s, kSceneFrameDelta_s, nullptr);
      if (i + 1 < frames) backend->Present();
    }
    if (!o.snapshot.empty() && !Snapshot(*backend, o.snapshot)) return 1;
    backend->Present();
  } else {
    // A scene on a window, to look at and touch (commands go nowhere).
    while (!backend->ShouldClose()) {
      backend->WaitEvents(0.25);
      ui.Frame(*backend, model, spec.now_s, kSceneFrameDelta_s, nullptr);
      backend->Present();
      model.TakeOutbox();
    }
  }
  if (!o.targets.empty() && !WriteTargets(o.targets, ui.drawn())) return 1;
  return 0;
}

int RunLive(const Options& o) {
  int w = 1280, h = 800;
  if (!o.size.empty() && !ParseSize(o.size, &w, &h)) {
    std::fprintf(stderr, "boomdamp-hmi: --size must be WxH (at least 320x240)\n");
    return 2;
  }
  std::optional<ScriptRunner> script;
  std::string error;
  if (!o.script.empty()) {
    std::vector<ScriptStep> steps;
    if (!LoadScript(o.script, &steps, &error)) {
      std::fprintf(stderr, "boomdamp-hmi: %s\n", error.c_str());
      return 2;
    }
    script.emplace(std::move(steps));
  }
  AppModel model;
  TuneJob tune_job;
  if (!o.tune_file.empty()) {
    TuneStatus st;
    st.source = o.tune_file;
    st.state = ReadTuneFile(o.tune_file, &st.suggestion, &st.error) ? TuneState::kDone
                                                                    : TuneState::kFailed;
    model.OnTune(st);
  } else if (!o.plant.empty()) {
    TuneStatus st;
    st.state = TuneState::kRunning;
    st.source = o.plant;
    model.OnTune(st);
    tune_job.Start(o.sim_path.empty() ? SelfDir() + "/boomdamp-sim" : o.sim_path, o.plant);
  }
  IpcClient::Options io;
  io.socket_path = o.socket_path.empty() ? boomdamp::ipc::client_socket_path() : o.socket_path;
  io.client_version = BOOMDAMP_VERSION;
  IpcClient client(io);

  Ui ui;
  ui.RecordTexts(!o.targets.empty());
  if (!ui.Init(w, h, o.theme == "night" ? Theme::kNight : Theme::kDay, o.font_dir, &error)) {
    std::fprintf(stderr, "boomdamp-hmi: %s\n", error.c_str());
    return 1;
  }
  std::unique_ptr<Backend> backend = MakeBackend(o.headless, w, h, &error);
  if (!backend) {
    std::fprintf(stderr, "boomdamp-hmi: %s\n", error.c_str());
    return 1;
  }
  if (o.verbose) std::fprintf(stderr, "renderer: %s\n", backend->RendererInfo().c_str());

  const Clock::time_point t0 = Clock::now();
  double last_frame_s = 0;
  double last_draw_s = -1;
  std::uint64_t drawn_revision = ~std::uint64_t{0};
  int extra_frames = 2;
  int frames = 0;
  int rc = 0;
  // Off-screen: the frame rate. In a window: the most frames per second that new data alone
  // causes (telemetry arrives at 100 Hz); input still redraws at once. Idle in the cab, a frame
  // per telemetry sample would keep a core of a software-rendered display busy (scripts/bench).
  const double frame_period_s = 1.0 / std::max(1.0, o.fps);
  for (;;) {
    // Waiting: a window sleeps in GLFW until input or the timeout; off-screen we pace ourselves.
    // While connected the socket is polled at about the telemetry rate, otherwise at 4 Hz.
    double now = Seconds(t0);
    bool input = false;
    if (o.headless) {
      const double next = last_frame_s + frame_period_s;
      if (next > now) std::this_thread::sleep_for(std::chrono::duration<double>(next - now));
    } else {
      const double timeout = client.connected() ? std::min(frame_period_s, 0.25) : 0.25;
      input = backend->WaitEvents(timeout);
      if (backend->ShouldClose()) break;
    }
    now = Seconds(t0);
    const double dt = std::max(now - last_frame_s, 1e-3);
    client.Poll(model, now);
    if (auto st = tune_job.Poll()) model.OnTune(*st);
    model.Tick(now);

    ScriptRunner::Action action;
    if (script) {
      action = script->Step(model, ui.drawn(), now);
      if (action.failed) {
        std::fprintf(stderr, "boomdamp-hmi: %s\n", action.message.c_str());
        rc = 1;
        break;
      }
      if (action.quit) break;
    }
    // Redraw on input, on new data, and at least every 0.25 s (data age, stale transitions);
    // a few frames after input so that ImGui's hover and release states settle.
    if (input) extra_frames = 2;
    const bool data_due =
        model.revision() != drawn_revision && (o.headless || now - last_draw_s >= frame_period_s);
    const bool redraw =
        o.headless || input || extra_frames > 0 || data_due || now - last_draw_s >= 0.25;
    if (!redraw) continue;
    if (extra_frames > 0) --extra_frames;
    ui.Frame(*backend, model, now, dt, script ? &action.pointer : nullptr);
    // Commands the frame produced go out now, not a frame later.
    client.Poll(model, now);
    drawn_revision = model.revision();
    last_draw_s = now;
    last_frame_s = now;
    ++frames;
    if (script) {
      const ScriptRunner::Action after = script->AfterFrame(model, ui.drawn(), now);
      if (after.failed) {
        std::fprintf(stderr, "boomdamp-hmi: %s\n", after.message.c_str());
        rc = 1;
        break;
      }
    }
    if (!action.snapshot.empty()) {
      if (!Snapshot(*backend, action.snapshot)) {
        rc = 1;
        break;
      }
      if (o.verbose) std::fprintf(stderr, "snapshot %s at %.2f s\n", action.snapshot.c_str(), now);
    }
    const bool last =
        (o.frames > 0 && frames >= o.frames) || (o.duration_s > 0 && now >= o.duration_s);
    if (last && !o.snapshot.empty() && !Snapshot(*backend, o.snapshot)) rc = 1;
    backend->Present();
    if (last) break;
  }
  if (!o.targets.empty() && !WriteTargets(o.targets, ui.drawn())) rc = 1;
  return rc;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"boomdamp-hmi: operator and technician screen of the boom damping daemon"};
  Options o;
  app.add_option("--socket", o.socket_path,
                 "Daemon socket (default: $BOOMDAMP_SOCKET, $XDG_RUNTIME_DIR/boomdamp/"
                 "boomdampd.sock or /run/boomdamp/boomdampd.sock)");
  app.add_flag("--headless", o.headless, "Render off-screen (EGL surfaceless), no window");
  app.add_option("--snapshot", o.snapshot, "Write the last frame to this PNG");
  app.add_option("--frames", o.frames, "Stop after N frames (scenes: frames to render, default 3)");
  app.add_option("--size", o.size, "Display size WxH (default 1280x800; 800x480 is the small one)");
  app.add_option("--scene", o.scene, "Draw a named fixture state instead of connecting");
  app.add_flag("--list-scenes", o.list_scenes, "Print the scene names and exit");
  app.add_option("--theme", o.theme, "day | night")->check(CLI::IsMember({"day", "night"}));
  app.add_option("--role", o.role, "Role for a scene: operator | technician")
      ->check(CLI::IsMember({"operator", "technician"}));
  app.add_option("--tune", o.tune_file,
                 "Tuning suggestion from this JSON (boomdamp-sim tune --json)");
  app.add_option("--plant", o.plant, "Run boomdamp-sim tune on this plant for the suggestion");
  app.add_option("--sim", o.sim_path, "boomdamp-sim to run (default: next to this binary)");
  app.add_option("--script", o.script, "Run these steps (waits, clicks, snapshots, checks)");
  app.add_option("--targets", o.targets, "Write the last frame's controls and texts as JSON");
  app.add_option("--font-dir", o.font_dir, "Directory with DejaVuSans.ttf and DejaVuSans-Bold.ttf")
      ->capture_default_str();
  app.add_option("--fps", o.fps,
                 "Live: the off-screen frame rate; in a window the most redraws per second new "
                 "data causes (input redraws at once)")
      ->capture_default_str();
  app.add_option("--duration", o.duration_s, "Stop after this many seconds (live)");
  app.add_flag("-v,--verbose", o.verbose, "Print the renderer and snapshot times");
  CLI::App* report = app.add_subcommand(
      "report", "Render a session's report page, or the pumping envelope's, to a PNG");
  CLI::Option* db_opt = report->add_option("--db", o.db, "The daemon's SQLite session store");
  CLI::Option* session_opt = report->add_option("--session", o.session, "Session id");
  report
      ->add_option("--envelope", o.envelope,
                   "The pumping envelope page instead, from `boomdamp-sim envelope --json` output")
      ->excludes(db_opt)
      ->excludes(session_opt);
  report
      ->add_flag("--commissioning", o.commissioning,
                 "The session's commissioning page instead: the measured valve curve and the "
                 "identified against the measured ringdown")
      ->needs(db_opt)
      ->needs(session_opt);
  report->add_option("--out", o.out, "Output PNG");
  report->add_option("--json", o.json_out, "Write the report's figures as JSON (- for stdout)");
  report->add_option("--size", o.size, "Page size WxH (default 1600x1000)");
  report->add_option("--theme", o.theme, "day | night")->check(CLI::IsMember({"day", "night"}));
  report->add_option("--font-dir", o.font_dir, "Font directory");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (o.list_scenes) {
    for (const SceneSpec& s : Scenes()) {
      std::printf("%-26s %dx%d %-5s %-10s %s\n", s.name.c_str(), s.width_px, s.height_px,
                  s.night ? "night" : "day", boomdamp::ipc::role_name(s.role),
                  s.description.c_str());
    }
    return 0;
  }
  if (report->parsed()) {
    if (!o.envelope.empty()) {
      if (o.out.empty() || !o.json_out.empty()) {
        std::fprintf(stderr,
                     "boomdamp-hmi report --envelope: --out F.png is required (and "
                     "--json is the simulator's own output)\n");
        return 2;
      }
      return RunEnvelopeReport(o);
    }
    if (o.db.empty() || o.session < 0) {
      std::fprintf(stderr, "boomdamp-hmi report: --db FILE --session N (or --envelope FILE)\n");
      return 2;
    }
    if (o.out.empty() && o.json_out.empty()) {
      std::fprintf(stderr, "boomdamp-hmi report: --out F.png and/or --json F.json is required\n");
      return 2;
    }
    return o.commissioning ? RunCommissioningReport(o) : RunReport(o);
  }
  if (o.headless && o.scene.empty() && o.snapshot.empty() && o.script.empty() && o.frames == 0 &&
      o.duration_s == 0) {
    std::fprintf(stderr,
                 "boomdamp-hmi: --headless needs --snapshot, --script, --frames or "
                 "--duration (it has no window to close)\n");
    return 2;
  }
  return o.scene.empty() ? RunLive(o) : RunScene(o);
}
