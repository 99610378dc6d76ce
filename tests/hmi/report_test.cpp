// `boomdamp-hmi report` against a session store with the daemon's own schema (created by
// daemon/store's migrate_file, so a schema change that breaks the reader breaks this test), filled
// with a known session: the reader returns what was written, and the report page is rendered.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <sys/wait.h>

#include <algorithm>
#include <boomdamp/daemon/config.hpp>
#include <boomdamp/server/telemetry_json.hpp>
#include <boomdamp/sim/lockstep.hpp>
#include <boomdamp/store/store.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "app/envelope_data.hpp"
#include "app/ipc_client.hpp"
#include "app/scenes.hpp"
#include "app/session_store.hpp"
#include "backend/image_io.hpp"
#include "boomdamp/envelope_colour.hpp"

namespace boomdamp::hmi {
namespace {

const char* StateText(DampingState s) {
  return s == DampingState::kDamping ? "damping" : "standby";
}

// Writes `samples` as session `id`'s telemetry rows, in the daemon's schema.
void WriteTelemetry(const std::string& path, int id, const std::vector<SessionSample>& samples) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "BEGIN", nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_stmt* ins = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(db,
                               "INSERT INTO telemetry(session, seq, t_s, rod_force_N, "
                               "piston_position_m, piston_velocity_m_s, v_set_m_s, valve_command, "
                               "valve_enable, spring_base_m, state) VALUES (?, ?, ?, ?, ?, 0, ?, "
                               "?, 1, 0.745, ?)",
                               -1, &ins, nullptr),
            SQLITE_OK);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const SessionSample& s = samples[i];
    sqlite3_bind_int(ins, 1, id);
    sqlite3_bind_int64(ins, 2, static_cast<sqlite3_int64>(i));
    sqlite3_bind_double(ins, 3, s.t_s);
    sqlite3_bind_double(ins, 4, s.force_N);
    sqlite3_bind_double(ins, 5, s.position_m);
    sqlite3_bind_double(ins, 6, s.v_set_m_s);
    sqlite3_bind_double(ins, 7, s.valve_command);
    sqlite3_bind_text(ins, 8, StateText(s.state), -1, SQLITE_STATIC);
    ASSERT_EQ(sqlite3_step(ins), SQLITE_DONE);
    sqlite3_reset(ins);
  }
  sqlite3_finalize(ins);
  ASSERT_EQ(sqlite3_exec(db, "COMMIT", nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(db);
}

class ReportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("boomdamp-hmi-report-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    db_ = (dir_ / "store" / "sessions.db").string();
    store::migrate_file(db_);
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(db_.c_str(), &db), SQLITE_OK);
    auto exec = [&](const std::string& sql) {
      char* err = nullptr;
      ASSERT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err), SQLITE_OK) << err << "\n"
                                                                                  << sql;
    };
    exec(
        "INSERT INTO sessions(id, started_unix_s, ended_unix_s, end_reason, daemon_version, "
        "config_file, config_hash, machine_id) VALUES (3, 1717416300, 1717416450, 'clean', "
        "'0.1.0', 'boomdampd.toml', 'abc', 'test')");
    fixture_ = FixtureSession(3);
    sqlite3_close(db);
    WriteTelemetry(db_, 3, fixture_.samples);
    ASSERT_EQ(sqlite3_open(db_.c_str(), &db), SQLITE_OK);
    exec(
        "INSERT INTO kpis(session, start_t_s, end_t_s, amplitude_start_N, amplitude_max_N, "
        "amplitude_end_N, decay_time_s, damping_ratio, estimates) VALUES (3, 78, 150, 60000, "
        "60000, 800, 1.6, NULL, 4)");
    exec(
        "INSERT INTO events(session, t_s, wall_unix_s, kind, state_from, state_to) VALUES "
        "(3, 78, 1717416378, 'state_changed', 'standby', 'damping')");
    sqlite3_close(db);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::filesystem::path dir_;
  std::string db_;
  SessionData fixture_;
};

