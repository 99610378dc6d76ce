#include "app/envelope_data.hpp"

#include <algorithm>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace boomdamp::hmi {

namespace {

double Num(const nlohmann::json& j, const char* key) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return std::numeric_limits<double>::quiet_NaN();
  return it->get<double>();
}

}  // namespace

const EnvelopeCell* EnvelopeData::Find(const std::string& pose, bool filled, double factor) const {
  for (const EnvelopeCell& c : cells) {
    if (c.pose == pose && c.filled == filled && c.frequency_factor == factor) return &c;
  }
  return nullptr;
}

bool ParseEnvelopeJson(const std::string& text, EnvelopeData* out, std::string* error) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) {
    *error = "not JSON (boomdamp-sim envelope --json writes it)";
    return false;
  }
  for (const char* key : {"points", "worst_ratio", "resonant_ratio", "never_worse"}) {
    if (!j.contains(key)) {
      *error = std::string("no '") + key + "' (boomdamp-sim envelope --json writes it)";
      return false;
    }
  }
  const nlohmann::json& pts = j["points"];
  if (!pts.is_array() || pts.empty()) {
    *error = "'points' must be a non-empty array";
    return false;
  }
  EnvelopeData d;
  d.grid = j.value("grid", "");
  d.corner = j.value("corner", "");
  d.reference_pose = j.value("reference_pose", "");
  d.worst_ratio = Num(j, "worst_ratio");
  d.resonant_ratio = Num(j, "resonant_ratio");
  d.worst_point = j.value("worst_point", nlohmann::json(-1)).is_number_integer()
                      ? j.value("worst_point", -1)
                      : -1;
  d.resonant_point = j.value("resonant_point", nlohmann::json(-1)).is_number_integer()
                         ? j.value("resonant_point", -1)
                         : -1;
  d.never_worse = j["never_worse"].is_boolean() && j["never_worse"].get<bool>();
  d.max_valve_saturated_fraction = j.value("max_valve_saturated_fraction", 0.0);
  d.end_zone_reached = j.value("end_zone_reached", false);
  bool any_empty = false, any_full = false;
  for (const nlohmann::json& p : pts) {
    if (!p.is_object() || !p.contains("pose") || !p["pose"].is_string() || !p.contains("filled") ||
        !p["filled"].is_boolean() || !p.contains("frequency_factor") ||
        !p["frequency_factor"].is_number()) {
      *error = "a point without pose, filled and frequency_factor";
      return false;
    }
    EnvelopeCell c;
    c.pose = p["pose"].get<std::string>();
    c.filled = p["filled"].get<bool>();
    c.frequency_factor = p["frequency_factor"].get<double>();
    c.stroke_frequency_hz = Num(p, "stroke_frequency_hz");
    c.rate_m3_h = Num(p, "rate_m3_h");
    c.reachable = p.value("reachable", true);
    c.tip_rms_off_m = Num(p, "tip_rms_off_m");
    c.tip_rms_on_m = Num(p, "tip_rms_on_m");
    c.ratio = Num(p, "ratio");
    c.run = c.reachable && std::isfinite(c.ratio) && p.value("error", std::string()).empty();
    if (p.contains("valve_saturated_fraction") && p["valve_saturated_fraction"].is_number()) {
      c.valve_saturated_fraction = p["valve_saturated_fraction"].get<double>();
    }
    c.end_zone_reached = p.value("end_zone_reached", false);
    if (p.contains("faults_on") && p["faults_on"].is_array() && !p["faults_on"].empty() &&
        p["faults_on"][0].is_string()) {
      c.first_fault_on = p["faults_on"][0].get<std::string>();
    }
    if (std::find(d.poses.begin(), d.poses.end(), c.pose) == d.poses.end()) {
      d.poses.push_back(c.pose);
    }
    if (std::find(d.frequency_factors.begin(), d.frequency_factors.end(), c.frequency_factor) ==
        d.frequency_factors.end()) {
      d.frequency_factors.push_back(c.frequency_factor);
    }
    (c.filled ? any_full : any_empty) = true;
    d.cells.push_back(std::move(c));
  }
  std::sort(d.frequency_factors.begin(), d.frequency_factors.end());
  if (any_empty) d.fills.push_back(false);
  if (any_full) d.fills.push_back(true);
  *out = std::move(d);
  return true;
}

bool ReadEnvelopeFile(const std::string& path, EnvelopeData* out, std::string* error) {
  std::ifstream f(path);
  if (!f) {
    *error = "cannot read " + path;
    return false;
  }
  std::stringstream ss;
  ss << f.rdbuf();
  if (!ParseEnvelopeJson(ss.str(), out, error)) {
    *error = path + ": " + *error;
    return false;
  }
  out->source = path;
  return true;
}

}  // namespace boomdamp::hmi
