"""Real processes on a UDP multicast bus on loopback: boomdamp-sim serve plays the machine,
boomdampd damps it. Each rig gets its own multicast group, port and temp dir, and cleans up."""
import json
import os
import random
import shutil
import signal
import socket
import subprocess
import tempfile
import time


def die_with_parent():
    """preexec_fn: the child gets SIGKILL when the test process dies (a ctest timeout kills only
    the test's own process: without this its simulator and daemon would run on, orphaned)."""
    import ctypes
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def write_test_config(assets, directory):
    """The daemon's default config, with the sensor-period jitter check widened: on a shared
    2-core VM the simulated sensors are sent with ms of scheduling jitter that a real machine's
    sensor node does not have (the jitter fault itself is tested with a jitter of several
    periods). Likewise the overrun budget: compiles on the other core stall even a SCHED_FIFO
    thread here now and then (cyclictest shows ms tails)."""
    path = os.path.join(directory, "boomdampd.toml")
    with open(f"{assets}/config/boomdampd.toml") as src, open(path, "w") as dst:
        dst.write(src.read() + "\n[watchdog]\nperiod_tolerance_fraction = 1.5\n"
                  "jitter_events_max = 40\noverrun_max = 40\n")
    return path


class Rig:
    def __init__(self, bin_dir, assets, daemon_args=(), sim_args=(), start_daemon=True):
        self.bin, self.assets = bin_dir, assets
        self.dir = tempfile.mkdtemp(prefix="boomdamp-it-")
        rnd = random.Random(os.getpid() ^ int(time.time() * 1e6))
        self.url = "udp:239.255.%d.%d:%d" % (rnd.randint(1, 254), rnd.randint(1, 254),
                                             rnd.randint(20000, 60000))
        self.control = os.path.join(self.dir, "sim.sock")
        self.sim_log = os.path.join(self.dir, "truth.csv")
        self.events = os.path.join(self.dir, "events.jsonl")
        self.telemetry = os.path.join(self.dir, "telemetry.csv")
        self.record = os.path.join(self.dir, "record.log")
        self.status = os.path.join(self.dir, "status.json")
        self.config = write_test_config(assets, self.dir)
        # The simulator plays the machine's sensor node: give it a real-time priority where the
        # system permits (root: CI), so that a build on the other core does not stall its frames
        # past the daemon's 10 ms sensor timeout.
        rt = ["chrt", "-f", "50"] if os.geteuid() == 0 and shutil.which("chrt") else []
        self.sim = subprocess.Popen(
            [*rt, f"{bin_dir}/boomdamp-sim", "serve", "--plant", f"{assets}/plants/default.toml",
             "--bus", self.url, "--control", self.control, "--log", self.sim_log, *sim_args],
            preexec_fn=die_with_parent, stdout=subprocess.DEVNULL, stderr=open(os.path.join(self.dir, "sim.err"), "w"))
        deadline = time.time() + 10
        while not os.path.exists(self.control):
            if time.time() > deadline or self.sim.poll() is not None:
                raise RuntimeError("boomdamp-sim serve did not start: " + self.read("sim.err"))
            time.sleep(0.05)
        self.daemon = None
        if start_daemon:
            self.start_daemon(*daemon_args)

    def start_daemon(self, *extra):
        # Hermetic by default: a socket in the rig's dir and no session store, unless the caller
        # brings its own.
        own = []
        if "--socket" not in extra:
            own += ["--socket", os.path.join(self.dir, "boomdampd.sock")]
        if "--store" not in extra and "--no-store" not in extra:
            own += ["--no-store"]
        self.daemon = subprocess.Popen(
            [f"{self.bin}/boomdampd", "--config", self.config, "--bus", self.url, *own,
             "--events", self.events,
             "--telemetry", self.telemetry, "--record", self.record, "--status-json", self.status,
             *extra],
            preexec_fn=die_with_parent, stdout=subprocess.DEVNULL, stderr=open(os.path.join(self.dir, "daemon.err"), "w"))

    def read(self, name):
        try:
            with open(os.path.join(self.dir, name)) as f:
                return f.read()
        except OSError:
            return ""

    def ctl(self, line):
        """One command to the simulator's control socket; returns its reply line."""
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(5)
            s.connect(self.control)
            s.sendall((line + "\n").encode())
            reply = s.makefile().readline().strip()
        if reply.startswith("error"):
            raise RuntimeError(f"sim control '{line}': {reply}")
        return reply

    def sim_status(self):
        return json.loads(self.ctl("status"))

    def event_list(self):
        out = []
        for line in self.read("events.jsonl").splitlines():
            try:
                out.append(json.loads(line))
            except ValueError:
                pass  # a line being written
        return out

    def state(self):
        st = "standby"
        for e in self.event_list():
            if e["kind"] == "state_changed":
                st = e["to"]
        return st

    def wait(self, predicate, timeout_s, what):
        deadline = time.time() + timeout_s
        while time.time() < deadline:
            if predicate():
                return
            if self.daemon is not None and self.daemon.poll() is not None:
                raise AssertionError(f"daemon exited while waiting for {what}: " +
                                     self.read("daemon.err")[-2000:])
            time.sleep(0.02)
        raise AssertionError(f"timed out after {timeout_s} s waiting for {what}; events: " +
                             json.dumps(self.event_list()[-16:]))

    def wait_state(self, state, timeout_s=5):
        self.wait(lambda: self.state() == state, timeout_s, f"state {state}")

    def signal(self, sig):
        self.daemon.send_signal(sig)

    def stop_daemon(self):
        if self.daemon is not None and self.daemon.poll() is None:
            self.daemon.send_signal(signal.SIGTERM)
            try:
                self.daemon.wait(10)
            except subprocess.TimeoutExpired:
                self.daemon.kill()
                raise AssertionError("daemon did not stop on SIGTERM within 10 s")

    def close(self):
        try:
            self.stop_daemon()
        finally:
            if self.sim.poll() is None:
                try:
                    self.ctl("quit")
                    self.sim.wait(5)
                except Exception:
                    self.sim.kill()

    def truth(self):
        """The simulator's ground-truth CSV as a list of dicts of floats."""
        rows = []
        lines = self.read("truth.csv").splitlines()
        if not lines:
            return rows
        head = lines[0].split(",")
        for line in lines[1:]:
            parts = line.split(",")
            if len(parts) != len(head):
                continue
            try:
                rows.append({k: float(v) for k, v in zip(head, parts)})
            except ValueError:
                continue
        return rows


def settle(t, f, start_s, end_s, noise_floor_N=300.0):
    """The simulator's decay metric (sim/src/metrics.cpp) on a sampled force signal."""
    pre = [x for ti, x in zip(t, f) if ti < start_s]
    fs = sum(pre) / len(pre)
    amp = max(abs(x - fs) for ti, x in zip(t, f) if ti >= start_s)
    end_amp = max(abs(x - fs) for ti, x in zip(t, f) if end_s - 1 <= ti <= end_s)
    band = max(0.05 * end_amp, 3 * noise_floor_N)
    last = end_s
    for ti, x in zip(t, f):
        if ti >= end_s and abs(x - fs) > band:
            last = ti
    return {"static_force_N": fs, "force_amplitude_N": amp, "settle_time_s": last - end_s,
            "amplitude_at_end_N": end_amp}
