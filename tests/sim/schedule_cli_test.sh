#!/usr/bin/env bash
# `boomdamp-sim tune --schedule` end to end on a small grid (2 poses x line empty and full): four
# points inside the config's [limits], d not below the fixed d, their inclinations the poses';
# the TOML it prints, put in place of the repository's own [schedule], loads (the lockstep reads
# the daemon's config with the daemon's reader) and a run with it differs from one with the fixed
# c, d (BOOM_POSE reaches the daemon's loop in the lockstep). Without --grid: refused, saying so.
# Then the same for `commission --schedule`, the table a technician commissions pose by pose.
set -u
sim=$1 assets=$2
fail() { echo "FAIL: $*"; exit 1; }
py=/usr/bin/python3
dir=$(mktemp -d /tmp/boomdamp-schedule-XXXXXX)
trap 'rm -rf "$dir"' EXIT
cat > "$dir/g.toml" <<'T'
frequency_factors = [1.0]
line = ["empty", "full"]
reference_pose = "horizontal"
[pump]
stroke_volume_m3 = 0.0548
[[pose]]
name = "horizontal"
[[pose]]
name = "tower"
A_deg = 75
B_deg = 10
C_deg = 20
D_deg = 0
T
cfg=$assets/config/boomdampd.toml
json=$("$sim" tune --schedule --plant "$assets/plants/default.toml" --grid "$dir/g.toml" \
       --config "$cfg" --jobs 2 --json) || fail "tune --schedule --json failed"
echo "$json" | $py -c '
import json, sys
j = json.load(sys.stdin)
pts = j["points"]
assert [(p["pose"], p["filled"]) for p in pts] == [("horizontal", False), ("horizontal", True),
                                                  ("tower", False), ("tower", True)], pts
for p in pts:
    assert 3e5 <= p["c_N_per_m"] <= 6e6, p
    assert 1.2e6 * (1 - 1e-9) <= p["d_Ns_per_m"] <= 4e6, p
    assert p["settle_estimate_s"] > 0 and p["first_mode_hz"] > 0.5, p
assert pts[0]["inclination_deg"] == [0, 0, 0, 0], pts[0]
assert [round(a) for a in pts[2]["inclination_deg"]] == [75, 85, 105, 105], pts[2]
assert "[[schedule.point]]" in j["toml"] and "enabled = 1" in j["toml"]
' || fail "the schedule's points"
# The printed table is the config's [schedule]: the repository's own one replaced by it.
sed '/^# ---- Pose-scheduled c and d/,$d' "$cfg" > "$dir/c.toml"
"$sim" tune --schedule --plant "$assets/plants/default.toml" --grid "$dir/g.toml" \
  --config "$cfg" --jobs 2 >> "$dir/c.toml" || fail "tune --schedule (TOML) failed"
grep -q '^enabled = 1' "$dir/c.toml" || fail "no enabled schedule in the config"
out=$("$sim" run --plant "$assets/plants/default.toml" --scenario "$assets/scenarios/pose-tower.toml" \
      --damping on --config "$dir/c.toml" --json) || fail "run with the schedule failed"
fixed=$("$sim" run --plant "$assets/plants/default.toml" --scenario "$assets/scenarios/pose-tower.toml" \
        --damping on --json) || fail "run without it failed"
$py -c '
import json, sys
a, b = json.loads(sys.argv[1]), json.loads(sys.argv[2])
assert a["tip_rms_m"] != b["tip_rms_m"], "the schedule changed nothing in the lockstep"
' "$out" "$fixed" || fail "the schedule is not live in the lockstep"
msg=$("$sim" tune --schedule --plant "$assets/plants/default.toml" 2>&1) \
  && fail "tune --schedule without --grid succeeded"
case $msg in *"needs --grid"*) ;; *) fail "without --grid: '$msg'" ;; esac
echo "tune --schedule: ok"

# `boomdamp-sim commission --schedule`: the same table from the commissioning procedure at each
# pose and fill (no plant model in the numbers): the daemon's suggestions, inside [limits], d not
# below [commissioning] suggest_d_min, the poses' inclinations, modes identified; the TOML loads.
json=$("$sim" commission --schedule --plant "$assets/plants/default.toml" --grid "$dir/g.toml" \
       --config "$cfg" --jobs 2 --json) || fail "commission --schedule --json failed"
echo "$json" | $py -c '
import json, sys
j = json.load(sys.stdin)
pts = j["points"]
assert [(p["pose"], p["filled"]) for p in pts] == [("horizontal", False), ("horizontal", True),
                                                  ("tower", False), ("tower", True)], pts
done = [p for p in pts if p["outcome"] == "done"]
assert len(done) >= 3, pts
for p in done:
    assert 3e5 <= p["c_N_per_m"] <= 6e6, p
    assert 1.2e6 * (1 - 1e-9) <= p["d_Ns_per_m"] <= 4e6, p
    assert p["predicted_settle_s"] > 0 and len(p["identified_frequencies_hz"]) >= 2, p
assert pts[1]["outcome"] == "done", pts[1]  # the default plant as it stands: the README figures
assert abs(pts[1]["identified_frequencies_hz"][0] - 0.812) < 0.01, pts[1]
assert [round(a) for a in pts[2]["inclination_deg"]] == [75, 85, 105, 105], pts[2]
toml = j["toml"]
assert toml.count("[[schedule.point]]") == len(done), toml
assert toml.count("left out") == len(pts) - len(done), toml
assert "commissioned in lockstep" in toml, toml
' || fail "the commissioned schedule's points"
sed '/^# ---- Pose-scheduled c and d/,$d' "$cfg" > "$dir/k.toml"
"$sim" commission --schedule --plant "$assets/plants/default.toml" --grid "$dir/g.toml" \
  --config "$cfg" --jobs 2 >> "$dir/k.toml" || fail "commission --schedule (TOML) failed"
"$sim" run --plant "$assets/plants/default.toml" --scenario "$assets/scenarios/pose-tower.toml" \
  --damping on --config "$dir/k.toml" --json > /dev/null || fail "run with the commissioned schedule"
msg=$("$sim" commission --schedule --plant "$assets/plants/default.toml" 2>&1) \
  && fail "commission --schedule without --grid succeeded"
case $msg in *"needs --grid"*) ;; *) fail "commission without --grid: '$msg'" ;; esac
echo "commission --schedule: ok"
