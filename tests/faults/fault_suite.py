#!/usr/bin/env python3
"""Issue 8, injected faults: boomdamp-sim serve plays the machine on a UDP multicast bus on
loopback, boomdampd damps it with its SQLite store and IPC socket, and each case injects one
fault while damping and asserts, where the kind has them:
  - the named fault: raised (fault_raised) and the episode's first fault, which the HMI shows;
  - the safe state within one timeout of the cause: the daemon's VALVE_CMD with enable 0 (its own
    frame log) and the simulated valve neutral, measured from the moment the simulator began the
    fault, within the fault's detection time (its DBC timeout, frame count, persistence or
    budget) plus MARGIN_MS for this shared VM;
  - the boom holding: the tip's excursion from where it was, from the simulator's truth.csv,
    within TIP_BOUND_MM;
  - the alarm reaching an IPC subscriber (what the HMI shows): the fault_raised event message and
    telemetry in state fault naming it;
  - the event in SQLite (events table) and, after an IPC ack, the way back to DAMPING without a
    restart;
  - for the transients (issue 19: timeouts, jitter, overruns) the HOLD first, named by its cause,
    and either the latched FAULT once the hold lasts longer than the supervisor's hold_max_ms
    (the injection stays), or the way back to DAMPING by itself, with no ack (a short stall, the
    overrun burst).

usage: fault_suite.py BIN_DIR ASSETS CASE      one case (a ctest: faults.CASE)
       fault_suite.py BIN_DIR ASSETS --list    the case names
       fault_suite.py BIN_DIR ASSETS --table   every case, then a markdown table of the results
       fault_suite.py BIN_DIR ASSETS kill9 --reps N   (scripts/soak: N kill -9 repetitions)
       FLOOD_WINDOW=N   hmi_flood keeps at most N commands unanswered (default 2000)
Each case prints one summary line "SUMMARY kind | fault | safe state ms | tip mm | notes".
Needs root (the roles of tests/ipc, a tmpfs for the full/unwritable store). A case that fails
after the simulator's own frames were late (sensor timeouts the case did not cause, or the
simulator's loop late by more than a sensor timeout) is run once more and must then pass.
"""
import json
import os
import shutil
import signal
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from faultrig import (Client, Fail, FaultRig, Subscriber, check, safe_delay_ms,  # noqa: E402
                      tip_excursion_mm, wait_for)

# This VM's scheduling noise on top of each detection time: hypervisor stalls of > 10 ms happen,
# and the measurement itself (frame log vs simulator clock) is good to a 2 ms tick.
MARGIN_MS = 50.0

# The boom holding. With damping on and no excitation the boom is at rest; a fault must leave it
# there: the valve goes neutral, the cylinder is hydraulically locked, and only the boom's own
# residual vibration may move the tip. The excursion is taken from the simulator's truth.csv
# beyond the range the tip swept in the 1.5 s before the fault (faultrig.tip_excursion_mm: the
# damping-on limit cycle of the truer plant, +-3-4 mm, is not the fault's), up to 0.5 s after the
# safe state:
# measured 0.1-5 mm here (the largest where a frozen measurement fed the controller for its 200 ms
# detection time), with the piston within 0.1 mm. The C-joint levers the piston's travel about
# 16.6 times to the tip (a jog moving the piston 18.4 mm moved the tip 306 mm): a valve still
# driven at a tenth of its 0.15 m/s for just the 50 ms valve timeout moves the piston 0.75 mm and
# the tip 12 mm. Hence 10 mm at the tip and, sharper, 1 mm at the piston.
TIP_BOUND_MM = 10.0
PISTON_BOUND_MM = 1.0

RIGS = []
SUMMARY = []


def summary(kind, fault, safe_ms, tip_mm, note=""):
    row = (kind, fault, "%.0f" % safe_ms if isinstance(safe_ms, (int, float)) else safe_ms,
           "%.2f" % tip_mm if isinstance(tip_mm, (int, float)) else tip_mm, note)
    SUMMARY.append(row)
    print("SUMMARY %s | %s | %s | %s | %s" % row, flush=True)


def new_rig(name, **kw):
    rig = FaultRig(BIN, ASSETS, name, **kw)
    RIGS.append(rig)
    rig.expect_timeouts = set()  # timeouts the case causes: no evidence of late frames
    return rig


def late_frames(rig):
    """Evidence that the simulator's own frames were late: sensor timeouts / jitter faults the
    case did not inject, or the simulator's loop late by more than a sensor timeout (10 ms)."""
    late = []
    for n in range(1, rig.starts + 1):
        up = False  # the daemon's first timeouts, before the simulator's first frames, do not count
        try:
            lines = open(os.path.join(rig.dir, "events%d.jsonl" % n)).read().splitlines()
        except OSError:
            continue
        for line in lines:
            try:
                e = json.loads(line)
            except ValueError:
                continue
            up = up or e["kind"] == "state_changed" and e.get("to") in ("standby", "damping")
            if (up and e["kind"] == "fault_raised" and e["fault"].endswith("_timeout") and
                    e["fault"] not in rig.expect_timeouts):
                late.append(line)
    try:
        st = rig.sim_status()
        if st["loop"]["max_lateness_us"] > 10000:
            late.append("simulator loop late by %.1f ms" % (st["loop"]["max_lateness_us"] / 1e3))
    except Exception:
        pass
    return late


def wait_state(sub, state, timeout_s=5, mark=0):
    return wait_for(lambda: next((m for m in sub.telemetry(mark) if m["state"] == state), None),
                    timeout_s, "telemetry in state %s" % state)


def engage_settled(rig, sub, hold_s=2.0):
    """DAMPING held for hold_s before a fault is injected: longer than the tip's 1.5 s reference
    window (faultrig.tip_excursion_mm), so that the window holds the damped boom's own swing and
    not the rest before engaging. A
    sensor timeout from this VM's stalls before the injection is acknowledged as an operator
    would, up to three times; it has nothing to do with the case."""
    for _ in range(3):
        rig.damping_on()
        mark = sub.mark()
        time.sleep(hold_s)
        tel = sub.telemetry(mark)
        if tel and all(m["state"] == "damping" for m in tel) and rig.status()["state"] == "damping":
            return
        time.sleep(0.6)
    raise Fail("damping did not hold for %.1f s before the injection" % hold_s)


def ack_and_engage(rig, sub, timeout_s=8):
    """Recovery without a restart: ack over IPC (again while the cause settles), then damping
    on; DAMPING must then hold for 0.3 s."""
    t = time.monotonic()
    rig.damping_on(timeout_s)
    mark = sub.mark()
    time.sleep(0.3)
    tel = sub.telemetry(mark)
    check(tel and all(m["state"] == "damping" for m in tel),
          "left damping right after recovery: %r" % sorted({m["state"] for m in tel}))
    return time.monotonic() - t


# The supervisor's defaults (assets/config/boomdampd.toml [supervisor], the test config keeps them).
HOLD_MAX_S = 3.0
RESUME_SETTLE_S = 0.2

# What each kind does now (the table of --table): latched at once, or a transient's HOLD that
# resumes by itself, and latches only when it lasts longer than HOLD_MAX_S.
TRANSIENT_FAULTS = {"cyl_state_timeout", "cyl_pressures_timeout", "valve_status_timeout",
                    "cyl_state_period_jitter", "cyl_pressures_period_jitter",
                    "valve_status_period_jitter", "loop_overrun"}


# Where damping goes on without the lost sensor (issue 19 §3, DEGRADED): the sensor the daemon
# then does without (its "sensor_lost"). As in daemon/safety's fault table (SensorGroup).
_PRESSURES = ["cyl_pressures_" + k for k in ("timeout", "bad_checksum", "bad_counter",
                                             "wrong_length", "period_jitter")] + \
    ["%s_%s" % (p, k) for p in ("supply_pressure", "pressure_a", "pressure_b")
     for k in ("out_of_range", "frozen", "noisy")]
DEGRADED_FAULTS = dict([(f, "pressures") for f in _PRESSURES] +
                       [(f, "strain_gauges") for f in ("force_out_of_range", "force_frozen",
                                                       "force_noisy", "force_implausible")])