TEST_F(ReportTest, ReaderReturnsWhatTheStoreHolds) {
  SessionData s;
  std::string error;
  ASSERT_TRUE(ReadSessionFromDb(db_, 3, &s, &error)) << error;
  EXPECT_EQ(s.summary.id, 3);
  EXPECT_DOUBLE_EQ(s.summary.duration_s, 150);
  EXPECT_EQ(s.summary.note, "clean");
  ASSERT_EQ(s.samples.size(), fixture_.samples.size());
  EXPECT_DOUBLE_EQ(s.samples[4000].force_N, fixture_.samples[4000].force_N);
  EXPECT_EQ(s.samples.back().state, DampingState::kDamping);
  ASSERT_EQ(s.kpis.size(), 1u);
  EXPECT_DOUBLE_EQ(s.kpis[0].decay_time_s, 1.6);
  EXPECT_TRUE(std::isnan(s.kpis[0].damping_ratio)) << "NULL is no estimate";
  ASSERT_EQ(s.events.size(), 1u);
  EXPECT_EQ(s.events[0].detail, "standby -> damping");
  EXPECT_FALSE(ReadSessionFromDb(db_, 99, &s, &error));
  EXPECT_NE(error.find("no session 99"), std::string::npos);
  EXPECT_FALSE(ReadSessionFromDb((dir_ / "nothing.db").string(), 3, &s, &error));
}

TEST_F(ReportTest, RendersTheReportPage) {
  const std::string out = (dir_ / "report.png").string();
  const std::string cmd = std::string("'") + BOOMDAMP_HMI_BIN + "' report --db '" + db_ +
                          "' --session 3 --out '" + out + "' --size 1600x1000";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  Image img;
  std::string error;
  ASSERT_TRUE(ReadPng(out, &img, &error)) << error;
  EXPECT_EQ(img.width_px, 1600);
  EXPECT_EQ(img.height_px, 1000);
  // The force line is drawn: some pixels have the day theme's force blue (0x0047AB).
  long blue = 0;
  for (int y = 0; y < img.height_px; ++y) {
    for (int x = 0; x < img.width_px; ++x) {
      const std::uint8_t* p = img.Pixel(x, y);
      if (p[0] < 40 && p[1] > 50 && p[1] < 100 && p[2] > 150) ++blue;
    }
  }
  EXPECT_GT(blue, 2000);
  const std::string bad = std::string("'") + BOOMDAMP_HMI_BIN + "' report --db '" + db_ +
                          "' --session 42 --out '" + out + "' 2>/dev/null";
  EXPECT_NE(std::system(bad.c_str()), 0) << "a missing session is an error";
}

TEST_F(ReportTest, JsonHasThePagesFigures) {
  const std::string out = (dir_ / "report.json").string();
  const std::string cmd = std::string("'") + BOOMDAMP_HMI_BIN + "' report --db '" + db_ +
                          "' --session 3 --json '" + out + "'";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  EXPECT_FALSE(std::filesystem::exists(dir_ / "report.png")) << "no --out: no page rendered";
  std::ifstream f(out);
  const nlohmann::json j = nlohmann::json::parse(f);
  EXPECT_EQ(j["session"], 3);
  EXPECT_EQ(j["episodes_off"], 1);
  EXPECT_EQ(j["episodes_on"], 1);
  // The same figures as the page's (the fixture: +-60 kN undamped, on within 3 s).
  const std::vector<Episode> eps = FindEpisodes(fixture_.samples);
  const EpisodeComparison c = CompareEpisodes(fixture_.samples, eps);
  EXPECT_NEAR(j["off"]["amplitude_N"].get<double>(), 60e3, 3e3);
  EXPECT_NEAR(j["off"]["amplitude_N"].get<double>(), c.off_kpis.amplitude_N, 1e-6);
  EXPECT_LT(j["on"]["settle_time_s"].get<double>(), 3);
  EXPECT_NEAR(j["on"]["t0_s"].get<double>(), 78, 0.05);
  EXPECT_NEAR(j["amplitude_off_on"].get<double>(), c.amplitude_off_on, 1e-9);
  EXPECT_GT(j["amplitude_off_on"].get<double>(), 1);
  EXPECT_NEAR(j["settle_off_on"].get<double>(), c.settle_off_on, 1e-9);
  const std::string neither =
      std::string("'") + BOOMDAMP_HMI_BIN + "' report --db '" + db_ + "' --session 3 2>/dev/null";
  EXPECT_NE(std::system(neither.c_str()), 0) << "neither --out nor --json is a usage error";
}

