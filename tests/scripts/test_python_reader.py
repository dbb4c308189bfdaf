"""The Python reader of percola's files (python/percola, used in place): open_run on the
outputs of prepare, equilibrate and shear gives their stage, summary, pass records, profiles
and particles, and a shear run's trajectory, as the HDF5 file holds them (h5py on the same file), and refuses a file that
is no percola file with one InputError line.
Run: `PERCOLA_BIN_DIR=build/bin /usr/bin/python3 tests/scripts/test_python_reader.py`.
"""

import os
import sys
import tempfile
import unittest

import h5py
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(HERE)), "python"))
import percola  # noqa: E402
from stage_harness import make_tracer_run, require_executables  # noqa: E402


class Reader(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        require_executables()
        cls.tmp = tempfile.TemporaryDirectory(prefix="percola_reader_")
        cls.dir = cls.tmp.name
        cls.inputs, cls.shear = make_tracer_run(cls.dir, ["--trajectory-every", "0.02", "--trajectory-fines", "1"])

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_shear_run(self):
        r = percola.open_run(self.shear)
        self.assertEqual(r.stage, "shear")
        with h5py.File(self.shear, "r") as f:
            self.assertEqual(r.summary["v_p_star"], f["summary"].attrs["v_p_star"])
            self.assertEqual(r.summary["n_passes"], f["summary"].attrs["n_passes"])
            for k in ("band_time", "band_displacement", "status"):
                np.testing.assert_array_equal(r.passes[k], f["passes/" + k][()])
            np.testing.assert_array_equal(r.particles["position"], f["particles/position"][()])
            np.testing.assert_array_equal(r.fines["radius"], f["tracer/radius"][()])
        self.assertEqual(r.config["coupling"], "tracer")

    def test_trajectory(self):
        t = percola.open_run(self.shear).trajectory
        with h5py.File(self.shear, "r") as f:
            for k in ("time", "fine_position", "fine_pass", "fine_radius"):
                np.testing.assert_array_equal(t[k], f["trajectory/" + k][()])
        self.assertEqual(t["fine_position"].shape, (t["frames"], 1, 3))  # --trajectory-fines 1
        self.assertEqual(t["every"], 0.02)
        self.assertNotIn("bed_position", t)
        self.assertEqual(percola.open_run(self.inputs["eq"]).trajectory, {})

    def test_equilibrated_bed(self):
        r = percola.open_run(self.inputs["eq"])
        self.assertEqual(r.stage, "equilibrate")
        with h5py.File(self.inputs["eq"], "r") as f:
            np.testing.assert_array_equal(r.profiles["vx"], f["profiles/vx"][()].ravel())
            self.assertEqual(r.particles["Lx"], f["box"].attrs["Lx"])
        self.assertEqual(r.passes, {})

    def test_not_a_percola_file(self):
        path = os.path.join(self.dir, "other.h5")
        with h5py.File(path, "w") as f:
            f["x"] = [1.0]
        with self.assertRaises(percola.InputError) as e:
            percola.open_run(path)
        self.assertIn("not a percola file", str(e.exception))
        with self.assertRaises(percola.InputError):
            percola.open_run(os.path.join(self.dir, "missing.h5"))


if __name__ == "__main__":
    unittest.main()