# Damping goes on in DEGRADED, so the boom is not held still as by a closed valve: on the force
# from the pressures it is damped only beyond the seal friction, which hides small swings from
# the pressures (the default plant's 6-7 kN), and holds a tip limit cycle of ~8 mm (lockstep,
# tip-shake, freeze:force: limit_cycle_tip_m 8.4 mm); measured here 0.17-10.3 mm at the tip and
# 0.01-0.70 mm at the piston over three force_frozen runs, and once 25.2 mm at the tip (piston
# 1.64 mm) inside a full `ctest -j2` on 2 loaded cores. The piston bound is what catches a
# runaway valve: at a tenth of full speed it moves the piston 15 mm in the 1 s this window
# covers. The tip bound only catches the boom swinging freely (a 60 kN swing is ~0.4 m at the
# tip), with room for a loaded machine's timing.
DEGRADED_TIP_BOUND_MM = 40.0
DEGRADED_PISTON_BOUND_MM = 3.0
SOURCE_LEFT = {"pressures": "with the gauges alone", "strain_gauges": "with the force from the pressures"}


def reaction(fault):
    degraded = DEGRADED_FAULTS.get(fault)
    if fault in TRANSIENT_FAULTS:
        return "HOLD, resumes by itself; %s after %.0f s" % (
            "DEGRADED (damping %s)" % SOURCE_LEFT[degraded] if degraded else "FAULT", HOLD_MAX_S)
    if degraded:
        return "DEGRADED: damping goes on %s; ack once repaired" % SOURCE_LEFT[degraded]
    return "FAULT (latched)"


def check_hold(sub, mark, fault, timeout_s):
    """Telemetry in HOLD naming `fault` as its cause, the fault ranked transient: nothing latched,
    nothing to acknowledge. Returns the first such message."""
    tel = wait_for(lambda: [m for m in sub.telemetry(mark)
                            if m["state"] == "hold" and m.get("hold_cause") == fault],
                   timeout_s, "telemetry in state hold naming %s" % fault)
    m = tel[0]
    check(m["first_fault"] == "none", "a hold latched %s" % m["first_fault"])
    d = {x["name"]: x for x in m["fault_details"]}
    if fault in d:
        check(d[fault]["class"] == "transient", "fault_details %r" % m["fault_details"])
    return m


def check_sql_degraded(rig, session, fault):
    """The fault, the way into DEGRADED (from damping, or from the hold a silence began with) and
    back to DAMPING after the IPC ack, in SQLite."""
    ev = rig.sql_events(session)
    check(any(e["kind"] == "fault_raised" and e["fault"] == fault for e in ev),
          "no fault_raised %s in SQLite: %r" % (fault, [(e["kind"], e["fault"]) for e in ev]))
    i_deg = next((i for i, e in enumerate(ev) if e["kind"] == "state_changed" and
                  e["to"] == "degraded" and e["from"] in ("damping", "hold")), None)
    check(i_deg is not None, "no damping (or hold) -> degraded in SQLite")
    check(not any(e["kind"] == "state_changed" and e["to"] == "fault" for e in ev[i_deg:]),
          "a FAULT after the degradation in SQLite")
    i_ack = next((i for i, e in enumerate(ev) if i > i_deg and e["kind"] == "command"
                  and e["name"] == "ack"), None)
    check(i_ack is not None, "the IPC ack is not in SQLite")
    check(any(e["kind"] == "state_changed" and e["from"] == "degraded" and e["to"] == "damping"
              for e in ev[i_ack:]), "no degraded -> damping after the ack in SQLite")


def first_held_command_ms(rig, inject_mono_ns, wait_s=3.0):
    """The first VALVE_CMD with enable 0 after the injection, in ms after it: in DEGRADED the one
    cycle the daemon holds the valve while it changes the force source."""
    t_inj = inject_mono_ns * 1e-9

    def held():
        return next(((t - t_inj) * 1e3 for t, en, _u in rig.valve_commands()
                     if t >= t_inj - 0.002 and en == 0), None)

    wait_for(lambda: held() is not None, wait_s, "the VALVE_CMD held at the change of source")
    return max(0.0, held())


def check_sql_fault(rig, session, fault):
    """The fault, the way into FAULT and the way back out after the IPC ack, in SQLite."""
    ev = rig.sql_events(session)
    i_raised = next((i for i, e in enumerate(ev) if e["kind"] == "fault_raised" and e["fault"] == fault), None)
    check(i_raised is not None, "no fault_raised %s in SQLite: %r" %
          (fault, [(e["kind"], e["fault"]) for e in ev]))
    i_fault = next((i for i, e in enumerate(ev) if e["kind"] == "state_changed" and e["to"] == "fault"
                    and e["from"] in ("damping", "hold")), None)
    check(i_fault is not None, "no damping (or hold) -> fault in SQLite")
    if fault in TRANSIENT_FAULTS:
        check(any(e["kind"] == "state_changed" and e["from"] == "damping" and e["to"] == "hold"
                  and e["fault"] == fault for e in ev[:i_fault]),
              "no damping -> hold (%s) before the fault in SQLite" % fault)
    i_ack = next((i for i, e in enumerate(ev) if i > i_fault and e["kind"] == "command" and e["name"] == "ack"), None)
    check(i_ack is not None, "the IPC ack is not in SQLite")
    i_sb = next((i for i, e in enumerate(ev) if i > i_fault and e["kind"] == "state_changed"
                 and e["from"] == "fault" and e["to"] == "standby"), None)
    i_dmp = next((i for i, e in enumerate(ev) if i_sb is not None and i > i_sb and
                  e["kind"] == "state_changed" and e["to"] == "damping"), None)
    check(i_sb is not None and i_dmp is not None, "no fault -> standby -> damping in SQLite")


# ---- Faults injected into the machine's frames ----

# (case, simulator spec, the daemon's fault, its detection time in ms, why that time)
SENSOR_FAULTS = [
    ("cyl_state_lost", "drop:cyl_state", "cyl_state_timeout", 10, "DBC timeout"),
    ("cyl_pressures_lost", "drop:cyl_pressures", "cyl_pressures_timeout", 10, "DBC timeout"),
    ("force_frozen", "freeze:force", "force_frozen", 200, "100 frames"),
    ("pressure_a_frozen", "freeze:pressure_a", "pressure_a_frozen", 200, "100 frames"),
    # The DBC's integer signals cannot carry a NaN: the sensor node's codec sends 0 (and reports
    # it). The daemon sees a force dropping to 0 in one frame.
    ("force_nan", "nan:force", "force_noisy", 2, "next frame"),
    ("position_out_of_range", "range:position=2.5", "position_out_of_range", 2, "next frame"),
    ("force_out_of_range", "value:force=9e9", "force_out_of_range", 2, "next frame"),
    ("pressure_b_out_of_range", "raw:pressure_b=0xFFFF", "pressure_b_out_of_range", 2, "next frame"),
    ("force_noisy", "noise:force=50000", "force_noisy", 10, "a few frames"),
    # The chamber pressure p_A steps down 2.5 MPa (below the 8 MPa step limit, so not "noisy"):
    # the gauges' force then disagrees with p_A*A_A - p_B*A_B by ~50 kN, more than the 10 kN +
    # 10 % tolerance, for longer than the 100 ms persistence. Set from the live p_A below.
    ("force_implausible", "value:pressure_a={p_A_minus_2_5MPa}", "force_implausible", 100, "persistence"),
    ("bad_counter", "bad_counter:cyl_state", "cyl_state_bad_counter", 6, "3 frames (rx_errors_max 2)"),
    ("bad_checksum", "bad_checksum:cyl_pressures", "cyl_pressures_bad_checksum", 6, "3 frames"),
    ("wrong_length", "wrong_length:cyl_state", "cyl_state_wrong_length", 6, "3 frames"),
    ("bus_silent", "bus_silence", "cyl_state_timeout", 10, "DBC timeout"),
    # Each frame up to 3 periods (6 ms) late: inter-arrival times off by more than the test
    # config's 1.5 periods, while no gap reaches the 10 ms timeout (4 periods would: 2 + 8 ms).
    ("period_jitter", "jitter:cyl_state=3", "cyl_state_period_jitter", 1000, "jitter window"),
    ("valve_fault", "valve_fault", "valve_fault", 10, "VALVE_STATUS period"),
    ("valve_silent", "valve_silent", "valve_status_timeout", 50, "DBC timeout"),
]


