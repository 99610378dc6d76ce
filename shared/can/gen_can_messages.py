#!/usr/bin/python3
"""Generates boomdamp/can/messages.gen.hpp from the bus DBC (STYLE.md section 6).

The DBC is the only source of every CAN id, length, period, timeout and scaling; this script turns
it into a constexpr C++ table plus one typed struct per message, so that nothing about the bus is
typed twice. It uses the standard library only, so the build needs nothing beyond Debian's python3.

Supported DBC subset (everything else is ignored, anything ambiguous is an error):
  BO_ <id> <NAME>: <dlc> <tx>             standard 11-bit ids only, dlc 1..8
  SG_ <NAME> : <start>|<len>@1<+|-> (<factor>,<offset>) [<min>|<max>] "<unit>" <rx>
                                          Intel byte order only, 1..32 bits, no multiplexing
  BA_ "GenMsgCycleTime" BO_ <id> <ms>;    period, required > 0 for every message
  BA_ "BoomdampTimeoutMs" BO_ <id> <ms>;  receive timeout, required >= period
  CM_ BO_ / CM_ SG_                       copied as doc comments
  VAL_ <id> <SIGNAL> <n> "<label>" ... ;  emitted as named constants on the struct

Bus conventions checked here (and again by static_assert in C++, see message_table.hpp):
  * every message <MSG> has <MSG>_CRC at 0|8 (CRC-8 SAE J1850 in byte 0) and <MSG>_COUNTER, a
    4-bit unsigned rolling counter at 8|4;
  * signals do not overlap and fit in the message length;
  * DBC [min|max] lies inside the raw range, allowing at most one quantum of overshoot (a signed
    Q15 value is declared [-1|1] although +1 itself is one step beyond raw 32767).

Naming rules (the C++ names are derived, never chosen):
  * struct name   = the message name in PascalCase: each '_'-separated word capitalised, the rest
                    lower case.                               CYL_STATE -> CylState
  * field name    = snake_case(signal name) + '_' + unit suffix, the suffix omitted when the DBC unit
                    is empty.                                  ROD_FORCE, "N" -> rod_force_N
      snake_case: an '_' is put between a lower-case letter or digit and a following capital, then
                  everything is lower-cased.                  PistonPos -> piston_pos
      unit suffix: the unit verbatim (case kept: N, Pa, m) except '/' -> '_per_', '%' -> 'pct',
                  '\u00b0' -> 'deg', '^' dropped, any other non [A-Za-z0-9] -> '_'.
                                                               "m/s^2" -> m_per_s2
  * the <MSG>_CRC and <MSG>_COUNTER signals get no field: encode() fills them.
  * field type    = integer when the signal is integer-valued by construction, i.e. factor == 1,
                    offset == 0 and length <= 16 bits: uint8_t/uint16_t (int8_t/int16_t if signed),
                    the smallest holding the raw range. Everything else is double. Enables, states
                    and fault codes are therefore compared exactly, and ROD_FORCE (20 bits) stays
                    double like every other physical quantity.
  * table entry   = k<Struct>Desc (MessageDesc); signal array k<Struct>Signals.
  * VAL_ constant = k + PascalCase(signal) + PascalCase(label), a static member of the struct.
                                             VALVE_STATE 0 "neutral" -> ValveStatus::kValveStateNeutral

Usage: gen_can_messages.py --dbc boomdamp.dbc --out .../boomdamp/can/messages.gen.hpp
"""

import argparse
import os
import re
import sys

CPP_KEYWORDS = {
    "alignas", "alignof", "and", "asm", "auto", "bool", "break", "case", "catch", "char", "class",
    "const", "constexpr", "continue", "default", "delete", "do", "double", "else", "enum",
    "explicit", "export", "extern", "false", "float", "for", "friend", "goto", "if", "inline",
    "int", "long", "mutable", "namespace", "new", "noexcept", "not", "nullptr", "operator", "or",
    "private", "protected", "public", "register", "return", "short", "signed", "sizeof", "static",
    "struct", "switch", "template", "this", "throw", "true", "try", "typedef", "typename", "union",
    "unsigned", "using", "virtual", "void", "volatile", "while", "xor",
}