// The report against the lockstep (issue 20, item 6): the tip-shake scenario run through the
// daemon's cycle with damping off and then on, the force recorded as the daemon stores it (the
// strain gauges' reading, decimated to the store's 100 rows/s), the two runs one session. The
// report knows neither where the shake ended nor the true force; the lockstep knows both. Their
// figures must agree to what that costs, and no more:
// - the report counts from the decay's first peak, within half a period of the shake's end;
// - it reads the gauges: their zero error is in its static force, and their noise, left after
//   its smoothing (3 sigma / sqrt(samples)), can keep a sample outside the band that the true
//   force has left. Its settle time lies between the truth's for the band and for the band
//   narrowed by that noise.
struct LockstepTrace {
  std::vector<double> t_s, true_force_N;  // the plant's, at the loop rate
  std::vector<SessionSample> stored;      // what the store keeps
};

LockstepTrace ReadLockstepCsv(const std::string& csv, double t_offset_s, std::size_t every) {
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);  // header
  LockstepTrace out;
  for (std::size_t row = 0; std::getline(in, line); ++row) {
    std::vector<double> v;
    std::stringstream ss(line);
    for (std::string cell; std::getline(ss, cell, ',');) v.push_back(std::stod(cell));
    // t_s (0), rod_force_N (2: true), rod_force_sensor_N (3), piston_position_m (4),
    // v_set_m_s (6), valve_command (7), damping (13)
    out.t_s.push_back(v[0]);
    out.true_force_N.push_back(v[2]);
    if (row % every != 0) continue;
    out.stored.push_back({v[0] + t_offset_s, v[3], v[4], v[6], v[7],
                          v[13] > 0 ? DampingState::kDamping : DampingState::kStandby});
  }
  return out;
}

// The test's own oracle: from `from_s`, until |F - F_static| stays within the band.
double SettleTime(const LockstepTrace& tr, double static_N, double from_s, double band_N) {
  double last_out = from_s;
  for (std::size_t i = 0; i < tr.t_s.size(); ++i) {
    if (tr.t_s[i] >= from_s && std::abs(tr.true_force_N[i] - static_N) > band_N) {
      last_out = tr.t_s[std::min(i + 1, tr.t_s.size() - 1)];
    }
  }
  return last_out - from_s;
}

