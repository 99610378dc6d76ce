#!/usr/bin/python3
"""Cross-checks the C++ codec against an independent DBC reader (STYLE.md section 6).

Runs boomdamp-can-encode, decodes every candump -L line with Debian's python3-canmatrix, and checks:
  * each signal against the physical value asked for, within half a quantum (CASES below, keyed by
    DBC signal name and written independently of the C++ side, so a field bound to the wrong signal
    or a wrong scaling fails);
  * the CRC-8 SAE J1850 recomputed here from its definition (id LE, then bytes 1..7);
  * the rolling counter (starts at 14, +1 mod 16 per message) and that bits outside every signal
    are 0;
  * the compiled-in message table (boomdamp-can-encode --table) against canmatrix's reading of the
    DBC: ids, lengths, periods, timeouts and every signal's layout and scaling. That checks our own
    DBC parser, gen_can_messages.py, against someone else's.
Then it breaks the inputs on purpose and requires every breakage to be reported, so that a checker
that has gone blind fails instead of passing.

Usage: check_with_canmatrix.py --dbc assets/can/boomdamp.dbc --encoder build/bin/boomdamp-can-encode
Exit status 0 only if everything matched and every mutation was caught.
"""

import argparse
import copy
import json
import logging
import re
import subprocess
import sys

# Expected physical values per output line of boomdamp-can-encode, in its order. Values outside the
# raw range are written as what must arrive (the saturated value), NaN as 0.
CASES = [
    ("CYL_STATE", {"PISTON_POSITION": 0.0, "ROD_FORCE": 0.0}),
    ("CYL_STATE", {"PISTON_POSITION": 2.0, "ROD_FORCE": 500000.0}),
    ("CYL_STATE", {"PISTON_POSITION": 0.0, "ROD_FORCE": -500000.0}),
    ("CYL_STATE", {"PISTON_POSITION": 1.23456, "ROD_FORCE": -12345.4}),
    ("CYL_STATE", {"PISTON_POSITION": 0.7071068, "ROD_FORCE": 98765.6}),
    ("CYL_STATE", {"PISTON_POSITION": 1048575e-5, "ROD_FORCE": 524287.0}),
    ("CYL_STATE", {"PISTON_POSITION": 0.0, "ROD_FORCE": -524288.0}),
    ("CYL_PRESSURES", {"SUPPLY_PRESSURE": 0.0, "PRESSURE_A": 0.0, "PRESSURE_B": 0.0}),
    ("CYL_PRESSURES", {"SUPPLY_PRESSURE": 60e6, "PRESSURE_A": 60e6, "PRESSURE_B": 60e6}),
    ("CYL_PRESSURES", {"SUPPLY_PRESSURE": 21e6, "PRESSURE_A": 12.3456e6, "PRESSURE_B": 0.5e6}),
    ("CYL_PRESSURES", {"SUPPLY_PRESSURE": 0.0, "PRESSURE_A": 65.535e6, "PRESSURE_B": 65.535e6}),
    ("VALVE_CMD", {"VALVE_ENABLE": 0, "VALVE_COMMAND": 0.0}),
    ("VALVE_CMD", {"VALVE_ENABLE": 1, "VALVE_COMMAND": 32767 / 32768}),
    ("VALVE_CMD", {"VALVE_ENABLE": 1, "VALVE_COMMAND": -1.0}),
    ("VALVE_CMD", {"VALVE_ENABLE": 1, "VALVE_COMMAND": 0.123456}),
    ("VALVE_CMD", {"VALVE_ENABLE": 1, "VALVE_COMMAND": -0.5}),
    ("VALVE_CMD", {"VALVE_ENABLE": 1, "VALVE_COMMAND": 0.0}),
    ("VALVE_STATUS", {"VALVE_STATE": 0, "SPOOL_POSITION": 0.0, "VALVE_FAULT_CODE": 0}),
    ("VALVE_STATUS", {"VALVE_STATE": 1, "SPOOL_POSITION": 0.25, "VALVE_FAULT_CODE": 0}),
    ("VALVE_STATUS", {"VALVE_STATE": 2, "SPOOL_POSITION": -0.99, "VALVE_FAULT_CODE": 255}),
    ("VALVE_STATUS", {"VALVE_STATE": 15, "SPOOL_POSITION": 0.5, "VALVE_FAULT_CODE": 17}),
    ("DAEMON_HEARTBEAT", {"DAEMON_STATE": 0, "DAEMON_FAULT_CODE": 0, "LOOP_OVERRUNS": 0}),
    ("DAEMON_HEARTBEAT", {"DAEMON_STATE": 1, "DAEMON_FAULT_CODE": 0, "LOOP_OVERRUNS": 1234}),
    ("DAEMON_HEARTBEAT", {"DAEMON_STATE": 2, "DAEMON_FAULT_CODE": 42, "LOOP_OVERRUNS": 65535}),
    ("PUMP_STATE", {"PUMPING": 0, "LINE_FILLED": 0, "STROKE_COUNT": 0, "DELIVERY_RATE": 0.0,
                    "CONCRETE_PRESSURE": 0.0}),
    ("PUMP_STATE", {"PUMPING": 1, "LINE_FILLED": 1, "STROKE_COUNT": 255, "DELIVERY_RATE": 160.0,
                    "CONCRETE_PRESSURE": 8.5e6}),
    ("PUMP_STATE", {"PUMPING": 1, "LINE_FILLED": 0, "STROKE_COUNT": 17, "DELIVERY_RATE": 655.35,
                    "CONCRETE_PRESSURE": 0.0}),
    ("BOOM_POSE", {"INCLINATION_A": 0.0, "INCLINATION_B": 0.0, "INCLINATION_C": 0.0,
                   "INCLINATION_D": 0.0}),
    ("BOOM_POSE", {"INCLINATION_A": 45.0, "INCLINATION_B": 12.35, "INCLINATION_C": -7.5,
                   "INCLINATION_D": -90.0}),
    ("BOOM_POSE", {"INCLINATION_A": 180.0, "INCLINATION_B": -180.0, "INCLINATION_C": 204.75,
                   "INCLINATION_D": -204.8}),
]
FIRST_COUNTER = 14

