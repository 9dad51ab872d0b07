#!/usr/bin/python3
"""test_python_lcmlog.py BUILD_DIR [PYTHON_DIR...]: the pure-Python log reader (python/tandem_lcmlog.py)
and the lcm-gen -p types against the C++ tools, on the committed live recording.

PYTHON_DIR...: where `tandem` and tandem_lcmlog are (default: BUILD_DIR/lcmtypes/python and the
checkout's python/); BUILD_DIR/bin/tandem_info is the C++ reader compared with.
"""

import os
import re
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
BUILD = os.path.abspath(sys.argv[1]) if len(sys.argv) > 1 else os.path.join(ROOT, "build")
PATHS = sys.argv[2:] or [os.path.join(BUILD, "lcmtypes", "python"), os.path.join(ROOT, "python")]
LOG = os.path.join(ROOT, "logs", "dynamic_live.lcm")
sys.modules["lcm"] = None  # the generated types and the reader must not need LCM's python module
sys.dont_write_bytecode = True  # no __pycache__ in the checkout
sys.path[:0] = PATHS

import tandem  # noqa: E402
import tandem_lcmlog  # noqa: E402


def cxx_info(path):
    """tandem_info's events, per-channel counts and type names, and whether it says DAMAGED."""
    out = subprocess.run([os.path.join(BUILD, "bin", "tandem_info"), path], capture_output=True, text=True, check=True).stdout
    events = int(re.search(r"^events:\s+(\d+)", out, re.M).group(1))
    table = out.split("\nchannel ", 1)[1].splitlines()[1:]
    counts = {line.split()[0]: int(line.split()[2]) for line in table if line.strip()}
    types = {line.split()[0]: line.split()[1] for line in table if line.strip()}
    return events, counts, types, "DAMAGED" in out


def py_counts(path):
    counts = {}
    with tandem_lcmlog.LogReader(path) as log:
        for ev in log:
            counts[ev.channel] = counts.get(ev.channel, 0) + 1
        return counts, log.stats


