"""The rig of the injected-fault suite: tests/ipc's rig (boomdamp-sim serve + boomdampd with its
SQLite store and IPC socket, roles, the protocol client) with what tests/integration's rig adds
(the simulator's fault injection and ground truth, the daemon's own frame log), and the
measurements every case makes: when the valve reached its safe state, how far the boom's tip
moved, what an IPC subscriber (the HMI) saw, what SQLite recorded."""
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "ipc"))
sys.path.insert(0, os.path.join(HERE, "..", "integration"))
import ipc_integration as ipc  # noqa: E402
from bus_integration import parse_commands  # noqa: E402

Client, Fail, check, wait_for = ipc.Client, ipc.Fail, ipc.check, ipc.wait_for


class Subscriber:
    """An IPC client subscribed to telemetry and events, collecting on a thread: what the cab
    display sees. Each message gets the test's monotonic receive time as "_rx"."""

    def __init__(self, socket_path, rate_hz=100, name="fault-watch"):
        self.c = Client(socket_path)
        check(self.c.hello(name)["type"] == "welcome", "subscriber hello")
        check(self.c.command("subscribe", rate_hz=rate_hz)["ok"], "subscribe")
        self.messages = []
        self.lock = threading.Lock()
        self.stop_ = threading.Event()
        self.th = threading.Thread(target=self._run, daemon=True)
        self.th.start()

    def _run(self):
        while not self.stop_.is_set():
            try:
                m = self.c.recv(0.2)
            except (EOFError, OSError):
                return
            if m is not None:
                m["_rx"] = time.monotonic()
                with self.lock:
                    self.messages.append(m)

    def mark(self):
        with self.lock:
            return len(self.messages)

    def since(self, mark=0, type_=None):
        with self.lock:
            return [m for m in self.messages[mark:] if type_ is None or m["type"] == type_]

    def events(self, mark=0, kind=None):
        return [m for m in self.since(mark, "event") if kind is None or m["kind"] == kind]

    def telemetry(self, mark=0):
        return self.since(mark, "telemetry")

    def latest(self):
        tel = self.telemetry()
        return tel[-1] if tel else None

    def closed_within(self, timeout_s):
        """True if the daemon closed the connection (the reading thread saw EOF) in time."""
        self.th.join(timeout_s)
        return not self.th.is_alive()

    def close(self):
        self.stop_.set()
        self.th.join(2)
        self.c.close()


