#!/usr/bin/env python3
"""Sorts the late wake-ups of boomdamp-rt and cyclictest in a `perf sched timehist` listing
(scripts/rt-trace) by where the time went.

    rt_trace_report.py TIMEHIST [--samples FILE --sample-period-us 200] [--period-us 2000]
                       [--late-us 1000] [--skip-s 0.5] [--json FILE]

A timehist line is one switch-out of a thread: its time, CPU, name, then how long it waited
(switched out to woken), its scheduling delay (woken to running) and how long it ran. A periodic
thread is late by the time from one wake-up to the next, less the period, plus its scheduling
delay. Three kinds of lateness:
  after a long cycle  the cycle before ran long (below), the wake-up after it is late with it.
  woken late  the wake-up came late and the thread then ran at once (delay < late/4). "CPU
              idle" when nothing but the idle task ran there meanwhile: the timer's interrupt
              itself came late, to a CPU with nothing to do - a halted virtual CPU that its host
              woke late, or interrupts off.
  ran late    woken on time, kept from the CPU; the report names what ran there instead.
And "ran long": a cycle (a switch-in to the next switch-out) of more than --late-us/2, where the
thread's own work is tens of microseconds. The guest counts time its virtual CPU was stopped by
the host as the run time of whatever thread was on it, so cyclictest - which does nothing but
wake - showing the same is the host's signature. With --samples (`perf script -F cpu,time,event`
of a cpu-clock event sampled every --sample-period-us on each CPU) each long cycle says which it
was: "executed" (the samples came: the CPU really was busy with it - in the kernel, if its own
work is microseconds), or "CPU stopped" (under a quarter of the samples came: the virtual CPU was
not running).
"""
import argparse
import bisect
import collections
import json
import re
import sys

LINE = re.compile(r"^\s*(\d+\.\d+)\s+\[(\d+)\]\s+(\S.*?)\s+(\d+\.\d+)\s+(\d+\.\d+)\s+(\d+\.\d+)\s*$")
TARGETS = ("boomdamp-rt", "cyclictest")


def parse(path):
    rows = []
    for line in open(path, errors="replace"):
        m = LINE.match(line)
        if m:
            t, cpu, task, wait, delay, run = m.groups()
            rows.append((float(t), int(cpu), task, float(wait) * 1e-3, float(delay) * 1e-3,
                         float(run) * 1e-3))
    return rows