class LogReaderTest(unittest.TestCase):
    def test_counts_agree_with_tandem_info(self):
        events, counts, types, damaged = cxx_info(LOG)
        got, stats = py_counts(LOG)
        self.assertEqual(got, counts)
        self.assertEqual(stats.events, events)
        self.assertFalse(damaged)
        self.assertTrue(stats.complete)
        self.assertFalse(stats.truncated)
        self.assertEqual(stats.file_bytes, os.path.getsize(LOG))
        # the Python types find the same type for each channel as tandem_info's fingerprints
        with tandem_lcmlog.LogReader(LOG) as log:
            seen = {}
            for ev in log:
                seen.setdefault(ev.channel, type(tandem_lcmlog.decode(ev)).__name__)
        self.assertEqual(seen, types)

    def test_decoded_fields_in_range(self):
        imu, fixes = [], []
        with tandem_lcmlog.LogReader(LOG) as log:
            for ev in log:
                if ev.channel == "IMU":
                    imu.append(tandem_lcmlog.decode(ev, tandem.imu_t))
                elif ev.channel == "ULTRASONIC":
                    fixes.append(tandem_lcmlog.decode(ev))
        self.assertEqual(len(imu), 8792)
        self.assertEqual(len(fixes), 160)
        for m in imu:  # gravity on z, the table's robot: |a| and |w| small
            self.assertLess(abs(m.linear_accel[2] - 9.81), 1.0)
            self.assertLess(max(abs(w) for w in m.angular_velocity), 5.0)
        for f in fixes:  # the path's rectangle (README: x 0.05-1.55 m, y -1.35 - -0.35 m) plus noise
            self.assertTrue(-0.2 < f.position[0] < 1.8 and -1.6 < f.position[1] < -0.1, f.position)
            self.assertEqual(f.flags & tandem.position_fix_t.FLAG_NOT_AVAILABLE, 0)
            self.assertGreaterEqual(f.receive_utime, f.utime)
        self.assertEqual([f.seq for f in fixes], sorted(f.seq for f in fixes))
        # the log's times and the messages' agree (the logger stamps on receipt)
        self.assertAlmostEqual((imu[-1].utime - imu[0].utime) * 1e-6, 43.98, delta=0.1)

    def test_truncated_copy_gives_the_events_up_to_the_cut(self):
        full, _ = tandem_lcmlog.read_events(LOG)
        cut = full[5000].offset + 40  # inside event 5000's data
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "cut.lcm")
            with open(LOG, "rb") as src, open(path, "wb") as dst:
                dst.write(src.read(cut))
            events, stats = tandem_lcmlog.read_events(path)
            self.assertEqual(events, full[:5000])
            self.assertTrue(stats.truncated)
            self.assertFalse(stats.complete)
            self.assertEqual(stats.damaged_regions, [[full[5000].offset, 40]])
            n, counts, _, damaged = cxx_info(path)
            self.assertTrue(damaged)
            self.assertEqual((n, counts), (len(events), py_counts(path)[0]))

    def test_damage_in_the_middle_is_skipped_as_the_cxx_reader_does(self):
        full, _ = tandem_lcmlog.read_events(LOG)
        with open(LOG, "rb") as f:
            data = bytearray(f.read())
        data[full[100].offset + 20] ^= 0x40  # channel length out of range: event 100 is skipped
        data[full[7000].offset + 1] ^= 0xFF  # one damaged sync byte where an event is expected: repaired
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "damaged.lcm")
            with open(path, "wb") as f:
                f.write(data)
            events, stats = tandem_lcmlog.read_events(path)
            self.assertEqual(len(events), len(full) - 1)
            self.assertEqual(stats.repaired_headers, 1)
            self.assertEqual(len(stats.damaged_regions), 1)
            self.assertFalse(stats.truncated)
            n, counts, _, damaged = cxx_info(path)
            self.assertTrue(damaged)
            self.assertEqual((n, counts), (len(events), py_counts(path)[0]))

    def test_not_a_log_and_empty(self):
        with self.assertRaises(tandem_lcmlog.NotALogError):
            tandem_lcmlog.read_events(os.path.join(ROOT, "README.md"))
        with tempfile.NamedTemporaryFile() as f:
            events, stats = tandem_lcmlog.read_events(f.name)
            self.assertEqual((events, stats.events, stats.complete), ([], 0, True))

    def test_decode_checks_before_it_reads(self):
        with self.assertRaises(tandem_lcmlog.DecodeError):
            tandem_lcmlog.decode(b"\x01\x02")
        with self.assertRaises(tandem_lcmlog.DecodeError):
            tandem_lcmlog.decode(tandem.imu_t().encode()[:20])  # cut short
        with self.assertRaises(tandem_lcmlog.DecodeError):
            tandem_lcmlog.decode(tandem.imu_t().encode(), tandem.pose_t)  # another type
        m = tandem.ekf_state_t()
        m.state = [1.0, -2.0, 0.5, 0.25]
        self.assertEqual(list(tandem_lcmlog.decode(m.encode()).state), m.state)

    def test_example_loads_plain_lists(self):
        example = os.path.join(ROOT, "python", "examples", "load_log.py")
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(PATHS), PYTHONDONTWRITEBYTECODE="1")
        out = subprocess.run([sys.executable, example, LOG], capture_output=True, text=True, env=env, check=True).stdout
        self.assertIn("19949 events, complete", out)
        self.assertRegex(out, r"ULTRASONIC\s+160 events")
        csv = subprocess.run([sys.executable, example, LOG, "--csv", "GROUND_TRUTH"], capture_output=True, text=True,
                             env=env, check=True).stdout.splitlines()
        self.assertEqual(csv[0], "t_s,x,y")
        self.assertEqual(len(csv), 1 + 8798)
        sys.path.insert(0, os.path.dirname(example))
        import load_log

        channels, _ = load_log.load(LOG)
        xs, ys = load_log.xy(channels["GROUND_TRUTH"]["msg"])
        self.assertIs(type(xs), list)
        self.assertEqual(len(xs), 8798)
        self.assertAlmostEqual(min(xs), 0.05, places=2)
        self.assertAlmostEqual(max(ys), -0.35, places=2)


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1], verbosity=2)
