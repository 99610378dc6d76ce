#!/usr/bin/python3
"""Judges the VM session of tests/vm on the host (vm-test.sh runs it after run-vm.sh).

Usage: check_session.py --files DIR --bin BIN_DIR --assets ASSETS_DIR --dbc DBC
                        --scenario guest/shake.toml --work DIR

DIR holds what the guest sent back (guest/session.sh): candump.log, events.jsonl, sim.csv, the
gtest outputs, the status files. The checks, each printed as OK or FAIL:

  1. gtests: the socketcan tests and the interface-down tests ran for real in the VM: every test
     the filter lists passed, none skipped.
  2. The candump log, decoded with Debian's python3-canmatrix from assets/can/boomdamp.dbc (as
     tests/can/check_with_canmatrix.py does): only DBC ids (and the session's 0x7F0 markers),
     DLCs as in the DBC, every CRC right but the 5 injected ones, every rolling counter +1 but
     where the session broke it on purpose, periods as in the DBC, every value in its DBC range,
     VALVE_CMD with enable 0 always commanding 0, heartbeats telling the daemon's state.
  3. The daemon's decisions against the timeline: damping on, then per injected fault exactly the
     named fault, FAULT, the valve neutral on the bus within the DBC timeout; acknowledged, damping
     again; vcan0 down: timeouts, no crash; the sim stopped: cyl_state_timeout and VALVE_CMD
     enable 0 within 10 ms + two cycles of the last sensor frame.
  4. The tip shake decays as in the lockstep simulation (the figure tests/integration holds the UDP
     bus to) and as on the UDP bus on this host, run now with the same scenario.
  5. The candump log replayed through boomdampd on the host (replay:FILE, the operator's requests
     sent at the marker times) gives the same sequence of events (fault events within 20 ms,
     operator-driven ones within 100 ms), the same valve enable on >= 99.9 % of the frames, a
     valve opening of the same shape and size in the shake (its slowly drifting offset is the
     controller's integral, open loop; see check_replay), and v_set within 25 % RMS.
  6. A self-test: the log and the events broken on purpose must fail the checks of 2 and 3.
The host's own real-time runs (replay, UDP reference) are repeated, at most three times, when the
host stalled them; the VM's are not (its clock is QEMU's instruction counter, run-vm.sh).
Exit status 0 only if every check passed.
"""

import argparse
import bisect
import csv
import json
import logging
import os
import random
import re
import signal
import socket
import subprocess
import sys
import time
import tomllib

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "can"))
from check_with_canmatrix import bus_crc, crc8_j1850  # noqa: E402 - the CRC from its definition

CYL_STATE, CYL_PRESSURES, VALVE_CMD, VALVE_STATUS, HEARTBEAT = 0x100, 0x101, 0x080, 0x180, 0x700
PUMP_STATE, BOOM_POSE = 0x200, 0x210  # issue 18: the pump controller, the inclinometers
MARKER = 0x7F0  # guest/session.sh: one frame before every action, data = step code
# What the simulated machine sends (and stops sending when the sim is stopped).
SENSOR_IDS = (CYL_STATE, CYL_PRESSURES, VALVE_STATUS, PUMP_STATE, BOOM_POSE)
MARKS = [0x01, 0x10, 0x11, 0x20, 0x21, 0x30, 0x31, 0x40, 0x41, 0x50, 0x51, 0x60, 0x61, 0x70, 0x7F]
OPERATOR_MARKS = [0x20, 0x21, 0x40, 0x41, 0x60, 0x61]  # SIGUSR1 right after each of these
LOOP_PERIOD_S = 0.002  # assets/config/boomdampd.toml, loop.rate_hz = 500
DECAY_END_S = 7.5      # sim time: the shake ends at 5.5 s (guest/shake.toml), faults start at 8 s
LINE = re.compile(r"^\((\d+\.\d{6})\) (\S+) ([0-9A-F]{3}|[0-9A-F]{8})#([0-9A-F]{0,16})$")

FAULT_CODES = {"cyl_state_timeout": 1, "cyl_state_bad_checksum": 2, "cyl_state_bad_counter": 3}


class Report:
    def __init__(self):
        self.failures = 0

    def check(self, ok, what, detail=""):
        print(f"{'OK  ' if ok else 'FAIL'} {what}" + (f": {detail}" if detail and not ok else ""))
        if not ok:
            self.failures += 1
        return ok

    def note(self, text):
        print(f"     {text}")


class QuietReport(Report):
    """Counts failures without printing: for the checks' own self-test."""

    def check(self, ok, what, detail=""):
        if not ok:
            self.failures += 1
        return ok

    def note(self, text):
        pass


class Frame:
    __slots__ = ("t", "id", "data", "n")

    def __init__(self, t, can_id, data, n):
        self.t, self.id, self.data, self.n = t, can_id, data, n

    def counter(self):
        return self.data[1] & 0x0F

    def crc_ok(self):
        return len(self.data) == 8 and self.data[0] == bus_crc(self.id, self.data)


def read(path):
    with open(path, encoding="utf-8", errors="replace") as f:
        return f.read()


def parse_log(text, rep, what):
    frames, bad = [], []
    for n, line in enumerate(text.splitlines(), 1):
        m = LINE.match(line)
        if not m or len(m.group(4)) % 2:
            bad.append(f"line {n}: {line!r}")
            continue
        frames.append(Frame(float(m.group(1)), int(m.group(3), 16), bytes.fromhex(m.group(4)), n))
    rep.check(not bad and frames, f"{what}: {len(frames)} lines in candump -L format",
              "; ".join(bad[:3]) if bad else ("empty" if not frames else ""))
    return frames


def in_window(t, lo, hi):
    return lo <= t < hi


# ---- 1. gtests -----------------------------------------------------------------------------------
def check_gtests(files, rep):
    for name in ("bus-tests", "vm-tests"):
        listed = [ln.strip() for ln in read(f"{files}/{name}.list").splitlines()
                  if ln.startswith("  ") and ln.strip()]
        out = read(f"{files}/{name}.txt")
        passed = re.findall(r"^\[       OK \] (\S+)", out, re.M)
        skipped = re.findall(r"^\[  SKIPPED \] (\S+)", out, re.M)
        failed = re.findall(r"^\[  FAILED  \] (\S+) \(", out, re.M)
        ok = (len(listed) > 0 and len(passed) == len(listed) and not skipped and not failed and
              re.search(rf"^\[  PASSED  \] {len(listed)} tests?\.", out, re.M) is not None)
        rep.check(ok, f"VM gtests {name}: {len(passed)}/{len(listed)} passed, none skipped",
                  f"failed {failed}, skipped {skipped}" if not ok else "")
        for test in passed:
            rep.note(test)


