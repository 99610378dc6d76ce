#!/usr/bin/python3
"""Tests of shared/can/gen_can_messages.py: the naming rules and that a DBC breaking a bus convention
is refused with an error rather than turned into a header.

Usage: test_gen_can_messages.py <path to gen_can_messages.py> <path to boomdamp.dbc>
"""

import importlib.util
import os
import sys
import tempfile
import unittest

GEN_PATH, DBC_PATH = sys.argv[1], sys.argv[2]
spec = importlib.util.spec_from_file_location("gen_can_messages", GEN_PATH)
gen = importlib.util.module_from_spec(spec)
spec.loader.exec_module(gen)

GOOD_MESSAGE = """\
BO_ 16 TEST_MSG: 8 A
 SG_ TEST_MSG_CRC : 0|8@1+ (1,0) [0|255] "" B
 SG_ TEST_MSG_COUNTER : 8|4@1+ (1,0) [0|15] "" B
 SG_ SPEED : 16|16@1- (0.01,0) [-300|300] "m/s" B
 SG_ MODE : 12|4@1+ (1,0) [0|15] "" B
"""
GOOD_ATTRS = """\
BA_ "GenMsgCycleTime" BO_ 16 10;
BA_ "BoomdampTimeoutMs" BO_ 16 50;
"""


def generate(text):
    with tempfile.TemporaryDirectory() as d:
        dbc = os.path.join(d, "t.dbc")
        with open(dbc, "w", encoding="utf-8") as f:
            f.write(text)
        messages = gen.parse_dbc(dbc)
        gen.validate_and_derive(messages)
        return gen.emit(messages, "t.dbc")


class Naming(unittest.TestCase):
    def test_struct_names(self):
        self.assertEqual(gen.pascal_case("CYL_STATE"), "CylState")
        self.assertEqual(gen.pascal_case("DAEMON_HEARTBEAT"), "DaemonHeartbeat")
        self.assertEqual(gen.pascal_case("PistonPos"), "PistonPos")

    def test_snake_case(self):
        self.assertEqual(gen.snake_case("PRESSURE_A"), "pressure_a")
        self.assertEqual(gen.snake_case("PistonPos2Max"), "piston_pos2_max")

    def test_unit_suffix(self):
        self.assertEqual(gen.unit_suffix("N"), "N")
        self.assertEqual(gen.unit_suffix("Pa"), "Pa")
        self.assertEqual(gen.unit_suffix("m/s^2"), "m_per_s2")
        self.assertEqual(gen.unit_suffix("%"), "pct")
        self.assertEqual(gen.unit_suffix("\u00b0C"), "degC")
        self.assertEqual(gen.unit_suffix(""), "")

    def test_generated_fields_and_types(self):
        header = generate(GOOD_MESSAGE + GOOD_ATTRS)
        self.assertIn("struct TestMsg {", header)
        self.assertIn("double speed_m_per_s = 0.0;", header)
        self.assertIn("std::uint8_t mode = 0;", header)  # factor 1, offset 0, <= 16 bits
        self.assertNotIn("test_msg_crc", header)
        self.assertNotIn("test_msg_counter", header)

    def test_real_dbc_names(self):
        with open(DBC_PATH, encoding="utf-8") as f:
            header = generate(f.read())
        for decl in ("struct CylState {", "double piston_position_m", "double rod_force_N",
                     "struct CylPressures {", "double supply_pressure_Pa", "double pressure_a_Pa",
                     "double pressure_b_Pa", "struct ValveCmd {", "std::uint8_t valve_enable",
                     "double valve_command", "struct ValveStatus {", "std::uint8_t valve_state",
                     "double spool_position", "std::uint8_t valve_fault_code",
                     "struct DaemonHeartbeat {", "std::uint8_t daemon_state",
                     "std::uint8_t daemon_fault_code", "std::uint16_t loop_overruns",
                     "kValveStateNeutral = 0", "kDaemonStateDamping = 1",
                     "kLoopPeriodMs = 2"):
            self.assertIn(decl, header)

    def test_integer_rule_boundaries(self):
        def sig(factor=1.0, offset=0.0, length=16, signed=False):
            return {"factor": factor, "offset": offset, "length": length, "signed": signed}
        self.assertEqual(gen.integer_type(sig(length=16)), "std::uint16_t")
        self.assertEqual(gen.integer_type(sig(length=8, signed=True)), "std::int8_t")
        self.assertIsNone(gen.integer_type(sig(length=17)))
        self.assertIsNone(gen.integer_type(sig(factor=2.0)))
        self.assertIsNone(gen.integer_type(sig(offset=1.0)))