RE_BO = re.compile(r"^BO_\s+(\d+)\s+([A-Za-z_][A-Za-z0-9_]*)\s*:\s*(\d+)\s+(\S+)\s*$")
RE_SG = re.compile(
    r"^SG_\s+([A-Za-z_][A-Za-z0-9_]*)\s*(\S+)?\s*:\s*"
    r"(\d+)\|(\d+)@([01])([+-])\s*"
    r"\(\s*([^,\s]+)\s*,\s*([^)\s]+)\s*\)\s*"
    r"\[\s*([^|\s]+)\s*\|\s*([^\]\s]+)\s*\]\s*"
    r"\"([^\"]*)\"\s*(.*)$")
RE_BA_BO = re.compile(r"BA_\s+\"([A-Za-z0-9_]+)\"\s+BO_\s+(\d+)\s+([^;\s]+)\s*;")
RE_CM_BO = re.compile(r"CM_\s+BO_\s+(\d+)\s+\"([^\"]*)\"\s*;", re.S)
RE_CM_SG = re.compile(r"CM_\s+SG_\s+(\d+)\s+([A-Za-z_][A-Za-z0-9_]*)\s+\"([^\"]*)\"\s*;", re.S)
RE_VAL = re.compile(r"VAL_\s+(\d+)\s+([A-Za-z_][A-Za-z0-9_]*)\s+((?:-?\d+\s+\"[^\"]*\"\s*)+);")
RE_VAL_ITEM = re.compile(r"(-?\d+)\s+\"([^\"]*)\"")

DBC_EXTENDED_ID_FLAG = 0x80000000
MAX_STANDARD_ID = 0x7FF


class DbcError(Exception):
    pass


def fail(where, msg):
    raise DbcError(f"{where}: {msg}")


def pascal_case(name):
    return "".join(w[:1].upper() + w[1:].lower() for w in snake_case(name).split("_") if w)


def snake_case(name):
    s = re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", name)
    return re.sub(r"_+", "_", s).strip("_").lower()


def unit_suffix(unit):
    s = unit.replace("/", "_per_").replace("%", "pct").replace("\u00b0", "deg").replace("^", "")
    s = re.sub(r"[^A-Za-z0-9]", "_", s)
    return re.sub(r"_+", "_", s).strip("_")


def check_identifier(ident, where):
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", ident) or ident in CPP_KEYWORDS:
        fail(where, f"derived name '{ident}' is not a valid C++ identifier")


def parse_number(text, where):
    try:
        return float(text)
    except ValueError:
        fail(where, f"'{text}' is not a number")


def parse_int(text, where):
    try:
        return int(text)
    except ValueError:
        fail(where, f"'{text}' is not an integer")


def raw_range(length, signed):
    if signed:
        return -(1 << (length - 1)), (1 << (length - 1)) - 1
    return 0, (1 << length) - 1