class FaultRig(ipc.Rig):
    """ipc.Rig whose daemon also writes its frames (candump -L), its events (JSON lines) and
    takes --test-hooks; `extra` are further daemon arguments."""

    HOOKS = ["--test-hooks"]

    def __init__(self, bin_dir, assets, name, extra=(), **kw):
        self.extra = list(extra)
        self.starts = 0
        super().__init__(bin_dir, assets, name, **kw)

    def start_daemon(self, wait_ready=True):
        self.starts += 1
        n = self.starts
        self.daemon_log = os.path.join(self.dir, "daemon%d.err" % n)
        self.record = os.path.join(self.dir, "record%d.log" % n)
        self.events_path = os.path.join(self.dir, "events%d.jsonl" % n)
        self.daemon = subprocess.Popen(
            [f"{self.bin}/boomdampd", "--config", self.config, "--bus", self.url,
             "--status-json", self.status_json, "--record", self.record,
             "--events", self.events_path, *self.HOOKS, *self.extra],
            preexec_fn=ipc.die_with_parent, stdout=subprocess.DEVNULL, stderr=open(self.daemon_log, "w"))
        if wait_ready:
            wait_for(lambda: self.ready(), 15, "boomdampd with fresh sensors")
            wait_for(lambda: self.acknowledged(), 10, "boomdampd in standby")

    # ---- the simulator ----
    def simc(self, line):
        reply = self.sim_cmd(line)
        check(not reply.startswith("error"), "sim '%s': %s" % (line, reply))
        return reply

    def sim_status(self):
        return json.loads(self.simc("status"))

    def inject(self, spec):
        """Injects a fault now; returns (sim time it began, the same moment on CLOCK_MONOTONIC)."""
        self.simc(spec)
        st = self.sim_status()
        active = [f["spec"] for f in st["faults"] if f["active"]]
        check(active, "the fault %s is not active in the simulator: %r" % (spec, st["faults"]))
        m = re.search(r"@([-0-9.eE]+)", active[-1])
        check(m, "no start time in %r" % active[-1])
        start_s = float(m.group(1))
        mono_ns = st["mono_ns"] - (st["sim_time_s"] - start_s) * 1e9
        return start_s, mono_ns

    def truth_rows(self):
        rows = []
        try:
            lines = open(self.truth).read().splitlines()
        except OSError:
            return rows
        if not lines:
            return rows
        head = lines[0].split(",")
        for line in lines[1:]:
            p = line.split(",")
            if len(p) == len(head):
                try:
                    rows.append({k: float(v) for k, v in zip(head, p)})
                except ValueError:
                    pass
        return rows

    # ---- the daemon ----
    def command(self, cmd, **args):
        c = Client(self.socket)
        c.hello("fault-suite")
        try:
            return c.command(cmd, **args)
        finally:
            c.close()

    def damping_on(self, timeout_s=8):
        """Acknowledge and engage, pressing again as an operator would while a cause settles
        (the supervisor refuses an ack until the causes have been gone for cause_settle_ms)."""
        deadline = time.monotonic() + timeout_s
        last = None
        while time.monotonic() < deadline:
            st = self.status()["state"]
            if st == "damping":
                return
            # FAULT, and DEGRADED back to both sources: an ack; STANDBY (or an ack's result): on.
            ack = st in ("fault", "degraded")
            last = self.command("ack" if ack else "damping", **({} if ack else {"on": True}))
            time.sleep(0.05 if last.get("ok") else 0.2)
        raise Fail("not back to damping within %.0f s; last reply %r, status %r"
                   % (timeout_s, last, self.status()))

    def valve_commands(self):
        """(monotonic s, enable, u) of every VALVE_CMD this daemon sent."""
        # The log's stamps are wall clock (CLOCK_MONOTONIC + an offset the daemon took at start):
        # back to CLOCK_MONOTONIC with the offset now (NTP slews < 0.5 ms/s).
        off = time.time() - time.monotonic()
        try:
            return [(t - off, en, u) for t, en, u in parse_commands(open(self.record).read())]
        except OSError:
            return []

    def sql_events(self, session=None):
        q = ("SELECT id, session, t_s, kind, state_from, state_to, fault, request, reason, name, "
             "detail FROM events")
        rows = self.sql(q + (" WHERE session = ?" if session else "") + " ORDER BY id",
                        (session,) if session else ())
        keys = ["id", "session", "t_s", "kind", "from", "to", "fault", "request", "reason", "name",
                "detail"]
        return [dict(zip(keys, r)) for r in rows]

    def signal(self, sig):
        self.daemon.send_signal(sig)

    def kill9(self):
        os.kill(self.daemon.pid, signal.SIGKILL)
        self.daemon.wait(10)


def safe_delay_ms(rig, start_s, inject_mono_ns, wait_s=3.0):
    """When the fault's cause met the safe state, in ms after the injection, as
    (command_ms, valve_ms): the first VALVE_CMD the daemon sent with enable 0 (its frame log,
    CLOCK_MONOTONIC), and the simulated valve's neutral episode (sim time). Either may be 0 when
    the cause itself put the valve neutral (valve_fault, valve_silent)."""
    t_inj = inject_mono_ns * 1e-9

    def cmd_off():
        for t, en, _u in rig.valve_commands():
            if t >= t_inj - 0.002 and en == 0:
                return (t - t_inj) * 1e3
        return None

    c = wait_for(lambda: cmd_off() is not None, wait_s, "a VALVE_CMD with enable 0 after the fault")
    c = cmd_off()
    v = rig.sim_status()["valve"]
    check(v["state"] != "active", "the simulated valve is still active: %r" % v)
    valve_ms = max(0.0, (v["neutral_since_s"] - start_s) * 1e3) if v["neutral_since_s"] is not None else None
    return max(0.0, c), valve_ms


def tip_excursion_mm(rig, t0_s, t1_s, ref_window_s=1.5):
    """How far the tip (and the piston) went over [t0, t1] (sim time) beyond the range it swept
    in the ref_window_s before t0, from truth.csv, in mm. A boom at rest sweeps nothing, so this is
    its excursion from where it was; on the default plant damping on holds a small limit cycle
    (tip +-3-4 mm at the first mode, issue 14's seal friction and valve play) and what counts is
    what the fault adds to it. 1.5 s covers more than one period of the 0.8 Hz first mode."""
    rows = rig.truth_rows()
    ref = [r for r in rows if t0_s - ref_window_s <= r["t_s"] < t0_s]
    win = [r for r in rows if t0_s <= r["t_s"] <= t1_s]
    check(ref and win, "truth.csv does not cover [%.2f, %.2f] s (%d rows)" % (t0_s, t1_s, len(rows)))

    def beyond(key):
        lo, hi = min(r[key] for r in ref), max(r[key] for r in ref)
        return max(max(0.0, r[key] - hi, lo - r[key]) for r in win) * 1e3

    return beyond("tip_z_m"), beyond("piston_position_m")
