#!/usr/bin/env python3
"""rt_trace_report.py on a made-up `perf sched timehist` listing with one of each kind of late
wake-up, and clock samples that say which long cycle executed and which had its CPU stopped."""
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
PERIOD = 2.0e-3


def line(t, cpu, task, wait, delay, run):
    return f"{t:15.6f} [{cpu:04d}]  {task:<30s}  {wait * 1e3:9.3f}  {delay * 1e3:9.3f}  {run * 1e3:9.3f} \n"


def main():
    rt, other = "boomdamp-rt[11/10]", "boomdamp-ipc[12/10]"
    rows, samples = [], []
    plan = {5: "stopped", 10: "executed", 15: "ran_late", 20: "woken_late_idle"}
    deadline, prev_end = 100.0, 100.0 - PERIOD + 20e-6
    for i in range(30):
        kind = plan.get(i)
        deadline += PERIOD
        wake_at, delay, run = deadline, 5e-6, 20e-6
        if kind == "ran_late":
            delay = 1.5e-3  # the IPC thread held the CPU
            rows.append(line(wake_at + delay, 1, other, 0.5e-3, 1e-6, delay))
        if kind == "woken_late_idle":
            wake_at += 3e-3  # the timer came late; the CPU had nothing else to do
            rows.append(line(wake_at - 10e-6, 1, "<idle>", 0, 0, 2e-3))
        if kind in ("stopped", "executed"):
            run = 4e-3
        start = wake_at + delay
        end = start + run
        rows.append(line(end, 1, rt, wake_at - prev_end, delay, run))
        # A clock sample every 0.2 ms on CPU 1, none while it was stopped.
        if kind != "stopped":
            t = start + 0.1e-3
            while t < end:
                samples.append(f"[001] {t:.6f}:          cpu-clock: \n")
                t += 0.2e-3
        prev_end = end
        if end > deadline + PERIOD:  # the loop skips the deadlines it missed
            deadline += PERIOD * int((end - deadline) / PERIOD)
    rows.sort(key=lambda r: float(r.split()[0]))
    with tempfile.TemporaryDirectory() as d:
        th, sm, js = (os.path.join(d, n) for n in ("timehist.txt", "samples.txt", "report.json"))
        with open(th, "w") as f:
            f.write("           time    cpu  task name   wait time  sch delay   run time\n")
            f.writelines(rows)
        with open(sm, "w") as f:
            f.writelines(sorted(samples, key=lambda s: float(s.split()[1].rstrip(":"))))
        out = subprocess.run([sys.executable, os.path.join(HERE, "rt_trace_report.py"), th,
                              "--samples", sm, "--skip-s", "0", "--json", js], capture_output=True, text=True)
        print(out.stdout, out.stderr)
        assert out.returncode == 0, out.returncode
        r = json.load(open(js))["threads"]["boomdamp-rt"]
    kinds = sorted(e["kind"] for e in r["late_wakes"])
    assert kinds == ["after a long cycle", "after a long cycle", "ran late", "woken late"], kinds
    ran_late = [e for e in r["late_wakes"] if e["kind"] == "ran late"][0]
    assert ran_late["ran_instead"] == [other], ran_late
    woken = [e for e in r["late_wakes"] if e["kind"] == "woken late"][0]
    assert woken["cpu_idle"] is True, woken
    assert 2.5 < woken["late_ms"] < 3.5, woken
    assert r["ran_long"] == 2 and r["ran_long_cpu_stopped"] == 1 and r["ran_long_executed"] == 1, r
    stopped = [c for c in r["long_cycles"] if c["cpu_stopped"]][0]
    assert stopped["samples"] == 0 and stopped["samples_expected"] == 20, stopped
    print("ok")


if __name__ == "__main__":
    main()