CANDUMP_LINE = re.compile(r"^\((\d+\.\d{6})\) (\S+) ([0-9A-F]{3})#([0-9A-F]{0,16})$")


def crc8_j1850(data, reg=0xFF):
    """CRC-8/SAE-J1850: poly 0x1D, init 0xFF, no reflection, xor-out 0xFF."""
    for byte in data:
        reg ^= byte
        for _ in range(8):
            reg = ((reg << 1) ^ 0x1D) & 0xFF if reg & 0x80 else (reg << 1) & 0xFF
    return reg ^ 0xFF


def bus_crc(can_id, data):
    return crc8_j1850(bytes([can_id & 0xFF, (can_id >> 8) & 0xFF]) + bytes(data[1:]))


def parse_candump(text):
    frames, errors = [], []
    for n, line in enumerate(text.splitlines(), 1):
        m = CANDUMP_LINE.match(line)
        if not m or len(m.group(4)) % 2:
            errors.append(f"line {n}: not candump -L format: {line!r}")
            continue
        frames.append((int(m.group(3), 16), bytes.fromhex(m.group(4))))
    return frames, errors


def frame_by_id(db, can_id):
    for frame in db.frames:
        if frame.arbitration_id.id == can_id and not frame.arbitration_id.extended:
            return frame
    return None


def check_frames(db, frames):
    errors = []
    if len(frames) != len(CASES):
        errors.append(f"{len(frames)} frames, expected {len(CASES)}")
    last_counter = {}
    for n, ((can_id, data), (msg_name, expected)) in enumerate(zip(frames, CASES), 1):
        where = f"frame {n} ({msg_name})"
        frame = frame_by_id(db, can_id)
        if frame is None:
            errors.append(f"{where}: id {can_id:#x} is not in the DBC")
            continue
        if frame.name != msg_name:
            errors.append(f"{where}: id {can_id:#x} is {frame.name}")
            continue
        if len(data) != frame.size:
            errors.append(f"{where}: {len(data)} bytes, DBC says {frame.size}")
            continue
        decoded = frame.decode(data)
        crc_name, counter_name = f"{frame.name}_CRC", f"{frame.name}_COUNTER"
        for sig in frame.signals:
            if sig.name in (crc_name, counter_name):
                continue
            if sig.name not in expected:
                errors.append(f"{where}: DBC signal {sig.name} has no expected value")
                continue
            got = float(decoded[sig.name].phys_value)
            want = float(expected[sig.name])
            tol = 0.5 * abs(float(sig.factor)) * (1 + 1e-9)
            if abs(got - want) > tol:
                errors.append(f"{where}: {sig.name} = {got!r}, expected {want!r} +- {tol:g}")
        for name in expected:
            if frame.signal_by_name(name) is None:
                errors.append(f"{where}: expected signal {name} is not in the DBC")
        crc_sent = int(decoded[crc_name].raw_value)
        if crc_sent != bus_crc(can_id, data):
            errors.append(f"{where}: CRC {crc_sent:#04x}, recomputed {bus_crc(can_id, data):#04x}")
        counter = int(decoded[counter_name].raw_value)
        want_counter = (last_counter[can_id] + 1) % 16 if can_id in last_counter else FIRST_COUNTER
        if counter != want_counter:
            errors.append(f"{where}: counter {counter}, expected {want_counter}")
        last_counter[can_id] = counter
        used = 0
        for sig in frame.signals:
            used |= ((1 << int(sig.size)) - 1) << int(sig.start_bit)
        stray = int.from_bytes(data, "little") & ~used
        if stray:
            errors.append(f"{where}: bits outside every signal are set: {stray:#x}")
    return errors


