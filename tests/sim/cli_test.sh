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

out=$("$sim" run --plant "$assets/plants/default.toml" --scenario "$assets/scenarios/tip-shake.toml" --damping off --json --csv /tmp/boomdamp-cli-$$.csv) || fail "run failed"
echo "$out" | $py -c 'import json,sys; j=json.load(sys.stdin); assert {"static_force_N","force_amplitude_N","settle_time_s","damping_ratio","realtime_factor"} <= j.keys()' \
  || fail "run JSON keys"
[ "$(head -1 /tmp/boomdamp-cli-$$.csv | cut -d, -f1-3)" = "t_s,tip_force_N,rod_force_N" ] || fail "csv header"
[ "$(wc -l < /tmp/boomdamp-cli-$$.csv)" -gt 1000 ] || fail "csv rows"
rm -f /tmp/boomdamp-cli-$$.csv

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
