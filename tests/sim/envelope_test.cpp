// The pumping envelope (sim/src/envelope.cpp): the grid file, the points it makes, the figures
// over them, the heatmap's colours and picture, and one real point in lockstep.
#include "boomdamp/sim/envelope.hpp"

#include <gtest/gtest.h>
#include <stb/stb_image.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include "boomdamp/sim/linear.hpp"
#include "boomdamp/toml_reader.hpp"

namespace boomdamp::sim {
namespace {

const std::string kAssets = BOOMDAMP_ASSETS;

constexpr const char* kSmallGrid = R"(
frequency_factors = [0.5, 1.0, 3.0]
line = ["full"]
pumping_s = 10
transient_s = 3
reference_pose = "stretched"
[pump]
start_s = 1
stroke_volume_m3 = 0.0548
[[pose]]
name = "stretched"
[[pose]]
name = "up"
A_deg = 40
)";

TEST(EnvelopeGrid, TheShippedGridHasTheIssuesPosesAndSweep) {
  const EnvelopeGrid g = load_envelope_grid(kAssets + "/envelope/default.toml");
  ASSERT_GE(g.poses.size(), 6U);  // folded, horizontal, 30, 45, 60 degrees, tower
  EXPECT_EQ(g.reference_pose, "horizontal");
  ASSERT_FALSE(g.frequency_factors.empty());
  EXPECT_DOUBLE_EQ(g.frequency_factors.front(), 0.5);
  EXPECT_DOUBLE_EQ(g.frequency_factors.back(), 2.0);
  ASSERT_EQ(g.filled.size(), 2U);
  EXPECT_FALSE(g.filled[0]);
  EXPECT_TRUE(g.filled[1]);
  // Every pose is one the default plant can take (C within its stroke).
  const PlantConfig plant = load_plant(kAssets + "/plants/default.toml");
  EXPECT_NO_THROW(envelope_points(plant, g));
}

TEST(EnvelopeGrid, ABadFileIsRefusedNamingTheKey) {
  const auto refused = [](const std::string& text, const std::string& key) {
    try {
      parse_envelope_grid(text, "g.toml");
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
      return;
    }
    ADD_FAILURE() << "accepted: " << text;
  };
  const std::string pump = "[pump]\n[[pose]]\nname = \"a\"\n";
  refused("frequency_factors = []\n" + pump, "frequency_factors");
  refused("frequency_factors = [0.01]\n" + pump, "frequency_factors");
  refused("frequency_factors = [1]\nline = [\"half\"]\n" + pump, "line");
  refused("frequency_factors = [1]\nreference_pose = \"b\"\n" + pump, "reference_pose");
  refused("frequency_factors = [1]\npumping_s = 5\ntransient_s = 6\n" + pump, "transient_s");
  refused("frequency_factors = [1]\n" + pump + "A = 3\n", "A");
  refused("frequency_factors = [1]\n" + pump + "[[pose]]\nname = \"a\"\n", "twice");
  refused("frequency_factors = [1]\n" + pump + "typo = 1\n", "typo");
  refused("frequency_factors = [1]\n[pump]\nstroke_volume = 1\n[[pose]]\nname = \"a\"\n",
          "stroke_volume");
}

TEST(Envelope, PointsFollowEachPosesOwnFirstModeAndThePumpsLimit) {
  const PlantConfig plant = load_plant(kAssets + "/plants/default.toml");
  const EnvelopeGrid g = parse_envelope_grid(kSmallGrid, "g.toml");
  const std::vector<EnvelopePoint> pts = envelope_points(plant, g);
  ASSERT_EQ(pts.size(), 6U);  // 2 poses x 1 fill x 3 factors, poses outermost
  PlantConfig up = plant;
  apply_pose(up, {{"A", 40}}, "test");
  const double f_stretched = analyse_blocked(plant).frequencies_hz.at(0);
  const double f_up = analyse_blocked(up).frequencies_hz.at(0);
  EXPECT_EQ(pts[0].pose, "stretched");
  EXPECT_EQ(pts[3].pose, "up");
  EXPECT_NEAR(pts[1].first_mode_hz, f_stretched, 1e-9);
  EXPECT_NEAR(pts[4].first_mode_hz, f_up, 1e-9);
  EXPECT_NEAR(pts[0].stroke_frequency_hz, 0.5 * f_stretched, 1e-9);
  // The delivery: a stroke's volume per stroke.
  EXPECT_NEAR(pts[1].rate_m3_h, 0.0548 * f_stretched * 3600, 1e-6);
  // 3 x 0.81 Hz is a 0.41 s stroke, shorter than 0.2 s switch + 2 x 0.15 s ramps.
  EXPECT_TRUE(pts[1].reachable);
  EXPECT_FALSE(pts[2].reachable);
  EXPECT_NE(pts[2].error.find("beyond the pump"), std::string::npos);

  const Scenario sc = envelope_scenario(g, pts[4]);
  ASSERT_EQ(sc.excitations.size(), 1U);
  EXPECT_EQ(sc.excitations[0].kind, ExcitationKind::kPumping);
  EXPECT_DOUBLE_EQ(sc.excitations[0].stroke_frequency_hz, pts[4].stroke_frequency_hz);
  EXPECT_DOUBLE_EQ(sc.excitations[0].start_s, 1);
  EXPECT_DOUBLE_EQ(sc.excitations[0].end_s, 11);
  EXPECT_DOUBLE_EQ(sc.evaluation_start_s, 4);
  EXPECT_DOUBLE_EQ(sc.evaluation_end_s, 11);
  ASSERT_EQ(sc.pose.size(), 1U);
  EXPECT_EQ(sc.pose[0].link, "A");
}

TEST(Envelope, TheFiguresComeFromTheRunPointsOnly) {
  const PlantConfig plant = load_plant(kAssets + "/plants/default.toml");  // line full
  const EnvelopeGrid g = parse_envelope_grid(kSmallGrid, "g.toml");
  EnvelopeResult r;
  r.points = envelope_points(plant, g);
  const auto set = [&](std::size_t i, double off, double on) {
    r.points[i].tip_rms_off_m = off;
    r.points[i].tip_rms_on_m = on;
    r.points[i].ratio = off / on;
  };
  set(0, 0.2, 0.02);   // 10x
  set(1, 0.9, 0.1);    // 9x: the reference pose's resonance
  set(3, 0.05, 0.06);  // on worse than off
  set(4, 0.5, 0.25);
  r.points[4].error = "off: threw";  // a run that failed counts in nothing
  r.points[3].valve_saturated_fraction = 0.02;
  summarise_envelope(plant, g, r);
  EXPECT_EQ(r.runs, 3);
  EXPECT_EQ(r.worst_point, 3);
  EXPECT_NEAR(r.worst_ratio, 0.05 / 0.06, 1e-12);
  EXPECT_EQ(r.resonant_point, 1);
  EXPECT_NEAR(r.resonant_ratio, 9, 1e-12);
  EXPECT_FALSE(r.never_worse);
  EXPECT_DOUBLE_EQ(r.max_valve_saturated_fraction, 0.02);
  set(3, 0.06, 0.05);
  summarise_envelope(plant, g, r);
  EXPECT_TRUE(r.never_worse);
  EXPECT_EQ(r.worst_point, 3);
}

TEST(EnvelopeHeatmap, ColoursGoFromRedThroughOrangeToGreen) {
  const auto rgb = [](unsigned c) {
    return std::array<int, 3>{static_cast<int>(c >> 16), static_cast<int>((c >> 8) & 0xFF),
                              static_cast<int>(c & 0xFF)};
  };
  const auto red = rgb(envelope_ratio_colour(0.5)), one = rgb(envelope_ratio_colour(1));
  const auto three = rgb(envelope_ratio_colour(3)), ten = rgb(envelope_ratio_colour(10));
  const auto many = rgb(envelope_ratio_colour(100));
  EXPECT_EQ(red, one);                // no help and worse: the same red
  EXPECT_EQ(ten, many);               // the goal and beyond: the same green
  EXPECT_GT(one[0], 2 * one[1]);      // red
  EXPECT_GT(three[0], three[2] * 3);  // orange: red and green, little blue
  EXPECT_GT(three[1], one[1] + 60);
  EXPECT_GT(ten[1], 2 * ten[0]);  // green
  EXPECT_NE(envelope_ratio_colour(2), envelope_ratio_colour(2.5));
}

TEST(EnvelopeHeatmap, ThePictureHasACellPerPointInItsColour) {
  const PlantConfig plant = load_plant(kAssets + "/plants/default.toml");
  const EnvelopeGrid g = parse_envelope_grid(kSmallGrid, "g.toml");
  EnvelopeResult r;
  r.points = envelope_points(plant, g);
  for (EnvelopePoint& p : r.points) {
    p.tip_rms_off_m = 1;
    p.tip_rms_on_m = 1;
    p.ratio = 1;
  }
  r.points[0].ratio = 20;  // stretched, 0.5: green
  summarise_envelope(plant, g, r);
  const std::string png =
      (std::filesystem::temp_directory_path() / "boomdamp_envelope_test.png").string();
  write_envelope_png(r, g, "test", "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", png);
  int w = 0, h = 0, n = 0;
  unsigned char* px = stbi_load(png.c_str(), &w, &h, &n, 3);
  ASSERT_NE(px, nullptr);
  // One panel of 3 columns: 20 + 130 + 3 x 84 + 20 wide; the cells start at y = 96, 46 high.
  EXPECT_EQ(w, 20 + 130 + 3 * 84 + 20);
  const auto at = [&](int x, int y) {
    const unsigned char* p = px + (static_cast<std::size_t>(y) * w + x) * 3;
    return (unsigned{p[0]} << 16) | (unsigned{p[1]} << 8) | p[2];
  };
  // Near a cell's corner, away from its text: the cell's colour.
  EXPECT_EQ(at(150 + 4, 96 + 4), envelope_ratio_colour(20));
  EXPECT_EQ(at(150 + 84 + 4, 96 + 4), envelope_ratio_colour(1));
  EXPECT_EQ(at(150 + 2 * 84 + 4, 96 + 4), 0xB4B4B4U);  // 3 f1: the pump cannot
  stbi_image_free(px);
  std::remove(png.c_str());
  EXPECT_THROW(write_envelope_png(r, g, "test", "/nonexistent.ttf", png), std::runtime_error);
}

// One point for real: at the stretched pose's resonance the daemon's loop takes the tip's RMS
// down several times (README: 9.4x over 20 s of steady pumping); off the resonance at 0.5 f1 the
// second harmonic of the strokes still rings the first mode, and damping helps there too.
TEST(Envelope, AtTheReferenceResonanceDampingHelpsSeveralTimes) {
  const PlantConfig plant = load_plant(kAssets + "/plants/default.toml");
  EnvelopeGrid g = parse_envelope_grid(kSmallGrid, "g.toml");
  g.poses.resize(1);
  g.frequency_factors = {1.0};
  EnvelopeOptions opt;
  opt.run.config_path = kAssets + "/config/boomdampd.toml";
  opt.jobs = 2;
  const EnvelopeResult r = run_envelope(plant, g, opt);
  ASSERT_EQ(r.points.size(), 1U);
  const EnvelopePoint& p = r.points[0];
  ASSERT_TRUE(p.error.empty()) << p.error;
  EXPECT_TRUE(p.faults_on.empty());
  EXPECT_GT(p.tip_rms_off_m, 0.2);
  EXPECT_GT(p.ratio, 4) << "off " << p.tip_rms_off_m << " on " << p.tip_rms_on_m;
  EXPECT_FALSE(p.end_zone_reached);
  EXPECT_EQ(r.resonant_point, 0);
  EXPECT_DOUBLE_EQ(r.resonant_ratio, p.ratio);
}

}  // namespace
}  // namespace boomdamp::sim
