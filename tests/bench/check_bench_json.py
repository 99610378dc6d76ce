#!/usr/bin/env python3
"""Checks a scripts/bench JSON (out/bench.json) for every stable key, and that the numbers a
smoke run must produce were produced (not null).

    check_bench_json.py BENCH_JSON
"""
import json
import sys

# Dotted paths every run has. Those marked * must also hold a number (a benchmark that ran).
KEYS = """
schema mode seconds_per_latency_run host.cores host.tools host.load_start* host.load_end* host.root
loop.period_us* loop.rt_priority*
cost_per_cycle.controller_step_ns* cost_per_cycle.daemon_cycle_ns* cost_per_cycle.period_fraction_pct*
allocations_in_loop.count* allocations_in_loop.cycles* allocations_in_loop.passed
end_to_end_us.p50* end_to_end_us.p99*
phase_lock.enabled_in_config phase_lock.locked phase_lock.lag_us* phase_lock.end_to_end_us_locked.p50*
phase_lock.end_to_end_us_locked.p99* phase_lock.end_to_end_us_free.p50* phase_lock.end_to_end_us_free.p99* phase_lock.target_p99_us*
simulator.load* simulator.lockstep_rtf* simulator.lockstep_cpu_rtf* simulator.lockstep_cpu_rtf_damping_off* simulator.lockstep_rtf_damping_off* simulator.plant_alone_rtf* simulator.target
simulator.integrator simulator.lockstep_cpu_rtf_multirate* simulator.lockstep_speedup_multirate*
simulator.plant_alone_rtf_multirate* simulator.plant_alone_speedup_multirate* simulator.multirate_target
simulator.scaling simulator.callgrind.total_Ir simulator.callgrind.Ir_per_simulated_s
simulator.callgrind.top_self simulator.callgrind.inclusive
hmi.load* hmi.bare_frame_ms* hmi.hmi_frame_ms* hmi.ratio* hmi.triangles* hmi.blocks_4x4* hmi.triangles_by_kind.lines* hmi.triangles_by_kind.glyphs* hmi.renderer hmi.window_idle_cpu_pct*
hmi.xvfb_idle_cpu_pct* hmi.window_alive
logger.rows_per_s* logger.needed_rows_per_s* logger.headroom* logger.rows_per_commit
logger.batch_interval_ms logger.ring_high_water* logger.ring_capacity* logger.rows_written_in_loaded_run*
logger.dropped_in_loaded_run*
bus_load.1000_kbit_pct* bus_load.500_kbit_pct* bus_load.250_kbit_pct*
loaded_runs table loaded_pooled.runs* loaded_pooled.boomdampd.p999* loaded_pooled.cyclictest.p999*
loaded_pooled.ratio.p999* loaded_pooled.boomdampd.samples* loaded_pooled.cyclictest.samples*
""".split()
PER_RUN = """
load* boomdampd.p50* boomdampd.p99* boomdampd.p999* boomdampd.max* boomdampd.overruns* boomdampd.cycles*
cyclictest.p50* cyclictest.p99* cyclictest.p999* cyclictest.max* cyclictest.overruns* cyclictest.samples*
ratio.p50 ratio.p99 ratio.p999 ratio.max ratio.overruns
end_to_end_us.p50* end_to_end_us.p99* end_to_end_us.max* cycle_time_us.p50* cycle_time_us.p99*
state* hmi.clients_accepted* hmi.telemetry_sent* store.enabled* store.rows_written* store.dropped*
store.telemetry_ring_high_water* store.telemetry_ring_capacity* rt_rings.telemetry_high_water*
rt_rings.telemetry_capacity* dropped.telemetry* dropped.events*
""".split()
SCALING = "elements_per_link* modes* reduce_ms* plant_alone_rtf* lockstep_rtf_damping_on* lockstep_rtf_damping_off* lockstep_cpu_rtf_damping_on* lockstep_cpu_rtf_damping_off*".split()


def get(doc, path):
    cur = doc
    for part in path.split("."):
        if not isinstance(cur, dict) or part not in cur:
            raise KeyError(path)
        cur = cur[part]
    return cur


def main():
    doc = json.load(open(sys.argv[1]))
    keys = list(KEYS)
    for run in ("idle", "loaded"):
        keys += [f"latency.{run}.{k}" for k in PER_RUN]
    errors = []
    tools = doc.get("host", {}).get("tools", {})
    # Numbers that need a tool the machine may lack (scripts/bench's setup installs them).
    optional = []
    if not tools.get("cyclictest") or not doc.get("host", {}).get("root"):
        optional += ["cyclictest.", "ratio."]
    if not tools.get("xvfb"):
        optional += ["hmi.window_idle_cpu_pct", "hmi.xvfb_idle_cpu_pct"]
    for k in keys:
        need = k.endswith("*")
        k = k.rstrip("*")
        if any(o in k for o in optional):
            need = False
        try:
            v = get(doc, k)
        except KeyError:
            errors.append(f"missing: {k}")
            continue
        if need and v is None:
            errors.append(f"null: {k}")
    sc = doc.get("simulator", {}).get("scaling", [])
    if [s.get("elements_per_link") for s in sc] != [4, 8, 16]:
        errors.append("simulator.scaling: not 4, 8, 16 elements per link")
    for s in sc:
        for k in SCALING:
            if s.get(k.rstrip("*")) is None:
                errors.append(f"null: simulator.scaling[{s.get('elements_per_link')}].{k.rstrip('*')}")
    # What the loaded run is for: a subscribed HMI and a writing store.
    L = doc.get("latency", {}).get("loaded", {})
    if not (L.get("hmi", {}).get("telemetry_sent") or 0) > 0:
        errors.append("loaded run: the HMI received no telemetry")
    if not (L.get("store", {}).get("rows_written") or 0) > 0:
        errors.append("loaded run: the store wrote no rows")
    if doc.get("allocations_in_loop", {}).get("count") != 0:
        errors.append("allocations in the loop: not 0")
    if not doc.get("table"):
        errors.append("no table")
    for e in errors:
        print("FAIL:", e)
    print(f"{len(keys)} keys checked, {len(errors)} problems")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
