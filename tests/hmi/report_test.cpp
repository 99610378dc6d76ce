// `boomdamp-hmi report` against a session store with the daemon's own schema (created by
// daemon/store's migrate_file, so a schema change that breaks the reader breaks this test), filled
// with a known session: the reader returns what was written, and the report page is rendered.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <sys/wait.h>

#include <boomdamp/store/store.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "app/scenes.hpp"
#include "app/session_store.hpp"
#include "backend/image_io.hpp"

namespace boomdamp::hmi {
namespace {

const char* StateText(DampingState s) {
  return s == DampingState::kDamping ? "damping" : "standby";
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
    exec("BEGIN");
    sqlite3_stmt* ins = nullptr;
    ASSERT_EQ(
        sqlite3_prepare_v2(db,
                           "INSERT INTO telemetry(session, seq, t_s, rod_force_N, "
                           "piston_position_m, piston_velocity_m_s, v_set_m_s, valve_command, "
                           "valve_enable, spring_base_m, state) VALUES (3, ?, ?, ?, ?, 0, ?, "
                           "?, 1, 0.745, ?)",
                           -1, &ins, nullptr),
        SQLITE_OK);
    for (std::size_t i = 0; i < fixture_.samples.size(); ++i) {
      const SessionSample& s = fixture_.samples[i];
      sqlite3_bind_int64(ins, 1, static_cast<sqlite3_int64>(i));
      sqlite3_bind_double(ins, 2, s.t_s);
      sqlite3_bind_double(ins, 3, s.force_N);
      sqlite3_bind_double(ins, 4, s.position_m);
      sqlite3_bind_double(ins, 5, s.v_set_m_s);
      sqlite3_bind_double(ins, 6, s.valve_command);
      sqlite3_bind_text(ins, 7, StateText(s.state), -1, SQLITE_STATIC);
      ASSERT_EQ(sqlite3_step(ins), SQLITE_DONE);
      sqlite3_reset(ins);
    }
    sqlite3_finalize(ins);
    exec("COMMIT");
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
  const EpisodeComparison c = CompareLongestEpisodes(fixture_.samples, eps);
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

}  // namespace
}  // namespace boomdamp::hmi
