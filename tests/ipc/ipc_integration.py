#!/usr/bin/env python3
"""Issue 5 with real processes. boomdamp-sim serve plays the machine on a UDP multicast bus on
loopback, boomdampd damps it and serves its IPC socket, boomdampctl talks to it as root (the
technician), through setpriv as an operator and as a user without a role, and a Python client of
its own speaks the protocol from shared/ipc/include/boomdamp/ipc/protocol.hpp byte for byte. The
session is then read back from SQLite with Python's sqlite3, independent of the daemon's code.

usage: ipc_integration.py BIN_DIR ASSETS CASE      (CASE: session, protocol, slow_client, jog,
                                                   kill9, store_locked,
                                                   crash_cycles)
Every case uses its own multicast group, port and temp dir, bounds every wait, and stops what it
started. On failure the temp dir is kept and the daemon's log tail printed. A case that failed
after the daemon saw sensor timeouts it was not given (the simulator's frames late: machine load)
is run once more, and must then pass.
"""
import json
import math
import os
import random
import re
import shutil
import signal
import socket
import sqlite3
import struct
import subprocess
import sys
import tempfile
import threading
import time
import tomllib

# Roles (the test config maps them; see Rig.config_text).
#   technician: root (technician_uids = [0])
#   operator:   uid 65534, primary gid nogroup (operator_groups = ["nogroup"]), and in group
#               users, the socket's group, so that it can reach the socket
#   no role:    uid 65534 with primary gid users: reaches the socket, maps to no role
OPERATOR = ["setpriv", "--reuid=65534", "--regid=65534", "--groups=100", "--"]
NO_ROLE = ["setpriv", "--reuid=65534", "--regid=100", "--clear-groups", "--"]


class Fail(Exception):
    pass


def check(cond, what):
    if not cond:
        raise Fail(what)


def wait_for(pred, timeout_s, what, step_s=0.05):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(step_s)
    v = pred()
    if not v:
        raise Fail("timed out after %.1f s waiting for %s" % (timeout_s, what))
    return v