def degraded_case(rig, sub, kind, spec, fault, budget_ms, why, mark, start_s, inj_ns, session):
    """DEGRADED: damping goes on with the sensor that is left; the valve is held for one cycle at
    the change of source, never longer; the boom stays where it was; after the cause is gone an
    ack returns to DAMPING on both sources."""
    lost = DEGRADED_FAULTS[fault]
    transient = fault in TRANSIENT_FAULTS
    named = lambda m: fault in m["faults"] or m["first_fault"] == fault  # noqa: E731
    tel = wait_for(lambda: [m for m in sub.telemetry(mark) if m["state"] == "degraded" and named(m)],
                   3 + (HOLD_MAX_S + 1 if transient else 0),
                   "telemetry in state degraded naming %s" % fault)
    check(tel[0]["first_fault"] == fault, "first fault %s, expected %s" % (tel[0]["first_fault"], fault))
    check(tel[0].get("sensor_lost") == lost, "sensor_lost %r, expected %s" % (tel[0].get("sensor_lost"), lost))
    held_ms = first_held_command_ms(rig, inj_ns)
    if not transient:
        check(held_ms <= budget_ms + MARGIN_MS, "degraded %.1f ms after the fault, allowed %d + %d ms"
              % (held_ms, budget_ms, MARGIN_MS))
    time.sleep(1.0)
    after = [m for m in sub.telemetry(mark) if m["t_s"] > tel[0]["t_s"]]
    check(after and all(m["state"] == "degraded" for m in after),
          "left degraded: %r" % sorted({m["state"] for m in after}))
    # The valve is held for one cycle at each change of source. An injected constant p_A
    # changes it twice (force_implausible, then pressure_a_frozen 100 frames later), and a
    # telemetry sample may fall on that second held cycle: a held sample is allowed next to a
    # change of sensor_lost, nowhere else.
    lost_seq = [tel[0].get("sensor_lost")] + [m.get("sensor_lost") for m in after]
    changes = {i for i in range(1, len(lost_seq)) if lost_seq[i] != lost_seq[i - 1]}
    near_change = {j for i in changes for j in (i - 2, i - 1, i)}
    held = [i for i, m in enumerate(after) if not m["valve_enable"]]
    check(all(i in near_change for i in held),
          "damping did not go on degraded: the valve held in %d of %d samples, source changes at "
          "%r, held at %r" % (len(held), len(after), sorted(changes), held))
    end_s = rig.sim_status()["sim_time_s"]
    tip, pos = tip_excursion_mm(rig, start_s, end_s)
    check(tip <= DEGRADED_TIP_BOUND_MM and pos <= DEGRADED_PISTON_BOUND_MM,
          "the boom moved: tip %.2f mm, piston %.2f mm" % (tip, pos))
    st = rig.status()
    # The operator can still move the boom: a jog is taken in DEGRADED (and stopped at once).
    r = rig.command("jog", rate_m_s=0.002)
    rig.command("jog", rate_m_s=0.0)
    check(r.get("ok"), "a jog in DEGRADED was refused: %r" % r)
    # An injected pressure value stays constant: 0.2 s after the implausibility pressure_x_frozen
    # says which source lied, and damping moves on to the gauges.
    final = "pressures" if spec.startswith("value:pressure") else lost
    check(st["state"] == "degraded" and st.get("sensor_lost") == final,
          "status %s %r, expected degraded %s" % (st["state"], st.get("sensor_lost"), final))
    rig.simc("clear")
    time.sleep(0.55)  # cause_settle_ms
    rec_s = ack_and_engage(rig, sub)
    sub.close()
    check(rig.stop_daemon() == 0, "exit code")
    check_sql_degraded(rig, session, fault)
    summary(kind, fault, held_ms, tip,
            "%s; spec %s; valve held %s; budget %d ms (%s); piston %.2f mm; back to both sources "
            "%.1f s after clear+ack" % (reaction(fault), spec,
                                        "for the %.0f s hold" % HOLD_MAX_S if transient else "one cycle",
                                        budget_ms, why, pos, rec_s + 0.55))


def sensor_case(kind, spec, fault, budget_ms, why):
    rig = new_rig(kind)
    if fault.endswith("_timeout"):
        rig.expect_timeouts = ({"cyl_state_timeout", "cyl_pressures_timeout", "valve_status_timeout"}
                               if spec == "bus_silence" else {fault})
    sub = Subscriber(rig.socket)
    try:
        engage_settled(rig, sub)
        session = rig.status()["store"]["session_id"]
        if "{p_A_minus_2_5MPa}" in spec:
            spec = spec.format(p_A_minus_2_5MPa="%.0f" % (rig.sim_status()["truth"]["p_A_Pa"] - 2.5e6))
        mark = sub.mark()
        start_s, inj_ns = rig.inject(spec)
        # The alarm as the HMI gets it.
        ev = wait_for(lambda: [e for e in sub.events(mark, "fault_raised") if e.get("fault") == fault],
                      budget_ms / 1e3 + 3, "the fault_raised %s event over IPC" % fault)
        transient = fault in TRANSIENT_FAULTS
        if transient:
            # First a HOLD (the injection stays on, so it then latches after HOLD_MAX_S).
            check_hold(sub, mark, fault, budget_ms / 1e3 + 3)
        if fault in DEGRADED_FAULTS:
            return degraded_case(rig, sub, kind, spec, fault, budget_ms, why, mark, start_s,
                                 inj_ns, session)
        # Telemetry's "faults" are the conditions active now: a step (X_noisy) is gone one frame
        # later, but stays the first fault until acknowledged.
        named = lambda m: fault in m["faults"] or m["first_fault"] == fault  # noqa: E731
        tel = wait_for(lambda: [m for m in sub.telemetry(mark) if m["state"] == "fault" and named(m)],
                       3 + (HOLD_MAX_S + 1 if transient else 0),
                       "telemetry in state fault naming %s" % fault)
        first = tel[0]["first_fault"]
        # The named fault is the one the operator is shown: the first of the episode.
        check(first == fault, "first fault %s, expected %s" % (first, fault))
        # While it is active, fault_details carries it with its class and the operator's sentence,
        # latching ones first (what the cab's banner names).
        active = [m for m in tel if fault in m["faults"]]
        for m in active[:1]:
            d = {x["name"]: x for x in m["fault_details"]}
            check(fault in d and d[fault]["action"] and
                  d[fault]["class"] == ("transient" if transient else "latching"),
                  "fault_details %r" % m["fault_details"])
            classes = [x["class"] for x in m["fault_details"]]
            check(classes == sorted(classes, key=["latching", "transient", "motion_stop",
                                                  "warning"].index),
                  "fault_details not most important first: %r" % classes)
        cmd_ms, valve_ms = safe_delay_ms(rig, start_s, inj_ns)
        safe_ms = max(cmd_ms, valve_ms or 0.0)
        check(safe_ms <= budget_ms + MARGIN_MS,
              "safe state %.1f ms after the fault (command %.1f, valve %s ms), allowed %d + %d ms"
              % (safe_ms, cmd_ms, valve_ms, budget_ms, MARGIN_MS))
        if transient:
            # Held all along: the hold never let the valve be driven before it latched.
            check(not any(m["valve_enable"] for m in sub.telemetry(mark)
                          if m["t_s"] > tel[0]["t_s"] - HOLD_MAX_S + 0.2),
                  "the valve was driven between the hold and the fault")
        time.sleep(0.5)
        end_s = rig.sim_status()["sim_time_s"]
        tip, pos = tip_excursion_mm(rig, start_s, end_s)
        check(tip <= TIP_BOUND_MM and pos <= PISTON_BOUND_MM,
              "the boom moved: tip %.2f mm, piston %.2f mm" % (tip, pos))
        st = rig.status()
        check(st["state"] == "fault" and (fault in st["faults"] or st["first_fault"] == fault),
              "status %s %s %r" % (st["state"], st["first_fault"], st["faults"]))
        check(ev[0].get("code"), "event without a code %r" % ev[0])
        rig.simc("clear")
        time.sleep(0.55)  # cause_settle_ms: the cause gone for 500 ms before an ack counts
        rec_s = ack_and_engage(rig, sub)
        sub.close()
        check(rig.stop_daemon() == 0, "exit code")
        check_sql_fault(rig, session, fault)
        summary(kind, fault, safe_ms, tip,
                "%s; spec %s; first %s; budget %d ms (%s); piston %.2f mm; back to damping %.1f s "
                "after clear+ack" % (reaction(fault), spec, first, budget_ms, why, pos, rec_s + 0.55))
    finally:
        sub.close()


