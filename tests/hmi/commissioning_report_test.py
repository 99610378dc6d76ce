#!/usr/bin/env python3
"""hmi.golden.commissioning_report: a commissioning as `boomdamp-sim commission --db` keeps it
(the daemon's procedure in lockstep, stored through daemon/store exactly as boomdampd stores it),
read back and drawn by `boomdamp-hmi report --commissioning`: the page's figures are the
procedure's, and the page is its golden (assets/goldens/commissioning_report.png; rewritten by
scripts/update-goldens like every golden).

  commissioning_report_test.py SIM HMI GOLDEN_CHECK GOLDEN OUT_DIR ASSETS
"""
import json
import os
import shutil
import subprocess
import sys

sim, hmi, check, golden, out, assets = sys.argv[1:7]
shutil.rmtree(out, ignore_errors=True)
os.makedirs(out)
db = os.path.join(out, "commissioning.db")
# Relative paths from the assets: the page names the machine and the config, and must be the
# same wherever the repository is checked out.
ran = subprocess.run([sim, "commission", "--plant", "plants/default.toml", "--config",
                      "config/boomdampd.toml", "--db", db, "--json"], cwd=assets,
                     capture_output=True, text=True, check=True)
proc = json.loads(ran.stdout)
page_json = os.path.join(out, "page.json")
page_png = os.path.join(out, "page.png")
subprocess.run([hmi, "report", "--db", db, "--session", "1", "--commissioning", "--out", page_png,
                "--json", page_json], check=True)
page = json.load(open(page_json))

def same(a, b, what):
    assert abs(a - b) <= 1e-12 * max(1.0, abs(b)), (what, a, b)

assert page["rows"] == 2, page
for k in ("valve_dead_band", "valve_offset", "valve_hysteresis", "valve_gain_positive",
          "valve_gain_negative"):
    same(page["valve"][k], proc[k], k)
assert page["valve"]["ok"] and page["valve"]["steps_fitted"] >= 8, page["valve"]
assert page["boom"]["ok"], page["boom"]
assert page["boom"]["identified_frequencies_hz"] == proc["identified_frequencies_hz"]
same(page["boom"]["suggested_c_N_per_m"], proc["suggested_c_N_per_m"], "c")
same(page["boom"]["suggested_d_Ns_per_m"], proc["suggested_d_Ns_per_m"], "d")
same(page["boom"]["predicted_settle_s"], proc["predicted_settle_s"], "settle")
assert page["boom"]["ringdown_samples"] > 100, page["boom"]
for t in ("valve_test", "boom_test"):
    assert page[t]["outcome"] == "done" and page[t]["record_samples"] > 1000, page[t]
    assert page[t]["who"] == "technician (boomdamp-sim commission)", page[t]
    assert page[t]["piston_travel_max_m"] <= 0.02, page[t]
assert not page["applied"], page
print("page: dead band %.4f null %+.4f, modes %s Hz, c %.3g d %.3g" %
      (page["valve"]["valve_dead_band"], page["valve"]["valve_offset"],
       ["%.3f" % f for f in page["boom"]["identified_frequencies_hz"]],
       page["boom"]["suggested_c_N_per_m"], page["boom"]["suggested_d_Ns_per_m"]))
sys.exit(subprocess.run([check, "--scene", "commissioning_report", "--golden", golden,
                         "--out-dir", out, "--actual", page_png]).returncode)