def parse_dbc(path):
    with open(path, encoding="utf-8", errors="strict") as f:
        text = f.read()
    name = os.path.basename(path)
    messages = []
    by_id = {}
    current = None
    for lineno, raw_line in enumerate(text.splitlines(), 1):
        line = raw_line.strip()
        where = f"{name}:{lineno}"
        if line.startswith("BO_ "):
            m = RE_BO.match(line)
            if not m:
                fail(where, "cannot parse BO_ line")
            dbc_id = int(m.group(1))
            if dbc_id & DBC_EXTENDED_ID_FLAG or dbc_id > MAX_STANDARD_ID:
                fail(where, f"id {dbc_id:#x} is not a standard 11-bit id (only those are supported)")
            if dbc_id in by_id:
                fail(where, f"duplicate message id {dbc_id:#x}")
            current = {
                "id": dbc_id, "name": m.group(2), "dlc": parse_int(m.group(3), where),
                "signals": [], "comment": "", "attrs": {}, "where": where,
            }
            if not 1 <= current["dlc"] <= 8:
                fail(where, f"dlc {current['dlc']} outside 1..8 (classic CAN)")
            messages.append(current)
            by_id[dbc_id] = current
        elif line.startswith("SG_ "):
            if current is None:
                fail(where, "SG_ outside a BO_")
            m = RE_SG.match(line)
            if not m:
                fail(where, "cannot parse SG_ line")
            if m.group(2):
                fail(where, f"multiplexed signal '{m.group(1)}' is not supported")
            if m.group(5) != "1":
                fail(where, f"signal '{m.group(1)}' is Motorola (@0); only Intel (@1) is supported")
            sig = {
                "name": m.group(1),
                "start": parse_int(m.group(3), where),
                "length": parse_int(m.group(4), where),
                "signed": m.group(6) == "-",
                "factor": parse_number(m.group(7), where),
                "offset": parse_number(m.group(8), where),
                "min": parse_number(m.group(9), where),
                "max": parse_number(m.group(10), where),
                "unit": m.group(11),
                "comment": "",
                "values": [],
                "where": where,
            }
            current["signals"].append(sig)
        elif line and not raw_line[:1].isspace():
            current = None  # any other top-level statement ends the BO_ block

    for m in RE_BA_BO.finditer(text):
        msg = by_id.get(int(m.group(2)))
        if msg is None:
            fail(name, f"BA_ {m.group(1)} for unknown message id {m.group(2)}")
        msg["attrs"][m.group(1)] = m.group(3)
    for m in RE_CM_BO.finditer(text):
        msg = by_id.get(int(m.group(1)))
        if msg is None:
            fail(name, f"CM_ BO_ for unknown message id {m.group(1)}")
        msg["comment"] = m.group(2)
    for m in RE_CM_SG.finditer(text):
        sig = find_signal(by_id, int(m.group(1)), m.group(2), name, "CM_ SG_")
        sig["comment"] = m.group(3)
    for m in RE_VAL.finditer(text):
        sig = find_signal(by_id, int(m.group(1)), m.group(2), name, "VAL_")
        sig["values"] = [(int(v), label) for v, label in RE_VAL_ITEM.findall(m.group(3))]
    return messages


def find_signal(by_id, msg_id, sig_name, where, what):
    msg = by_id.get(msg_id)
    if msg is None:
        fail(where, f"{what} for unknown message id {msg_id}")
    for sig in msg["signals"]:
        if sig["name"] == sig_name:
            return sig
    fail(where, f"{what} for unknown signal {msg['name']}.{sig_name}")


def integer_type(sig):
    if sig["factor"] != 1.0 or sig["offset"] != 0.0 or sig["length"] > 16:
        return None
    bits = 8 if sig["length"] <= 8 else 16
    return f"std::{'int' if sig['signed'] else 'uint'}{bits}_t"