def target_of(task):
    for name in TARGETS:
        if task.startswith(name + "["):
            return name
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("timehist")
    ap.add_argument("--period-us", type=float, default=2000)
    ap.add_argument("--late-us", type=float, default=1000)
    ap.add_argument("--json")
    ap.add_argument("--skip-s", type=float, default=0.5)
    ap.add_argument("--samples")
    ap.add_argument("--sample-period-us", type=float, default=200)
    a = ap.parse_args()
    samples = collections.defaultdict(list)
    if a.samples:
        for line in open(a.samples, errors="replace"):
            m = re.match(r"^\s*\[(\d+)\]\s+(\d+\.\d+):", line)
            if m:
                samples[int(m.group(1))].append(float(m.group(2)))
        for v in samples.values():
            v.sort()
    rows = parse(a.timehist)
    if not rows:
        print("rt_trace_report: no timehist lines in " + a.timehist, file=sys.stderr)
        return 1
    period, late_min = a.period_us * 1e-6, a.late_us * 1e-6
    by_cpu = collections.defaultdict(list)  # switch-out times and tasks, per CPU
    for t, cpu, task, _, _, run in rows:
        by_cpu[cpu].append((t, task, run))
    # cyclictest's main thread sleeps 10 ms at a time: its measuring thread is the one that wakes
    # at the period. Keep, per target name, the thread with the most switches.
    counts = collections.Counter(task for _, _, task, _, _, _ in rows if target_of(task))
    chosen = {}
    for task, n in counts.most_common():
        chosen.setdefault(target_of(task), task)
    report = {"period_us": a.period_us, "late_us": a.late_us, "threads": {}}
    for name, task in chosen.items():
        mine = [r for r in rows if r[2] == task]
        # Its set-up first (boomdamp-rt locks and faults in the whole address space before its
        # loop starts): not cycles.
        mine = [r for r in mine if r[0] >= mine[0][0] + a.skip_s]
        late = []
        for i in range(1, len(mine)):
            t, cpu, _, wait, delay, run = mine[i]
            pt, _, _, _, pdelay, prun = mine[i - 1]
            woke = t - run - delay
            prev_woke = pt - prun - pdelay
            # From the deadline (the last wake-up plus a period) to running: the wake-up's own
            # lateness and the scheduling delay after it.
            lateness = woke - prev_woke - period + delay
            if lateness < late_min:
                continue
            slept = woke - wait
            entry = {"t_s": round(t, 6), "cpu": cpu, "late_ms": round(lateness * 1e3, 3),
                     "wait_ms": round(wait * 1e3, 3), "delay_ms": round(delay * 1e3, 3),
                     "previous_run_ms": round(prun * 1e3, 3)}
            if prun > late_min / 2:
                entry["kind"] = "after a long cycle"
            elif delay >= late_min / 4:
                entry["kind"] = "ran late"
                ran = collections.Counter(
                    otask for ot, otask, orun in by_cpu[cpu] if woke < ot and ot - orun < woke + delay)
                entry["ran_instead"] = [k for k, _ in ran.most_common(3)]
            else:
                entry["kind"] = "woken late"
                ran = collections.Counter(otask for ot, otask, orun in by_cpu[cpu]
                                          if ot > slept and ot - orun < woke and otask != task)
                entry["ran_meanwhile"] = [k for k, _ in ran.most_common(3)]
                entry["cpu_idle"] = all(k.startswith("<idle>") for k in ran)
            late.append(entry)
        long_runs = [r[5] for r in mine if r[5] > late_min / 2]
        long_cycles = []
        for t, cpu, _, _, _, run in mine:
            if run <= late_min / 2:
                continue
            c = {"t_s": round(t, 6), "cpu": cpu, "run_ms": round(run * 1e3, 3)}
            if a.samples:
                ts = samples.get(cpu, [])
                n = bisect.bisect(ts, t) - bisect.bisect(ts, t - run)
                expected = run / (a.sample_period_us * 1e-6)
                c["samples"] = n
                c["samples_expected"] = round(expected, 1)
                c["cpu_stopped"] = n < expected / 4
            long_cycles.append(c)
        report["threads"][name] = {
            "thread": task, "wakes": len(mine), "late": len(late),
            "woken_late": sum(e["kind"] == "woken late" for e in late),
            "after_long_cycle": sum(e["kind"] == "after a long cycle" for e in late),
            "woken_late_cpu_idle": sum(e.get("cpu_idle", False) for e in late),
            "ran_long": len(long_runs),
            "ran_long_cpu_stopped": sum(c.get("cpu_stopped", False) for c in long_cycles),
            "ran_long_executed": sum(c.get("cpu_stopped") is False for c in long_cycles),
            "long_cycles": long_cycles,
            "longest_run_ms": round(max(long_runs, default=0.0) * 1e3, 3),
            "ran_late": sum(e["kind"] == "ran late" for e in late),
            "worst_ms": max((e["late_ms"] for e in late), default=0.0),
            "late_wakes": late}
    for name in TARGETS:
        if name not in report["threads"]:
            print(f"{name}: not in the trace")
            continue
        r = report["threads"][name]
        print(f"{name} ({r['thread']}): {r['wakes']} wake-ups, {r['late']} more than "
              f"{a.late_us:.0f} us late (worst {r['worst_ms']:.2f} ms): after a long cycle "
              f"{r['after_long_cycle']}, woken late {r['woken_late']} "
              f"({r['woken_late_cpu_idle']} to an idle CPU), ran late {r['ran_late']}; "
              f"{r['ran_long']} cycles ran over {a.late_us / 2:.0f} us (longest {r['longest_run_ms']:.2f} ms)"
              + (f": {r['ran_long_executed']} executed, {r['ran_long_cpu_stopped']} with the CPU stopped"
                 if a.samples else ""))
        for e in sorted(r["late_wakes"], key=lambda e: -e["late_ms"])[:5]:
            if e["kind"] == "woken late":
                what = "CPU idle" if e["cpu_idle"] else "meanwhile: " + ", ".join(e["ran_meanwhile"])
            elif e["kind"] == "ran late":
                what = "instead: " + ", ".join(e["ran_instead"])
            else:
                what = f"the cycle before ran {e['previous_run_ms']:.2f} ms"
            print(f"  {e['t_s']:.6f} s cpu {e['cpu']}: {e['late_ms']:.2f} ms late, {e['kind']} ({what})")
        for c in sorted(r["long_cycles"], key=lambda c: -c["run_ms"])[:5]:
            how = ""
            if "samples" in c:
                how = (f", {c['samples']} of {c['samples_expected']:.0f} clock samples: "
                       + ("CPU stopped" if c["cpu_stopped"] else "executed"))
            print(f"  {c['t_s']:.6f} s cpu {c['cpu']}: a cycle ran {c['run_ms']:.2f} ms{how}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(report, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