def case_sensor_stall():
    """The position/force sensor silent for 0.1 s, as a stalled sensor node or bus is: HOLD within
    the 10 ms timeout, and DAMPING again by itself RESUME_SETTLE_S after the frames are back,
    nobody acknowledging (issue 19: availability)."""
    rig = new_rig("sensor_stall")
    rig.expect_timeouts = {"cyl_state_timeout"}
    sub = Subscriber(rig.socket)
    try:
        engage_settled(rig, sub)
        session = rig.status()["store"]["session_id"]
        mark = sub.mark()
        start_s, inj_ns = rig.inject("drop:cyl_state")
        time.sleep(0.1)
        rig.simc("clear")
        t_clear = time.monotonic()
        check_hold(sub, mark, "cyl_state_timeout", 3)
        cmd_ms, valve_ms = safe_delay_ms(rig, start_s, inj_ns)
        safe_ms = max(cmd_ms, valve_ms or 0.0)
        check(safe_ms <= 10 + MARGIN_MS, "safe state %.1f ms after the stall began" % safe_ms)
        # Back by itself: telemetry in DAMPING after the hold, no ack sent.
        tel = wait_for(lambda: (lambda t: [m for m in t if m["state"] == "damping" and
                                            any(x["state"] == "hold" for x in t if x["t_s"] < m["t_s"])])(
                           sub.telemetry(mark)), 3, "damping again after the hold")
        back_s = time.monotonic() - t_clear
        hold_msgs = [m for m in sub.telemetry(mark) if m["state"] == "hold"]
        hold_s = hold_msgs[-1]["t_s"] - hold_msgs[0]["t_s"]
        check(hold_s <= 0.1 + RESUME_SETTLE_S + 0.3,
              "held %.2f s for a 0.1 s stall (resume settle %.1f s)" % (hold_s, RESUME_SETTLE_S))
        time.sleep(0.5)
        st = rig.status()
        check(st["state"] == "damping" and st["first_fault"] == "none" and st["holds"] >= 1,
              "status after the stall %s %s holds %s" % (st["state"], st["first_fault"], st["holds"]))
        tip, pos = tip_excursion_mm(rig, start_s, rig.sim_status()["sim_time_s"])
        sub.close()
        check(rig.stop_daemon() == 0, "exit code")
        ev = rig.sql_events(session)
        seq = [(e["from"], e["to"]) for e in ev if e["kind"] == "state_changed"]
        check(("damping", "hold") in seq and seq[seq.index(("damping", "hold")) + 1:][:1] ==
              [("hold", "damping")], "SQLite state changes %r" % seq)
        t_hold = next(e["t_s"] for e in ev if e["kind"] == "state_changed" and e["to"] == "hold")
        check(not any(e["kind"] == "command" and e["name"] == "ack" and e["t_s"] > t_hold
                      for e in ev),
              "an ack in SQLite after the hold: nobody should have needed one")
        summary("sensor_stall", "cyl_state_timeout", safe_ms, tip,
                "HOLD, resumed by itself: drop:cyl_state for 0.1 s; held %.2f s; damping again "
                "%.2f s after the frames came back; 0 acks; piston %.2f mm" % (hold_s, back_s, pos))
    finally:
        sub.close()


# ---- The RT loop stalled ----

def case_loop_overrun():
    """SIGRTMIN through boomdampd --test-hooks: overrun_max + 10 cycles each stalled 4 periods."""
    rig = new_rig("overrun")
    sub = Subscriber(rig.socket)
    try:
        rig.damping_on()
        wait_state(sub, "damping")
        session = rig.status()["store"]["session_id"]
        time.sleep(0.5)
        overruns0 = rig.status()["overruns"]
        mark = sub.mark()
        st = rig.sim_status()
        t_sig = time.monotonic_ns()
        rig.signal(signal.SIGRTMIN)
        start_s = st["sim_time_s"] + (t_sig - st["mono_ns"]) * 1e-9
        overrun_max = 40  # the test config's [watchdog] (tests/ipc Rig.config_text)
        # That many stalled cycles, each 4 periods of busy wait and then up to one period until
        # the loop's next deadline in phase (it skips the missed ones).
        budget_ms = (overrun_max + 1) * (4 + 1) * 2.0
        wait_for(lambda: [e for e in sub.events(mark, "fault_raised") if e.get("fault") == "loop_overrun"],
                 3, "loop_overrun over IPC")
        # A transient: HOLD, not FAULT.
        check_hold(sub, mark, "loop_overrun", 3)
        cmd_ms, valve_ms = safe_delay_ms(rig, start_s, t_sig)
        safe_ms = max(cmd_ms, valve_ms or 0.0)
        check(safe_ms <= budget_ms + MARGIN_MS, "safe state %.0f ms after SIGRTMIN, allowed %.0f + %.0f"
              % (safe_ms, budget_ms, MARGIN_MS))
        time.sleep(0.5)
        d_over = rig.status()["overruns"] - overruns0
        check(d_over > overrun_max, "only %d overruns counted" % d_over)
        tip, pos = tip_excursion_mm(rig, start_s, rig.sim_status()["sim_time_s"])
        check(tip <= TIP_BOUND_MM and pos <= PISTON_BOUND_MM, "the boom moved: tip %.2f mm, piston %.2f mm" % (tip, pos))
        # The budget clears once the stalled cycles age out of its window (500 cycles): then
        # damping resumes by itself, without an ack, well within the 3 s hold.
        wait_for(lambda: [m for m in sub.telemetry(mark) if m["state"] == "damping"
                          and any(x["state"] == "hold" for x in sub.telemetry(mark)
                                  if x["t_s"] < m["t_s"])],
                 HOLD_MAX_S + 1, "damping again after the overrun hold")
        holds = [m for m in sub.telemetry(mark) if m["state"] == "hold"]
        hold_s = holds[-1]["t_s"] - holds[0]["t_s"]
        check(not any(m["state"] == "fault" for m in sub.telemetry(mark)), "an overrun burst latched")
        sub.close()
        check(rig.stop_daemon() == 0, "exit code")
        ev = rig.sql_events(session)
        seq = [(e["from"], e["to"]) for e in ev if e["kind"] == "state_changed"]
        check(("damping", "hold") in seq and ("hold", "damping") in seq, "SQLite %r" % seq)
        summary("loop_overrun", "loop_overrun", safe_ms, tip,
                "HOLD, resumed by itself: SIGRTMIN (--test-hooks): %d overruns; budget %.0f ms (%d "
                "stalled cycles of 10 ms); held %.2f s; 0 acks" % (d_over, budget_ms, overrun_max + 1,
                                                                 hold_s))
    finally:
        sub.close()


# ---- The HMI ----