def check_table(db, table):
    errors = []
    names = [f.name for f in db.frames]
    if [m["name"] for m in table] != names:
        errors.append(f"table messages {[m['name'] for m in table]} != DBC {names}")
    for entry in table:
        frame = next((f for f in db.frames if f.name == entry["name"]), None)
        if frame is None:
            continue
        where = f"table {entry['name']}"
        want = {
            "id": frame.arbitration_id.id,
            "dlc": frame.size,
            "period_ms": int(frame.attribute("GenMsgCycleTime", db)),
            "timeout_ms": int(frame.attribute("BoomdampTimeoutMs", db)),
            "counter_signal": f"{frame.name}_COUNTER",
            "crc_signal": f"{frame.name}_CRC",
        }
        for key, value in want.items():
            if entry[key] != value:
                errors.append(f"{where}: {key} = {entry[key]!r}, DBC says {value!r}")
        if [s["name"] for s in entry["signals"]] != [s.name for s in frame.signals]:
            errors.append(f"{where}: signals {[s['name'] for s in entry['signals']]} differ")
            continue
        for ours, theirs in zip(entry["signals"], frame.signals):
            if not theirs.is_little_endian:
                errors.append(f"{where}.{theirs.name}: DBC says Motorola byte order")
            want_sig = {
                "start_bit": int(theirs.start_bit), "bit_length": int(theirs.size),
                "is_signed": bool(theirs.is_signed), "factor": float(theirs.factor),
                "offset": float(theirs.offset), "min": float(theirs.min),
                "max": float(theirs.max), "unit": theirs.unit,
            }
            for key, value in want_sig.items():
                if ours[key] != value:
                    errors.append(f"{where}.{theirs.name}: {key} = {ours[key]!r}, DBC {value!r}")
    return errors


def with_crc(can_id, data):
    data = bytearray(data)
    data[0] = bus_crc(can_id, data)
    return bytes(data)


def mutations(frames, table):
    """(description, frames, table) variants that a working checker must reject."""
    def frames_with(index, new):
        out = list(frames)
        out[index] = new
        return out

    can_id, data = frames[3]  # CYL_STATE 1.23456 m / -12345.4 N
    flipped = bytearray(data)
    flipped[4] ^= 0x01
    yield "one flipped data bit", frames_with(3, (can_id, bytes(flipped))), table
    yield "a signal changed, CRC fixed up", frames_with(3, (can_id, with_crc(can_id, flipped))), table
    skipped = bytearray(data)
    skipped[1] = (skipped[1] & 0xF0) | ((skipped[1] + 1) & 0x0F)
    yield "a counter skipped, CRC fixed up", frames_with(3, (can_id, with_crc(can_id, skipped))), table
    stray = bytearray(frames[0][1])
    stray[7] |= 0x80  # CYL_STATE bit 63 belongs to no signal
    yield "a stray bit set", frames_with(0, (frames[0][0], with_crc(frames[0][0], stray))), table
    yield "a frame missing", frames[:-1], table
    yield "a frame under the wrong id", frames_with(7, (frames[0][0], frames[7][1])), table
    bad = copy.deepcopy(table)
    bad[0]["signals"][2]["factor"] *= 10
    yield "a wrong factor in the table", frames, bad
    bad = copy.deepcopy(table)
    bad[2]["timeout_ms"] += 1
    yield "a wrong timeout in the table", frames, bad
    bad = copy.deepcopy(table)
    bad[1]["signals"][3]["start_bit"] += 1
    yield "a wrong start bit in the table", frames, bad


def run(encoder, *args):
    result = subprocess.run([encoder, *args], capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise RuntimeError(f"{encoder} {' '.join(args)} exited {result.returncode}: {result.stderr}")
    return result.stdout


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dbc", required=True)
    parser.add_argument("--encoder", required=True)
    args = parser.parse_args()

    logging.getLogger("canmatrix").setLevel(logging.ERROR)  # "ldf is not supported" and the like
    import canmatrix.formats  # noqa: E402 - after the logging setup on purpose

    if crc8_j1850(b"123456789") != 0x4B:
        print("FAIL: this script's own CRC-8/SAE-J1850 misses the catalogue check value 0x4B")
        return 1
    db = canmatrix.formats.loadp_flat(args.dbc)
    frames, errors = parse_candump(run(args.encoder))
    table = json.loads(run(args.encoder, "--table"))
    errors += check_frames(db, frames)
    errors += check_table(db, table)
    for e in errors:
        print(f"FAIL: {e}")
    if errors:
        return 1

    blind = []
    for description, bad_frames, bad_table in mutations(frames, table):
        if not check_frames(db, bad_frames) and not check_table(db, bad_table):
            blind.append(description)
    for description in blind:
        print(f"FAIL: the checker did not notice {description}")
    if blind:
        return 1
    n_signals = sum(len(expected) for _, expected in CASES)
    print(f"OK: {len(frames)} frames / {n_signals} signals decoded by canmatrix within half a "
          f"quantum, CRC and counters recomputed; table of {len(table)} messages matches the DBC; "
          f"all deliberate breakages caught")
    return 0


if __name__ == "__main__":
    sys.exit(main())