def validate_and_derive(messages):
    if not messages:
        fail("DBC", "no messages")
    struct_names = set()
    for msg in messages:
        where = f"{msg['where']} ({msg['name']})"
        msg["struct"] = pascal_case(msg["name"])
        check_identifier(msg["struct"], where)
        if msg["struct"] in struct_names:
            fail(where, f"struct name {msg['struct']} derived twice")
        struct_names.add(msg["struct"])

        for attr, key in (("GenMsgCycleTime", "period_ms"), ("BoomdampTimeoutMs", "timeout_ms")):
            if attr not in msg["attrs"]:
                fail(where, f"missing BA_ \"{attr}\" (required for every message)")
            msg[key] = parse_int(msg["attrs"][attr], where)
            if msg[key] <= 0:
                fail(where, f"{attr} must be > 0")
        if msg["timeout_ms"] < msg["period_ms"]:
            fail(where, "BoomdampTimeoutMs is shorter than the period: every frame would time out")

        used_bits = {}
        names = set()
        fields = set()
        for index, sig in enumerate(msg["signals"]):
            swhere = f"{sig['where']} ({msg['name']}.{sig['name']})"
            sig["index"] = index
            if sig["name"] in names:
                fail(swhere, "duplicate signal name")
            names.add(sig["name"])
            if not 1 <= sig["length"] <= 32:
                fail(swhere, "length must be 1..32 bits (the codec keeps raw values exact in int64)")
            if sig["start"] + sig["length"] > 8 * msg["dlc"]:
                fail(swhere, f"signal does not fit in {msg['dlc']} bytes")
            for bit in range(sig["start"], sig["start"] + sig["length"]):
                if bit in used_bits:
                    fail(swhere, f"bit {bit} overlaps signal {used_bits[bit]}")
                used_bits[bit] = sig["name"]
            if sig["factor"] == 0.0:
                fail(swhere, "factor must not be 0")
            lo, hi = raw_range(sig["length"], sig["signed"])
            phys = sorted((lo * sig["factor"] + sig["offset"], hi * sig["factor"] + sig["offset"]))
            quantum = abs(sig["factor"])
            if sig["min"] > sig["max"]:
                fail(swhere, "min > max")
            if sig["min"] < phys[0] - quantum or sig["max"] > phys[1] + quantum:
                fail(swhere, f"[{sig['min']}|{sig['max']}] exceeds the raw range "
                             f"[{phys[0]}|{phys[1]}] by more than a quantum")

            sig["role"] = "data"
            if sig["name"] == msg["name"] + "_CRC":
                sig["role"] = "crc"
                if (sig["start"], sig["length"], sig["signed"], sig["factor"], sig["offset"]) != \
                        (0, 8, False, 1.0, 0.0):
                    fail(swhere, "the CRC signal must be 0|8@1+ (1,0): the CRC covers bytes 1..7")
                msg["crc_index"] = index
            elif sig["name"] == msg["name"] + "_COUNTER":
                sig["role"] = "counter"
                if (sig["length"], sig["signed"], sig["factor"], sig["offset"]) != \
                        (4, False, 1.0, 0.0):
                    fail(swhere, "the counter signal must be 4-bit unsigned with (1,0)")
                msg["counter_index"] = index
            else:
                field = snake_case(sig["name"])
                suffix = unit_suffix(sig["unit"])
                if suffix:
                    field += "_" + suffix
                check_identifier(field, swhere)
                if field in fields:
                    fail(swhere, f"field name {field} derived twice")
                fields.add(field)
                sig["field"] = field
                sig["ctype"] = integer_type(sig) or "double"
        for key, what in (("crc_index", "_CRC"), ("counter_index", "_COUNTER")):
            if key not in msg:
                fail(where, f"missing signal {msg['name']}{what} (every message carries one)")
        if not any(s["role"] == "data" for s in msg["signals"]):
            fail(where, "message has no data signals")


def cpp_double(value):
    text = repr(float(value))
    if text in ("inf", "-inf", "nan"):
        raise DbcError(f"non-finite number {text}")
    return text


def cpp_string(text):
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def comment_text(text):
    return " ".join(text.split())


def wrap_comment(text, indent, width=100):
    """Wraps text into '// ' lines so that the generated header also honours the 100 columns."""
    prefix = " " * indent + "// "
    lines, line = [], ""
    for word in text.split():
        if line and len(prefix) + len(line) + 1 + len(word) > width:
            lines.append(prefix + line)
            line = word
        else:
            line = f"{line} {word}" if line else word
    if line:
        lines.append(prefix + line)
    return lines


