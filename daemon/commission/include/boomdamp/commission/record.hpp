// A commissioning test as it is kept (issue 17): the figures the analysis found, what the
// report draws of them, and the raw record the test signal took, so that a technician's result
// can be looked at, re-analysed or argued about long after the truck has left the yard.
//
// The JSON objects are the ones `boomdampctl commission show` answers with (keys as the issue
// names them: valve_dead_band, identified_frequencies_hz, suggested_c_N_per_m, ...), so the
// store, the IPC reply and `boomdamp-sim commission --json` cannot disagree. The raw record is a
// BLOB of little-endian float64, kRecordColumns per sample in kRecordFormat's order: no schema
// of its own to migrate, readable by any tool (numpy.frombuffer(blob, '<f8').reshape(-1, 9)).
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <vector>

#include "boomdamp/commission/analysis.hpp"

namespace boomdamp::commission {

inline constexpr int kRecordColumns = 9;
inline constexpr const char* kRecordFormat =
    "f64le t_s command position_m force_N supply_pressure_Pa pressure_A_Pa pressure_B_Pa phase "
    "enable";

std::vector<std::uint8_t> pack_record(std::span<const RecordSample> record);
// Throws std::invalid_argument when the size is not a whole number of samples.
std::vector<RecordSample> unpack_record(std::span<const std::uint8_t> blob);

nlohmann::json valve_json(const ValveFit& v);
nlohmann::json boom_json(const BoomFit& b);
nlohmann::json suggestion_json(const Suggestion& g);

// What the report draws. Valve: every step's (command, opening, sweep, used in the fit), the
// four edge lines, the edges measured and the config's curve beside the proposed one. Boom: the
// ringdowns' force, measured and as the identified modes explain it (decimated), with its time.
nlohmann::json valve_drawing_json(const ValveFit& v, const control::ValveCurve& config_curve);
nlohmann::json boom_drawing_json(const BoomFit& b);

// One ended test as it is kept: kind (valve | boom), outcome (done | aborted), the reason (the
// abort's, or the analysis's refusal), the result JSON, serialised - {"kind", "outcome",
// "abort_reason", "duration_s", "piston_travel_max_m", "piston_speed_max_m_s", "plan": {the
// bounds}, "valve"|"boom"+"suggestion": the figures above, "drawing": {"valve"|"boom": ...}} - and
// the raw record packed. `valve` for a valve test, `boom` and `suggestion` for a boom test (null
// when aborted: no analysis ran).
struct KeptTest {
  std::string kind, outcome, reason;
  std::string result_json;  // the result, serialised (as the store keeps it)
  std::vector<std::uint8_t> record;
};
// `context`: keys the caller knows and the test signal does not (the daemon: the boom's pose and
// the line's fill when the test ended), merged into the result; nullptr = none.
KeptTest keep_test(const TestSignal& t, const ValveFit* valve, const BoomFit* boom,
                   const Suggestion* suggestion, const control::ValveCurve& config_curve,
                   const nlohmann::json* context = nullptr);

// The curve as {"command": [...], "opening": [...]}.
nlohmann::json curve_json(const control::ValveCurve& v);

}  // namespace boomdamp::commission