TEST(ReportVsLockstep, TheSameShakeGivesTheLockstepsFigures) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("boomdamp-hmi-lockstep-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string assets = BOOMDAMP_ASSETS;
  const sim::PlantConfig plant = sim::load_plant(assets + "/plants/default.toml");
  const sim::Scenario shake = sim::load_scenario(assets + "/scenarios/tip-shake.toml");
  const double shake_end_s = shake.excitations.front().end_s;
  constexpr std::size_t kEvery = 5;  // 500 Hz loop -> 100 rows/s, the store's default
  sim::RunResult run[2];
  LockstepTrace trace[2];
  std::vector<SessionSample> samples;
  for (int on = 0; on < 2; ++on) {
    sim::RunOptions o;
    o.damping = on == 1;
    o.config_path = assets + "/config/boomdampd.toml";
    o.csv_path = (dir / (on ? "on.csv" : "off.csv")).string();
    run[on] = sim::run_lockstep(plant, shake, o);
    ASSERT_TRUE(run[on].faults.empty());
    ASSERT_NEAR(run[on].loop_rate_hz, 500, 1e-6);
    const double t0 = samples.empty() ? 0 : samples.back().t_s + 0.01;
    trace[on] = ReadLockstepCsv(o.csv_path, t0, kEvery);
    samples.insert(samples.end(), trace[on].stored.begin(), trace[on].stored.end());
  }
  const std::string db = (dir / "sessions.db").string();
  store::migrate_file(db);
  sqlite3* h = nullptr;
  ASSERT_EQ(sqlite3_open(db.c_str(), &h), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(h,
                         "INSERT INTO sessions(id, started_unix_s, ended_unix_s, end_reason, "
                         "daemon_version, config_file, config_hash, machine_id) VALUES (7, "
                         "1717416300, 1717416500, 'clean', '0.1.0', 'boomdampd.toml', 'abc', "
                         "'lockstep')",
                         nullptr, nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(h);
  WriteTelemetry(db, 7, samples);
  const std::string out = (dir / "report.json").string();
  const std::string cmd = std::string("'") + BOOMDAMP_HMI_BIN + "' report --db '" + db +
                          "' --session 7 --json '" + out + "' --out '" +
                          (dir / "report.png").string() + "'";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::ifstream f(out);
  const nlohmann::json j = nlohmann::json::parse(f);

  const DecayAnalysis analysis;
  const double sigma_N = plant.sensors.force_noise_N;
  ASSERT_DOUBLE_EQ(3 * sigma_N, analysis.noise_band_N) << "the data sheet's noise is the plant's";
  const double stored_dt_s = kEvery / run[0].loop_rate_hz;
  const auto left_N = [&](double window_s) {  // 3 sigma of the noise after a moving mean
    return 3 * sigma_N / std::sqrt(2 * std::round(0.5 * window_s / stored_dt_s) + 1);
  };
  double settle_lo[2], settle_hi[2];
  for (int on = 0; on < 2; ++on) {
    const sim::DecayMetrics& lock = run[on].decay;
    const nlohmann::json& rep = j[on ? "on" : "off"];
    SCOPED_TRACE(on ? "damping on" : "damping off");
    ASSERT_TRUE(rep["valid"].get<bool>()) << rep["reason"];
    ASSERT_TRUE(lock.settled);
    const double period_s = 1.0 / rep["frequency_hz"].get<double>();
    const double band_N = std::max(lock.settle_band_N, analysis.noise_band_N);
    settle_lo[on] = lock.settle_time_noise_floor_s;  // the truth, the same band rule
    settle_hi[on] = SettleTime(trace[on], lock.settled_force_N, shake_end_s,
                               band_N - left_N(analysis.smooth_s));
    std::printf(
        "%s: amplitude report %.0f N, lockstep %.0f N; settle report %.2f s, lockstep %.2f s "
        "(%.2f s in the band less the noise); zeta report %.4f, lockstep %.4f\n",
        on ? "on" : "off", rep["amplitude_N"].get<double>(), lock.force_amplitude_N,
        rep["settle_time_s"].get<double>(), settle_lo[on], settle_hi[on],
        rep["damping_ratio"].get<double>(), lock.damping_ratio);
    // Where the shake ended, found from the force alone.
    EXPECT_NEAR(rep["decay_t0_s"].get<double>() - rep["t0_s"].get<double>(), shake_end_s,
                0.5 * period_s);
    EXPECT_NEAR(rep["static_force_N"].get<double>(),
                lock.settled_force_N + plant.sensors.force_offset_N, left_N(analysis.smooth_s));
    EXPECT_NEAR(rep["amplitude_N"].get<double>(), lock.force_amplitude_N,
                0.02 * lock.force_amplitude_N + left_N(analysis.amplitude_smooth_s));
    // One band rule: 5 % of the swing, or the gauges' noise where wider - the lockstep's.
    EXPECT_NEAR(rep["band_N"].get<double>(), band_N, 0.05 * band_N);
    ASSERT_TRUE(rep["settled"].get<bool>());
    const double settle = rep["settle_time_s"].get<double>();
    EXPECT_GE(settle, settle_lo[on] - 0.5 * period_s);
    EXPECT_LE(settle, settle_hi[on] + 0.5 * period_s);
  }
  // The undamped boom's damping ratio (many peaks: well defined) and the headline ratios.
  EXPECT_NEAR(j["off"]["damping_ratio"].get<double>(), run[0].decay.damping_ratio,
              0.1 * run[0].decay.damping_ratio);
  const double lock_amplitude = run[0].decay.force_amplitude_N / run[1].decay.force_amplitude_N;
  EXPECT_NEAR(j["amplitude_off_on"].get<double>(), lock_amplitude, 0.1 * lock_amplitude);
  const double settle_off_on = j["settle_off_on"].get<double>();
  EXPECT_GE(settle_off_on, 0.9 * settle_lo[0] / settle_hi[1]);
  EXPECT_LE(settle_off_on, 1.1 * settle_hi[0] / settle_lo[1]);
  EXPECT_FALSE(j["settle_estimated"].get<bool>());
  if (!HasFailure() && !std::getenv("BOOMDAMP_KEEP_TEST_FILES"))
    std::filesystem::remove_all(dir);  // else kept: the runs and the page
}

}  // namespace
}  // namespace boomdamp::hmi