def case_hmi_lost_jogging():
    """A panel jogs with heartbeats every 50 ms and then hangs (connection open, nothing sent):
    the spring base stops within the 200 ms heartbeat timeout (+ the jog ramp), damping goes
    on; releasing the jog and jogging again with heartbeats moves it again."""
    rig = new_rig("hmi_lost")
    sub = Subscriber(rig.socket, rate_hz=100)
    try:
        rig.damping_on()
        wait_state(sub, "damping")
        session = rig.status()["store"]["session_id"]
        # The daemon's clock: telemetry t_s counts from its start.
        t_a = time.monotonic()
        up = rig.status()["uptime_s"]
        t_b = time.monotonic()
        t0 = (t_a + t_b) / 2 - up
        j = Client(rig.socket)
        j.hello("jog-panel")
        rate = 0.02
        check(j.command("jog", rate_m_s=rate)["ok"], "jog")
        last_hb = time.monotonic()
        t_end = last_hb + 1.0
        while time.monotonic() < t_end:
            time.sleep(0.05)
            check(j.command("heartbeat")["ok"], "heartbeat")
            last_hb = time.monotonic()
        mark = sub.mark()
        time.sleep(1.2)  # the panel hangs
        tel = sub.telemetry(0)
        pts = [((m["t_s"] + t0) - last_hb, m["spring_base_m"]) for m in tel]
        moving = [(t, y) for t, y in pts if -0.5 < t < 0]
        check(len(moving) > 20, "no telemetry while jogging")
        v_jog = (moving[-1][1] - moving[0][1]) / (moving[-1][0] - moving[0][0])
        check(abs(v_jog - rate) < 0.3 * rate, "spring base moved at %.4f m/s while jogging at %.3f" % (v_jog, rate))
        after = [(t, y) for t, y in pts if t >= 0]
        y_final = after[-1][1]
        # The motion stops: the first sample from which on the spring base stays within 0.1 mm of
        # where it ends.
        t_stop = next(t for t, y in after if all(abs(y2 - y_final) < 1e-4 for t2, y2 in after if t2 >= t))
        # The stop begins: the rate falls below 90 % of the jog rate.
        t_brake = None
        for (ta, ya), (tb, yb) in zip(after, after[1:]):
            if tb > ta and (yb - ya) / (tb - ta) < 0.9 * rate:
                t_brake = ta
                break
        ev = [e for e in sub.events(mark, "fault_raised") if e.get("fault") == "hmi_heartbeat_lost"]
        check(ev, "hmi_heartbeat_lost did not reach the subscriber")
        check(t_brake is not None and t_brake <= 0.2 + MARGIN_MS / 1e3,
              "the spring base kept its rate for %s s after the last heartbeat" % t_brake)
        # A motion stop halts the spring base in the cycle of the fault (no jog ramp): standstill
        # within the 200 ms heartbeat timeout, plus this VM's margin.
        check(t_stop <= 0.2 + MARGIN_MS / 1e3, "the spring base stopped %.3f s after the last heartbeat" % t_stop)
        st = rig.status()
        check(st["state"] == "damping", "damping stopped: %s" % st["state"])
        # No tip bound here: damping goes on, and the piston follows the spring base to where it
        # stopped through the spring-damper (time constant d/c ~ 1.3 s) - by design. Reported:
        # the piston's speed in the last 0.2 s of the hang against its speed while jogging.
        v_pist_jog = statistics.mean(abs(m["piston_velocity_m_s"]) for m in tel
                                     if -0.3 < m["t_s"] + t0 - last_hb < 0)
        v_pist_end = statistics.mean(abs(m["piston_velocity_m_s"]) for m in tel
                                     if m["t_s"] + t0 - last_hb > 1.0)
        # Recovery: release the jog, jog again with heartbeats: it moves again.
        check(j.command("jog", rate_m_s=0.0)["ok"], "release")
        time.sleep(0.1)
        check(j.command("jog", rate_m_s=-rate)["ok"], "jog again")
        y_a = sub.latest()["spring_base_m"]
        for _ in range(10):
            time.sleep(0.05)
            j.command("heartbeat")
        y_b = sub.latest()["spring_base_m"]
        check(y_b < y_a - 0.003, "no motion after the jog was released and pressed again: %.4f m" % (y_b - y_a))
        j.command("jog", rate_m_s=0.0)
        j.close()
        sub.close()
        check(rig.stop_daemon() == 0, "exit code")
        sq = rig.sql_events(session)
        check(any(e["kind"] == "fault_raised" and e["fault"] == "hmi_heartbeat_lost" for e in sq), "not in SQLite")
        summary("hmi_lost_jogging", "hmi_heartbeat_lost", t_stop * 1e3, "- (follows the spring base)",
                "spring-base rate falls %.0f ms, spring base still %.0f ms after the last heartbeat "
                "(timeout 200 ms); piston %.1f -> %.1f mm/s (spring-damper lag); damping on; jogs "
                "again after release" % (t_brake * 1e3, t_stop * 1e3, v_pist_jog * 1e3,
                                         v_pist_end * 1e3))
    finally:
        sub.close()