def fnv1a64(data):
    h = 0xcbf29ce484222325
    for b in data:
        h ^= b
        h = (h * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return "fnv1a64:%016x" % h


# ---- The protocol, written from protocol.hpp ----

class Client:
    def __init__(self, path=None, tcp=None, rcvbuf=None):
        if tcp:
            self.s = socket.create_connection(tcp, timeout=5)
        else:
            self.s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            if rcvbuf:
                self.s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
            self.s.connect(path)
        self.buf = b""
        self.queue = []
        self.next_id = 1

    def close(self):
        self.s.close()

    def send_raw(self, data):
        self.s.sendall(data)

    def send(self, msg):
        payload = json.dumps(msg).encode()
        self.s.sendall(struct.pack("<I", len(payload)) + payload)

    def _frame(self):
        if len(self.buf) < 4:
            return None
        (n,) = struct.unpack("<I", self.buf[:4])
        if n == 0 or n > 65536:
            raise Fail("daemon sent a bad frame length %d" % n)
        if len(self.buf) < 4 + n:
            return None
        payload, self.buf = self.buf[4:4 + n], self.buf[4 + n:]
        msg = json.loads(payload.decode("utf-8"))
        check(msg.get("v") == 1 and isinstance(msg.get("type"), str), "bad envelope %r" % msg)
        return msg

    def recv(self, timeout=5.0):
        """The next message; None on timeout; raises EOFError when the daemon closed."""
        if self.queue:
            return self.queue.pop(0)
        deadline = time.monotonic() + timeout
        while True:
            m = self._frame()
            if m is not None:
                return m
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            self.s.settimeout(left)
            try:
                data = self.s.recv(65536)
            except socket.timeout:
                return None
            except ConnectionResetError:
                raise EOFError()
            if not data:
                raise EOFError()
            self.buf += data

    def hello(self, client="ipc-it", token=None):
        msg = {"v": 1, "type": "hello", "client": client, "version": "test"}
        if token is not None:
            msg["token"] = token
        self.send(msg)
        m = self.recv(5)
        check(m is not None, "no answer to hello")
        return m

    def command(self, cmd, timeout=5.0, **args):
        i = self.next_id
        self.next_id += 1
        self.send(dict(v=1, type="command", id=i, cmd=cmd, args=args))
        held = []
        deadline = time.monotonic() + timeout
        try:
            while time.monotonic() < deadline:
                m = self.recv(deadline - time.monotonic())
                if m is None:
                    break
                if m["type"] == "reply" and m.get("id") == i:
                    return m
                held.append(m)
        finally:
            self.queue = held + self.queue
        raise Fail("no reply to %s within %.1f s" % (cmd, timeout))

    def closed_within(self, timeout):
        """True if the daemon closes this connection within timeout (messages are drained)."""
        deadline = time.monotonic() + timeout
        try:
            while time.monotonic() < deadline:
                self.recv(deadline - time.monotonic())
        except (EOFError, OSError):
            return True
        return False


# ---- Processes ----

def die_with_parent():
    """preexec_fn: the child gets SIGKILL when the test process dies (a ctest timeout kills only
    the test's own process: without this its simulator and daemon would run on, orphaned)."""
    import ctypes
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


RIGS = []  # every rig of this run, for the retry rule in main()


class Rig:
    def __init__(self, bin_dir, assets, name, ipc_extra="", store_extra="", start=True):
        RIGS.append(self)
        self.bin, self.assets, self.name = bin_dir, assets, name
        self.dir = tempfile.mkdtemp(prefix="boomdamp-ipc-%s-" % name)
        os.chmod(self.dir, 0o755)  # the operator (uid 65534) must reach run/ below it
        rnd = random.Random(os.getpid() ^ int(time.time() * 1e6))
        self.url = "udp:239.255.%d.%d:%d" % (rnd.randint(1, 254), rnd.randint(1, 254),
                                             rnd.randint(20000, 60000))
        self.socket = os.path.join(self.dir, "run", "boomdampd.sock")
        self.db = os.path.join(self.dir, "state", "sessions.db")
        self.truth = os.path.join(self.dir, "truth.csv")
        self.sim_control = os.path.join(self.dir, "sim.sock")
        self.status_json = os.path.join(self.dir, "status.json")
        self.config = os.path.join(self.dir, "boomdampd.toml")
        with open(os.path.join(assets, "config", "boomdampd.toml")) as f:
            base = f.read()
        with open(self.config, "w") as f:
            f.write(base + self.config_text(ipc_extra, store_extra))
        self.daemon = None
        self.daemon_log = None
        # The simulator stands in for the machine's sensor nodes, which keep their 2 ms period
        # whatever the computer does: on this shared machine that takes SCHED_FIFO (else a build
        # on the other core delays its frames past their 10 ms timeout and the daemon faults).
        rt = ["chrt", "-f", "60"] if shutil.which("chrt") else []
        self.sim = subprocess.Popen(
            rt + [f"{bin_dir}/boomdamp-sim", "serve", "--plant", f"{assets}/plants/default.toml",
             "--bus", self.url, "--control", self.sim_control, "--log", self.truth],
            preexec_fn=die_with_parent, stdout=subprocess.DEVNULL, stderr=open(os.path.join(self.dir, "sim.err"), "w"))
        wait_for(lambda: os.path.exists(self.sim_control) or self.sim.poll() is not None, 10,
                 "the simulator's control socket")
        check(self.sim.poll() is None, "boomdamp-sim serve died: " + self.read("sim.err"))
        if start:
            try:
                self.start_daemon()
            except BaseException:
                self.close(False)  # no orphaned simulator or daemon when start-up fails
                raise

    def config_text(self, ipc_extra, store_extra):
        # The watchdog widened as in tests/integration/rig.py: this shared 2-core machine sends
        # the simulated sensors with ms of scheduling jitter a real sensor node does not have.
        return ("\n[watchdog]\nperiod_tolerance_fraction = 1.5\njitter_events_max = 40\n"
                "overrun_max = 40\n"
                "\n[ipc]\nsocket_path = \"%s\"\nsocket_group = \"users\"\n"
                "operator_groups = [\"nogroup\"]\ntechnician_groups = []\n%s"
                "\n[store]\npath = \"%s\"\nmachine_id = \"it-pump-1\"\n%s"
                % (self.socket, ipc_extra, self.db, store_extra))

    def start_daemon(self, wait_ready=True):
        n = 1 if self.daemon is None else 2
        self.daemon_log = os.path.join(self.dir, "daemon%d.err" % n)
        self.daemon = subprocess.Popen(
            [f"{self.bin}/boomdampd", "--config", self.config, "--bus", self.url,
             "--status-json", self.status_json],
            preexec_fn=die_with_parent, stdout=subprocess.DEVNULL, stderr=open(self.daemon_log, "w"))
        if wait_ready:
            wait_for(lambda: self.ready(), 15, "boomdampd with fresh sensors")
            # A daemon that starts before the first sensor frames arrives in FAULT (timeouts):
            # acknowledge once the causes have settled, as an operator would.
            wait_for(lambda: self.acknowledged(), 10, "boomdampd in standby")

    def acknowledged(self):
        c = Client(self.socket)
        c.hello("rig")
        r = c.command("ack")
        c.close()
        return r["ok"] and r["state"] == "standby"

    def ready(self):
        if self.daemon.poll() is not None:
            raise Fail("boomdampd exited %s: %s" % (self.daemon.returncode, self.tail(self.daemon_log)))
        if not os.path.exists(self.socket):
            return False
        try:
            c = Client(self.socket)
            c.hello()
            st = c.command("status")["status"]
            c.close()
            return st["sensors_ready"] and st["store"]["session_id"]
        except (OSError, EOFError, Fail):
            return False

    def status(self):
        c = Client(self.socket)
        c.hello()
        st = c.command("status")["status"]
        c.close()
        return st

    def ctl(self, *args, user=None, timeout=30):
        cmd = (user or []) + [f"{self.bin}/boomdampctl", "--socket", self.socket, *args]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        return p.returncode, p.stdout, p.stderr

    def sim_cmd(self, line):
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(5)
            s.connect(self.sim_control)
            s.sendall((line + "\n").encode())
            reply = b""
            while not reply.endswith(b"\n"):
                chunk = s.recv(65536)
                if not chunk:
                    break
                reply += chunk
            return reply.decode().strip()

    def stop_daemon(self):
        self.daemon.send_signal(signal.SIGTERM)
        try:
            return self.daemon.wait(timeout=15)
        except subprocess.TimeoutExpired:
            self.daemon.kill()
            self.daemon.wait()
            raise Fail("boomdampd did not stop within 15 s of SIGTERM")

    def late_sensor_frames(self):
        """Sensor timeouts the test did not cause: the simulator's frames were late (machine
        load), which faults the daemon as it must, but is not what these tests are about."""
        late = []
        for name in sorted(os.listdir(self.dir)) if os.path.isdir(self.dir) else []:
            if name.startswith("daemon") and name.endswith(".err"):
                for line in self.read(name).splitlines():
                    if '"kind":"fault_raised"' in line and '_timeout"' in line and '"t_s":0.' not in line:
                        late.append(line)
        return late

    def read(self, name):
        try:
            with open(os.path.join(self.dir, name)) as f:
                return f.read()
        except OSError:
            return ""

    def tail(self, path, n=25):
        try:
            with open(path) as f:
                return "".join(f.readlines()[-n:])
        except OSError:
            return ""

    def close(self, ok):
        for p in (self.daemon, self.sim):
            if p is not None and p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        if ok:
            shutil.rmtree(self.dir, ignore_errors=True)
        else:
            print("kept %s; daemon log tail:\n%s" % (self.dir, self.tail(self.daemon_log or "")))

    def sql(self, query, args=()):
        con = sqlite3.connect("file:%s?mode=ro" % self.db, uri=True, timeout=5)
        try:
            return con.execute(query, args).fetchall()
        finally:
            con.close()


def read_truth(path):
    t, f = [], []
    with open(path) as fh:
        header = fh.readline().strip().split(",")
        it, iforce = header.index("t_s"), header.index("rod_force_N")
        for line in fh:
            parts = line.strip().split(",")
            if len(parts) == len(header):
                t.append(float(parts[it]))
                f.append(float(parts[iforce]))
    return t, f


def compare_with_truth(rows, truth_t, truth_f):
    """Aligns the daemon's telemetry (t_s on the daemon's clock) with the simulator's ground truth
    (sim time) by least squares over the time offset, truth interpolated linearly. Returns
    (offset_s, mean_N, std_N, max_abs_dev_N, n)."""
    dt = truth_t[1] - truth_t[0]
    t0 = truth_t[0]

    def interp(t):
        x = (t - t0) / dt
        i = int(math.floor(x))
        if i < 0 or i + 1 >= len(truth_f):
            return None
        a = x - i
        return truth_f[i] * (1 - a) + truth_f[i + 1] * a

    def cost(offset, stride=1):
        s, n = 0.0, 0
        for t, f in rows[::stride]:
            g = interp(t + offset)
            if g is not None:
                s += (f - g) ** 2
                n += 1
        return (s / n if n > len(rows[::stride]) // 2 else float("inf")), n

    # Coarse: the processes started within a few s of each other.
    best = min((cost(o * 0.01, 4)[0], o * 0.01) for o in range(-1000, 1001))[1]
    for step in (0.001, 0.0002):
        best = min((cost(best + k * step, 2)[0], best + k * step) for k in range(-12, 13))[1]
    res = []
    for t, f in rows:
        g = interp(t + best)
        if g is not None:
            res.append(f - g)
    mean = sum(res) / len(res)
    std = math.sqrt(sum((r - mean) ** 2 for r in res) / len(res))
    return best, mean, std, max(abs(r - mean) for r in res), len(res)


# ---- Cases ----

def case_session(bin_dir, assets):
    """damping on, limits refused with the range, an operator's and a technician's parameter
    changes, a peer with no role, a tip shake, damping off, SIGTERM; then the session in SQLite."""
    rig = Rig(bin_dir, assets, "session")
    ok = False
    try:
        # A subscriber for the whole run: the telemetry schema, its rate, the KPIs, the events.
        sub = Client(rig.socket)
        welcome = sub.hello("it-subscriber")
        check(welcome["type"] == "welcome" and welcome["role"] == "technician", "welcome %r" % welcome)
        names = [p["name"] for p in welcome["params"]]
        check(len(names) == 43 and "limits.c_max_N_per_m" in names
              and "valve.valve_hysteresis" in names
              and "spring_damper.position_hold_order" in names
              and "valve_adaptation.time_constant_s" in names and "schedule.enabled" in names
              and "spring_damper.position_hold_s" in names
              and "commissioning.suggest_d_min_Ns_per_m" in names
              and "feed_forward.line_couple_N_per_Pa" in names, "params table %r" % names)
        # The config's pose schedule, with its names, for the technician's screen (issue 18).
        sched = welcome.get("schedule", [])
        check(len(sched) == 12 and sched[0]["name"] == "folded, line empty"
              and sched[0]["line"] == "empty" and len(sched[0]["inclination_deg"]) == 4,
              "welcome schedule %r" % sched[:2])
        cmax = [p for p in welcome["params"] if p["name"] == "limits.c_max_N_per_m"][0]
        check(cmax["access"] == "technician" and cmax["value"] == 6e6 and cmax["min"] == 1e4 and
              cmax["unit"] == "N/m", "param entry %r" % cmax)
        r = sub.command("subscribe", rate_hz=50)
        check(r["ok"] and r["rate_hz"] == 50, "subscribe %r" % r)
        messages = []
        stop = threading.Event()

        def collect():
            while not stop.is_set():
                try:
                    m = sub.recv(0.2)
                except EOFError:
                    return
                if m is not None:
                    m["_rx"] = time.monotonic()
                    messages.append(m)

        th = threading.Thread(target=collect)
        th.start()

        st_sock, st_dir = os.stat(rig.socket), os.stat(os.path.dirname(rig.socket))
        check(oct(st_sock.st_mode & 0o777) == "0o660" and st_sock.st_gid == 100,
              "socket mode %o gid %d" % (st_sock.st_mode & 0o777, st_sock.st_gid))
        check(oct(st_dir.st_mode & 0o777) == "0o750" and st_dir.st_gid == 100,
              "socket dir mode %o gid %d" % (st_dir.st_mode & 0o777, st_dir.st_gid))
        # A second daemon on the same socket must not start (nor remove the live socket).
        p = subprocess.run([f"{bin_dir}/boomdampd", "--config", rig.config, "--bus", rig.url,
                            "--duration", "1", "--no-rt"], capture_output=True, text=True, timeout=20)
        check(p.returncode == 1 and "another boomdampd is serving on " + rig.socket in p.stderr,
              "second daemon: %d %r" % (p.returncode, p.stderr[-300:]))
        check(os.path.exists(rig.socket), "the second daemon removed the first one's socket")

        rc, out, err = rig.ctl("damping", "on")
        check(rc == 0 and "state damping" in out, "damping on: %d %s %s" % (rc, out, err))
        rc, out, err = rig.ctl("set", "c=9e6")
        check(rc == 1 and "c_N_per_m 9e6 outside [3e5, 6e6] N/m" in err, "set c=9e6: %d %r" % (rc, err))
        rc, out, err = rig.ctl("set", "d=9e6")
        check(rc == 1 and "d_Ns_per_m 9e6 outside [9e5, 4e6] N*s/m" in err, "set d=9e6: %d %r" % (rc, err))
        rc, out, err = rig.ctl("set", "c=1e6", user=OPERATOR)
        check(rc == 0 and "c 1e6 N/m" in out, "operator set c=1e6: %d %r %r" % (rc, out, err))
        rc, out, err = rig.ctl("set-param", "limits.c_max_N_per_m=7e6", user=OPERATOR)
        check(rc == 1 and "forbidden" in err and "technician parameter" in err,
              "operator set-param limits: %d %r" % (rc, err))
        rc, out, err = rig.ctl("set-param", "limits.c_max_N_per_m=7e6")
        check(rc == 0 and "6e6 -> 7e6" in out, "technician set-param limits: %d %r %r" % (rc, out, err))
        rc, out, err = rig.ctl("set", "c=9e6")  # the new limit is in force at once
        check(rc == 1 and "outside [3e5, 7e6] N/m" in err, "set c=9e6 after: %d %r" % (rc, err))
        rc, out, err = rig.ctl("status", user=NO_ROLE)
        check(rc == 3 and "has no role" in err, "no-role status: %d %r" % (rc, err))
        rc, out, err = rig.ctl("set", "c=oops")
        check(rc == 2, "bad usage: %d" % rc)
        rc, out, err = rig.ctl("staus")
        check(rc == 2 and "unknown command 'staus'; did you mean 'status'?" in err,
              "typo: %d %r" % (rc, err))
        rc, out, err = rig.ctl("status")
        # Counts as integers, the valve as it reports itself, the store's rows as written now.
        m = re.search(r"loop +(\d+) cycles, (\d+) overruns", out)
        check(rc == 0 and m is not None and int(m.group(1)) > 100, "status loop line: %r" % out)
        check(re.search(r"valve +active, fault code 0", out) is not None, "status valve: %r" % out)
        rows = re.search(r"session \d+, (\d+) rows", out)
        check(rows is not None and int(rows.group(1)) > 20, "status store rows: %r" % out)
        rc, out, err = rig.ctl("set", "c=9e6")
        check(err.startswith("boomdampctl: refused: c_N_per_m 9e6 outside"), "refusal text %r" % err)

        check(rig.sim_cmd("shake 210 0 4") == "ok", "sim shake")
        time.sleep(7)
        rc, out, err = rig.ctl("damping", "off")
        check(rc == 0 and "state standby" in out, "damping off: %d %s %s" % (rc, out, err))
        time.sleep(0.5)
        stop.set()
        th.join()
        sub.close()
        rc = rig.stop_daemon()
        check(rc == 0, "boomdampd exit %d" % rc)

        # The telemetry the HMI sees.
        tel = [m for m in messages if m["type"] == "telemetry"]
        check(len(tel) > 300, "only %d telemetry messages" % len(tel))
        keys = {"t_s", "rod_force_N", "piston_position_m", "piston_velocity_m_s", "v_set_m_s",
                "valve_command", "valve_enable", "supply_pressure_Pa", "pressure_A_Pa",
                "pressure_B_Pa", "spring_base_m", "state", "faults", "first_fault", "fault_action",
                "fault_details", "c_N_per_m", "d_Ns_per_m", "limits", "loop", "link", "kpi",
                "store"}
        check(keys <= set(tel[0]), "telemetry lacks %s" % (keys - set(tel[0])))
        check(set(tel[0]["limits"]) == {"c_min_N_per_m", "c_max_N_per_m", "d_min_Ns_per_m",
                                        "d_max_Ns_per_m"}, "limits %r" % tel[0]["limits"])
        check({"cycles", "overruns", "wake_p50_us", "wake_p99_us"} <= set(tel[0]["loop"]), "loop")
        check({"sensors_ready", "data_age_ms"} <= set(tel[0]["link"]), "link")
        span = tel[-1]["t_s"] - tel[0]["t_s"]
        rate = (len(tel) - 1) / span
        check(45 <= rate <= 52, "telemetry at %.1f Hz, asked for 50" % rate)
        ages = sorted(m["link"]["data_age_ms"] for m in tel)
        p50, p99 = ages[len(ages) // 2], ages[int(0.99 * (len(ages) - 1))]
        print("telemetry: %d messages at %.1f Hz; age when queued p50 %.1f ms, p99 %.1f ms, max %.1f ms"
              % (len(tel), rate, p50, p99, ages[-1]))
        check(p50 < 20, "median data age %.1f ms" % p50)
        check(any(m["limits"]["c_max_N_per_m"] == 7e6 for m in tel), "limits change not in telemetry")
        damp = [m for m in tel if m["state"] == "damping"]
        amp = max(m["kpi"]["amplitude_N"] for m in damp)
        check(amp > 2000, "largest KPI amplitude while damping %.0f N" % amp)
        check(any(m["kpi"]["damping_ratio"] is not None for m in damp), "no damping ratio estimate")
        # Decay time and damping ratio only of a free decay, and the reason where there is none.
        reasons = {"valid", "waiting", "calm", "not_decaying", "irregular"}
        check(all(m["kpi"]["reason"] in reasons and
                  m["kpi"]["valid"] == (m["kpi"]["reason"] == "valid") and
                  (m["kpi"]["damping_ratio"] is not None) == m["kpi"]["valid"] for m in tel),
              "kpi validity %r" % next((m["kpi"] for m in tel if m["kpi"]["valid"] !=
                                        (m["kpi"]["damping_ratio"] is not None)), None))
        ev = [m for m in messages if m["type"] == "event"]
        kinds = [e["kind"] for e in ev]
        check("param_changed" in kinds and "command_refused" in kinds and "client_refused" in kinds,
              "events seen by the subscriber: %r" % kinds)

        # The session in SQLite.
        (sid, end_reason, machine, version, chash, started, ended), = rig.sql(
            "SELECT id, end_reason, machine_id, daemon_version, config_hash, started_unix_s, "
            "ended_unix_s FROM sessions")
        with open(rig.config, "rb") as f:
            want_hash = fnv1a64(f.read())
        check(end_reason == "clean" and machine == "it-pump-1" and chash == want_hash and
              ended > started, "session row %r" % ((sid, end_reason, machine, version, chash),))
        check(rig.sql("PRAGMA integrity_check") == [("ok",)], "integrity")
        events = rig.sql("SELECT id, t_s, kind, state_from, state_to, name, old_value, new_value, "
                         "who_uid, who_gid, who_pid, who_role, reason, detail FROM events "
                         "WHERE session = ? ORDER BY id", (sid,))
        times = [e[1] for e in events]
        check(times == sorted(times), "events not in time order")

        def find(pred, what):
            for i, e in enumerate(events):
                if pred(e):
                    return i, e
            raise Fail("no event " + what + " in " + "\n".join(map(str, events)))

        i_on, _ = find(lambda e: e[2] == "state_changed" and e[3] == "standby" and e[4] == "damping", "damping on")
        i_cmd, e = find(lambda e: e[2] == "command" and e[5] == "damping" and e[13] == "on", "command damping on")
        check(e[8] == 0 and e[11] == "technician" and i_cmd < i_on, "damping command %r" % (e,))
        i_rc, e = find(lambda e: e[2] == "command_refused" and e[12] == "c_N_per_m 9e6 outside [3e5, 6e6] N/m",
                       "refused c")
        check(e[8] == 0 and e[11] == "technician" and e[13] == "refused", "refused c %r" % (e,))
        i_c, e = find(lambda e: e[2] == "param_changed" and e[5] == "spring_damper.c_N_per_m", "c change")
        check(e[6] == 9.3e5 and e[7] == 1e6 and e[8] == 65534 and e[9] == 65534 and e[10] > 0 and
              e[11] == "operator", "operator's c change %r" % (e,))
        i_f, e = find(lambda e: e[2] == "command_refused" and e[5] == "set_param", "forbidden")
        check(e[8] == 65534 and e[11] == "operator" and e[13] == "forbidden" and
              "technician parameter" in e[12], "operator's forbidden set_param %r" % (e,))
        i_l, e = find(lambda e: e[2] == "param_changed" and e[5] == "limits.c_max_N_per_m", "limit change")
        check(e[6] == 6e6 and e[7] == 7e6 and e[8] == 0 and e[11] == "technician", "limit change %r" % (e,))
        _, e = find(lambda e: e[2] == "client_refused", "client refused")
        check(e[8] == 65534 and e[9] == 100 and "has no role" in e[12], "no-role refusal %r" % (e,))
        i_off, _ = find(lambda e: e[2] == "state_changed" and e[3] == "damping" and e[4] == "standby", "damping off")
        check(i_on < i_rc < i_c < i_f < i_l < i_off, "event order %r" % ([i_on, i_rc, i_c, i_f, i_l, i_off],))

        kpis = rig.sql("SELECT start_t_s, end_t_s, amplitude_max_N, decay_time_s, damping_ratio, "
                       "estimates FROM kpis WHERE session = ?", (sid,))
        check(len(kpis) == 1, "kpi episodes %r" % kpis)
        k = kpis[0]
        check(k[1] > k[0] and k[2] > 2000 and k[5] >= 1 and k[4] is not None and 0 < k[4] < 1,
              "kpi episode %r" % (k,))

        rows = rig.sql("SELECT t_s, rod_force_N FROM telemetry WHERE session = ? ORDER BY seq", (sid,))
        rate = (len(rows) - 1) / (rows[-1][0] - rows[0][0])
        check(95 <= rate <= 101, "stored telemetry at %.1f rows/s, [store] telemetry_rate_hz 100" % rate)
        gaps = max(b[0] - a[0] for a, b in zip(rows, rows[1:]))
        check(gaps < 0.05, "largest gap in stored telemetry %.3f s" % gaps)
        # The strain gauges as the plant models them: zero error plus Gaussian noise.
        with open(os.path.join(assets, "plants", "default.toml"), "rb") as f:
            sensors = tomllib.load(f)["sensors"]
        noise, bias = sensors["force_noise_N"], sensors["force_offset_N"]
        tt, tf = read_truth(rig.truth)
        offset, mean, std, worst, n = compare_with_truth(rows, tt, tf)
        swing = max(f for _, f in rows) - min(f for _, f in rows)
        print("force vs ground truth: %d rows, clock offset %.4f s, error %.0f +- %.0f N "
              "(sensor: %.0f +- %.0f N), worst %.0f N from the mean, swing %.0f N"
              % (n, offset, mean, std, bias, noise, worst, swing))
        check(n > 0.9 * len(rows), "only %d of %d rows overlap the truth" % (n, len(rows)))
        check(swing > 5000, "the shake left no trace: swing %.0f N" % swing)
        check(abs(mean - bias) < 0.5 * noise, "mean error %.0f N, the gauges' zero error is %.0f N" % (mean, bias))
        check(std < 1.5 * noise, "error spread %.0f N, the gauges' noise is %.0f N" % (std, noise))
        check(worst < 7 * noise, "worst sample %.0f N off the truth" % worst)
        ok = True
    finally:
        rig.close(ok)


def case_protocol(bin_dir, assets):
    """Malformed, oversized, truncated and out-of-order input, another version, unknown types and
    commands, the TCP listener's token, max_clients: each gets its clear error, and a subscribed
    client keeps its telemetry throughout."""
    port = random.Random(os.getpid()).randint(20000, 60000)
    token = "it-token-0123456789"
    rig = Rig(bin_dir, assets, "protocol",
              ipc_extra='tcp_listen = "127.0.0.1:%d"\ntcp_token = "%s"\ntcp_role = "operator"\n'
                        'max_clients = 8\n' % (port, token))
    ok = False
    try:
        base0 = rig.status()
        time.sleep(3)  # a window without abuse: this machine's own stray overruns
        watcher = Client(rig.socket)
        watcher.hello("watcher")
        watcher.command("subscribe", rate_hz=20)
        got = []
        stop = threading.Event()

        def watch():
            while not stop.is_set():
                try:
                    m = watcher.recv(0.2)
                except EOFError:
                    return
                if m is not None and m["type"] == "telemetry":
                    got.append(time.monotonic())

        th = threading.Thread(target=watch)
        th.start()
        t_start = time.monotonic()
        loop_before = rig.status()
        silent = Client(rig.socket)  # never says hello: timed out after 5 s

        c = Client(rig.socket)
        c.send({"v": 2, "type": "hello", "client": "future", "version": "9"})
        m = c.recv()
        check(m == {"v": 1, "type": "error", "code": "version",
                    "error": "protocol version 2 not supported; this daemon speaks version 1"},
              "v2 hello: %r" % m)
        check(c.closed_within(3), "v2 peer not closed")

        c = Client(rig.socket)
        c.send_raw(struct.pack("<I", 70000) + b"x" * 100)
        m = c.recv()
        check(m["type"] == "error" and m["code"] == "protocol" and "bad frame length 70000" in m["error"],
              "oversized frame: %r" % m)
        check(c.closed_within(3), "oversized-frame peer not closed")

        c = Client(rig.socket)
        c.send_raw(struct.pack("<I", 0))
        m = c.recv()
        check(m["type"] == "error" and "bad frame length 0" in m["error"], "zero length: %r" % m)
        check(c.closed_within(3), "zero-length peer not closed")

        c = Client(rig.socket)
        bad = b'{"v":1,"type":'
        c.send_raw(struct.pack("<I", len(bad)) + bad)
        m = c.recv()
        check(m["type"] == "error" and m["error"] == "message is not valid UTF-8 JSON", "bad json: %r" % m)
        bad = b'{"v":1,"type":"hello","client":"\xff"}'
        c.send_raw(struct.pack("<I", len(bad)) + bad)
        m = c.recv()
        check(m["type"] == "error" and "UTF-8" in m["error"], "bad utf-8: %r" % m)
        c.send_raw(struct.pack("<I", 2) + b"[]")
        m = c.recv()
        check(m["error"] == "message must be a JSON object", "array: %r" % m)
        w = c.hello("after-bad-json")  # the framing was intact: the connection still works
        check(w["type"] == "welcome", "hello after bad json: %r" % w)
        c.send({"v": 1, "type": "bogus"})
        m = c.recv()
        check(m["type"] == "error" and m["error"] == "unknown message type 'bogus'", "unknown type %r" % m)
        r = c.command("fly")
        check(r["ok"] is False and r["code"] == "invalid" and r["error"] == "unknown command 'fly'", "fly %r" % r)
        r = c.command("set", c_N_per_m="1e6")
        check(r["ok"] is False and r["code"] == "invalid", "string number %r" % r)
        r = c.command("set", c_N_per_m=1e6, q=1)
        check(r["ok"] is False and "unknown argument 'q'" in r["error"], "unknown argument %r" % r)
        r = c.command("damping")
        check(r["ok"] is False and r["code"] == "invalid", "damping without on %r" % r)
        c.send({"v": 1, "type": "command", "cmd": "status"})
        m = c.recv()
        check(m["type"] == "error" and "integer \"id\"" in m["error"], "no id %r" % m)
        c.send({"v": 1, "type": "hello", "client": "again", "version": "x"})
        m = c.recv()
        check(m["type"] == "error" and m["error"] == "hello was already received", "second hello %r" % m)
        r = c.command("status")
        check(r["ok"] and r["status"]["role"] == "technician", "status after all that %r" % r)
        # Two commands in one write, split frames: replies by id.
        f1 = json.dumps({"v": 1, "type": "command", "id": 101, "cmd": "heartbeat"}).encode()
        f2 = json.dumps({"v": 1, "type": "command", "id": 102, "cmd": "status"}).encode()
        data = struct.pack("<I", len(f1)) + f1 + struct.pack("<I", len(f2)) + f2
        c.send_raw(data[:3])
        time.sleep(0.05)
        c.send_raw(data[3:20])
        time.sleep(0.05)
        c.send_raw(data[20:])
        ids = sorted(c.recv()["id"] for _ in range(2))
        check(ids == [101, 102], "replies %r" % ids)
        c.close()

        c = Client(rig.socket)
        c.send({"v": 1, "type": "command", "id": 1, "cmd": "status"})
        m = c.recv()
        check(m["type"] == "error" and m["error"] == "send a hello first (got 'command')", "before hello %r" % m)
        check(c.closed_within(3), "command-before-hello peer not closed")

        c = Client(rig.socket)  # truncated: half a frame, then gone
        c.send_raw(struct.pack("<I", 500) + b'{"v":1')
        c.close()

        # TCP: the token decides, the role is tcp_role.
        t = Client(tcp=("127.0.0.1", port))
        m = t.hello("tcp-no-token")
        check(m["type"] == "error" and m["code"] == "unauthorized" and "token" in m["error"], "no token %r" % m)
        check(t.closed_within(3), "tokenless TCP peer not closed")
        t = Client(tcp=("127.0.0.1", port))
        m = t.hello("tcp-bad", token="it-token-0123456788")
        check(m["type"] == "error" and m["error"] == "wrong token", "wrong token %r" % m)
        check(t.closed_within(3), "wrong-token TCP peer not closed")
        t = Client(tcp=("127.0.0.1", port))
        m = t.hello("tcp-good", token=token)
        check(m["type"] == "welcome" and m["role"] == "operator", "tcp welcome %r" % m)
        r = t.command("set_param", name="limits.c_max_N_per_m", value=7e6)
        check(r["ok"] is False and r["code"] == "forbidden", "tcp operator limits %r" % r)
        t.close()
        rc, out, err = subprocess.run([f"{bin_dir}/boomdampctl", "--tcp", "127.0.0.1:%d" % port,
                                       "--token", token, "status"], capture_output=True, text=True,
                                      timeout=10).returncode, "", ""
        check(rc == 0, "boomdampctl over tcp: %d" % rc)

        # max_clients = 8: watcher + silent are connected; the 7th new one is refused busy.
        extra = []
        busy = None
        for _ in range(8):
            k = Client(rig.socket)
            extra.append(k)
            try:
                m = k.hello("filler")
            except (BrokenPipeError, ConnectionResetError):
                # Refused at accept: the daemon sent its error and closed before our hello got
                # there. The error is still in the socket.
                m = k.recv(2)
                check(m is not None, "refused without an error message")
            if m["type"] == "error":
                busy = m
                break
        check(busy is not None and busy["code"] == "busy", "max_clients not enforced: %r" % busy)
        for k in extra:
            k.close()

        wait_for(lambda: silent.closed_within(0.1), 8, "the hello timeout")
        time.sleep(1)
        stop.set()
        th.join()
        span = time.monotonic() - t_start
        gaps = [b - a for a, b in zip(got, got[1:])]
        check(len(got) > 0.85 * 20 * (span - 1.5), "watcher got %d telemetry in %.1f s" % (len(got), span))
        check(max(gaps) < 0.5, "watcher's telemetry stalled %.2f s" % max(gaps))
        # The loop did not notice: the RT thread never waits for the IPC thread. Overruns are
        # compared with a stray allowance (this VM stalls even SCHED_FIFO threads now and then:
        # the slow_client case measures the same allowance against an idle window).
        loop_after = rig.status()
        d_cycles = loop_after["cycles"] - loop_before["cycles"]
        d_over = loop_after["overruns"] - loop_before["overruns"]
        check(d_cycles > 0.98 * 500 * (span - 0.5), "the loop ran %d cycles in %.1f s" % (d_cycles, span))
        base_cycles = max(1, loop_before["cycles"] - base0["cycles"])
        d_base = (loop_before["overruns"] - base0["overruns"]) * d_cycles / base_cycles
        margin = max(2, d_cycles // 100)
        print("protocol abuse: %d loop cycles, %d overruns (%.1f expected from the window without), "
              "watcher %d telemetry in %.1f s" % (d_cycles, d_over, d_base, len(got), span))
        check(d_over <= d_base + margin, "%d overruns in %d cycles of protocol abuse, %.1f without "
              "(margin %d)" % (d_over, d_cycles, d_base, margin))
        watcher.close()
        check(rig.stop_daemon() == 0, "exit code")
        refused = rig.sql("SELECT reason, detail FROM events WHERE kind = 'client_refused'")
        reasons = [r[0] for r in refused]
        check("wrong token" in reasons and "no token" in reasons and "too many clients" in reasons,
              "audited refusals %r" % refused)
        check(any(r[1] and r[1].startswith("127.0.0.1:") for r in refused), "peer address %r" % refused)
        check(rig.sql("SELECT COUNT(*) FROM events WHERE kind = 'command_refused' AND "
                      "reason = 'unknown command ''fly'''")[0][0] == 1, "fly not audited")
        ok = True
    finally:
        rig.close(ok)


def case_slow_client(bin_dir, assets):
    """A client that subscribes at full rate and stops reading: its telemetry is skipped, it is
    dropped after client_stuck_timeout_ms, the loop does not overrun for it, and another client's
    telemetry keeps its rate."""
    rig = Rig(bin_dir, assets, "slow",
              ipc_extra="client_queue_bytes = 16384\nclient_stuck_timeout_ms = 1000\n")
    ok = False
    try:
        good = Client(rig.socket)
        good.hello("good")
        good.command("subscribe", rate_hz=50)
        window_s = 6

        def receive(seconds):
            tel = []
            t0 = time.monotonic()
            while time.monotonic() - t0 < seconds:
                m = good.recv(0.5)
                if m is not None and m["type"] == "telemetry":
                    tel.append(m["t_s"])
            return tel

        # A baseline window without the stuck client: this shared machine's own overruns.
        base0 = rig.status()
        receive(window_s)
        before = rig.status()
        t_before = time.monotonic()
        stuck = Client(rig.socket, rcvbuf=4096)
        stuck.hello("stuck")
        r = stuck.command("subscribe", rate_hz=1000)
        check(r["ok"] and r["rate_hz"] == 100, "clamped to the telemetry rate: %r" % r)
        tel = receive(window_s)
        after = rig.status()
        elapsed = time.monotonic() - t_before
        check(after["ipc"]["clients_dropped"] == before["ipc"]["clients_dropped"] + 1,
              "stuck client not dropped: %r" % after["ipc"])
        check(after["ipc"]["telemetry_skipped"] > 0, "nothing skipped")
        check(stuck.closed_within(5), "the stuck client's connection is still open")
        rate = (len(tel) - 1) / (tel[-1] - tel[0])
        gaps = max(b - a for a, b in zip(tel, tel[1:]))
        check(rate > 47 and gaps < 0.1, "the good client got %.1f Hz, gap %.3f s" % (rate, gaps))
        d_base = before["overruns"] - base0["overruns"]
        d_over = after["overruns"] - before["overruns"]
        d_cycles = after["cycles"] - before["cycles"]
        print("overruns: %d in %d s without, %d in %d s with the stuck client (%d cycles, %.1f s)"
              % (d_base, window_s, d_over, window_s, d_cycles, elapsed))
        check(d_cycles > 0.98 * 500 * (elapsed - 0.3), "the loop ran %d cycles in %.1f s" % (d_cycles, elapsed))
        # Unchanged within this shared VM's own noise: its stray overruns come in bursts (steal
        # time), so the margin is 1 % of the window's cycles. A client that held the loop up would
        # overrun (nearly) every cycle and is still caught; so is the cycle count above.
        margin = max(2, d_cycles // 100)
        check(d_over <= d_base + margin,
              "%d overruns with the stuck client, %d without (margin %d)" % (d_over, d_base, margin))
        check(rig.stop_daemon() == 0, "exit code")
        dropped = rig.sql("SELECT reason, who_client FROM events WHERE kind = 'client_dropped'")
        check(len(dropped) == 1 and dropped[0][1] == "stuck" and "did not read for" in dropped[0][0],
              "audit %r" % dropped)
        ok = True
    finally:
        rig.close(ok)


def case_jog(bin_dir, assets):
    """The spring base moves while the jogging client sends heartbeats, stops when they stop
    (hmi_heartbeat_lost), and the rate goes to 0 when the jogging client disconnects."""
    rig = Rig(bin_dir, assets, "jog")
    ok = False
    try:
        rc, out, err = rig.ctl("damping", "on")
        check(rc == 0, "damping on %s" % err)
        sub = Client(rig.socket)
        sub.hello("jog-watch")
        sub.command("subscribe", rate_hz=50)

        def base_now():
            for _ in range(100):
                m = sub.recv(1)
                if m is not None and m["type"] == "telemetry":
                    last = m
                    while True:  # the freshest
                        m = sub.recv(0)
                        if m is None:
                            return last["spring_base_m"]
                        if m["type"] == "telemetry":
                            last = m
            raise Fail("no telemetry")

        # Round trips: a heartbeat is answered at once, a parameter change once it is stored.
        lat = Client(rig.socket)
        lat.hello("latency")

        def rtt(cmd, n, **args):
            out = []
            for i in range(n):
                t = time.monotonic()
                r = lat.command(cmd, **args)
                out.append((time.monotonic() - t) * 1e3)
                check(r["ok"], "%s %r" % (cmd, r))
            out.sort()
            return out[len(out) // 2], out[int(0.95 * (n - 1))]

        hb = rtt("heartbeat", 100)
        st = rtt("set", 50, d_Ns_per_m=1.2e6)
        print("round trip: heartbeat p50 %.2f ms p95 %.2f ms; set (stored first) p50 %.2f ms p95 %.2f ms"
              % (hb + st))
        check(hb[0] < 20 and st[0] < 100, "round trips %r %r" % (hb, st))
        lat.close()

        y0 = base_now()
        rc, out, err = rig.ctl("jog", "0.02", "--for", "1.0")
        check(rc == 0, "jog: %d %s" % (rc, err))
        time.sleep(0.4)  # the rate ramps down at jog_accel_m_s2
        y1 = base_now()
        check(0.012 < y1 - y0 < 0.026, "spring base moved %.4f m for 0.02 m/s x 1 s" % (y1 - y0))
        rc, out, err = rig.ctl("jog", "0.2", "--for", "0.1")
        check(rc == 1 and "rate_m_s 0.2 outside [-0.05, 0.05] m/s" in err, "fast jog %d %r" % (rc, err))

        # One jog command and then silence: the watchdog stops the motion within 200 ms.
        j = Client(rig.socket)
        j.hello("jog-no-heartbeat")
        check(j.command("jog", rate_m_s=0.02)["ok"], "jog")
        time.sleep(0.5)
        y2 = base_now()
        time.sleep(1.0)
        y3 = base_now()
        check(abs(y3 - y2) < 0.001, "spring base kept moving without heartbeats: %.4f m" % (y3 - y2))
        check(rig.status()["jog_rate_m_s"] == 0.02, "jog rate")
        j.close()
        wait_for(lambda: rig.status()["jog_rate_m_s"] == 0, 3, "jog rate 0 after the jogging client left")
        sub.close()
        check(rig.stop_daemon() == 0, "exit code")
        ev = rig.sql("SELECT kind, fault, name, reason, detail FROM events ORDER BY id")
        check(any(e[0] == "fault_raised" and e[1] == "hmi_heartbeat_lost" for e in ev), "no hmi_heartbeat_lost")
        check(any(e[0] == "command" and e[2] == "jog" and e[3] == "client disconnected" for e in ev),
              "no jog stop on disconnect: %r" % ev)
        ok = True
    finally:
        rig.close(ok)


def case_kill9(bin_dir, assets):
    """kill -9 while commands are acknowledged and telemetry is logged; restart: the file is
    intact, every acknowledged change is in it, the old session is closed as aborted."""
    rig = Rig(bin_dir, assets, "kill9")
    ok = False
    try:
        rc, out, err = rig.ctl("damping", "on")
        check(rc == 0, "damping on %s" % err)
        c = Client(rig.socket)
        c.hello("acker")
        acked = []
        killer = threading.Timer(2.0, lambda: os.kill(rig.daemon.pid, signal.SIGKILL))
        killer.start()
        i = 0
        try:
            while True:
                value = 5e5 + 1000 * (i % 500)
                i += 1
                r = c.command("set", c_N_per_m=value, timeout=5)
                check(r["ok"], "set refused %r" % r)
                if r.get("persisted"):
                    acked.append(value)
        except (EOFError, OSError, Fail) as e:
            if not isinstance(e, (EOFError, OSError)) and "no reply" not in str(e):
                raise
        killer.join()
        check(rig.daemon.wait(timeout=10) == -signal.SIGKILL, "daemon not killed")
        check(len(acked) > 20, "only %d acknowledged commands" % len(acked))
        check(rig.sql("PRAGMA integrity_check") == [("ok",)], "integrity after kill -9")
        stored = [r[0] for r in rig.sql(
            "SELECT new_value FROM events WHERE session = 1 AND kind = 'param_changed' AND "
            "name = 'spring_damper.c_N_per_m' ORDER BY id")]
        # Each acknowledged value is in the file, in the order acknowledged.
        pos = 0
        for v in acked:
            while pos < len(stored) and stored[pos] != v:
                pos += 1
            check(pos < len(stored), "acknowledged c = %g is not in the file" % v)
            pos += 1
        last_t = rig.sql("SELECT MAX(t_s) FROM telemetry WHERE session = 1")[0][0]
        check(last_t is not None and last_t > 1.5, "telemetry up to %r s" % last_t)
        print("kill -9: %d acknowledged, %d stored, telemetry up to %.2f s" % (len(acked), len(stored), last_t))

        rig.start_daemon()
        rc, out, err = rig.ctl("sessions")
        check(rc == 0 and "aborted" in out, "sessions: %s %s" % (out, err))
        # Each session by its own id (the request's id once overwrote it: every answer was 1).
        for n, reason in ((2, "open"), (1, "aborted")):
            rc, out, err = rig.ctl("session", str(n))
            check(rc == 0 and out.startswith("session %d " % n) and reason in out.split("\n")[0],
                  "session %d: %d %r %r" % (n, rc, out[:200], err))
        rc, out, err = rig.ctl("session", "99")
        check(rc == 1 and "no session 99" in err and not out, "session 99: %d %r %r" % (rc, out, err))
        check(rig.stop_daemon() == 0, "exit code after restart")
        s = rig.sql("SELECT id, end_reason, ended_unix_s IS NOT NULL FROM sessions ORDER BY id")
        check(s == [(1, "aborted", 1), (2, "clean", 1)], "sessions %r" % s)
        check(rig.sql("PRAGMA integrity_check") == [("ok",)], "integrity after restart")
        ok = True
    finally:
        rig.close(ok)


def case_store_locked(bin_dir, assets):
    """Another process holds the database's write lock for 2 s: the store alarms (status and
    telemetry), control goes on, replies say persisted false, and after the lock nothing is
    missing."""
    rig = Rig(bin_dir, assets, "locked")
    ok = False
    try:
        rc, out, err = rig.ctl("damping", "on")
        check(rc == 0, "damping on %s" % err)
        sub = Client(rig.socket)
        sub.hello("lock-watch")
        sub.command("subscribe", rate_hz=20)
        con = sqlite3.connect(rig.db, timeout=5, isolation_level=None)
        con.execute("BEGIN EXCLUSIVE")
        t_lock = time.monotonic()
        st = wait_for(lambda: (lambda s: s if not s["store"]["ok"] else None)(rig.status()), 3,
                      "the store alarm")
        check("locked" in st["store"]["error"], "store error %r" % st["store"])
        check(st["state"] == "damping", "control stopped: %s" % st["state"])
        c = Client(rig.socket)
        c.hello("during-lock")
        r = c.command("set", c_N_per_m=1.1e6)
        check(r["ok"] and r["persisted"] is False, "reply during the lock %r" % r)
        saw_alarm = False
        while time.monotonic() - t_lock < 2.0:
            m = sub.recv(0.2)
            if m is not None and m["type"] == "telemetry" and not m["store"]["ok"]:
                saw_alarm = True
        check(saw_alarm, "telemetry never showed the store alarm")
        cycles = rig.status()["cycles"]
        con.execute("COMMIT")
        con.close()
        wait_for(lambda: rig.status()["store"]["ok"], 5, "the store to recover")
        check(rig.status()["cycles"] > cycles, "loop")
        r = c.command("set", c_N_per_m=1.2e6)
        check(r["ok"] and r["persisted"] is True, "reply after the lock %r" % r)
        c.close()
        sub.close()
        check(rig.stop_daemon() == 0, "exit code")
        rows = rig.sql("SELECT t_s FROM telemetry ORDER BY seq")
        gap = max(b[0] - a[0] for a, b in zip(rows, rows[1:]))
        check(gap < 0.05, "telemetry gap %.3f s across the lock" % gap)
        ev = rig.sql("SELECT kind, new_value FROM events ORDER BY id")
        check(("param_changed", 1.1e6) in ev and ("param_changed", 1.2e6) in ev, "changes %r" % ev)
        kinds = [e[0] for e in ev]
        check("store_error" in kinds and "store_recovered" in kinds, "alarm not in the log %r" % kinds)
        ok = True
    finally:
        rig.close(ok)


def case_crash_cycles(bin_dir, assets, cycles=None):
    """Crash safety of the store: CYCLES times (default 100, BOOMDAMP_CRASH_CYCLES overrides) the
    daemon logs telemetry at its full rate while a client's parameter changes are acknowledged,
    is killed with -9 at a random moment, and is restarted. After every restart the file passes
    PRAGMA integrity_check, the killed session is closed as aborted, and every change that was
    acknowledged as persisted before the kill is in it, in order."""
    cycles = cycles or int(os.environ.get("BOOMDAMP_CRASH_CYCLES", "100"))
    rig = Rig(bin_dir, assets, "crash", start=False)
    rnd = random.Random(os.getpid())
    ok = False
    stats = {"acked": 0, "rows": 0, "kill_after_s": []}
    try:
        for k in range(1, cycles + 1):
            rig.start_daemon(wait_ready=False)
            wait_for(lambda: rig.ready(), 15, "boomdampd %d with its session open" % k)
            c = Client(rig.socket)
            c.hello("crash-%d" % k)
            delay = rnd.uniform(0.05, 1.0)
            stats["kill_after_s"].append(delay)
            killer = threading.Timer(delay, lambda: os.kill(rig.daemon.pid, signal.SIGKILL))
            acked, i = [], 0
            killer.start()
            try:
                while True:
                    value = 5e5 + 1000 * (i % 500) + k
                    i += 1
                    r = c.command("set", c_N_per_m=value, timeout=5)
                    check(r["ok"], "set refused %r" % r)
                    if r.get("persisted"):
                        acked.append(value)
            except (EOFError, OSError):
                pass
            except Fail as e:
                if "no reply" not in str(e):
                    raise
            killer.join()
            c.close()
            check(rig.daemon.wait(timeout=10) == -signal.SIGKILL, "cycle %d: daemon not killed" % k)
            # The restart closes the killed session; the next cycle's daemon is that restart.
            rig.start_daemon(wait_ready=False)
            wait_for(lambda: rig.ready(), 15, "boomdampd restarted after kill %d" % k)
            check(rig.sql("PRAGMA integrity_check") == [("ok",)], "cycle %d: integrity" % k)
            sid = k * 2 - 1
            end = rig.sql("SELECT end_reason, ended_unix_s IS NOT NULL FROM sessions WHERE id = ?",
                          (sid,))
            check(end == [("aborted", 1)], "cycle %d: killed session %d is %r" % (k, sid, end))
            stored = [r[0] for r in rig.sql(
                "SELECT new_value FROM events WHERE session = ? AND kind = 'param_changed' AND "
                "name = 'spring_damper.c_N_per_m' ORDER BY id", (sid,))]
            pos = 0
            for v in acked:
                while pos < len(stored) and stored[pos] != v:
                    pos += 1
                check(pos < len(stored), "cycle %d: acknowledged c = %g is not in the file" % (k, v))
                pos += 1
            stats["acked"] += len(acked)
            stats["rows"] += rig.sql("SELECT COUNT(*) FROM telemetry WHERE session = ?", (sid,))[0][0]
            # The restarted daemon ends cleanly: SIGTERM, so that each cycle starts the same way.
            check(rig.stop_daemon() == 0, "cycle %d: exit code after SIGTERM" % k)
            end = rig.sql("SELECT end_reason FROM sessions WHERE id = ?", (sid + 1,))
            check(end == [("clean",)], "cycle %d: restarted session %r" % (k, end))
        n = rig.sql("SELECT COUNT(*), SUM(end_reason = 'aborted'), SUM(end_reason = 'clean') "
                    "FROM sessions")[0]
        check(n == (2 * cycles, cycles, cycles), "sessions (all, aborted, clean) %r" % (n,))
        d = sorted(stats["kill_after_s"])
        print("crash cycles: %d kill -9 + restart, integrity ok every time, %d aborted + %d clean "
              "sessions, %d acknowledged changes all present, %d telemetry rows in the killed "
              "sessions; kill after %.2f..%.2f s (median %.2f)"
              % (cycles, n[1], n[2], stats["acked"], stats["rows"], d[0], d[-1], d[len(d) // 2]))
        ok = True
    finally:
        rig.close(ok)


CASES = {
    "session": case_session,
    "protocol": case_protocol,
    "slow_client": case_slow_client,
    "jog": case_jog,
    "kill9": case_kill9,
    "store_locked": case_store_locked,
    "crash_cycles": case_crash_cycles,
}


def main():
    if len(sys.argv) != 4 or sys.argv[3] not in CASES:
        print(__doc__, file=sys.stderr)
        return 2
    bin_dir, assets, case = sys.argv[1:]
    for tool in ("boomdamp-sim", "boomdampd", "boomdampctl"):
        if not os.access(os.path.join(bin_dir, tool), os.X_OK):
            print("missing %s/%s" % (bin_dir, tool), file=sys.stderr)
            return 1
    if os.geteuid() != 0:
        # The role tests run clients as other users: that needs root (and util-linux's setpriv).
        print("SKIP: needs root")
        return 77
    for tool in ("setpriv", "chrt"):
        if shutil.which(tool) is None:
            print(f"FAIL: {tool} not found: install the Debian package util-linux (scripts/deps)",
                  file=sys.stderr)
            return 1
    for attempt in (1, 2):
        try:
            CASES[case](bin_dir, assets)
            break
        except Fail as e:
            late = [l for r in RIGS for l in r.late_sensor_frames()]
            if attempt == 1 and late:
                for r in RIGS:
                    shutil.rmtree(r.dir, ignore_errors=True)
            del RIGS[:]
            if attempt == 1 and late:
                # Once, and only for this: a fault from late simulator frames is the machine's
                # load, not the daemon's IPC or store; the second attempt must pass outright.
                print("attempt 1 failed (%s) after late sensor frames from the simulator:\n  %s\n"
                      "retrying once" % (e, "\n  ".join(late[:4])))
                continue
            print("FAIL %s: %s" % (case, e), file=sys.stderr)
            return 1
    print("ok %s" % case)
    return 0


if __name__ == "__main__":
    sys.exit(main())