class Rejects(unittest.TestCase):
    def assertRejected(self, text, fragment):
        with self.assertRaises(gen.DbcError) as ctx:
            generate(text)
        self.assertIn(fragment, str(ctx.exception))

    def test_good_input_is_accepted(self):
        generate(GOOD_MESSAGE + GOOD_ATTRS)

    def test_overlap(self):
        self.assertRejected(GOOD_MESSAGE.replace("12|4", "11|4") + GOOD_ATTRS, "overlaps")

    def test_motorola(self):
        self.assertRejected(GOOD_MESSAGE.replace("16|16@1-", "16|16@0-") + GOOD_ATTRS, "Motorola")

    def test_missing_crc(self):
        text = GOOD_MESSAGE.replace(" SG_ TEST_MSG_CRC : 0|8@1+ (1,0) [0|255] \"\" B\n", "")
        self.assertRejected(text + GOOD_ATTRS, "TEST_MSG_CRC")

    def test_crc_not_in_byte_0(self):
        text = GOOD_MESSAGE.replace("TEST_MSG_CRC : 0|8", "TEST_MSG_CRC : 56|8")
        self.assertRejected(text + GOOD_ATTRS, "CRC signal must be 0|8")

    def test_counter_width(self):
        text = GOOD_MESSAGE.replace("TEST_MSG_COUNTER : 8|4@1+ (1,0) [0|15]",
                                    "TEST_MSG_COUNTER : 8|3@1+ (1,0) [0|7]")
        self.assertRejected(text + GOOD_ATTRS, "counter signal must be 4-bit")

    def test_missing_period(self):
        self.assertRejected(GOOD_MESSAGE + GOOD_ATTRS.splitlines()[1] + "\n", "GenMsgCycleTime")

    def test_timeout_shorter_than_period(self):
        self.assertRejected(GOOD_MESSAGE + GOOD_ATTRS.replace("BO_ 16 50", "BO_ 16 5"), "shorter")

    def test_range_beyond_raw(self):
        text = GOOD_MESSAGE.replace("[-300|300]", "[-400|400]")  # raw range is +-327.68
        self.assertRejected(text + GOOD_ATTRS, "exceeds the raw range")

    def test_does_not_fit(self):
        self.assertRejected(GOOD_MESSAGE.replace("TEST_MSG: 8", "TEST_MSG: 3") + GOOD_ATTRS,
                            "does not fit")

    def test_extended_id(self):
        text = (GOOD_MESSAGE + GOOD_ATTRS).replace(" 16 ", " 2147483664 ")
        self.assertRejected(text, "standard 11-bit")

    def test_too_long_signal(self):
        text = GOOD_MESSAGE.replace("16|16@1- (0.01,0) [-300|300]", "16|33@1- (0.01,0) [-300|300]")
        self.assertRejected(text + GOOD_ATTRS, "1..32 bits")

    def test_multiplexed(self):
        self.assertRejected(GOOD_MESSAGE.replace("SG_ SPEED :", "SG_ SPEED m1 :") + GOOD_ATTRS,
                            "multiplexed")

    def test_duplicate_field(self):
        text = GOOD_MESSAGE + ' SG_ MODe : 32|4@1+ (1,0) [0|15] "" B\n'
        self.assertRejected(text + GOOD_ATTRS, "derived twice")


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0]], verbosity=1)