def case_hmi_flood():
    """One client pipelines thousands of commands as fast as the socket takes them: every one is
    answered, the loop's overruns stay at this VM's own rate (a baseline window of the same
    length), and another subscriber's telemetry and another client's round trips are unaffected."""
    rig = new_rig("flood")
    sub = Subscriber(rig.socket, rate_hz=50)
    try:
        rig.damping_on()
        wait_state(sub, "damping")
        window_s = 3.0

        def measure(seconds):
            s0 = rig.status()
            m0 = sub.mark()
            rtts = []
            probe = Client(rig.socket)
            probe.hello("probe")
            t0 = time.monotonic()
            while time.monotonic() - t0 < seconds:
                t = time.monotonic()
                check(probe.command("heartbeat", timeout=3)["ok"], "probe")
                rtts.append((time.monotonic() - t) * 1e3)
                time.sleep(0.02)
            el = time.monotonic() - t0
            probe.close()
            s1 = rig.status()
            tel = [m["_rx"] for m in sub.telemetry(m0)]
            gaps = max(b - a for a, b in zip(tel, tel[1:])) if len(tel) > 1 else 99
            rtts.sort()
            return (s1["overruns"] - s0["overruns"], s1["cycles"] - s0["cycles"], el,
                    len(tel) / el, gaps, rtts[len(rtts) // 2], rtts[-1])

        base = measure(window_s)
        # The flood, from a process of its own (so that this one's probe and subscriber do not
        # share its interpreter): see flood_main.
        fp = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--flood", rig.socket,
                               "%.1f" % (window_s + 0.4)], stdout=subprocess.PIPE, text=True)
        t_f = time.monotonic()
        time.sleep(0.2)
        during = measure(window_s)
        out, _ = fp.communicate(timeout=60)
        flood_s = time.monotonic() - t_f
        check(fp.returncode == 0, "the flooder failed: %r" % out)
        n, n_answered = map(int, out.split())
        answered = [n_answered]
        check(n > 3000, "only %d commands sent" % n)
        check(answered[0] == n, "%d of %d flood commands answered" % (answered[0], n))
        d_base = base[0]
        d_over, c_over, el_d = during[0], during[1], during[2]
        margin = max(2, c_over // 100)  # as tests/ipc slow_client: this VM's stray overruns
        check(d_over <= d_base + margin, "%d overruns during the flood, %d without (margin %d)"
              % (d_over, d_base, margin))
        check(c_over > 0.98 * 500 * (el_d - 0.3), "the loop ran %d cycles in %.1f s" % (c_over, el_d))
        check(during[3] > 0.9 * 50 and during[4] < 0.25, "the subscriber got %.1f Hz, gap %.3f s" % during[3:5])
        check(base[3] > 0.9 * 50, "the subscriber got %.1f Hz without the flood" % base[3])
        # Another panel's heartbeats keep within the 200 ms heartbeat timeout (50 ms margin): a
        # flood elsewhere must not stop an operator's jog.
        check(during[6] < 150, "another client's heartbeat round trip up to %.0f ms during the flood"
              % during[6])
        st = rig.status()
        check(st["state"] == "damping", "state %s" % st["state"])
        sub.close()
        check(rig.stop_daemon() == 0, "exit code")
        summary("hmi_flood", "- (none: control unaffected)", "-", "-",
                "%d commands answered in %.1f s; overruns %d vs %d baseline in %.0f s; subscriber %.0f Hz "
                "max gap %.0f ms; another client's heartbeat p50 %.1f ms, max %.1f ms (%.1f / %.1f without)"
                % (n, flood_s, d_over, d_base, window_s, during[3], during[4] * 1e3, during[5], during[6],
                   base[5], base[6]))
    finally:
        sub.close()


# ---- The daemon's process ----

def case_kill9(reps=10):
    """kill -9 while damping, reps times on one simulator: the simulated valve goes neutral by
    its own 50 ms timeout after the last command frame (+ one 2 ms simulator tick), the HMI's
    connection closes, the boom holds; restarted, the daemon closes the killed session as
    aborted and damps again."""
    rig = new_rig("kill9")
    gaps, tips, fails, retried = [], [], [], 0
    sessions = []
    for i in range(reps):
        if i:
            rig.start_daemon()
        for attempt in (1, 2):
            sub = Subscriber(rig.socket)
            try:
                engage_settled(rig, sub, 0.3)  # re-engages after this VM's stray sensor timeouts
                sessions.append(rig.status()["store"]["session_id"])
                v0 = rig.sim_status()["valve"]
                check(v0["state"] == "active", "valve not active before the kill: %r" % v0)
                t_kill_s = rig.sim_status()["sim_time_s"]
                lat0 = rig.sim_status()["loop"]["max_lateness_us"]
                rig.kill9()
                check(sub.closed_within(2), "the HMI's connection stayed open")
                v = wait_for(lambda: (lambda v: v if v["timeout_neutral_count"] > v0["timeout_neutral_count"] else None)(
                    rig.sim_status()["valve"]), 2, "the valve's timeout")
                gap = (v["timeout_neutral_mono_ns"] - v["last_valid_cmd_mono_ns"]) / 1e6
                time.sleep(0.4)
                st = rig.sim_status()
                tip, pos = tip_excursion_mm(rig, t_kill_s, st["sim_time_s"])
                # The simulator's worst tick lateness is a lifetime maximum: a new one above 1 ms
                # in this repetition means its own loop was late (this VM), which is retried once.
                late = st["loop"]["max_lateness_us"] > max(lat0, 1000)
                # The valve's 50 ms timeout, checked at the simulator's 2 ms ticks (one tick of
                # tolerance), plus 1 ms for that tick's own wake-up at SCHED_FIFO.
                ok = gap <= 50 + 2 + 1 and v["neutral_reason"] == "timeout" and tip <= TIP_BOUND_MM
                if not ok and attempt == 1 and late:
                    retried += 1
                    rig.start_daemon()
                    continue
                gaps.append(gap)
                tips.append(tip)
                if not ok:
                    fails.append("rep %d: neutral %.1f ms after the last command (%s), tip %.2f mm"
                                 % (i + 1, gap, v["neutral_reason"], tip))
                break
            finally:
                sub.close()
    rig.start_daemon()
    check(rig.stop_daemon() == 0, "exit code of the last start")
    rows = dict(rig.sql("SELECT id, end_reason FROM sessions"))
    bad = [s for s in sessions if rows.get(s) != "aborted"]
    check(not bad, "killed sessions not closed as aborted: %r" % [(s, rows.get(s)) for s in bad])
    check(rig.sql("PRAGMA integrity_check") == [("ok",)], "integrity")
    g = sorted(gaps)
    line = ("n %d, neutral after the last command min %.1f / median %.1f / max %.1f ms, failures %d, "
            "retried (simulator late) %d, tip max %.2f mm" % (len(g), g[0], statistics.median(g), g[-1],
                                                             len(fails), retried, max(tips)))
    print("kill -9: " + line)
    for f_ in fails:
        print("  FAIL " + f_)
    summary("kill9", "- (valve timeout in the simulator)", "%.0f (max %.0f)" % (statistics.median(g), g[-1]),
            max(tips), line)
    check(not fails, "%d of %d repetitions failed" % (len(fails), len(g)))


# 2000 unanswered commands at a time: far past the daemon's per-client backlog (64), so that the
# flooder is held back on its own socket. Before that backpressure existed this backlog delayed
# other clients' telemetry by 0.3-0.45 s (found by this case, fixed in daemon/ipc/src/server.cpp).
WINDOW = int(os.environ.get("FLOOD_WINDOW", "2000"))


def flood_main(path, seconds):
    """The flooding client: pipelined commands in 16 kB writes, as fast as the socket takes them,
    for `seconds`; a thread reads the replies. At most WINDOW unanswered: the daemon drops a
    client whose unread replies pass 4 x client_queue_bytes (bounded memory), and a Python
    reader is slower than the daemon's writer. Prints "sent answered"."""
    import struct
    sent, answered = [0], [0]
    stop = threading.Event()
    f = Client(path)
    f.hello("flooder")

    def reader():
        while not (stop.is_set() and answered[0] >= sent[0]):
            try:
                m = f.recv(5)
            except EOFError:
                return
            if m is None:
                return
            if m["type"] == "reply":
                answered[0] += 1

    rd = threading.Thread(target=reader)
    rd.start()
    kinds = ["heartbeat", "heartbeat", "fly", "unsubscribe"]
    i = 0
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        batch = b""
        while len(batch) < 16384:
            p = json.dumps({"v": 1, "type": "command", "id": 1000 + i, "cmd": kinds[i % 4]}).encode()
            batch += struct.pack("<I", len(p)) + p
            i += 1
        f.send_raw(batch)
        sent[0] = i
        while sent[0] - answered[0] > WINDOW and time.monotonic() < t_end:
            time.sleep(0.001)
    stop.set()
    rd.join(30)
    print(sent[0], answered[0])
    return 0


def case_sigterm():
    """SIGTERM while damping: valve to hold (enable 0, not the valve's timeout), exit 0, the
    session ended clean in SQLite, the HMI's connection closed."""
    rig = new_rig("sigterm")
    sub = Subscriber(rig.socket)
    try:
        rig.damping_on()
        wait_state(sub, "damping")
        session = rig.status()["store"]["session_id"]
        time.sleep(0.3)
        v0 = rig.sim_status()["valve"]
        st = rig.sim_status()
        t_sig = time.monotonic_ns()
        rig.signal(signal.SIGTERM)
        start_s = st["sim_time_s"] + (t_sig - st["mono_ns"]) * 1e-9
        rc = rig.daemon.wait(15)
        check(rc == 0, "exit %d" % rc)
        check(sub.closed_within(2), "the HMI's connection stayed open")
        cmd_ms, valve_ms = safe_delay_ms(rig, start_s, t_sig)
        v = rig.sim_status()["valve"]
        # Put to hold by the daemon's last command (enable 0), not by the valve's own timeout: the
        # neutral episode began within a 2 ms tick (+ 2 ms) of the last valid command frame, and no
        # timeout took an active valve to neutral. (Once the daemon is gone, the valve reports
        # "timeout" as the reason it stays neutral: that is not an episode of its own.)
        check(v["timeout_neutral_count"] == v0["timeout_neutral_count"] and
              v["neutral_since_s"] is not None and v["neutral_since_s"] <= v["last_valid_cmd_s"] + 0.004,
              "the valve was not put to hold by the daemon: %r" % v)
        time.sleep(0.3)
        tip, pos = tip_excursion_mm(rig, start_s, rig.sim_status()["sim_time_s"])
        check(tip <= TIP_BOUND_MM, "tip %.2f mm" % tip)
        s = rig.sql("SELECT end_reason, ended_unix_s IS NOT NULL FROM sessions WHERE id = ?", (session,))
        check(s == [("clean", 1)], "session %r" % s)
        summary("sigterm", "- (clean stop)", max(cmd_ms, valve_ms or 0), tip,
                "exit 0, valve hold %.0f ms after SIGTERM, session end_reason clean" % max(cmd_ms, valve_ms or 0))
    finally:
        sub.close()


# ---- The session store ----

def store_alarm(sub, mark, what, timeout_s=5):
    return wait_for(lambda: next((m for m in sub.telemetry(mark) if not m["store"]["ok"] and what in m["store"]["error"]), None),
                    timeout_s, "telemetry with the store alarm (%s)" % what)


def check_control_continues(rig, sub, mark, seconds=1.0):
    c0 = rig.status()["cycles"]
    time.sleep(seconds)
    st = rig.status()
    check(st["state"] == "damping", "control stopped: %s" % st["state"])
    check(st["cycles"] - c0 > 0.9 * 500 * seconds, "the loop ran %d cycles" % (st["cycles"] - c0))
    r = rig.command("set", c_N_per_m=1.05e6)
    check(r["ok"] and r["persisted"] is False, "a change while the store fails: %r" % r)


def case_db_locked():
    rig = new_rig("db_locked")
    sub = Subscriber(rig.socket, rate_hz=20)
    try:
        rig.damping_on()
        session = rig.status()["store"]["session_id"]
        mark = sub.mark()
        con = sqlite3.connect(rig.db, timeout=5, isolation_level=None)
        con.execute("BEGIN EXCLUSIVE")
        t = time.monotonic()
        m = store_alarm(sub, mark, "locked")
        t_alarm = m["_rx"] - t
        check_control_continues(rig, sub, mark)
        con.execute("COMMIT")
        con.close()
        wait_for(lambda: rig.status()["store"]["ok"], 5, "the store to recover")
        check(rig.command("set", c_N_per_m=1.1e6)["persisted"] is True, "not persisted after the lock")
        sub.close()
        check(rig.stop_daemon() == 0, "exit code")
        kinds = [e["kind"] for e in rig.sql_events(session)]
        check("store_error" in kinds and "store_recovered" in kinds, "store events %r" % kinds)
        check(rig.sql("SELECT COUNT(*) FROM events WHERE session = ? AND new_value = 1.05e6", (session,))[0][0] == 1,
              "the change made during the lock was lost")
        summary("db_locked", "store alarm 'locked'", "-", "-",
                "alarm over IPC %.0f ms after the lock; damping went on; store_error + store_recovered "
                "in SQLite, the change made meanwhile kept" % (t_alarm * 1e3))
    finally:
        sub.close()


def mount_tmpfs(path, opts):
    os.makedirs(path, exist_ok=True)
    subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "boomdamp-faults", path], check=True)