namespace boomdamp::hmi {
namespace {

// ---- The pumping envelope's page (issue 18 §3) ----------------------------------------------

TEST(EnvelopeData, ReadsTheSimulatorsJson) {
  const std::string text = R"({"points": [
      {"pose": "b", "filled": true, "frequency_factor": 1.0, "stroke_frequency_hz": 0.8,
       "rate_m3_h": 160, "tip_rms_off_m": 0.9, "tip_rms_on_m": 0.1, "ratio": 9.0,
       "valve_saturated_fraction": 0.02, "end_zone_reached": false, "reachable": true,
       "faults_on": [], "error": ""},
      {"pose": "a", "filled": true, "frequency_factor": 0.5, "stroke_frequency_hz": 0.4,
       "rate_m3_h": 80, "tip_rms_off_m": 0.2, "tip_rms_on_m": 0.4, "ratio": 0.5,
       "valve_saturated_fraction": 0, "end_zone_reached": true, "reachable": true,
       "faults_on": ["force_noisy", "loop_oscillation"], "error": ""},
      {"pose": "a", "filled": true, "frequency_factor": 3.0, "stroke_frequency_hz": 2.4,
       "rate_m3_h": 480, "tip_rms_off_m": null, "tip_rms_on_m": null, "ratio": null,
       "valve_saturated_fraction": null, "end_zone_reached": false, "reachable": false,
       "faults_on": [], "error": "beyond the pump"}],
    "worst_ratio": 0.5, "resonant_ratio": 9.0, "never_worse": false, "worst_point": 1,
    "resonant_point": 0, "corner": "nominal", "reference_pose": "b"})";
  EnvelopeData e;
  std::string error;
  ASSERT_TRUE(ParseEnvelopeJson(text, &e, &error)) << error;
  EXPECT_EQ(e.poses, (std::vector<std::string>{"b", "a"}));  // the rows in the file's order
  EXPECT_EQ(e.frequency_factors, (std::vector<double>{0.5, 1.0, 3.0}));
  EXPECT_EQ(e.fills, (std::vector<bool>{true}));
  EXPECT_EQ(e.worst_point, 1);
  EXPECT_FALSE(e.never_worse);
  const EnvelopeCell* c = e.Find("a", true, 0.5);
  ASSERT_NE(c, nullptr);
  EXPECT_TRUE(c->run);
  EXPECT_EQ(c->first_fault_on, "force_noisy");
  EXPECT_TRUE(c->end_zone_reached);
  const EnvelopeCell* beyond = e.Find("a", true, 3.0);
  ASSERT_NE(beyond, nullptr);
  EXPECT_FALSE(beyond->run);
  EXPECT_FALSE(beyond->reachable);
  EXPECT_EQ(e.Find("a", false, 0.5), nullptr);
  EXPECT_FALSE(ParseEnvelopeJson("{}", &e, &error));
  EXPECT_NE(error.find("points"), std::string::npos) << error;
  EXPECT_FALSE(ParseEnvelopeJson("[1]", &e, &error));
  EXPECT_FALSE(ParseEnvelopeJson(R"({"points": [{"pose": 1}], "worst_ratio": 1,
      "resonant_ratio": 1, "never_worse": true})",
                                 &e, &error));
}

