// Plant and scenario files: unknown and missing keys are clear errors that name the key.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include "boomdamp/sim/plant_config.hpp"
#include "boomdamp/sim/scenario.hpp"
#include "boomdamp/toml_reader.hpp"

namespace boomdamp::sim {
namespace {

const std::string kAssets = BOOMDAMP_ASSETS;

std::string read(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

std::string write_temp(const std::string& text) {
  char name[] = "/tmp/boomdamp-plant-XXXXXX";
  const int fd = mkstemp(name);
  EXPECT_GE(fd, 0);
  close(fd);
  std::ofstream(name) << text;
  return name;
}

std::string error_of(const std::string& text) {
  const std::string path = write_temp(text);
  try {
    load_plant(path);
  } catch (const ConfigError& e) {
    std::remove(path.c_str());
    return e.what();
  }
  std::remove(path.c_str());
  return "";
}

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const size_t at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return s.replace(at, from.size(), to);
}

TEST(PlantConfig, DefaultLoads) {
  const PlantConfig p = load_plant(kAssets + "/plants/default.toml");
  EXPECT_EQ(p.links.size(), 4u);
  EXPECT_EQ(p.cylinder_link(), 2);
}

TEST(PlantConfig, UnknownKeyIsNamed) {
  const std::string base = read(kAssets + "/plants/default.toml");
  EXPECT_NE(error_of(replace(base, "stroke_m = 1.5", "stroke_m = 1.5\nstroke_mm = 1500"))
                .find("cylinder.stroke_mm': unknown key"),
            std::string::npos);
  EXPECT_NE(error_of(replace(base, "mass_kg = 250", "mass_kg = 250\ncolour = 1"))
                .find("'tip.colour'"),
            std::string::npos);
}

TEST(PlantConfig, MissingKeyIsNamed) {
  const std::string base = read(kAssets + "/plants/default.toml");
  EXPECT_NE(error_of(replace(base, "oil_bulk_modulus_Pa = 1.2e9", ""))
                .find("'cylinder.oil_bulk_modulus_Pa': missing required key"),
            std::string::npos);
  EXPECT_NE(error_of(replace(base, "gravity_m_s2 = 9.81", "")).find("'gravity_m_s2'"),
            std::string::npos);
  const std::string no_length = replace(base, "length_m = 8.5\nmass_per_length_kg_m = 130",
                                        "mass_per_length_kg_m = 130");
  EXPECT_NE(error_of(no_length).find("'links[2].length_m'"), std::string::npos);
}

TEST(PlantConfig, OutOfRangeAndWrongType) {
  const std::string base = read(kAssets + "/plants/default.toml");
  EXPECT_NE(error_of(replace(base, "stroke_m = 1.5", "stroke_m = -1")).find("must be in"),
            std::string::npos);
  EXPECT_NE(error_of(replace(base, "stroke_m = 1.5", "stroke_m = \"long\"")).find("number"),
            std::string::npos);
  EXPECT_NE(error_of(replace(base, "joint = \"C\"", "joint = \"Q\"")).find("cylinder.joint"),
            std::string::npos);
  EXPECT_NE(error_of("gravity_m_s2 = [").find(":1:"), std::string::npos);  // syntax, with line
}

TEST(Scenario, AllShippedScenariosLoad) {
  for (const char* name : {"tip-shake"}) {
    EXPECT_NO_THROW(load_scenario(kAssets + "/scenarios/" + name + ".toml")) << name;
  }
}

}  // namespace
}  // namespace boomdamp::sim