def umount(path):
    subprocess.run(["umount", "-l", path], check=False)


def case_db_full():
    """The store's file system fills up (a 4 MB tmpfs, filled by a file): the alarm reaches the
    HMI, damping goes on, rows wait in memory; the filler removed, the store catches up and logs
    what happened."""
    rig = new_rig("db_full", start=False)
    state = os.path.dirname(rig.db)
    mount_tmpfs(state, "size=4m,mode=0755")
    sub = None
    try:
        rig.start_daemon()
        sub = Subscriber(rig.socket, rate_hz=20)
        rig.damping_on()
        session = rig.status()["store"]["session_id"]
        time.sleep(0.3)
        mark = sub.mark()
        filler = os.path.join(state, "filler")
        t = time.monotonic()
        with open(filler, "wb") as fh:
            try:
                while True:
                    fh.write(b"\0" * 65536)
                    fh.flush()
            except OSError:
                pass
        m = store_alarm(sub, mark, "full", 10)
        t_alarm = m["_rx"] - t
        check_control_continues(rig, sub, mark)
        os.unlink(filler)
        wait_for(lambda: rig.status()["store"]["ok"], 10, "the store to recover")
        sub.close()
        check(rig.stop_daemon() == 0, "exit code")
        ev = rig.sql_events(session)
        kinds = [e["kind"] for e in ev]
        check("store_error" in kinds and "store_recovered" in kinds, "store events %r" % kinds)
        err = next(e for e in ev if e["kind"] == "store_error")
        check("full" in (err["reason"] or ""), "store_error %r" % err)
        check(rig.sql("PRAGMA integrity_check") == [("ok",)], "integrity")
        rows = rig.sql("SELECT t_s FROM telemetry WHERE session = ? ORDER BY seq", (session,))
        gap = max(b[0] - a[0] for a, b in zip(rows, rows[1:]))
        check(gap < 0.05, "telemetry gap %.3f s across the full disk" % gap)
        summary("db_full", "store alarm 'full'", "-", "-",
                "alarm over IPC %.0f ms after the disk filled; damping went on; store_error '%s' + "
                "store_recovered; no telemetry row lost (largest gap %.0f ms)" % (t_alarm * 1e3, err["reason"], gap * 1e3))
    finally:
        if sub:
            sub.close()
        if rig.daemon is not None and rig.daemon.poll() is None:
            rig.daemon.kill()
            rig.daemon.wait()
        umount(state)


def case_db_unwritable():
    """The store's directory is on a read-only file system when the daemon starts: the alarm
    reaches the HMI, the daemon damps without it; remounted writable, the store opens, the
    session starts and what happened meanwhile is in it."""
    rig = new_rig("db_unwritable", start=False)
    state = os.path.dirname(rig.db)
    mount_tmpfs(state, "size=4m,mode=0755,ro")
    sub = None
    try:
        rig.start_daemon(wait_ready=False)
        wait_for(lambda: os.path.exists(rig.socket), 15, "the socket")
        wait_for(lambda: rig.status()["sensors_ready"], 10, "sensors")
        sub = Subscriber(rig.socket, rate_hz=20)
        st = store_alarm(sub, 0, "", 5)["store"]
        check(rig.status()["store"]["session_id"] in (0, None), "a session in a read-only dir?")
        rig.damping_on()
        check_control_continues(rig, sub, 0)
        t = time.monotonic()
        subprocess.run(["mount", "-o", "remount,rw", state], check=True)
        wait_for(lambda: rig.status()["store"]["ok"] and rig.status()["store"]["session_id"], 10, "the store to open")
        t_rec = time.monotonic() - t
        session = rig.status()["store"]["session_id"]
        sub.close()
        check(rig.stop_daemon() == 0, "exit code")
        ev = rig.sql_events(session)
        check(any(e["kind"] == "state_changed" and e["to"] == "damping" for e in ev),
              "the damping on from before the store opened is not in SQLite: %r" % [e["kind"] for e in ev])
        check(rig.sql("SELECT COUNT(*) FROM events WHERE new_value = 1.05e6")[0][0] == 1,
              "the change made while unwritable was lost")
        kinds = sorted({e["kind"] for e in ev})
        summary("db_unwritable", "store alarm '%s'" % st["error"].split(": ")[-1], "-", "-",
                "damping without the store; remounted rw: open %.1f s later, the session has the earlier "
                "events (%s)" % (t_rec, ", ".join(kinds)))
    finally:
        if sub:
            sub.close()
        if rig.daemon is not None and rig.daemon.poll() is None:
            rig.daemon.kill()
            rig.daemon.wait()
        umount(state)


# ---- The config ----