def emit(messages, dbc_name):
    out = []
    w = out.append
    w(f"// GENERATED by shared/can/gen_can_messages.py from assets/can/{dbc_name}. Do not edit:")
    w("// change the DBC (the only source of the bus layout) and rebuild.")
    w("#pragma once")
    w("")
    w("#include <array>")
    w("#include <cstddef>")
    w("#include <cstdint>")
    w("#include <tuple>")
    w("")
    w("#include \"boomdamp/can/message_table.hpp\"")
    w("")
    w("namespace boomdamp::can {")
    w("")
    loop_period = min(m["period_ms"] for m in messages)
    w("// The shortest period on the bus; messages with this period are sent once per control-loop")
    w("// tick, so bus_load() rescales exactly these when asked about a different loop rate.")
    w(f"inline constexpr std::uint32_t kLoopPeriodMs = {loop_period};")
    w("")
    for msg in messages:
        s = msg["struct"]
        n = len(msg["signals"])
        if msg["comment"]:
            out.extend(wrap_comment(comment_text(msg["comment"]), 0))
        w(f"inline constexpr std::array<SignalDesc, {n}> k{s}Signals{{{{")
        w("    // name, start_bit, bit_length, is_signed, factor, offset, min, max, unit")
        for sig in msg["signals"]:
            w(f"    {{{cpp_string(sig['name'])}, {sig['start']}, {sig['length']}, "
              f"{'true' if sig['signed'] else 'false'}, {cpp_double(sig['factor'])}, "
              f"{cpp_double(sig['offset'])}, {cpp_double(sig['min'])}, {cpp_double(sig['max'])}, "
              f"{cpp_string(sig['unit'])}}},")
        w("}};")
        w(f"inline constexpr MessageDesc k{s}Desc{{")
        w(f"    .name = {cpp_string(msg['name'])},")
        w(f"    .id = {msg['id']:#05x},")
        w(f"    .dlc = {msg['dlc']},")
        w(f"    .period_ms = {msg['period_ms']},")
        w(f"    .timeout_ms = {msg['timeout_ms']},")
        w(f"    .counter_signal = {msg['counter_index']},")
        w(f"    .crc_signal = {msg['crc_index']},")
        w(f"    .signals = k{s}Signals,")
        w("};")
        w(f"static_assert(is_valid_message(k{s}Desc), \"{msg['name']} breaks a bus convention\");")
        w("")
        w(f"struct {s} {{")
        for sig in msg["signals"]:
            if sig["role"] != "data":
                continue
            for value, label in sig["values"]:
                const = "k" + pascal_case(sig["name"]) + pascal_case(unit_suffix(label))
                check_identifier(const, sig["where"])
                lit = str(value) if sig["ctype"] != "double" else cpp_double(value)
                w(f"  static constexpr {sig['ctype']} {const} = {lit};")
        for sig in msg["signals"]:
            if sig["role"] != "data":
                continue
            unit = f" {sig['unit']}" if sig["unit"] else ""
            doc = (f"[{sig['min']:g}, {sig['max']:g}]{unit}, {sig['factor']:g}{unit}/bit"
                   f"{' (signed)' if sig['signed'] else ''}.")
            if sig["comment"]:
                doc += " " + comment_text(sig["comment"])
            out.extend(wrap_comment(doc, 2))
            init = "0.0" if sig["ctype"] == "double" else "0"
            w(f"  {sig['ctype']} {sig['field']} = {init};")
        w("};")
        w("")
        data = [sig for sig in msg["signals"] if sig["role"] == "data"]
        w("template <>")
        w(f"struct MessageTraits<{s}> {{")
        w(f"  static constexpr const MessageDesc& kDesc = k{s}Desc;")
        w("  static constexpr std::tuple kFields{")
        for sig in data:
            w(f"      FieldRef<{s}, {sig['ctype']}>{{&{s}::{sig['field']}, {sig['index']}}},")
        w("  };")
        w("};")
        w("")
    w("// Every message of the DBC, in DBC order.")
    w(f"inline constexpr std::array<const MessageDesc*, {len(messages)}> kAllMessages{{{{")
    for msg in messages:
        w(f"    &k{msg['struct']}Desc,")
    w("}};")
    w("")
    w("// The typed structs, in the same order as kAllMessages (for typed tests and dispatch).")
    w(f"using AllMessageTypes = std::tuple<{', '.join(m['struct'] for m in messages)}>;")
    w("")
    w("}  // namespace boomdamp::can")
    return "\n".join(out) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dbc", required=True)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    try:
        messages = parse_dbc(args.dbc)
        validate_and_derive(messages)
        text = emit(messages, os.path.basename(args.dbc))
    except (DbcError, OSError, UnicodeDecodeError) as e:
        print(f"gen_can_messages.py: error: {e}", file=sys.stderr)
        return 1
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    tmp = args.out + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(tmp, args.out)  # never leave a half-written header for a parallel compile
    return 0


if __name__ == "__main__":
    sys.exit(main())