// The simulator's envelope on a small grid, through `boomdamp-hmi report --envelope`: the page
// names what it shows, and each run cell is drawn in the simulator's colour for its ratio.
TEST(EnvelopeReport, RendersTheSimulatorsEnvelope) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("boomdamp-hmi-envelope-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string grid = (dir / "grid.toml").string();
  {
    std::ofstream g(grid);
    g << "frequency_factors = [0.5, 1.0, 3.0]\nline = [\"full\"]\npumping_s = 8\n"
         "transient_s = 3\nreference_pose = \"horizontal\"\n[pump]\nstart_s = 1\n"
         "[[pose]]\nname = \"horizontal\"\n[[pose]]\nname = \"raised\"\nA_deg = 40\n";
  }
  const std::string json = (dir / "envelope.json").string();
  const std::string sim = std::string("'") + BOOMDAMP_SIM_BIN + "' envelope --plant '" +
                          BOOMDAMP_ASSETS + "/plants/default.toml' --grid '" + grid +
                          "' --jobs 2 --json > '" + json + "'";
  ASSERT_EQ(std::system(sim.c_str()), 0) << sim;
  EnvelopeData e;
  std::string error;
  ASSERT_TRUE(ReadEnvelopeFile(json, &e, &error)) << error;
  ASSERT_EQ(e.cells.size(), 6U);

  const std::string png = (dir / "envelope.png").string();
  const std::string targets = (dir / "targets.json").string();
  const std::string cmd = std::string("'") + BOOMDAMP_HMI_BIN + "' --targets '" + targets +
                          "' report --envelope '" + json + "' --out '" + png + "'";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  Image img;
  ASSERT_TRUE(ReadPng(png, &img, &error)) << error;
  std::ifstream tf(targets);
  const nlohmann::json t = nlohmann::json::parse(tf);
  std::vector<std::string> texts;
  for (const auto& d : t["drawn_texts"]) texts.push_back(d["text"].get<std::string>());
  const auto has = [&](const std::string& s) {
    return std::any_of(texts.begin(), texts.end(),
                       [&](const std::string& x) { return x.find(s) != std::string::npos; });
  };
  EXPECT_TRUE(has("Pumping envelope"));
  EXPECT_TRUE(has("raised"));
  EXPECT_TRUE(has("line full of concrete"));
  EXPECT_TRUE(has("At resonance"));
  EXPECT_TRUE(has("Worst point"));
  // The resonant cell: its ratio's text sits on its ratio's colour.
  const EnvelopeCell* res = e.Find("horizontal", true, 1.0);
  ASSERT_NE(res, nullptr);
  ASSERT_TRUE(res->run);
  char label[32];
  std::snprintf(label, sizeof label, res->ratio >= 10 ? "%.0f\xC3\x97" : "%.1f\xC3\x97",
                res->ratio);
  const unsigned want = ratio_colour_rgb(res->ratio);
  int checked = 0;
  for (const auto& d : t["drawn_texts"]) {
    if (d["text"].get<std::string>() != label) continue;
    const int x = static_cast<int>(d["rect"][0].get<double>()) - 4;
    const int y = static_cast<int>(d["rect"][1].get<double>()) + 2;
    const std::uint8_t* p = img.Pixel(x, y);
    const unsigned got = (unsigned{p[0]} << 16) | (unsigned{p[1]} << 8) | p[2];
    if (got == want) ++checked;
  }
  EXPECT_GE(checked, 1) << "no '" << label << "' on colour " << std::hex << want;
  const std::string bad = std::string("'") + BOOMDAMP_HMI_BIN + "' report --envelope '" + grid +
                          "' --out '" + png + "' 2>/dev/null";
  EXPECT_NE(std::system(bad.c_str()), 0) << "a file that is not the envelope's JSON is an error";
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace boomdamp::hmi

namespace boomdamp::hmi {
namespace {

// ---- The technician's schedule page (issue 18 §2) ------------------------------------------

// The scene's schedule and its shares are what the daemon would send at that pose: the shipped
// config's points through the welcome's JSON, and the shares and values through telemetry's,
// both parsed as the HMI parses them. A changed config or weighting breaks the scene here.
TEST(ScheduleScene, IsWhatTheDaemonSendsForTheShippedConfig) {
  using nlohmann::json;
  const daemon::DaemonConfig cfg =
      daemon::load_daemon_config(std::string(BOOMDAMP_ASSETS) + "/config/boomdampd.toml");
  AppModel m;
  SceneSpec spec;
  ASSERT_TRUE(BuildScene("technician_schedule", &m, &spec));
  const json welcome = {
      {"schedule", server::schedule_table_json(cfg.controller.schedule, cfg.schedule_names)}};
  const std::vector<SchedulePointInfo> daemon_pts = ParseSchedule(welcome);
  ASSERT_EQ(daemon_pts.size(), m.schedule().size());
  for (std::size_t i = 0; i < daemon_pts.size(); ++i) {
    SCOPED_TRACE(daemon_pts[i].name);
    EXPECT_EQ(m.schedule()[i].name, daemon_pts[i].name);
    EXPECT_EQ(m.schedule()[i].line, daemon_pts[i].line);
    EXPECT_EQ(m.schedule()[i].inclination_deg, daemon_pts[i].inclination_deg);
    EXPECT_DOUBLE_EQ(m.schedule()[i].c_N_per_m, daemon_pts[i].c_N_per_m);
    EXPECT_DOUBLE_EQ(m.schedule()[i].d_Ns_per_m, daemon_pts[i].d_Ns_per_m);
  }
  const MachineInfo& scene = m.machine();
  loop::TelemetrySample s;
  s.machine.pose = {.inclination_a_deg = scene.inclination_deg[0],
                    .inclination_b_deg = scene.inclination_deg[1],
                    .inclination_c_deg = scene.inclination_deg[2],
                    .inclination_d_deg = scene.inclination_deg[3]};
  s.machine.pose_heard = s.machine.pose_fresh = true;
  s.machine.pump.line_filled = scene.line_filled ? 1 : 0;
  s.machine.pump_heard = s.machine.pump_fresh = true;
  const Telemetry t = ParseTelemetry(server::machine_json(s, cfg.controller));
  ASSERT_TRUE(t.machine);
  ASSERT_EQ(t.machine->schedule_weights.size(), scene.schedule_weights.size());
  for (std::size_t i = 0; i < scene.schedule_weights.size(); ++i) {
    EXPECT_NEAR(scene.schedule_weights[i], t.machine->schedule_weights[i], 1e-4) << i;
  }
  ASSERT_TRUE(t.machine->schedule_c_N_per_m && scene.schedule_c_N_per_m);
  EXPECT_NEAR(*scene.schedule_c_N_per_m, *t.machine->schedule_c_N_per_m, 1e3);  // 1 kN/m shown
  EXPECT_NEAR(*scene.schedule_d_Ns_per_m, *t.machine->schedule_d_Ns_per_m, 1e3);
  EXPECT_EQ(scene.schedule_enabled, cfg.controller.schedule_enabled >= 0.5);  // shipped off
}

}  // namespace
}  // namespace boomdamp::hmi