def config_variants(assets):
    """(what, text or None for a missing file, what the one line must name): the key; for a
    file that is missing or not TOML, which has no key to name, the file (and line:column)."""
    base = open(os.path.join(assets, "config", "boomdampd.toml")).read()

    def sub_(old, new):
        check(old in base, old)
        return base.replace(old, new, 1)

    return [
        ("missing file", None, "cannot open"),
        ("bad TOML syntax", base + "\n[loop\n", "boomdampd.toml"),
        ("duplicate key", sub_("rate_hz = 500", "rate_hz = 500\nrate_hz = 400"), "rate_hz"),
        ("unknown table", base + "\n[bogus]\nx = 1\n", "'bogus'"),
        ("unknown key", sub_("[loop]\n", "[loop]\nrate = 500\n"), "'loop.rate'"),
        ("unknown key (controller section)", sub_("[spring_damper]\n", "[spring_damper]\nk = 1\n"), "'spring_damper.k'"),
        ("table is a value", base.replace("[loop]\nrate_hz = 500", "loop = 5"), "'loop'"),
        ("string for a number", sub_("rate_hz = 500", 'rate_hz = "500"'), "'loop.rate_hz'"),
        ("number for a bool", base + "\n[store]\nenabled = 1\n", "'store.enabled'"),
        ("float for an integer", base + "\n[store]\nbatch_interval_ms = 1.5\n", "'store.batch_interval_ms'"),
        ("number for a string", base + "\n[ipc]\nsocket_group = 5\n", "'ipc.socket_group'"),
        ("string for a string array", base + '\n[ipc]\noperator_groups = "x"\n', "'ipc.operator_groups'"),
        ("strings for an integer array", base + '\n[ipc]\noperator_uids = ["a"]\n', "'ipc.operator_uids'"),
        ("string for a number array", sub_("command = [-1.0, -0.5, -0.03, 0.04, 0.5, 1.0]", 'command = "x"'), "'valve_curve.command'"),
        ("out of range: loop", sub_("rate_hz = 500", "rate_hz = 10"), "'loop.rate_hz'"),
        ("out of range: controller", sub_("c_N_per_m = 9.3e5", "c_N_per_m = 1e12"), "'spring_damper.c_N_per_m'"),
        ("non-finite", sub_("c_N_per_m = 9.3e5", "c_N_per_m = nan"), "'spring_damper.c_N_per_m'"),
        ("out of range: watchdog number", base + "\n[watchdog]\nforce_max_abs_N = 1\n", "'watchdog.force_max_abs_N'"),
        ("out of range: watchdog count", base + "\n[watchdog]\noverrun_max = 2000000\n", "'watchdog.overrun_max'"),
        ("out of range: watchdog time", base + "\n[watchdog]\nhmi_heartbeat_timeout_ms = -1\n", "'watchdog.hmi_heartbeat_timeout_ms'"),
        ("out of range: supervisor", base + "\n[supervisor]\ncause_settle_ms = 1e6\n", "'supervisor.cause_settle_ms'"),
        ("out of range: ipc", base + "\n[ipc]\nmax_clients = 0\n", "'ipc.max_clients'"),
        ("out of range: store", base + "\n[store]\nbusy_timeout_ms = 99999\n", "'store.busy_timeout_ms'"),
        ("telemetry faster than the loop", base + "\n[telemetry]\nrate_hz = 900\n", "'telemetry.rate_hz'"),
        ("store faster than telemetry", base + "\n[store]\ntelemetry_rate_hz = 500\n", "'store.telemetry_rate_hz'"),
        ("valve curve lengths differ", sub_("opening = [-0.874508,", "opening = [0.1, -0.874508,"), "'valve_curve.opening'"),
        ("valve curve too short", sub_("command = [-1.0, -0.5, -0.03, 0.04, 0.5, 1.0]\nopening = [-0.874508, -0.423731, 0.0, 0.0, 0.490984, 1.024663]",
                                       "command = [0.0]\nopening = [0.0]"), "'valve_curve.command'"),
        ("relative socket path", base + '\n[ipc]\nsocket_path = "x.sock"\n', "'ipc.socket_path'"),
        ("relative store path", base + '\n[store]\npath = "x.db"\n', "'store.path'"),
        ("bad tcp_role", base + '\n[ipc]\ntcp_role = "boss"\n', "'ipc.tcp_role'"),
        ("tcp_listen not HOST:PORT", base + '\n[ipc]\ntcp_listen = "localhost"\ntcp_token = "0123456789abcdef"\n', "'ipc.tcp_listen'"),
        ("tcp_listen beyond loopback", base + '\n[ipc]\ntcp_listen = "10.0.0.1:7420"\ntcp_token = "0123456789abcdef"\n', "'ipc.tcp_listen'"),
        ("tcp token too short", base + '\n[ipc]\ntcp_listen = "127.0.0.1:7420"\ntcp_token = "short"\n', "'ipc.tcp_token'"),
        ("limits crossed", sub_("c_min_N_per_m = 3.0e5", "c_min_N_per_m = 7.0e6"), "c_min_N_per_m"),
        ("bus overloaded", sub_("rate_hz = 500", "rate_hz = 1000"), "loop.rate_hz"),
    ]


def case_config_broken():
    d = tempfile.mkdtemp(prefix="boomdamp-faults-config-")
    results = []
    try:
        for what, text, key in config_variants(ASSETS):
            path = os.path.join(d, "boomdampd.toml")
            if os.path.exists(path):
                os.unlink(path)
            if text is not None:
                with open(path, "w") as f:
                    f.write(text)
            p = subprocess.run([f"{BIN}/boomdampd", "--config", path, "--no-rt", "--no-store",
                                "--socket", os.path.join(d, "d.sock"), "--bus", "udp:239.255.9.9:40999",
                                "--duration", "0.2"], capture_output=True, text=True, timeout=20)
            lines = [l for l in p.stderr.splitlines() if l.strip()]
            ok = p.returncode == 2 and len(lines) == 1 and key in lines[0]
            results.append((what, ok, p.returncode, lines))
            print("%-4s %-34s exit %d: %s" % ("ok" if ok else "FAIL", what, p.returncode,
                                              lines[0] if len(lines) == 1 else lines))
    finally:
        shutil.rmtree(d, ignore_errors=True)
    bad = [r for r in results if not r[1]]
    check(not bad, "%d config variants not refused with exit 2 and one line naming the key: %r"
          % (len(bad), [(r[0], r[2], r[3]) for r in bad]))
    summary("config_broken", "- (exit 2)", "-", "-",
            "%d variants, each exit 2 with one line naming the key" % len(results))


# ---- Running ----

CASES = {k: (lambda k=k, s=s, f=f, b=b, w=w: sensor_case(k, s, f, b, w)) for k, s, f, b, w in SENSOR_FAULTS}
CASES.update({
    "sensor_stall": case_sensor_stall,
    "loop_overrun": case_loop_overrun,
    "hmi_lost_jogging": case_hmi_lost_jogging,
    "hmi_flood": case_hmi_flood,
    "kill9": case_kill9,
    "sigterm": case_sigterm,
    "db_locked": case_db_locked,
    "db_full": case_db_full,
    "db_unwritable": case_db_unwritable,
    "config_broken": case_config_broken,
})


def run(name, fn):
    """One case, again (up to three attempts) if it failed after the simulator's own frames were
    late. The CI run of stop 23 saw hmi_lost_jogging fail twice in a row on cyl_state_timeout
    raised and cleared 0.4 ms later, with the simulator's loop on time: the daemon's loop had
    been kept from running long enough that its per-cycle receive budget left the newest sensor
    frames in the socket (fixed in DaemonLoop::cycle, unit test DaemonLoop.AStalledLoop...). A
    stall of this shared VM can still delay the simulator itself; a failure without that
    evidence fails at once."""
    attempts = 3
    for attempt in range(1, attempts + 1):
        n0 = len(RIGS)
        ok = False
        try:
            fn()
            ok = True
            return True
        except (Fail, AssertionError) as e:
            late = [l for r in RIGS[n0:] for l in late_frames(r)]
            if attempt < attempts and late:
                print("attempt %d of %s failed (%s) after late simulator frames:\n  %s\nretrying"
                      % (attempt, name, e, "\n  ".join(str(x) for x in late[:4])))
                continue
            print("FAIL %s: %s" % (name, e), file=sys.stderr)
            return False
        finally:
            for r in RIGS[n0:]:
                r.close(ok)
            del RIGS[n0:]
    return False


def main():
    global BIN, ASSETS
    if len(sys.argv) < 4:
        print(__doc__, file=sys.stderr)
        return 2
    if sys.argv[1] == "--flood":
        return flood_main(sys.argv[2], float(sys.argv[3]))
    BIN, ASSETS, what = sys.argv[1:4]
    if what == "--list":
        print("\n".join(CASES))
        return 0
    if os.geteuid() != 0:
        print("SKIP: needs root (roles, tmpfs mounts)")
        return 77
    for tool, package in (("setpriv", "util-linux"), ("chrt", "util-linux"), ("mount", "mount")):
        if shutil.which(tool) is None:
            # Root but the tool is missing: an install step is missing, not a reason to skip.
            print(f"FAIL: {tool} not found: install the Debian package {package} (scripts/deps)",
                  file=sys.stderr)
            return 1
    if what == "--table":
        failed = [n for n, fn in CASES.items() if not run(n, fn)]
        print("\n| kind | fault | safe state (ms) | tip excursion (mm) | notes |\n|---|---|---|---|---|")
        for row in SUMMARY:
            print("| %s | %s | %s | %s | %s |" % row)
        print("\n%d cases, %d failed %s" % (len(CASES), len(failed), failed))
        return 1 if failed else 0
    if what not in CASES:
        print(__doc__, file=sys.stderr)
        return 2
    fn = CASES[what]
    if what == "kill9" and "--reps" in sys.argv:
        reps = int(sys.argv[sys.argv.index("--reps") + 1])
        fn = lambda: case_kill9(reps)  # noqa: E731
    if not run(what, fn):
        return 1
    print("ok faults.%s" % what)
    return 0


if __name__ == "__main__":
    sys.exit(main())
