#!/usr/bin/env bash
# `boomdamp-sim envelope` end to end on a small grid (2 poses x line full x 2 stroke factors, one
# beyond the pump): the issue's keys per point and at the top, the figures consistent with the
# rows, --png writes a PNG, the text form, a corner by name, and a bad grid refused with one line,
# exit 2.
set -u
sim=$1 assets=$2
fail() { echo "FAIL: $*"; exit 1; }
py=/usr/bin/python3
dir=$(mktemp -d /tmp/boomdamp-envelope-XXXXXX)
trap 'rm -rf "$dir"' EXIT
cat > "$dir/g.toml" <<'T'
frequency_factors = [1.0, 3.0]
line = ["full"]
pumping_s = 8
transient_s = 3
reference_pose = "horizontal"
[pump]
start_s = 1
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

out=$("$sim" envelope --plant "$assets/plants/default.toml" --grid "$dir/g.toml" \
      --config "$assets/config/boomdampd.toml" --jobs 2 --json --png "$dir/e.png") \
  || fail "envelope --json failed"
echo "$out" | $py -c '
import json, sys
j = json.load(sys.stdin)
top = {"points", "worst_ratio", "resonant_ratio", "never_worse", "wall_s"}
assert top <= j.keys(), top - j.keys()
row = {"pose", "filled", "stroke_frequency_hz", "rate_m3_h", "tip_rms_off_m", "tip_rms_on_m",
       "ratio", "valve_saturated_fraction", "end_zone_reached"}
pts = j["points"]
assert len(pts) == 4, len(pts)
for p in pts:
    assert row <= p.keys(), row - p.keys()
    assert p["filled"] is True
run = [p for p in pts if p["reachable"]]
assert len(run) == 2 and all(p["frequency_factor"] == 1.0 for p in run), pts
assert all(p["ratio"] is None for p in pts if not p["reachable"])
for p in run:
    assert abs(p["ratio"] - p["tip_rms_off_m"] / p["tip_rms_on_m"]) < 1e-9 * p["ratio"], p
    for m in ("off", "on"):  # the RMS is where the tip sits and how it bounces
        rms, off, vib = p["tip_rms_%s_m" % m], p["tip_offset_%s_m" % m], p["tip_vibration_rms_%s_m" % m]
        assert abs(rms * rms - off * off - vib * vib) < 1e-9 * max(rms * rms, 1e-12), (m, p)
    assert abs(p["rate_m3_h"] - 0.0548 * p["stroke_frequency_hz"] * 3600) < 1e-6, p
assert j["worst_ratio"] == min(p["ratio"] for p in run), j["worst_ratio"]
ref = [p for p in run if p["pose"] == "horizontal"][0]
assert j["resonant_ratio"] == ref["ratio"], (j["resonant_ratio"], ref)
assert j["never_worse"] == all(p["tip_rms_on_m"] <= p["tip_rms_off_m"] for p in run)
assert ref["ratio"] > 2, ref   # damping helps at the reference resonance, even in 5 s of it
assert j["wall_s"] > 0 and j["corner"] == "nominal"
' || fail "envelope JSON"
head -c 8 "$dir/e.png" | od -An -tx1 | grep -q "89 50 4e 47 0d 0a 1a 0a" || fail "--png is not a PNG"

"$sim" envelope --plant "$assets/plants/default.toml" --grid "$dir/g.toml" --jobs 2 \
  | grep -q "^2 points run in" || fail "envelope text"

# A corner by name: the nominal corner of the shipped set is the plant itself.
out2=$("$sim" envelope --plant "$assets/plants/default.toml" --grid "$dir/g.toml" --jobs 2 --json \
       --uncertainty "$assets/plants/uncertainty.toml" --corner nominal) || fail "--corner nominal"
$py - "$out" "$out2" <<'P' || fail "the nominal corner differs from the plant"
import json, sys
a, b = json.loads(sys.argv[1]), json.loads(sys.argv[2])
assert [p["ratio"] for p in a["points"]] == [p["ratio"] for p in b["points"]]
assert b["corner"] == "nominal"
P
"$sim" envelope --plant "$assets/plants/default.toml" --grid "$dir/g.toml" \
  --uncertainty "$assets/plants/uncertainty.toml" --corner nosuch 2>/dev/null
[ $? -eq 2 ] || fail "an unknown corner: expected exit 2"

printf 'frequency_factors = [1]\ntypo = 1\n[pump]\n[[pose]]\nname = "a"\n' > "$dir/bad.toml"
err=$("$sim" envelope --plant "$assets/plants/default.toml" --grid "$dir/bad.toml" 2>&1 >/dev/null)
rc=$?
[ $rc -eq 2 ] || fail "a bad grid: exit $rc, expected 2"
if [ "$(echo "$err" | wc -l)" -ne 1 ] || ! echo "$err" | grep -q typo; then
  fail "a bad grid: '$err'"
fi
echo "sim_envelope_cli: ok"