# ---- 2. the bus ----------------------------------------------------------------------------------
def load_dbc(dbc_path):
    logging.getLogger("canmatrix").setLevel(logging.ERROR)
    import canmatrix.formats  # noqa: E402 - after the logging setup on purpose
    db = canmatrix.formats.loadp_flat(dbc_path)
    return {f.arbitration_id.id: f for f in db.frames if not f.arbitration_id.extended}, db


def check_bus(frames, marks, dbc, db, rep):
    """Returns the injected frames' indices (bad CRC, stale copies) for the later checks."""
    by_id = {}
    for i, f in enumerate(frames):
        by_id.setdefault(f.id, []).append(i)
    unknown = sorted(set(by_id) - set(dbc) - {MARKER})
    rep.check(not unknown, "only DBC ids (and the session's 0x7F0 markers) on the bus",
              f"unknown ids {[hex(i) for i in unknown]}")
    missing = sorted(set(dbc) - set(by_id))
    names = ", ".join(dbc[i].name for i in sorted(dbc))
    rep.check(not missing, f"every DBC message seen ({names})",
              f"missing {[dbc[i].name for i in missing]}")
    wrong_len = [f for f in frames if f.id in dbc and len(f.data) != dbc[f.id].size]
    rep.check(not wrong_len, "every frame has its DBC length",
              f"{len(wrong_len)} do not, first line {wrong_len[0].n}" if wrong_len else "")

    # CRC: the only bad ones are the 5 injected copies of a CYL_STATE, byte 0 inverted.
    bad_crc = [i for i, f in enumerate(frames) if f.id in dbc and not f.crc_ok()]
    injected_crc = [i for i in bad_crc if frames[i].id == CYL_STATE and
                    in_window(frames[i].t, marks[0x10], marks[0x11])]
    sources = []
    for i in injected_crc:
        want = bytes([frames[i].data[0] ^ 0xFF]) + frames[i].data[1:]
        src = [j for j in by_id[CYL_STATE] if j < i and frames[j].data == want]
        sources.append(src[-1] if src else None)
    rep.check(len(bad_crc) == 5 and injected_crc == bad_crc and None not in sources and
              len({frames[i].data for i in injected_crc}) == 1,
              f"CRC-8 J1850 right on all {len(frames) - len(bad_crc)} frames but the 5 injected "
              "CYL_STATE copies with byte 0 inverted",
              f"bad CRC on lines {[frames[i].n for i in bad_crc][:10]}")

    # Stale copies: 5 CYL_STATE frames in the injection window repeating an earlier frame bit for
    # bit. A copy older than 14 periods could by chance carry the next counter: the session copies
    # fresh frames, so it must be younger. Only a repeat of the newest real frame with the same
    # bytes less than 15 periods back counts: with the boom at rest (position and force constant)
    # a real frame equals, by chance, real frames a multiple of 16 periods (the counter's wrap)
    # older, which are no copies; the sim sends each counter value once (no retry).
    cyl_period = int(dbc[CYL_STATE].attribute("GenMsgCycleTime", db)) * 1e-3 \
        if CYL_STATE in dbc else 0.002
    last, stale = {}, []
    for i in by_id.get(CYL_STATE, []):
        f = frames[i]
        j = last.get(f.data)
        if (j is not None and f.t - frames[j].t < 15 * cyl_period and
                in_window(f.t, marks[0x30], marks[0x31])):
            stale.append((i, j))
        else:
            last[f.data] = i  # the newest real frame with these bytes; copies don't move it
    ages = [frames[i].t - frames[j].t for i, j in stale]
    rep.check(len(stale) == 5 and len({frames[i].data for i, _ in stale}) == 1 and
              max(ages, default=1) < 14 * cyl_period,
              "5 stale CYL_STATE copies (valid CRC, repeated counter), each < 14 periods old",
              f"{len(stale)} copies, ages {[round(a * 1e3, 1) for a in ages]} ms")
    injected = set(bad_crc) | {i for i, _ in stale}

    # Rolling counters: +1 mod 16 per sender stream; broken only across the vcan0-down gap.
    breaks = []
    for can_id, idx in by_id.items():
        if can_id not in dbc:
            continue
        prev = None
        for i in idx:
            if i in injected:
                continue
            f = frames[i]
            if prev is not None and f.counter() != (prev.counter() + 1) % 16:
                across_down = prev.t < marks[0x51] and f.t >= marks[0x50]
                if not across_down:
                    breaks.append(f"{dbc[can_id].name} line {f.n}: "
                                  f"{prev.counter()} -> {f.counter()}")
            prev = f
    rep.check(not breaks, "rolling counters +1 mod 16 in every message (but across vcan0 down)",
              "; ".join(breaks[:5]))

    # Periods: real frames only, outside the vcan0-down gap; sensors until the sim was stopped,
    # the daemon's from its first frame to its end.
    down = (marks[0x50], marks[0x51] + 0.05)
    for can_id in sorted(dbc):
        msg = dbc[can_id]
        period = int(msg.attribute("GenMsgCycleTime", db)) * 1e-3
        timeout = int(msg.attribute("BoomdampTimeoutMs", db)) * 1e-3
        end = marks[0x70] if can_id in SENSOR_IDS else marks[0x7F]
        times = [frames[i].t for i in by_id.get(can_id, []) if i not in injected]
        gaps = [b - a for a, b in zip(times, times[1:])
                if b <= end and not (a < down[1] and b > down[0])]
        if len(gaps) < 20:
            rep.check(False, f"{msg.name}: periods", f"only {len(gaps)} gaps")
            continue
        gaps.sort()
        med = gaps[len(gaps) // 2]
        p999 = gaps[int(len(gaps) * 0.999)]
        within = sum(abs(g - period) <= 0.5 * period for g in gaps) / len(gaps)
        rep.check(abs(med - period) <= 0.05 * period and gaps[-1] < timeout and within >= 0.99,
                  f"{msg.name} every {period * 1e3:.0f} ms: median {med * 1e3:.2f} ms, "
                  f"99.9 % {p999 * 1e3:.2f} ms, max {gaps[-1] * 1e3:.2f} ms "
                  f"(timeout {timeout * 1e3:.0f} ms), {100 * within:.2f} % within +-50 %")

    # Values: canmatrix decodes each frame; every signal within its DBC [min, max].
    out_of_range, enable0_driven, n_decoded = [], [], 0
    for f in frames:
        if f.id not in dbc or len(f.data) != dbc[f.id].size:
            continue
        msg = dbc[f.id]
        decoded = msg.decode(f.data)
        n_decoded += 1
        for sig in msg.signals:
            v = float(decoded[sig.name].phys_value)
            if not float(sig.min) - 1e-9 <= v <= float(sig.max) + 1e-9:
                out_of_range.append(f"line {f.n} {sig.name} = {v:g}")
        if f.id == VALVE_CMD and int(decoded["VALVE_ENABLE"].raw_value) == 0 and \
                float(decoded["VALVE_COMMAND"].phys_value) != 0.0:
            enable0_driven.append(f.n)
    rep.check(not out_of_range, f"{n_decoded} frames decoded by canmatrix, every signal within its "
              "DBC range", "; ".join(out_of_range[:5]))
    rep.check(not enable0_driven, "VALVE_CMD with VALVE_ENABLE 0 always commands 0",
              f"lines {enable0_driven[:5]}")
    return injected, stale, injected_crc


# ---- 3. the daemon's decisions -------------------------------------------------------------------
def load_events(path):
    out = []
    for line in read(path).splitlines():
        if line.strip():
            out.append(json.loads(line))
    return out


def event_key(e):
    return tuple(e.get(k) for k in ("kind", "fault", "from", "to", "request", "reason"))


def valve_cmds(frames, dbc):
    """[(t, enable, u)] of VALVE_CMD, decoded by canmatrix."""
    out = []
    for f in frames:
        if f.id == VALVE_CMD:
            d = dbc[VALVE_CMD].decode(f.data)
            out.append((f.t, int(d["VALVE_ENABLE"].raw_value),
                        float(d["VALVE_COMMAND"].phys_value)))
    return out


def daemon_epoch(frames, telemetry_csv):
    """Log time of the daemon's t = 0 (its events' and telemetry's time base). Every cycle sends
    one VALVE_CMD and every Nth writes a telemetry row stamped with the cycle's time, so the
    first row belongs to the Nth VALVE_CMD."""
    with open(telemetry_csv, newline="") as fh:
        rows = [float(r["t_s"]) for _, r in zip(range(2), csv.DictReader(fh))]
    every = round((rows[1] - rows[0]) / LOOP_PERIOD_S)  # cycles per telemetry row
    cmds = [f.t for f in frames if f.id == VALVE_CMD]
    return cmds[every - 1] - rows[0]


def check_decisions(frames, marks, events, dbc, stale, injected_crc, status, t0, rep):

    def log_t(e):
        return t0 + e["t_s"]

    # State changes: exactly this sequence, each in its window of the timeline.
    expected = [
        ("standby", "damping", None, marks[0x01] - 0.5, marks[0x10]),
        ("damping", "fault", "cyl_state_bad_checksum", marks[0x10], marks[0x11] + 0.05),
        ("fault", "standby", None, marks[0x20], marks[0x20] + 0.1),
        ("standby", "damping", None, marks[0x21], marks[0x21] + 0.1),
        ("damping", "fault", "cyl_state_bad_counter", marks[0x30], marks[0x31] + 0.05),
        ("fault", "standby", None, marks[0x40], marks[0x40] + 0.1),
        ("standby", "damping", None, marks[0x41], marks[0x41] + 0.1),
        # vcan0 down for 1 s: a transient (issue 19). HOLD, and damping resumes by itself 200 ms
        # after the frames are back; the ack and damping_on at 0x60/0x61 find nothing to do.
        ("damping", "hold", "cyl_state_timeout", marks[0x50], marks[0x50] + 0.1),
        ("hold", "damping", None, marks[0x51] + 0.15, marks[0x51] + 0.5),
        # The sim stopped for good: HOLD; the session ends 1 s later, before the 3 s hold latches.
        ("damping", "hold", "cyl_state_timeout", marks[0x70], marks[0x70] + 0.1),
    ]
    changes = [e for e in events if e["kind"] == "state_changed"]
    got = [(e["from"], e["to"], e.get("fault")) for e in changes]
    want = [x[:3] for x in expected]
    ok = got == want and all(lo <= log_t(e) <= hi
                             for e, (_, _, _, lo, hi) in zip(changes, expected))
    rep.check(ok, f"daemon state changes as planned: {len(want)} transitions, each in its window",
              f"got {got}" if got != want else
              "; ".join(f"{e['from']}->{e['to']} at {log_t(e) - marks[0x01]:.3f} s not in "
                        f"[{lo - marks[0x01]:.3f}, {hi - marks[0x01]:.3f}]"
                        for e, (_, _, _, lo, hi) in zip(changes, expected)
                        if not lo <= log_t(e) <= hi))

    # Faults raised: exactly the named ones in each phase, none anywhere else. A silent bus
    # silences the pump controller and the inclinometers too (issue 18): their warnings.
    silent = {"cyl_state_timeout", "cyl_pressures_timeout", "valve_status_timeout",
              "pump_state_timeout", "boom_pose_timeout"}
    phases = [
        ("CRC injection", marks[0x10], marks[0x20], {"cyl_state_bad_checksum"}),
        ("stale counters", marks[0x30], marks[0x40], {"cyl_state_bad_counter"}),
        ("vcan0 down", marks[0x50], marks[0x60], silent),
        ("sim stopped", marks[0x70], float("inf"), silent),
    ]
    raised = [(log_t(e), e["fault"]) for e in events if e["kind"] == "fault_raised"]
    for name, lo, hi, want_set in phases:
        got_set = [fault for t, fault in raised if lo <= t < hi]
        rep.check(sorted(got_set) == sorted(want_set),
                  f"{name}: faults raised {sorted(want_set)}", f"got {got_set}")
    stray = [(round(t - marks[0x01], 3), fault) for t, fault in raised
             if not any(lo <= t < hi for _, lo, hi, _ in phases)]
    rep.check(not stray, "no fault raised outside the injected ones (no timing faults under TCG)",
              f"{stray}")

    # The valve on the bus follows the state: enable 1 exactly while damping.
    cmds = valve_cmds(frames, dbc)
    spans, state, since = [], "standby", t0
    for e in changes:
        spans.append((since, log_t(e), state))
        state, since = e["to"], log_t(e)
    spans.append((since, float("inf"), state))
    wrong = [(round(t - marks[0x01], 3), en, s) for t, en, _ in cmds for lo, hi, s in spans
             if lo + 0.003 <= t < hi - 0.001 and en != (1 if s == "damping" else 0)]
    n_on = sum(en for _, en, _ in cmds)
    rep.check(not wrong and n_on > 1000,
              f"VALVE_CMD enable 1 exactly while damping ({n_on} of {len(cmds)} frames)",
              f"{len(wrong)} frames disagree, first {wrong[:3]}")

    # Reaction times on the bus. The watchdog bridges 2 bad frames: the third trips it.
    def first_neutral_after(t):
        return next((tc for tc, en, _ in cmds if tc > t and en == 0), None)

    t3 = frames[injected_crc[2]].t if len(injected_crc) >= 3 else None
    tn = first_neutral_after(t3) if t3 else None
    rep.check(tn is not None and tn - t3 <= 2 * LOOP_PERIOD_S + 0.001,
              "CRC: valve neutral within 2 cycles of the third bad frame",
              f"{(tn - t3) * 1e3:.2f} ms" if tn and t3 else "no neutral command")
    if stale:
        ts = frames[stale[0][0]].t
        tn = first_neutral_after(ts)
        rep.check(tn is not None and tn - ts <= 0.05,
                  "stale counter: valve neutral within 50 ms of the first stale copy",
                  f"{(tn - ts) * 1e3:.2f} ms" if tn else "no neutral command")
    last_sensor = max(f.t for f in frames if f.id == CYL_STATE)
    tn = first_neutral_after(last_sensor)
    late_on = [tc for tc, en, _ in cmds if tn is not None and tc > tn and en == 1]
    rep.check(tn is not None and 0.010 <= tn - last_sensor <= 0.010 + 2 * LOOP_PERIOD_S + 0.002
              and not late_on,
              "sim stopped: VALVE_CMD enable 0 within 10 ms (the DBC timeout) + 2 cycles of the "
              "last CYL_STATE, and never enabled again",
              f"{(tn - last_sensor) * 1e3:.2f} ms" if tn else "no neutral command")
    t_to = [t for t, fault in raised if fault == "cyl_state_timeout" and t > marks[0x70]]
    rep.check(t_to and 0.010 <= t_to[0] - last_sensor <= 0.010 + 2 * LOOP_PERIOD_S + 0.002,
              "sim stopped: cyl_state_timeout 10 ms after the last CYL_STATE",
              f"{(t_to[0] - last_sensor) * 1e3:.2f} ms" if t_to else "none")

    # vcan0 down: the daemon lives on; its sends fail while down and come back when up.
    after_up = [tc for tc, _, _ in cmds if tc >= marks[0x51]]
    gap = [tc for tc, _, _ in cmds if marks[0x50] + 0.01 < tc < marks[0x51] - 0.01]
    rep.check(not gap and after_up and after_up[0] - marks[0x51] < 0.01 and
              status.get("tx_errors", 0) >= 400,
              "vcan0 down 1 s: no daemon frames while down, sends failed and counted "
              f"(tx_errors {status.get('tx_errors')}), frames again at once when up, no crash")

    # Heartbeats: DAEMON_STATE and the first fault's code, as the events say.
    hb = [(f.t, dbc[HEARTBEAT].decode(f.data)) for f in frames if f.id == HEARTBEAT]
    checks = [(s_lo + 0.15, s_hi - 0.01, s) for s_lo, s_hi, s in spans if s_hi - s_lo > 0.3]
    bad_hb = []
    first_fault = None
    for t, d in hb:
        st = int(d["DAEMON_STATE"].raw_value)
        code = int(d["DAEMON_FAULT_CODE"].raw_value)
        for lo, hi, s in checks:
            if lo <= t < hi:
                want_st = {"standby": 0, "damping": 1, "fault": 2, "hold": 3}[s]
                if s == "fault":
                    first_fault = [e.get("fault") for e in changes
                                   if e["to"] == "fault" and log_t(e) <= t][-1]
                want_code = FAULT_CODES.get(first_fault, -1) if s == "fault" else 0
                if st != want_st or code != want_code:
                    bad_hb.append((round(t - marks[0x01], 2), st, code, s))
    rep.check(hb and not bad_hb, f"{len(hb)} DAEMON_HEARTBEATs tell the state and the first "
              "fault's code", f"{bad_hb[:4]}")
    overruns = status.get("overruns")
    rep.check(status.get("fault_episodes", {}).get("loop_overrun", 0) == 0,
              f"the emulated daemon loop kept 500 Hz: {status.get('cycles')} cycles, "
              f"{overruns} overruns, wake latency p99 "
              f"{status.get('wake_latency_us', {}).get('p99')} us, no loop_overrun fault")
    return t0


# ---- 4. the decay --------------------------------------------------------------------------------
def settle(t, f, start_s, end_s, noise_floor_N=300.0):
    """sim/src/metrics.cpp's settle time and amplitude on a sampled force (as tests/integration)."""
    pre = [x for ti, x in zip(t, f) if ti < start_s]
    fs = sum(pre) / len(pre)
    amp = max(abs(x - fs) for ti, x in zip(t, f) if ti >= start_s)
    end_amp = max(abs(x - fs) for ti, x in zip(t, f) if end_s - 1 <= ti <= end_s)
    band = max(0.05 * end_amp, 3 * noise_floor_N)
    last = end_s
    for ti, x in zip(t, f):
        if ti >= end_s and abs(x - fs) > band:
            last = ti
    # The residual after the shake: continuous in the run, where the settle time jumps by half
    # a period whenever one peak more or less clears the band.
    after = [(x - fs) ** 2 for ti, x in zip(t, f) if end_s <= ti <= end_s + 2.0]
    rms = (sum(after) / len(after)) ** 0.5 if after else float("nan")
    return {"static_N": fs, "amplitude_N": amp, "settle_s": last - end_s, "residual_rms_N": rms}


def force_series(path, t_col, f_col, t_max):
    t, f = [], []
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            try:
                ti, fi = float(row[t_col]), float(row[f_col])
            except (KeyError, TypeError, ValueError):
                continue
            if ti < t_max:
                t.append(ti)
                f.append(fi)
    return t, f


def shake_window(scenario):
    text = read(scenario)
    start = float(re.search(r"^start_s\s*=\s*([\d.]+)", text, re.M).group(1))
    end = float(re.search(r"^end_s\s*=\s*([\d.]+)", text, re.M).group(1))
    return start, end


def udp_reference(bin_dir, assets, scenario, config, work):
    """The same shake on the UDP bus on this host, damping on: (metrics, events) or (None, why)."""
    rnd = random.Random(os.getpid() ^ int(time.time() * 1e6))
    url = "udp:239.255.%d.%d:%d" % (rnd.randint(1, 254), rnd.randint(1, 254),
                                    rnd.randint(20000, 60000))
    ctl = os.path.join(work, "udp-sim.sock")
    for p in (ctl, f"{work}/udp-events.jsonl"):
        if os.path.exists(p):
            os.unlink(p)
    # Without SCHED_FIFO: a clean-clone CI run with the sim at chrt -f 60 and the daemon taking
    # its own SCHED_FIFO faulted on cyl_state_timeout in all three attempts beside another ctest,
    # where this plain setup has passed in every CI run so far.
    sim = subprocess.Popen([f"{bin_dir}/boomdamp-sim", "serve", "--plant",
                            f"{assets}/plants/default.toml", "--bus", url, "--scenario", scenario,
                            "--control", ctl, "--log", f"{work}/udp-sim.csv", "--duration",
                            str(DECAY_END_S + 1)], stdout=subprocess.DEVNULL,
                           stderr=open(f"{work}/udp-sim.err", "w"))
    # The daemon only once the sim sends: its sensor timeouts run from its start.
    deadline = time.monotonic() + 10
    while sim.poll() is None and time.monotonic() < deadline:
        try:
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
                s.settimeout(2)
                s.connect(ctl)
                s.sendall(b"status\n")
                if json.loads(s.makefile().readline()).get("ticks", 0) >= 5:
                    break
        except (OSError, ValueError):
            pass
        time.sleep(0.01)
    daemon = subprocess.Popen([f"{bin_dir}/boomdampd", "--config", config, "--bus", url,
                               "--no-rt", "--engage", "--events", f"{work}/udp-events.jsonl",
                               "--socket", f"{work}/udp-daemon.sock", "--no-store",
                               "--duration", str(DECAY_END_S)],
                              stdout=subprocess.DEVNULL, stderr=open(f"{work}/udp-daemon.err", "w"))
    return sim, daemon, config


def check_decay(files, bin_dir, assets, scenario, udp, work, rep):
    start, end = shake_window(scenario)
    t, f = force_series(f"{files}/sim.csv", "t_s", "rod_force_N", DECAY_END_S)
    live = settle(t, f, start, end)
    ref_out = subprocess.run([f"{bin_dir}/boomdamp-sim", "run", "--plant",
                              f"{assets}/plants/default.toml", "--scenario", scenario, "--damping",
                              "on", "--csv", f"{work}/lockstep.csv"],
                             capture_output=True, text=True, check=False)
    if not rep.check(ref_out.returncode == 0, "lockstep reference run", ref_out.stderr[-500:]):
        return
    t, f = force_series(f"{work}/lockstep.csv", "t_s", "rod_force_N", DECAY_END_S)
    ref = settle(t, f, start, end)

    def fmt(m):
        return (f"amplitude {m['amplitude_N'] / 1e3:.2f} kN, settle {m['settle_s']:.2f} s, "
                f"residual RMS {m['residual_rms_N']:.0f} N, static {m['static_N'] / 1e3:.1f} kN")
    rep.note(f"lockstep:      {fmt(ref)}")
    rep.note(f"VM socketcan:  {fmt(live)}")
    # The figure tests/integration holds the UDP bus to: within 1.5x of lockstep.
    rep.check(live["settle_s"] <= 1.5 * ref["settle_s"] + 0.1 and
              0.5 * ref["amplitude_N"] <= live["amplitude_N"] <= 1.5 * ref["amplitude_N"] and
              abs(live["static_N"] - ref["static_N"]) < 5e3,
              "VM: the tip shake decays as in lockstep (settle <= 1.5x + 0.1 s, amplitude within "
              "0.5x..1.5x)")
    if udp is None:
        return
    u, why = finish_udp(udp, work, start, end)
    for attempt in (2, 3):
        if u is not None:
            break
        # A host stall of more than the 10 ms sensor timeout is a host problem, not a daemon one:
        # say so and try again, now that the replay no longer runs beside it.
        rep.note(f"UDP reference disturbed ({why}); attempt {attempt}")
        u, why = finish_udp(udp_reference(bin_dir, assets, scenario, udp[2], work), work, start,
                            end)
    if not rep.check(u is not None, "UDP reference on this host: damping on throughout", why):
        return
    rep.note(f"UDP on host:   {fmt(u)}")
    # Compared on the residual after the shake, not the settle time: the same runs settle in
    # 1.99 s idle and 0.45 s beside another ctest (one peak more or less above the 900 N band),
    # while their residual RMS moves 1110-1412 N against the VM's 1343 N. Without damping the
    # residual is 18 kN (lockstep, damping off).
    rep.check(abs(live["residual_rms_N"] - u["residual_rms_N"]) <= 0.35 * u["residual_rms_N"] and
              abs(live["amplitude_N"] - u["amplitude_N"]) <= 0.3 * u["amplitude_N"],
              "VM vs UDP bus: residual RMS after the shake within 35 %, amplitude within 30 %")


def finish_udp(udp, work, start, end):
    """Waits for the UDP run; (metrics, "") if the daemon damped throughout, else (None, why)."""
    sim, daemon, _ = udp
    try:
        sim.wait(DECAY_END_S + 30)
        daemon.wait(10)
    except subprocess.TimeoutExpired:
        sim.kill()
        daemon.kill()
        return None, "did not finish"
    path = f"{work}/udp-events.jsonl"
    events = load_events(path) if os.path.exists(path) else []
    keys = [event_key(e) for e in events]
    if keys != [("state_changed", None, "standby", "damping", None, None)]:
        return None, f"events {keys[:6]}"
    t, f = force_series(f"{work}/udp-sim.csv", "t_s", "rod_force_N", DECAY_END_S)
    if len(t) < 100:
        return None, "no ground-truth log"
    return settle(t, f, start, end), ""


# ---- 5. replay -----------------------------------------------------------------------------------
def config_with(config, path, extra):
    """The config file plus `extra` (TOML tables the base must not have already)."""
    text = read(config)
    for table in re.findall(r"^\[(\w+)\]", extra, re.M):
        if re.search(rf"^\s*\[{table}\]", text, re.M):
            raise RuntimeError(f"{config} has a [{table}] table now: merge check_session.py's "
                               "overrides into it by hand")
    with open(path, "w") as f:
        f.write(text + "\n# check_session.py: for a run on this host\n" + extra)
    return path


# No group lookups at start: through NSS they take tens of ms, which delays the first cycle after
# the bus was opened (see run_replay). Access control is not what these runs test.
NO_GROUPS = '[ipc]\noperator_groups = []\ntechnician_groups = []\nsocket_group = ""\n'


def replay_config(config, work):
    """The live config, with the overrun budget off: the replay runs on this host's (noisy)
    timing, and a missed deadline here says nothing about the recording. Everything the
    decisions depend on (timeouts, counters, CRC, jitter on the recorded stamps) is as live."""
    return config_with(config, f"{work}/replay.toml",
                       "[watchdog]\noverrun_max = 63\noverrun_window_cycles = 1\n" + NO_GROUPS)


def run_replay(frames_text, frames, marks, bin_dir, config, work, rep):
    """Replays the daemon's part of the candump log; returns (events, record frames, offset)."""
    lines = frames_text.splitlines()
    first = next(f for f in frames if f.id == VALVE_CMD)  # the daemon's first cycle
    trimmed = "\n".join(lines[first.n - 1:]) + "\n"
    log_path = f"{work}/replay-input.log"
    with open(log_path, "w") as fh:
        fh.write(trimmed)
    span = frames[-1].t - first.t
    out = {k: f"{work}/replay-{k}" for k in ("events.jsonl", "record.log", "telemetry.csv",
                                            "status.json", "daemon.err")}
    for p in out.values():
        if os.path.exists(p):
            os.unlink(p)
    err = open(out["daemon.err"], "w")
    daemon = subprocess.Popen([f"{bin_dir}/boomdampd", "--config", replay_config(config, work),
                               "--bus", f"replay:{log_path}", "--no-rt", "--engage", "--events",
                               out["events.jsonl"], "--record", out["record.log"], "--telemetry",
                               out["telemetry.csv"], "--status-json", out["status.json"],
                               "--socket", f"{work}/replay-daemon.sock", "--no-store",
                               "--duration", f"{span + 0.5:.3f}"],
                              stdout=subprocess.DEVNULL, stderr=err)
    # The replay's clock starts when the daemon opens the bus, some ms before its start line
    # ("... bus replay:FILE ...") or, should that line change, before its first telemetry rows.
    deadline = time.monotonic() + 10
    while "bus replay:" not in read(out["daemon.err"]):
        if telemetry_first_cycle(out["telemetry.csv"]) is not None:
            break
        if daemon.poll() is not None or time.monotonic() > deadline:
            rep.check(False, "replay daemon started", read(out["daemon.err"])[-500:])
            daemon.kill()
            return None
        time.sleep(0.002)
    t_banner = time.monotonic()
    # The start line comes when the loop's thread starts, one period before its first cycle; the
    # bus was opened (the replay's clock started) that cycle's t_s before it. The first
    # telemetry rows tell when the first cycle was.
    first_cycle_s = None
    while first_cycle_s is None and time.monotonic() < t_banner + 2:
        first_cycle_s = telemetry_first_cycle(out["telemetry.csv"])
        time.sleep(0.01)
    t_open = t_banner - max(0.0, (first_cycle_s or LOOP_PERIOD_S) - LOOP_PERIOD_S)
    for code in OPERATOR_MARKS:
        due = t_open + (marks[code] - first.t)
        while time.monotonic() < due:
            time.sleep(min(0.005, max(0.0, due - time.monotonic())))
        daemon.send_signal(signal.SIGUSR1)
    try:
        rc = daemon.wait(span + 30)
    except subprocess.TimeoutExpired:
        daemon.kill()
        rc = None
    err.close()
    rep.check(rc == 0, f"replay through boomdampd on the host ({span:.1f} s of log) exited 0",
              f"exit {rc}: {read(out['daemon.err'])[-500:]}")
    return out, first


def telemetry_first_cycle(path):
    """The daemon's first cycle (s after its t = 0) from its telemetry CSV, or None yet."""
    try:
        with open(path, newline="") as fh:
            rows = [float(r["t_s"]) for _, r in zip(range(2), csv.DictReader(fh))]
        if len(rows) < 2:
            return None
        return rows[0] - (round((rows[1] - rows[0]) / LOOP_PERIOD_S) - 1) * LOOP_PERIOD_S
    except (OSError, KeyError, ValueError):
        return None


def replay_disturbed(res, live_events):
    """Why a replay run says nothing about the daemon, or "": the replay clock starts when the
    daemon opens the bus, its loop some ms later, and the first cycle reads at most 64 frames,
    oldest first. If the host delayed the first cycle by more than ~55 ms (64 frames), that read
    is stale and the sensors time out at once, which the live daemon (first cycle after 4 ms) did
    not see."""
    if res is None:
        return ""
    out, _ = res
    # A stall of the whole process: the replay sends a VALVE_CMD every cycle (its send() always
    # succeeds), so a gap in them is time the host did not run the daemon. After more than 64
    # frames' worth (55 ms) the backlog is read stale: sensor timeouts the recording does not
    # have.
    if os.path.exists(out["record.log"]):
        sent = [float(line[1:18]) for line in read(out["record.log"]).splitlines()
                if " 080#" in line]
        gaps = [(b - a, a) for a, b in zip(sent, sent[1:])]
        worst = max(gaps, default=(0.0, 0.0))
        if worst[0] > 0.04:
            return (f"the host did not run it for {worst[0] * 1e3:.0f} ms "
                    f"({worst[1] - sent[0]:.2f} s into the log)")
    first_cycle = telemetry_first_cycle(out["telemetry.csv"])
    if first_cycle is None:
        return ""
    events = load_events(out["events.jsonl"]) if os.path.exists(out["events.jsonl"]) else []
    early = [e for e in events if e["t_s"] < 0.2 and e["kind"] == "fault_raised"]
    live_early = [e for e in live_events if e["t_s"] < 0.2 and e["kind"] == "fault_raised"]
    if early and not live_early and first_cycle > 0.04:
        return (f"its first cycle came {first_cycle * 1e3:.0f} ms after it opened the bus, and "
                f"it saw {[e['fault'] for e in early]} at once")
    return ""


def check_replay(res, frames, marks, live_events, dbc, config, files, scenario, rep):
    if res is None:
        return
    out, first = res
    events = load_events(out["events.jsonl"])
    live_keys = [event_key(e) for e in live_events]
    keys = [event_key(e) for e in events]
    same = keys == live_keys
    diff = ""
    if not same:
        k = next((i for i, (a, b) in enumerate(zip(keys, live_keys)) if a != b),
                 min(len(keys), len(live_keys)))
        diff = (f"first difference at event {k}: replay {keys[k] if k < len(keys) else None}, "
                f"live {live_keys[k] if k < len(live_keys) else None}")
    rep.check(same, f"replay: the same {len(live_keys)} events as live (state changes, faults, "
              "acks, refusals)", diff)
    if same and events:
        # Faults and the transitions they cause come from the recorded frames: within a few
        # cycles (plus this host's wake-up jitter). Acks, refusals and engagements follow the
        # operator's requests, which this script re-sends some ms off: 100 ms.
        def by_operator(e):
            return e["kind"] in ("acknowledged", "request_refused") or (
                e["kind"] == "state_changed" and e["to"] in ("standby", "damping"))
        data = [e["t_s"] - le["t_s"] for e, le in zip(events, live_events) if not by_operator(le)]
        med = sorted(data)[len(data) // 2] if data else 0.0
        worst_data = max((abs(o - med) for o in data), default=0.0)
        worst_op = max((abs(e["t_s"] - le["t_s"] - med) for e, le in zip(events, live_events)
                        if by_operator(le)), default=0.0)
        rep.check(worst_data <= 0.02 and worst_op <= 0.1,
                  f"replay: fault events within 20 ms of their live time (worst "
                  f"{worst_data * 1e3:.1f} ms), operator-driven ones within 100 ms (worst "
                  f"{worst_op * 1e3:.1f} ms)")

    rec = parse_log(read(out["record.log"]), rep, "replay record")
    status = json.loads(read(out["status.json"])) if os.path.exists(out["status.json"]) else {}
    n_sensor = sum(1 for f in frames if f.id in SENSOR_IDS and f.t >= first.t)
    rep.check(status.get("rx_frames") == n_sensor,
              f"replay: the daemon read all {n_sensor} sensor frames of the log",
              f"read {status.get('rx_frames')}")
    # Record time -> log time, by the first sensor frame (rx frames are stamped with their
    # scheduled time, which is the log's).
    rx = [f for f in rec if f.id in SENSOR_IDS]
    live_rx = [f for f in frames if f.id in SENSOR_IDS and f.t >= first.t]
    if not rx or not live_rx or rx[0].data != live_rx[0].data:
        rep.check(False, "replay record starts with the log's first sensor frame")
        return
    shift = rx[0].t - live_rx[0].t
    first_sensor_t = next(f.t for f in frames if f.id == CYL_STATE)  # the sim's t = 0
    k = min(len(rx), len(live_rx)) - 1
    rep.check(rx[k].data == live_rx[k].data and abs(rx[k].t - shift - live_rx[k].t) < 2e-6,
              "replay: sensor frames delivered on the log's own time base")

    live_cmds = valve_cmds([f for f in frames if f.t >= first.t], dbc)
    rep_cmds = [(t - shift, en, u) for t, en, u in valve_cmds(rec, dbc)]
    rep_t = [c[0] for c in rep_cmds]
    pairs = []
    for t, en, u in live_cmds:
        i = bisect.bisect_left(rep_t, t)
        best = min((j for j in (i - 1, i) if 0 <= j < len(rep_cmds)),
                   key=lambda j: abs(rep_t[j] - t), default=None)
        if best is not None and abs(rep_t[best] - t) <= 0.0015:
            pairs.append(((t, en, u), rep_cmds[best]))
    # The operator's requests reach the replay some ms off the live moment (a signal from this
    # script), and --engage asks from the daemon's 20 ms writer loop: the 150 ms after each
    # request and the first 250 ms are left out; everywhere else the enable is the live one.
    judged = [(a, b) for a, b in pairs if a[0] - first.t >= 0.25 and
              not any(0 <= a[0] - marks[m] <= 0.15 for m in OPERATOR_MARKS)]
    differ = [round(a[0] - first.t, 3) for a, b in judged if a[1] != b[1]]
    rep.check(len(pairs) >= 0.95 * len(live_cmds) and len(differ) <= 0.001 * len(judged),
              f"replay: VALVE_CMD enable as live on {len(judged) - len(differ)} of {len(judged)} "
              f"frames paired within 1.5 ms ({len(live_cmds)} live; >= 99.9 % required)",
              f"{len(differ)} differ, at {differ[:8]} s")

    # Cycles the replay skipped (overruns on this host; the VM's loop had none): a gap in its
    # VALVE_CMD frames. Each one leaves v_set * dt out of the controller's integrated set-point
    # and one step out of its filters.
    skips = [t for t, t_next in zip(rep_t, rep_t[1:]) if t_next - t > 1.5 * LOOP_PERIOD_S]

    # The command itself, through the valve curve of the config: u jumps across the valve's dead
    # band (-0.03..0.05) whenever the small velocity command of a damped boom changes sign, the
    # opening does not. What differs is the integral of the velocity error: open loop, the
    # recorded piston does not answer the replay's commands, so every skipped cycle and every
    # frame read a cycle earlier or later shifts it for good (it is bounded by the integral
    # limit, not corrected). With that drift taken out (a straight line over the shake), the
    # replay's opening must follow the live one: same shape, same size.
    curve = tomllib.loads(read(config))["valve_curve"]

    def opening(u):
        return interp(u, curve["command"], curve["opening"])
    start, end = shake_window(scenario)
    on = [(a, b) for a, b in pairs if a[1] == 1 and b[1] == 1]
    d_all = [opening(b[2]) - opening(a[2]) for a, b in on]
    shake = [(a[0], opening(a[2]), opening(b[2])) for a, b in on
             if start + 0.5 <= a[0] - first_sensor_t <= end]
    if len(shake) < 500:
        rep.check(False, "replay: valve commands paired in the shake", f"only {len(shake)}")
    else:
        t = [x[0] for x in shake]
        live_o = detrend(t, [x[1] for x in shake])
        rep_o = detrend(t, [x[2] for x in shake])
        swing, rep_swing = rms_of(live_o), rms_of(rep_o)
        corr = sum(x * y for x, y in zip(live_o, rep_o)) / (len(t) * swing * rep_swing or 1.0)
        drift = sum(x[2] - x[1] for x in shake) / len(shake)
        rep.note(f"valve opening in the shake: live swing RMS {100 * swing:.2f} % of full, "
                 f"replay {100 * rep_swing:.2f} %; replay - live offset {100 * drift:+.2f} %; "
                 f"{len(skips)} cycles skipped by the replay (host overruns)")
        rep.check(corr >= 0.8 and 0.5 <= rep_swing / swing <= 2.0,
                  f"replay: valve opening follows the live one in the shake (correlation "
                  f"{corr:.3f} >= 0.8, swing {rep_swing / swing:.2f}x the live one, 0.5..2)")
    worst = max(map(abs, d_all), default=float("inf"))
    # The offset's bound: the integral may hold up to integral_limit_m of error (15/s * 0.01 m =
    # 0.15 m/s, most of the valve); a replay half a valve off the live command is wrong.
    rep.check(worst <= 0.5, "replay: valve opening never half the valve from the live one "
              f"(worst {100 * worst:.2f} % of full)")

    # v_set, eq. 10's output, depends on the measured force and position only: it must come out
    # as live (as tests/integration's replay test), here in the shake, away from skipped cycles
    # (their filter step fades within 50 ms).
    live_tel = telemetry(f"{files}/telemetry.csv")
    t_sim_offset = first_sensor_t - daemon_epoch(frames, f"{files}/telemetry.csv")
    t0_live = daemon_epoch(frames, f"{files}/telemetry.csv")
    rep_tel = telemetry(out["telemetry.csv"])
    # Telemetry times are the daemons' own; align them on the events (the same sequence).
    offs = sorted(e["t_s"] - le["t_s"] for e, le in zip(events, live_events)
                  if e["kind"] == "fault_raised")
    off = offs[len(offs) // 2] if offs else 0.0
    rt = [r[0] for r in rep_tel]
    pairs = []
    for t, st, v in live_tel:
        t_log = t0_live + t
        if st != 1 or not start + 0.5 <= t - t_sim_offset <= end:
            continue
        i = bisect.bisect_left(skips, t_log)
        if i > 0 and t_log - skips[i - 1] < 0.05:
            continue
        j = bisect.bisect_left(rt, t + off)
        best = min((q for q in (j - 1, j) if 0 <= q < len(rep_tel)),
                   key=lambda q: abs(rt[q] - t - off), default=None)
        if best is None or abs(rt[best] - t - off) > 0.005 or rep_tel[best][1] != 1:
            continue
        pairs.append((rep_tel[best][2], v))
    # Less a constant: the spring base is set where the piston is when damping engages, and an
    # engage replayed a few ms off (operator-driven, its timing the host's) shifts v_set by a
    # constant c/d * (y0 - y0_live) for the whole episode; the shape must be the live one.
    n = len(pairs)
    bias = sum(r - v for r, v in pairs) / n if n else 0.0
    err2 = sum((r - v - bias) ** 2 for r, v in pairs)
    sig2 = sum(v * v for _, v in pairs)
    rel = (err2 / sig2) ** 0.5 if sig2 > 0 else float("inf")
    rep.check(n >= 100 and rel <= 0.25,
              f"replay: v_set in the shake as live ({n} telemetry samples away from skipped "
              f"cycles, RMS difference {100 * rel:.1f} % of the live RMS after a constant "
              f"{bias * 1e3:+.2f} mm/s, <= 25 %)")


def detrend(t, x):
    """x minus its least-squares straight line over t."""
    n = len(t)
    mt, mx = sum(t) / n, sum(x) / n
    den = sum((ti - mt) ** 2 for ti in t) or 1.0
    k = sum((ti - mt) * (xi - mx) for ti, xi in zip(t, x)) / den
    return [xi - mx - k * (ti - mt) for ti, xi in zip(t, x)]


def rms_of(x):
    return (sum(v * v for v in x) / len(x)) ** 0.5 if x else 0.0


def interp(x, xp, fp):
    """Piecewise-linear interpolation, constant outside (as numpy.interp)."""
    if x <= xp[0]:
        return fp[0]
    for k in range(1, len(xp)):
        if x <= xp[k]:
            return fp[k - 1] + (fp[k] - fp[k - 1]) * (x - xp[k - 1]) / (xp[k] - xp[k - 1])
    return fp[-1]


def telemetry(path):
    """[(t_s, state, v_set)] of a daemon telemetry CSV."""
    out = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            try:
                out.append((float(r["t_s"]), int(r["state"]), float(r["v_set_m_s"])))
            except (KeyError, TypeError, ValueError):
                continue
    return out


def self_test(frames, marks, events, dbc, db, status, t0, rep):
    """Breaks the session on purpose and requires the checks to notice each breakage, so that
    checks gone blind fail instead of passing (as tests/can/check_with_canmatrix.py does)."""
    def with_crc(f, data):
        data = bytearray(data)
        data[0] = bus_crc(f.id, data)
        return Frame(f.t, f.id, bytes(data), f.n)

    quiet_ok = marks[0x01] + 1.0  # a CYL_STATE / VALVE_CMD well inside the first damping
    i_cyl = next(i for i, f in enumerate(frames) if f.id == CYL_STATE and f.t > quiet_ok)
    i_cmd = next(i for i, f in enumerate(frames) if f.id == VALVE_CMD and f.t > marks[0x70] + 0.1)
    flipped = bytearray(frames[i_cyl].data)
    flipped[5] ^= 0x10
    enabled = bytearray(frames[i_cmd].data)
    enabled[1] |= 0x10  # VALVE_ENABLE = 1 after the sensors were gone
    no_counter_fault = [e for e in events if e.get("fault") != "cyl_state_bad_counter"]
    mutations = [
        ("a flipped data bit", frames[:i_cyl] + [Frame(frames[i_cyl].t, CYL_STATE,
                                                       bytes(flipped), 0)] + frames[i_cyl + 1:],
         events),
        ("a lost CYL_STATE frame", frames[:i_cyl] + frames[i_cyl + 1:], events),
        ("the valve enabled after the sim stopped (CRC fixed up)",
         frames[:i_cmd] + [with_crc(frames[i_cmd], enabled)] + frames[i_cmd + 1:], events),
        ("the stale-counter fault missing from the events", frames, no_counter_fault),
    ]
    blind = []
    for what, fr, ev in mutations:
        q = QuietReport()
        injected, stale, injected_crc = check_bus(fr, marks, dbc, db, q)
        check_decisions(fr, marks, ev, dbc, stale, injected_crc, status, t0, q)
        if q.failures == 0:
            blind.append(what)
    rep.check(not blind, f"the checks notice each of {len(mutations)} deliberate breakages",
              f"blind to {blind}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--files", required=True)
    ap.add_argument("--bin", required=True)
    ap.add_argument("--assets", required=True)
    ap.add_argument("--dbc", required=True)
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--work", required=True)
    a = ap.parse_args()
    os.makedirs(a.work, exist_ok=True)
    rep = Report()
    if crc8_j1850(b"123456789") != 0x4B:
        rep.check(False, "CRC-8/SAE-J1850 check value 0x4B")
        return 1
    config = f"{a.assets}/config/boomdampd.toml"

    # The two real-time runs on the host go first and side by side: the UDP reference (8 s) and
    # the replay (the session's length); the CPU-heavy checks come after them.
    # As tests/integration: on a shared host the simulated sensors jitter by ms; the VM does not
    # need this (icount), the host's UDP run does.
    udp_cfg = config_with(config, f"{a.work}/udp.toml",
                          "[watchdog]\nperiod_tolerance_fraction = 1.5\njitter_events_max = 40\n"
                          "overrun_max = 40\n" + NO_GROUPS)
    text = read(f"{a.files}/candump.log")
    frames = parse_log(text, rep, "candump log from the VM")
    marks = {}
    for f in frames:
        if f.id == MARKER and len(f.data) == 1:
            marks.setdefault(f.data[0], f.t)
    missing = [hex(m) for m in MARKS if m not in marks]
    if not rep.check(not missing, f"all {len(MARKS)} timeline markers in the log",
                     f"missing {missing}"):
        return 1
    udp = udp_reference(a.bin, a.assets, a.scenario, udp_cfg, a.work)
    t_replay = time.monotonic()
    events = load_events(f"{a.files}/events.jsonl")
    # This host is shared: a replay the host stalled says nothing about the daemon. Up to three
    # attempts; the last one is judged whatever happened to it.
    for attempt in range(3):
        replay = run_replay(text, frames, marks, a.bin, config, a.work, rep)
        why = replay_disturbed(replay, events)
        if not why:
            break
        rep.note(f"replay attempt {attempt + 1} disturbed: {why}" +
                 ("; running it again" if attempt < 2 else "; judging it anyway"))
    rep.note(f"replay took {time.monotonic() - t_replay:.1f} s")

    check_gtests(a.files, rep)
    dbc, db = load_dbc(a.dbc)
    status = json.loads(read(f"{a.files}/daemon-status.json"))
    injected, stale, injected_crc = check_bus(frames, marks, dbc, db, rep)
    t0 = daemon_epoch(frames, f"{a.files}/telemetry.csv")
    check_decisions(frames, marks, events, dbc, stale, injected_crc, status, t0, rep)
    t_self = time.monotonic()
    self_test(frames, marks, events, dbc, db, status, t0, rep)
    rep.note(f"self-test took {time.monotonic() - t_self:.1f} s")
    check_decay(a.files, a.bin, a.assets, a.scenario, udp, a.work, rep)
    check_replay(replay, frames, marks, events, dbc, config, a.files, a.scenario, rep)
    print(f"check_session: {rep.failures} check(s) failed" if rep.failures else
          "check_session: all checks passed")
    return 1 if rep.failures else 0


if __name__ == "__main__":
    sys.exit(main())
