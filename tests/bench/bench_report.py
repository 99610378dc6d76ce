#!/usr/bin/env python3
"""scripts/bench's report: reads the raw outputs of one run, prints the table, writes bench.json.

    bench_report.py RAW_DIR OUT_JSON --mode full|smoke --seconds S --period-us P --priority N --root 0|1

The JSON's keys are stable (tests/bench/check_bench_json.py lists the ones every run has); a number
that could not be measured is null, never missing.
"""
import argparse
import json
import math
import os
import re
import sys


def read(path):
    try:
        with open(path) as f:
            return f.read()
    except OSError:
        return ""


def load_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return {}


def loads(path):
    p = read(path).split()
    return [float(x) for x in p[:3]] if len(p) >= 3 else None


def num(x):
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else x


def ratio(a, b):
    return num(a / b) if a is not None and b else None


def pct_of(hist, q):
    """Quantile q of [(value, count), ...] sorted by value; None when empty."""
    total = sum(c for _, c in hist)
    if total == 0:
        return None
    need, seen = q * total, 0
    for v, c in hist:
        seen += c
        if seen >= need:
            return float(v)
    return float(hist[-1][0])


def cyclictest(path, period_us):
    """cyclictest -h: one line per microsecond bucket "us count", '#' comments."""
    hist, mx = [], None
    for line in read(path).splitlines():
        p = line.split()
        if len(p) >= 2 and p[0].isdigit():
            if int(p[1]):
                hist.append((int(p[0]), int(p[1])))
        m = re.match(r"# Max Latencies:\s+(\d+)", line)
        if m:
            mx = float(m.group(1))
    total = sum(c for _, c in hist)

    def pct(q):
        return pct_of(hist, q)

    # Overruns as the daemon counts them: deadlines passed before the thread woke.
    over = sum(c * (us // period_us) for us, c in hist) if hist else None
    return {"p50": pct(0.5), "p99": pct(0.99), "p999": pct(0.999),
            "max": mx if mx is not None else (float(hist[-1][0]) if hist else None),
            "overruns": over, "samples": total}


def pooled(raw, tags):
    """The loaded runs' wake-up histograms summed, boomdampd's (its status JSON's buckets, upper
    edges) and cyclictest's (1 us buckets): the percentiles of all their samples together. At
    30,000 samples a run's p99.9 is its 30th-worst wake-up, and which program sits on the
    virtual CPU its host stops decides it (README, "Benchmarks"); pooled, the runs' luck
    averages out instead of the worst ratio picking the luckiest cyclictest."""
    dh, ch = {}, {}
    for tag in tags:
        h = load_json(f"{raw}/{tag}-daemon.json").get("wake_latency_us", {}).get("histogram")
        if not h:
            return None
        for edge, n in h:
            dh[edge] = dh.get(edge, 0) + n
        for line in read(f"{raw}/{tag}-cyclictest.txt").splitlines():
            p = line.split()
            if len(p) >= 2 and p[0].isdigit() and int(p[1]):
                ch[int(p[0])] = ch.get(int(p[0]), 0) + int(p[1])
    d, c = sorted(dh.items()), sorted(ch.items())
    daemon = {k: pct_of(d, q) for k, q in (("p50", 0.5), ("p99", 0.99), ("p999", 0.999))}
    cyc = {k: pct_of(c, q) for k, q in (("p50", 0.5), ("p99", 0.99), ("p999", 0.999))}
    daemon["samples"] = sum(n for _, n in d)
    cyc["samples"] = sum(n for _, n in c)
    return {"runs": len(tags), "boomdampd": daemon, "cyclictest": cyc,
            "ratio": {k: ratio(daemon[k], cyc[k]) for k in ("p50", "p99", "p999")}}


def latency(raw, tag, period_us):
    d = load_json(f"{raw}/{tag}-daemon.json")
    w = d.get("wake_latency_us", {})
    daemon = {"p50": w.get("p50"), "p99": w.get("p99"), "p999": w.get("p999"), "max": w.get("max"),
              "overruns": d.get("overruns"), "cycles": d.get("cycles"),
              "sched_fifo": d.get("sched_fifo"), "memory_locked": d.get("memory_locked")}
    cyc = cyclictest(f"{raw}/{tag}-cyclictest.txt", period_us)
    r = {k: ratio(daemon[k], cyc[k]) for k in ("p50", "p99", "p999", "max")}
    r["overruns"] = ratio(daemon["overruns"], cyc["overruns"])
    e = d.get("end_to_end_us", {})
    c = d.get("cycle_time_us", {})
    st = d.get("store", {})
    ipc = d.get("ipc", {})
    rings = d.get("rt_rings", {})
    return {
        "load": loads(f"{raw}/{tag}-load.txt"),
        "boomdampd": daemon,
        "cyclictest": cyc,
        "ratio": r,
        "end_to_end_us": {"p50": e.get("p50"), "p99": e.get("p99"), "max": e.get("max")},
        "cycle_time_us": {"p50": c.get("p50"), "p99": c.get("p99"), "max": c.get("max")},
        "state": d.get("state"),
        "hmi": {"clients_accepted": ipc.get("clients_accepted"),
                "telemetry_sent": ipc.get("telemetry_sent"),
                "telemetry_skipped": ipc.get("telemetry_skipped")},
        "store": {"enabled": st.get("enabled"), "ok": st.get("ok"),
                  "rows_written": st.get("rows_written"), "dropped": st.get("dropped"),
                  "commits": st.get("commits"),
                  "telemetry_ring_high_water": st.get("telemetry_ring_high_water"),
                  "telemetry_ring_capacity": st.get("telemetry_ring_capacity"),
                  "event_ring_high_water": st.get("event_ring_high_water")},
        "rt_rings": {"telemetry_high_water": rings.get("telemetry_high_water"),
                     "telemetry_capacity": rings.get("telemetry_capacity"),
                     "events_high_water": rings.get("events_high_water"),
                     "frames_high_water": rings.get("frames_high_water")},
        "dropped": {"telemetry": d.get("telemetry_dropped"), "events": d.get("events_dropped")},
    }


def callgrind(raw):
    """Top functions by instructions (self), and inclusive totals of the plant's parts."""
    self_txt, incl_txt = read(f"{raw}/callgrind-self.txt"), read(f"{raw}/callgrind-incl.txt")
    if not self_txt:
        return {"total_Ir": None, "Ir_per_simulated_s": None, "top_self": [], "inclusive": {}}
    line_re = re.compile(r"^\s*([\d,]+)\s+\(\s*([\d.]+)%\)\s+(.*)$")
    total = None
    m = re.search(r"^\s*([\d,]+).*PROGRAM TOTALS", self_txt, re.M)
    if m:
        total = int(m.group(1).replace(",", ""))

    def short(name):
        # "file:function [object]" -> the qualified function name, without templates and
        # arguments.
        name = re.sub(r"\s*\[[^\]]*\]$", "", name)
        name = name.split(":", 1)[1] if re.match(r"^[^:\s]+\.\w+:", name) else name
        prev = None
        while prev != name:
            prev, name = name, re.sub(r"<[^<>]*>", "", name)
        name = name.split("(", 1)[0].strip().split(" ")[-1]
        return name[:90]

    rows = []
    for line in self_txt.splitlines():
        mm = line_re.match(line)
        if mm and "PROGRAM TOTALS" not in line and "=>" not in line:
            rows.append((short(mm.group(3)), int(mm.group(1).replace(",", ""))))
    # The same function appears once per source file it inlines: sum by name.
    agg = {}
    for n, ir in rows:
        agg[n] = agg.get(n, 0) + ir
    top = sorted(agg.items(), key=lambda kv: -kv[1])[:10]
    incl = {}
    for key, pat in (("run_lockstep", r"run_lockstep\("), ("Plant::step", r"Plant::step\("),
                     ("Plant::derivative", r"Plant::derivative\("),
                     ("sim::reduce (modes; start and re-linearisations)", r"sim::reduce\("),
                     ("Plant::truth", r"Plant::truth\("),
                     ("Plant::Plant (set-up: modes, static pose)", r"Plant::Plant\(")):
        best = 0
        for line in incl_txt.splitlines():
            mm = line_re.match(line)
            if mm and "=>" not in line and re.search(pat, mm.group(3)):
                best = max(best, int(mm.group(1).replace(",", "")))
        incl[key] = best or None
    secs = float(read(f"{raw}/callgrind-seconds.txt").strip() or "nan")
    per_s = None
    if incl.get("run_lockstep") and math.isfinite(secs):
        # The set-up (plant construction, its modes) is not per simulated second.
        setup = incl.get("Plant::Plant (set-up: modes, static pose)") or 0
        per_s = (incl["run_lockstep"] - setup) / secs
    return {"total_Ir": total, "simulated_s": secs if math.isfinite(secs) else None,
            "Ir_per_simulated_s": per_s,
            "top_self": [{"function": n, "Ir": ir, "pct": round(100.0 * ir / total, 2) if total else None}
                         for n, ir in top],
            "inclusive": incl}


def median(v):
    v = sorted(x for x in v if x is not None)
    return v[len(v) // 2] if v else None


def lockstep_cpu_rtf(raw, tag):
    """Simulated seconds per CPU second (user + sys, set-up included), the median of the runs
    {tag}-1..3 (.json from `run --json`, .cpu from bash's time)."""
    v = []
    for r in (1, 2, 3):
        j = load_json(f"{raw}/{tag}-{r}.json")
        t = read(f"{raw}/{tag}-{r}.cpu").split()
        if j.get("simulated_s") and len(t) == 2 and float(t[0]) + float(t[1]) > 0:
            v.append(j["simulated_s"] / (float(t[0]) + float(t[1])))
    return median(v)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("raw")
    ap.add_argument("out")
    ap.add_argument("--mode", default="full")
    ap.add_argument("--seconds", type=float, default=60)
    ap.add_argument("--period-us", type=int, default=2000)
    ap.add_argument("--priority", type=int, default=80)
    ap.add_argument("--root", type=int, default=1)
    a = ap.parse_args()
    raw, period_us = a.raw, a.period_us

    tools = {}
    for line in read(f"{raw}/tools.txt").splitlines():
        p = line.split()
        if len(p) == 2:
            tools[p[0].lower()] = p[1] == "1"
    core = {b["name"]: b for b in load_json(f"{raw}/core.json").get("benchmarks", [])}
    ctx = load_json(f"{raw}/core.json").get("context", {})
    ctl_ns = core.get("BM_ControllerStep", {}).get("cpu_time")
    cyc_ns = core.get("BM_DaemonCycle", {}).get("cpu_time")
    cost = {"controller_step_ns": ctl_ns, "daemon_cycle_ns": cyc_ns,
            "period_fraction_pct": num(cyc_ns / (period_us * 1e3) * 100) if cyc_ns else None,
            "target_pct": 1.0}

    lat = {"idle": latency(raw, "idle", period_us)}
    # The loaded run, repeated (scripts/bench): the worst by the p99.9 ratio stands for it.
    n_loaded = int(read(f"{raw}/loaded-runs.txt").strip() or 0)
    loaded_runs = [latency(raw, f"loaded-{r}", period_us) for r in range(1, n_loaded + 1)]
    if not loaded_runs:  # a raw directory of before the repeats
        loaded_runs = [latency(raw, "loaded", period_us)]

    def worst_key(L):
        v = L["ratio"]["p999"]
        return v if v is not None else -1.0

    lat["loaded"] = max(loaded_runs, key=worst_key)
    loaded_tags = [f"loaded-{r}" for r in range(1, n_loaded + 1)] or ["loaded"]
    loaded_pooled = pooled(raw, loaded_tags)
    # The loop as configured (the idle and loaded runs) and in the other timing mode (its own
    # run, scripts/bench): locked to the frames and free-running, side by side.
    idle_d = load_json(f"{raw}/idle-daemon.json")
    enabled = idle_d.get("phase_lock", {}).get("enabled")
    other = read(f"{raw}/other-mode.txt").strip() or "locked"
    locked = idle_d if other == "free" else load_json(f"{raw}/locked-daemon.json")
    free = load_json(f"{raw}/free-daemon.json") if other == "free" else idle_d
    le = locked.get("end_to_end_us", {})
    fe = free.get("end_to_end_us", {})
    pl = locked.get("phase_lock", {})
    phase_lock = {"enabled_in_config": enabled,
                  "locked": pl.get("locked"), "locks": pl.get("locks"),
                  "lag_us": pl.get("lag_us"), "error_us": pl.get("error_us"),
                  "end_to_end_us_locked": {"p50": le.get("p50"), "p99": le.get("p99"),
                                           "max": le.get("max")},
                  "end_to_end_us_free": {"p50": fe.get("p50"), "p99": fe.get("p99"),
                                         "max": fe.get("max")},
                  "target_p99_us": 500}

    at = read(f"{raw}/alloc.txt")
    m = re.search(r"allocations in (\d+) cycles of the loop[^:]*: (\d+)", at)
    alloc = {"count": int(m.group(2)) if m else None, "cycles": int(m.group(1)) if m else None,
             "passed": "1 passed, 0 failed" in at}

    scaling = []
    for n in (4, 8, 16):
        b = core.get(f"BM_PlantSecond/{n}", {})
        on = [load_json(f"{raw}/lockstep-{n}-on-{r}.json").get("realtime_factor") for r in (1, 2, 3)]
        off = [load_json(f"{raw}/lockstep-{n}-off-{r}.json").get("realtime_factor") for r in (1, 2, 3)]

        def cpu_rtf(damping):
            return lockstep_cpu_rtf(raw, f"lockstep-{n}-{damping}")
        rm = core.get(f"BM_ReduceModel/{n}", {})
        scaling.append({"elements_per_link": n, "modes": b.get("modes"),
                        "reduce_ms": rm.get("cpu_time"),
                        "plant_alone_rtf": b.get("realtime_factor"),
                        "lockstep_rtf_damping_on": median(on), "lockstep_rtf_damping_off": median(off),
                        "lockstep_cpu_rtf_damping_on": cpu_rtf("on"),
                        "lockstep_cpu_rtf_damping_off": cpu_rtf("off")})
    default = next(s for s in scaling if s["elements_per_link"] == 8)
    mr_cpu = lockstep_cpu_rtf(raw, "lockstep-8-on-multirate")
    mr_alone = core.get("BM_PlantSecondMultirate/8", {}).get("realtime_factor")

    def ratio(a, b):
        return num(a / b) if a is not None and b else None
    sim = {"load": loads(f"{raw}/sim-load.txt"),
           "lockstep_rtf": default["lockstep_rtf_damping_on"],
           "lockstep_cpu_rtf": default["lockstep_cpu_rtf_damping_on"],
           "lockstep_cpu_rtf_damping_off": default["lockstep_cpu_rtf_damping_off"],
           "lockstep_rtf_damping_off": default["lockstep_rtf_damping_off"],
           "plant_alone_rtf": default["plant_alone_rtf"], "target": 500,
           "integrator": load_json(f"{raw}/lockstep-8-on-1.json").get("integrator"),
           "lockstep_cpu_rtf_multirate": mr_cpu, "multirate_target": 1000,
           "lockstep_speedup_multirate": ratio(mr_cpu, default["lockstep_cpu_rtf_damping_on"]),
           "plant_alone_rtf_multirate": mr_alone,
           "plant_alone_speedup_multirate": ratio(mr_alone, default["plant_alone_rtf"]),
           "scaling": scaling, "callgrind": callgrind(raw)}

    ht = read(f"{raw}/hmi-frame.txt")

    def grab(pat):
        mm = re.search(pat, ht)
        return float(mm.group(1)) if mm else None

    rend = re.search(r"renderer: (.*)", ht)
    wc = read(f"{raw}/window-cpu.txt").split()
    win_cpu = xvfb_cpu = None
    win_alive = None
    if len(wc) == 8:
        tck, h0, h1, x0, x1, t0, t1, alive = (float(x) for x in wc)
        dt = t1 - t0
        win_cpu = round(100 * (h1 - h0) / tck / dt, 2) if dt > 0 else None
        xvfb_cpu = round(100 * (x1 - x0) / tck / dt, 2) if dt > 0 else None
        win_alive = bool(alive)
    hmi = {"load": loads(f"{raw}/hmi-load.txt"), "bare_frame_ms": grab(r"bare ImGui frame: ([\d.]+) ms"),
           "hmi_frame_ms": grab(r"HMI frame \([^)]*\): ([\d.]+) ms"),
           "ratio": grab(r"ratio: ([\d.]+)"), "target_ratio": 2.0,
           "triangles": grab(r"work: HMI frame (\d+) triangles"),
           "blocks_4x4": grab(r"work: HMI frame \d+ triangles, (\d+) 4x4 blocks"),
           "bare_blocks_4x4": grab(r"bare frame \d+ triangles, (\d+) blocks"),
           "triangles_by_kind": {
               "fills": grab(r"triangles: (\d+) fills"), "lines": grab(r"(\d+) lines, \d+ glyphs"),
               "glyphs": grab(r"lines, (\d+) glyphs")},
           "renderer": rend.group(1).strip() if rend else None,
           "window_idle_cpu_pct": win_cpu, "xvfb_idle_cpu_pct": xvfb_cpu,
           "window_alive": win_alive}

    st = load_json(f"{raw}/store.json")
    ls = lat["loaded"]["store"]
    logger = {"rows_per_s": st.get("rows_per_s"), "needed_rows_per_s": st.get("needed_rows_per_s"),
              "headroom": st.get("headroom"), "target_headroom": 20,
              "rows_per_commit": st.get("rows_per_commit"),
              "batch_interval_ms": st.get("batch_interval_ms"),
              "ring_high_water": ls["telemetry_ring_high_water"],
              "ring_capacity": ls["telemetry_ring_capacity"],
              "rows_written_in_loaded_run": ls["rows_written"], "dropped_in_loaded_run": ls["dropped"]}

    bus = {}
    for line in read(f"{raw}/bus-load.txt").splitlines():
        mm = re.match(r"\s*(\d+) kbit/s\s+([\d.]+) %", line)
        if mm:
            bus[f"{mm.group(1)}_kbit_pct"] = float(mm.group(2))
    bus_load = {"1000_kbit_pct": bus.get("1000_kbit_pct"), "500_kbit_pct": bus.get("500_kbit_pct"),
                "250_kbit_pct": bus.get("250_kbit_pct"), "target_1000_kbit_pct": 30.0}

    # ---- the table ----
    def f(x, fmt="%.0f"):
        return "-" if x is None else fmt % x

    def mark(ok):
        return "" if ok is None else ("  ok" if ok else "  MISSED")

    def lstr(v):
        return " ".join("%.2f" % x for x in (v or []))

    rows = []
    for tag, what in (("idle", "idle (no client, no store)"),
                      ("loaded", "HMI subscribed + store writing, worst of %d runs" % len(loaded_runs))):
        L = lat[tag]
        d, c, r = L["boomdampd"], L["cyclictest"], L["ratio"]
        rows.append((f"wake-up, {what}, load {lstr(L['load'])}", ""))
        for k, lab in (("p50", "p50"), ("p99", "p99"), ("p999", "p99.9"), ("max", "max")):
            ok = (r[k] <= 1.5) if (k == "p999" and r[k] is not None) else None
            rows.append((f"  {lab}: boomdampd / cyclictest",
                         "%s / %s us  (ratio %s)%s" % (f(d[k]), f(c[k]), f(r[k], "%.2f"), mark(ok))))
        rows.append(("  overruns: boomdampd / cyclictest",
                     "%s / %s  (of %s / %s cycles)" % (f(d["overruns"], "%d"), f(c["overruns"], "%d"),
                                                       f(d["cycles"], "%d"), f(c["samples"], "%d"))))
    if loaded_pooled:
        P = loaded_pooled
        rows.append((f"  the {P['runs']} loaded runs pooled ({P['boomdampd']['samples']} / "
                     f"{P['cyclictest']['samples']} wake-ups)", ""))
        for k, lab in (("p50", "p50"), ("p99", "p99"), ("p999", "p99.9")):
            r = P["ratio"][k]
            ok = (r <= 1.5) if (k == "p999" and r is not None) else None
            rows.append((f"    {lab}: boomdampd / cyclictest",
                         "%s / %s us  (ratio %s)%s" % (f(P["boomdampd"][k]), f(P["cyclictest"][k]),
                                                      f(r, "%.2f"), mark(ok))))
    rows.append(("cost per cycle: controller step", f(ctl_ns, "%.0f ns")))
    pf = cost["period_fraction_pct"]
    rows.append(("cost per cycle: daemon cycle (in-process bus)",
                 "%s us = %s %% of the period%s" % (f(cyc_ns and cyc_ns / 1e3, "%.2f"), f(pf, "%.3f"),
                                                     mark(pf <= 1.0 if pf is not None else None))))
    ci = lat["idle"]["cycle_time_us"]
    rows.append(("cycle time incl. bus I/O, live, p50 / p99", "%s / %s us" % (f(ci["p50"]), f(ci["p99"]))))
    rows.append(("allocations in the loop", "%s in %s cycles%s" % (
        f(alloc["count"], "%d"), f(alloc["cycles"], "%d"),
        mark(alloc["count"] == 0 if alloc["count"] is not None else None))))
    for tag in ("idle", "loaded"):
        e = lat[tag]["end_to_end_us"]
        rows.append((f"end-to-end sensor frame -> command, {tag}, p50 / p99",
                     "%s / %s us (phase lock %s)" % (
                         f(e["p50"]), f(e["p99"]),
                         "on" if phase_lock["enabled_in_config"] else "off, as configured")))
    le = phase_lock["end_to_end_us_locked"]
    rows.append(("end-to-end, the loop locked to the frames (phase_lock = true), idle",
                 "%s / %s us (locked: %s; target p99 500 us)%s" % (
                     f(le["p50"]), f(le["p99"]), "yes" if pl.get("locked") else "no",
                     mark(le["p99"] <= 500 if le["p99"] is not None else None))))
    fe = phase_lock["end_to_end_us_free"]
    rows.append(("end-to-end, the loop free-running (phase_lock = false), idle",
                 "%s / %s us (the random phase between the clocks)" % (f(fe["p50"]), f(fe["p99"]))))
    rtf = sim["lockstep_cpu_rtf"]
    rows.append((f"simulator, lockstep, default plant, damping on, load {lstr(sim['load'])}",
                 "%sx real time per CPU second (wall: %sx; target 500x)%s" % (
                     f(rtf), f(sim["lockstep_rtf"]), mark(rtf >= 500 if rtf is not None else None))))
    mr = sim["lockstep_cpu_rtf_multirate"]
    rows.append(("  the same on the multirate integrator (`run --integrator multirate`)",
                 "%sx per CPU s, %sx the %s default (target 1000x)%s; plant alone %sx against "
                 "%sx (%sx)" % (
                     f(mr), f(sim["lockstep_speedup_multirate"], "%.2f"), sim["integrator"] or "rk4",
                     mark(mr >= 1000 if mr is not None else None), f(sim["plant_alone_rtf_multirate"]),
                     f(sim["plant_alone_rtf"]), f(sim["plant_alone_speedup_multirate"], "%.2f"))))
    for s in scaling:
        rows.append((f"  {s['elements_per_link']} elements/link ({f(s['modes'], '%d')} modes)",
                     "lockstep on %sx / off %sx per CPU s (wall %sx / %sx), plant alone %sx; "
                     "model reduction %s ms" % (
                         f(s["lockstep_cpu_rtf_damping_on"]), f(s["lockstep_cpu_rtf_damping_off"]),
                         f(s["lockstep_rtf_damping_on"]), f(s["lockstep_rtf_damping_off"]),
                         f(s["plant_alone_rtf"]), f(s["reduce_ms"], "%.1f"))))
    cg = sim["callgrind"]
    if cg["Ir_per_simulated_s"]:
        rows.append(("  callgrind: instructions per simulated second",
                     "%.1f M (top: %s)" % (cg["Ir_per_simulated_s"] / 1e6, ", ".join(
                         "%s %.0f%%" % ("::".join(t["function"].split("::")[-2:]), t["pct"] or 0)
                         for t in cg["top_self"][:4]))))
    rows.append((f"HMI frame 1280x800 off-screen: HMI / bare ImGui, load {lstr(hmi['load'])}",
                 "%s / %s ms (ratio %s)%s" % (f(hmi["hmi_frame_ms"], "%.2f"), f(hmi["bare_frame_ms"], "%.2f"),
                                               f(hmi["ratio"], "%.2f"),
                                               mark(hmi["ratio"] <= 2 if hmi["ratio"] is not None else None))))
    kinds = hmi["triangles_by_kind"]
    rows.append(("  its work: triangles (lines, glyphs), 4x4 pixel blocks touched (bare: 2 triangles)",
                 "%s (%s, %s), %s (bare %s)" % (
                     f(hmi["triangles"], "%.0f"), f(kinds["lines"], "%.0f"),
                     f(kinds["glyphs"], "%.0f"), f(hmi["blocks_4x4"], "%.0f"),
                     f(hmi["bare_blocks_4x4"], "%.0f"))))
    rows.append(("HMI window idle, live daemon (Xvfb): CPU of the HMI / of Xvfb",
                 "%s %% / %s %% of one core" % (f(win_cpu, "%.1f"), f(xvfb_cpu, "%.1f"))))
    rows.append(("logger: rows/s sustained vs needed",
                 "%s vs %s rows/s (headroom %sx)%s" % (
                     f(logger["rows_per_s"]), f(logger["needed_rows_per_s"]), f(logger["headroom"]),
                     mark(logger["headroom"] >= 20 if logger["headroom"] is not None else None))))
    rows.append(("logger: telemetry ring high-water, loaded run",
                 "%s of %s rows (%s dropped)" % (f(logger["ring_high_water"], "%d"),
                                                 f(logger["ring_capacity"], "%d"),
                                                 f(logger["dropped_in_loaded_run"], "%d"))))
    b1 = bus_load["1000_kbit_pct"]
    rows.append(("bus load, worst-case stuffing: 1000 / 500 / 250 kbit/s",
                 "%s / %s / %s %%%s" % (f(b1, "%.1f"), f(bus_load["500_kbit_pct"], "%.1f"),
                                        f(bus_load["250_kbit_pct"], "%.1f"),
                                        mark(b1 <= 30 if b1 is not None else None))))

    w = max(len(r[0]) for r in rows)
    for r in rows:
        print(f"{r[0]:<{w}}  {r[1]}")

    doc = {
        "schema": 1,
        "mode": a.mode,
        "seconds_per_latency_run": a.seconds,
        "host": {"cores": os.cpu_count(), "tools": tools, "load_start": loads(f"{raw}/load-start.txt"),
                 "load_end": loads(f"{raw}/load-end.txt"), "root": bool(a.root),
                 "kernel": os.uname().release, "cpu_mhz": ctx.get("mhz_per_cpu")},
        "loop": {"period_us": period_us, "rt_priority": a.priority},
        "latency": lat,
        "loaded_runs": [{"ratio": L["ratio"], "load": L["load"],
                         "boomdampd": {k: L["boomdampd"][k] for k in ("p999", "max", "overruns")},
                         "cyclictest": {k: L["cyclictest"][k] for k in ("p999", "max", "overruns")}}
                        for L in loaded_runs],
        "loaded_pooled": loaded_pooled,
        "cost_per_cycle": cost,
        "allocations_in_loop": alloc,
        "end_to_end_us": lat["idle"]["end_to_end_us"],
        "phase_lock": phase_lock,
        "simulator": sim,
        "hmi": hmi,
        "logger": logger,
        "bus_load": bus_load,
        "table": [[r[0].strip(), r[1].strip()] for r in rows],
    }
    with open(a.out, "w") as fo:
        json.dump(doc, fo, indent=1)
    print(f"\n(JSON: {a.out}; raw outputs: {raw})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
