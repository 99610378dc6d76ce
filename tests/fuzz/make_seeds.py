#!/usr/bin/python3
"""Writes the seed corpus of tests/fuzz/corpus/<target>/ from the repository's real inputs.

    tests/fuzz/make_seeds.py        (re)writes seed-* files; crash-* regression inputs are kept

Seeds are small real inputs: the IPC messages of protocol.hpp, frames recorded by the simulator in
assets/goldens/replay/session.log (and frames of the other messages built with the bus CRC), the
repository's config, plants and scenarios. Everything libFuzzer adds later lives in build-fuzz/,
not here; only seeds and crash regressions are committed.
"""
import json
import pathlib
import re
import struct
import sys

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parents[1]
CORPUS = HERE / "corpus"
LOG = ROOT / "assets/goldens/replay/session.log"

# kAllMessages order of the generated table (shared/can, messages.gen.hpp).
MESSAGE_IDS = [0x100, 0x101, 0x080, 0x180, 0x700]


def write(target, name, data):
    d = CORPUS / target
    d.mkdir(parents=True, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    (d / f"seed-{name}").write_bytes(data)


def crc8_j1850(frame_id, data):
    reg = 0xFF
    for byte in [frame_id & 0xFF, (frame_id >> 8) & 0xFF] + list(data[1:]):
        reg ^= byte
        for _ in range(8):
            reg = ((reg << 1) ^ 0x1D) & 0xFF if reg & 0x80 else (reg << 1) & 0xFF
    return reg ^ 0xFF


def frame(frame_id, payload, counter):
    """A valid 8-byte frame: CRC in byte 0, counter in bits 8..11, payload bits from 12 on."""
    word = (counter & 0xF) << 8 | (payload << 12)
    data = bytearray(word.to_bytes(8, "little"))
    data[0] = crc8_j1850(frame_id, data)
    return bytes(data)


def log_frames():
    out = []
    for line in LOG.read_text().splitlines():
        _, _, f = line.split(" ")
        i, d = f.split("#")
        out.append((int(i, 16), bytes.fromhex(d)))
    return out


def ipc():
    def fr(obj):
        b = json.dumps(obj, separators=(",", ":")).encode() if not isinstance(obj, bytes) else obj
        return struct.pack("<I", len(b)) + b

    hello = {"v": 1, "type": "hello", "client": "boomdamp-hmi", "version": "0.1.0"}
    commands = [
        ("damping", {"on": True}), ("damping", {"on": False}), ("ack", {}),
        ("set", {"c_N_per_m": 930000, "d_Ns_per_m": 810000}),
        ("set_param", {"name": "limits.c_max_N_per_m", "value": 6e6}),
        ("jog", {"rate_m_s": 0.05}), ("heartbeat", {}), ("subscribe", {"rate_hz": 50}),
        ("unsubscribe", {}), ("status", {}), ("sessions", {"limit": 10}),
        ("session", {"id": 1, "telemetry": True, "max_rows": 1000}),
        ("commission", {"action": "valve"}), ("commission", {"action": "hold"}),
        ("commission", {"action": "show"}), ("commission", {"action": "apply"}),
        ("commission", {"action": "discard"}),
        ("commission", {"action": "stop"}),
    ]
    def server_side(name, data):
        # ipc_server sends the hello itself; ipc_command takes the same input (byte 0 is its
        # context: role, state, ...).
        write("ipc_server", name, data)
        write("ipc_command", name, data)

    stream = fr(hello)
    for n, (cmd, args) in enumerate(commands):
        msg = {"v": 1, "type": "command", "id": n + 1, "cmd": cmd, **args}
        write("ipc_frame", f"cmd-{cmd}-{n}", b"\x00" + fr(hello) + fr(msg))
        server_side(f"cmd-{cmd}-{n}", b"\x00" + fr(msg))
        stream += fr(msg)
    write("ipc_frame", "session-all-commands", b"\x07" + stream)
    server_side("session-all-commands", b"\x07" + stream[len(fr(hello)):])
    # A technician while damping (byte 0: role bit 0, state 1 in bits 1-3), the jog running.
    write("ipc_command", "technician-damping", b"\x43" + stream[len(fr(hello)):])
    refusals = [
        {"v": 1, "type": "command", "id": 1, "cmd": "set", "c_N_per_m": 9e9},
        {"v": 1, "type": "command", "id": 2, "cmd": "set_param", "name": "nope", "value": 1},
        {"v": 1, "type": "command", "id": 3, "cmd": "jog", "rate_m_s": 5, "extra": 1},
        {"v": 1, "type": "command", "cmd": "status"},
        {"v": 1, "type": "command", "id": 4, "cmd": "frobnicate"},
        {"v": 1, "type": "telemetry"},
        hello,
    ]
    server_side("refusals", b"\x00" + b"".join(fr(m) for m in refusals))
    server_side("bad-length", b"\x00" + struct.pack("<I", 0))
    server_side("bad-version", b"\x00" + fr({"v": 2, "type": "command", "id": 1}))
    write("ipc_frame", "hello-tcp-token",
          b"\x00" + fr({**hello, "token": "s3cret"}))
    daemon_side = [
        {"v": 1, "type": "welcome", "role": "operator", "daemon_version": "0.1.0", "protocol": 1,
         "session_id": None, "telemetry_rate_hz": 100, "client_id": 3,
         "params": [{"name": "spring_damper.c_N_per_m", "value": 930000, "default": 930000,
                     "min": 10000, "max": 1e8, "unit": "N/m", "access": "operator",
                     "description": "spring"}]},
        {"v": 1, "type": "reply", "id": 4, "ok": False, "code": "refused",
         "error": "c_N_per_m 9e6 outside [3e5, 6e6] N/m", "persisted": True},
        {"v": 1, "type": "error", "code": "version",
         "error": "protocol version 2 not supported; this daemon speaks version 1"},
        {"v": 1, "type": "telemetry", "t_s": 12.5, "rod_force_N": 170500.0,
         "piston_position_m": 0.71, "piston_velocity_m_s": -0.002, "v_set_m_s": 0.001,
         "valve_command": 0.02, "valve_enable": True, "state": "damping", "faults": [],
         "first_fault": "none", "fault_action": "", "loop": {"cycles": 6250, "overruns": 0},
         "link": {"sensors_ready": True, "data_age_ms": 0.4},
         "kpi": {"amplitude_N": 1200.0, "decay_time_s": None, "damping_ratio": None},
         "skipped": 0},
        {"v": 1, "type": "event", "t_s": 3.0, "kind": "state_changed", "from": "standby",
         "to": "damping"},
        {"v": 1, "type": "session_data", "id": 9, "table": "events", "columns": ["id", "t_s"],
         "rows": [[1, 0.5], [2, 0.75]]},
        {"v": 1, "type": "session_end", "id": 9, "rows": {"events": 2}},
    ]
    write("ipc_frame", "daemon-messages", b"\x03" + b"".join(fr(m) for m in daemon_side))
    write("ipc_frame", "bad-version", b"\x00" + fr({**hello, "v": 2}))
    write("ipc_frame", "bad-not-object", b"\x00" + fr(b"[1,2,3]") + fr(b"{\"v\":1}"))
    write("ipc_frame", "bad-json", b"\x00" + fr(b"{\"v\":1,\"type\":") + fr(hello))
    write("ipc_frame", "bad-utf8", b"\x00" + fr(b"{\"v\":1,\"type\":\"\xff\xfe\"}"))
    write("ipc_frame", "bad-length-zero", b"\x00" + struct.pack("<I", 0) + b"{}")
    write("ipc_frame", "bad-length-huge", b"\x00" + struct.pack("<I", 65537) + b"{}")
    write("ipc_frame", "truncated", b"\x05" + fr(hello)[:-3])


def can():
    frames = log_frames()
    by_id = {}
    for i, d in frames:
        by_id.setdefault(i, []).append(d)
    rec = lambda sel, d, dt: bytes([sel, len(d)]) + d.ljust(8, b"\0") + bytes([dt])
    # A stretch of the recording: position/force and pressures at 500 Hz, valve status.
    stream = b"".join(rec(MESSAGE_IDS.index(i), d, 200) for i, d in frames[:48])
    write("can_frame", "recorded-stream", stream)
    for i, ds in by_id.items():
        write("can_frame", f"recorded-{i:03x}", b"".join(rec(MESSAGE_IDS.index(i), d, 200)
                                                      for d in ds[:6]))
    for i in (0x080, 0x700):
        ds = [frame(i, 0x1234 + 7 * c, c) for c in range(6)]
        write("can_frame", f"built-{i:03x}", b"".join(rec(MESSAGE_IDS.index(i), d, 200)
                                                   for d in ds))
    d = by_id[0x100][0]
    write("can_frame", "faults", rec(0, d, 1) + rec(0, d, 1)            # repeated counter
          + rec(0, bytes([d[0] ^ 1]) + d[1:], 1)                        # bad CRC
          + rec(0, d[:7], 1) + rec(0xF5, d, 0xFF) + rec(0, d, 0xFF))    # length, unknown id, gap
    write("udp_datagram", "none", b"")
    for n, (i, d) in enumerate(frames[:3] + [(0x080, frame(0x080, 99, 3)),
                                              (0x12345678 | 0x80000000, bytes(range(8)))]):
        dgram = (b"BDCN" + bytes([1, 0, len(d), 0]) + struct.pack("<QI", 0x1122334455667788, n)
                 + struct.pack("<I", i) + d.ljust(8, b"\0") + struct.pack("<Q", 123456789 + n))
        assert len(dgram) == 40
        write("udp_datagram", f"frame-{n}", dgram)


def candump():
    lines = LOG.read_text().splitlines(keepends=True)
    write("candump_line", "recorded-20-lines", "".join(lines[:20]))
    write("candump_line", "recorded-one", lines[0])
    write("candump_line", "formats", "".join([
        "(1700000000.123456) vcan0 100#0011223344556677\n",
        "(1700000000.123457) vcan0 12345678#DEADBEEF\n",
        "(1700000000.123458) vcan0 123#R\n",
        "(1700000000.123459) vcan0 123#R5\n",
        "(1700000000.123460) vcan0 20000004#0004000000000000\n",
        "(1700000000.123461) can0 101#11.22.33.44\n",
        "(1700000000.123462) can0 101#1122334455667788_C\n",
        "(1700000000.123463) can0 080#00 R\n",
        "(1700000000.123464) can0 700#\r\n",
        "# a comment, ignored by replay\n",
        "(1700000000.123465) can0 7FF#FF T\n",
    ]))
    write("candump_line", "bad-fd", "(1700000000.123456) vcan0 123##1112233\n")
    write("candump_line", "bad-later-line",
          lines[0] + "(1700000000.12345) vcan0 100#00\n" + lines[1])


def toml_files():
    write("daemon_config", "boomdampd.toml", (ROOT / "assets/config/boomdampd.toml").read_bytes())
    base = (ROOT / "assets/config/boomdampd.toml").read_text()
    write("daemon_config", "ipc-store", base + """
[ipc]
socket_path = "/tmp/boomdamp-fuzz/d.sock"
operator_groups = ["boomdamp"]
technician_uids = [0, 1000]
tcp_listen = "127.0.0.1:7010"
tcp_token = "s3cret-token-0123456789"
tcp_role = "operator"
max_clients = 4

[store]
enabled = true
path = "/tmp/boomdamp-fuzz/sessions.db"
telemetry_rate_hz = 50
""")
    write("daemon_config", "empty", "")
    for p in sorted((ROOT / "assets/plants").glob("*.toml")):
        if p.name != "uncertainty.toml":  # the uncertainty set, not a plant
            write("plant_config", p.name, p.read_bytes())
    for p in sorted((ROOT / "assets/scenarios").glob("*.toml")):
        write("scenario", p.name, p.read_bytes())
    # Several excitations at once and an evaluation window (no committed scenario has both).
    write("scenario", "several-excitations.toml", """name = "several"
duration_s = 30

[[excitation]]
kind = "tip_load_step"
amplitude_N = 1000
start_s = 1

[[excitation]]
kind = "tip_shake"
amplitude_N = 210
frequency_hz = 0
start_s = 5
end_s = 15

[evaluation]
start_s = 15
end_s = 30
""")


# The TOML targets' dictionaries hold TOML's syntax (the tokens as libFuzzer writes them), keys and
# values of the formats written by hand (the daemon config's every key, enum values), and - kept
# current here - every key ("key = ") and table header ("[t]", "[[t]]") of that target's seeds.
TOML_SYNTAX = [
    '"="',
    '"["',
    '"]"',
    '"[["',
    '"]]"',
    '"{"',
    '"}"',
    '"\\""',
    '"\'\'\'"',
    '"\\"\\"\\""',
    '","',
    '"."',
    '"#"',
    '"\\x0a"',
    '"true"',
    '"false"',
    '"inf"',
    '"-inf"',
    '"nan"',
    '"+nan"',
    '"1e309"',
    '"0x"',
    '"0o"',
    '"0b"',
    '"1979-05-27T07:32:00Z"',
    '"-0.0"',
    '"9223372036854775807"',
    '"-9223372036854775808"',
]


def toml_dict(target, committed):
    """The committed dictionary with what the seeds add appended (sorted), and that addition."""
    keys, tables = set(), set()
    for p in sorted((CORPUS / target).glob("seed-*")):
        for line in p.read_text().splitlines():
            m = re.match(r"\s*([A-Za-z0-9_]+)\s*=", line)
            if m:
                keys.add(m.group(1))
            m = re.match(r"\s*\[\[?\s*([A-Za-z0-9_.]+)\s*\]\]?", line)
            if m:
                tables.add(m.group(1))
    want = ['"%s = "' % k for k in sorted(keys)]
    for t in sorted(tables):
        want += ['"[%s]"' % t, '"[[%s]]"' % t]
    lines = committed.splitlines() or (
        [f"# libFuzzer dictionary for {target}: TOML syntax and every key of the committed inputs"]
        + TOML_SYNTAX)
    have = set(lines)
    missing = [w for w in want if w not in have]
    return "\n".join(lines + missing) + "\n", missing


def main():
    check = "--check" in sys.argv[1:]
    if check:
        # Regenerate into a copy and compare: a committed seed or dictionary that no longer
        # matches the repository's inputs (a new key, a new scenario) fails.
        import filecmp
        import shutil
        import tempfile
        global CORPUS
        real = CORPUS
        tmp = pathlib.Path(tempfile.mkdtemp(prefix="boomdamp-seeds-"))
        shutil.copytree(real, tmp / "corpus")
        CORPUS = tmp / "corpus"
    for d in CORPUS.glob("*/seed-*"):
        d.unlink()
    ipc()
    can()
    candump()
    toml_files()
    dicts = {}
    for t in ("daemon_config", "plant_config", "scenario"):
        path = HERE / f"{t}.dict"
        dicts[t] = toml_dict(t, path.read_text() if path.exists() else "")
    if check:
        stale = []
        for d in sorted(real.iterdir()):
            cmp = filecmp.dircmp(d, CORPUS / d.name)
            stale += [f"corpus/{d.name}/{n}" for n in cmp.left_only + cmp.right_only + cmp.diff_files
                      if n.startswith("seed-")]
        for t, (_, missing) in dicts.items():
            if missing:
                stale.append(f"{t}.dict (lacks {', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''})")
        shutil.rmtree(tmp)
        if stale:
            print("stale (run tests/fuzz/make_seeds.py and commit): " + " ".join(stale))
            return 1
        print("seeds and dictionaries current")
        return 0
    for t, (text, _) in dicts.items():
        (HERE / f"{t}.dict").write_text(text)
    for d in sorted(CORPUS.iterdir()):
        print(f"{d.name}: {len(list(d.iterdir()))} files")
    return 0


if __name__ == "__main__":
    sys.exit(main())
