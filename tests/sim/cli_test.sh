#!/usr/bin/env bash
# boomdamp-sim's command-line contract: JSON keys, --help, bad arguments exit 2 with one line.
set -u
sim=$1 assets=$2
fail() { echo "FAIL: $*"; exit 1; }
py=/usr/bin/python3

out=$("$sim" modes --plant "$assets/plants/default.toml" --json) || fail "modes failed"
echo "$out" | $py -c 'import json,sys; j=json.load(sys.stdin); assert {"frequencies_hz","damping_ratios","static_cylinder_force_N"} <= j.keys(); assert 0.5 < j["frequencies_hz"][0] < 1.2' \
  || fail "modes JSON keys"
out=$("$sim" modes --plant "$assets/plants/default.toml" --c 1.4e6 --d 9e5 --json) || fail "modes c/d"
echo "$out" | $py -c 'import json,sys; j=json.load(sys.stdin); assert j["damping_ratios"][0] > 0.2, j' \
  || fail "modes with c, d should damp the first mode"

# The text form of tune (nested blocks, arrays inside them) prints every key, exit 0.
out=$("$sim" tune --plant "$assets/plants/default.toml" --config "$assets/config/boomdampd.toml" 2>&1) \
  || fail "tune (text) failed: $out"
for k in c_N_per_m realised.c_N_per_m position_hold.hold_rates_1_s position_hold.passive_above_hz; do
  echo "$out" | grep -q "^$k " || fail "tune text lacks $k"
done

out=$("$sim" run --plant "$assets/plants/default.toml" --scenario "$assets/scenarios/tip-shake.toml" --damping off --json --csv /tmp/boomdamp-cli-$$.csv) || fail "run failed"
echo "$out" | $py -c 'import json,sys; j=json.load(sys.stdin); assert {"static_force_N","force_amplitude_N","settle_time_s","damping_ratio","realtime_factor"} <= j.keys()' \
  || fail "run JSON keys"
[ "$(head -1 /tmp/boomdamp-cli-$$.csv | cut -d, -f1-3)" = "t_s,tip_force_N,rod_force_N" ] || fail "csv header"
[ "$(wc -l < /tmp/boomdamp-cli-$$.csv)" -gt 1000 ] || fail "csv rows"
rm -f /tmp/boomdamp-cli-$$.csv

# Issue 14's keys (their names are a contract), with damping on: settle_time_s on one 5 % band for
# off and on, never shorter than the old view on the band widened to the 3 sigma noise floor.
out=$("$sim" run --plant "$assets/plants/default.toml" --scenario "$assets/scenarios/tip-shake.toml" --damping on --json) || fail "run --damping on failed"
echo "$out" | $py -c '
import json, sys
j = json.load(sys.stdin)
new = {"settle_time_s", "noise_floor_N", "settle_time_noise_floor_s", "tip_rms_m", "tip_peak_m",
       "tip_static_drift_m", "limit_cycle_tip_m", "force_rms_N", "valve_saturated_fraction",
       "valve_in_dead_band_fraction", "faults"}
assert new <= j.keys(), new - j.keys()
assert j["faults"] == [], j["faults"]
assert j["noise_floor_N"] == 900, j["noise_floor_N"]  # 3 x the plant file force_noise_N (300 N)
# The figure itself is held by tests/control/closed_loop_test.cpp; here only the contract.
# issue 14: truer plant (friction/counterbalance/bench valve): the run may end in a small limit
# cycle (tip +-3-5 mm) instead of settled; the robustness issue earns the settling back.
assert j["settled"] or j["limit_cycle_tip_m"] < 0.006, j
assert j["settle_time_s"] >= j["settle_time_noise_floor_s"] > 0, j
assert 0 <= j["valve_in_dead_band_fraction"] <= 1 and 0 <= j["valve_saturated_fraction"] <= 1, j
' || fail "run --damping on: issue 14 keys"

# Several excitations; a bad value names the key and which excitation, in one line, exit 2.
scen=/tmp/boomdamp-cli-$$.toml
printf 'duration_s = 5\n[[excitation]]\nkind = "tip_load_step"\namplitude_N = 1000\nstart_s = 1\n[[excitation]]\nkind = "tip_impulse"\namplitude_N = 3000\nstart_s = 2\nend_s = 9\n' > "$scen"
err=$("$sim" run --plant "$assets/plants/default.toml" --scenario "$scen" 2>&1 >/dev/null); rc=$?
[ $rc -eq 2 ] || fail "bad scenario exited $rc, not 2"
[ "$(echo "$err" | wc -l)" -eq 1 ] || fail "bad scenario printed more than one line: $err"
echo "$err" | grep -q "excitation\[1\].end_s" || fail "bad scenario key not named: $err"
sed -i 's/end_s = 9/end_s = 2.3/' "$scen"
"$sim" run --plant "$assets/plants/default.toml" --scenario "$scen" --json >/dev/null || fail "two excitations"
rm -f "$scen"

# Issue 17: `commission --json` carries the issue's keys (a contract for scripts), each a number
# or a list of numbers, the procedure done on the default plant.
"$sim" commission --plant "$assets/plants/default.toml" --json | python3 -c '
import json, sys
j = json.load(sys.stdin)
keys = ["valve_dead_band", "valve_offset", "valve_gain_positive", "valve_gain_negative",
        "valve_hysteresis", "identified_frequencies_hz", "identified_damping_ratios", "fit_quality",
        "suggested_c_N_per_m", "suggested_d_Ns_per_m", "predicted_settle_s", "tip_excursion_max_m",
        "piston_travel_max_m", "duration_s"]
for k in keys:
    assert k in j, k
    v = j[k]
    assert all(isinstance(x, (int, float)) for x in (v if isinstance(v, list) else [v])), (k, v)
assert j["valve"]["ok"] and j["boom"]["ok"] and j["suggestion"]["ok"], j
assert len(j["identified_frequencies_hz"]) >= 2, j["identified_frequencies_hz"]
assert 0 < j["duration_s"] <= 180 and 0 < j["piston_travel_max_m"] <= 0.02, j
' || fail "commission --json: the issue 17 keys"

"$sim" --help >/dev/null || fail "--help"
"$sim" run --help >/dev/null || fail "run --help"
for bad in "" "modes" "modes --plant" "run --plant x.toml" "frobnicate" "modes --plant $assets/plants/default.toml --c 1"; do
  err=$("$sim" $bad 2>&1 >/dev/null); rc=$?
  [ $rc -eq 2 ] || fail "'$bad' exited $rc, not 2"
  [ "$(echo "$err" | wc -l)" -eq 1 ] || fail "'$bad' printed more than one line: $err"
done
err=$("$sim" modes --plant /nonexistent.toml 2>&1); [ $? -eq 2 ] || fail "missing plant file"
echo "$err" | grep -q nonexistent || fail "missing plant file not named"
echo "sim_cli: all passed"
