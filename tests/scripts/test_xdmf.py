"""The XDMF sidecars of the particle files (docs/model.md, "Stages and files"), opened with a
real XDMF reader: Debian's python3-meshio.

prepare, equilibrate and shear (with checkpoints) write OUT.xdmf beside OUT.h5, and a tracer
run OUT.fines.xdmf for its fines (/tracer). Each sidecar,
read by meshio, must give the file's particle count, positions, radii, kinds and ids exactly
(h5py on the same file), the velocities as 3-vectors, and must name its HDF5 file relatively
(the pair can be moved together). A finished run leaves no checkpoint sidecar. throats
(no particles) writes none.
Run: `PERCOLA_BIN_DIR=build/bin /usr/bin/python3 tests/scripts/test_xdmf.py`.
"""

import os
import sys
import tempfile
import unittest
import xml.etree.ElementTree as ET

import h5py
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import stage_harness  # noqa: E402
from stage_harness import make_tracer_run, require_executables  # noqa: E402

try:
    import meshio
except ImportError:  # scripts/setup.sh installs python3-meshio
    meshio = None


class Sidecars(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        require_executables()
        cls.tmp = tempfile.TemporaryDirectory(prefix="percola_xdmf_")
        cls.dir = cls.tmp.name
        cls.inputs, cls.shear = make_tracer_run(cls.dir, ["--checkpoint-every", stage_harness.CHECKPOINTS["shear"]])

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def check_sidecar(self, h5_path, group="particles", suffix=".xdmf"):
        xdmf = h5_path[:-3] + suffix
        self.assertTrue(os.path.isfile(xdmf), f"no sidecar beside {h5_path}")
        with open(xdmf) as f:
            text = f.read()
        self.assertNotIn(os.path.dirname(h5_path), text, "the sidecar must name its HDF5 file relatively")
        ET.fromstring(text)  # well-formed XML
        with h5py.File(h5_path, "r") as f:
            g = f[group]
            pos, radius, vel = g["position"][()], g["radius"][()], g["velocity"][()]
            kind = g["kind"][()] if "kind" in g else None
            ids = g["id"][()] if "id" in g else None
        self.assertGreater(len(radius), 0)
        if meshio is None:
            self.fail("python3-meshio is not installed (scripts/setup.sh installs it)")
        mesh = meshio.read(xdmf)
        self.assertEqual(len(mesh.points), len(radius))
        np.testing.assert_array_equal(mesh.points, pos)
        np.testing.assert_array_equal(mesh.point_data["radius"], radius)
        if kind is not None:
            np.testing.assert_array_equal(mesh.point_data["kind"].astype(np.int64), kind.astype(np.int64))
        if ids is not None:
            np.testing.assert_array_equal(mesh.point_data["id"].astype(np.uint64), ids)
        np.testing.assert_array_equal(mesh.point_data["velocity"], vel)
        self.assertEqual(mesh.point_data["angular_velocity"].shape, (len(radius), 3))
        self.assertEqual(mesh.cells[0].type, "vertex")
        self.assertEqual(len(mesh.cells[0].data), len(radius))

    def test_prepare(self):
        self.check_sidecar(self.inputs["bed"])

    def test_equilibrate(self):
        self.check_sidecar(self.inputs["eq"])

    def test_shear_with_tracer_fines_and_no_checkpoint_left(self):
        self.check_sidecar(self.shear)
        # The tracer's fines (/tracer, not particles of the bed's system) have their own.
        self.check_sidecar(self.shear, "tracer", ".fines.xdmf")
        self.assertEqual([n for n in os.listdir(self.dir) if ".ckpt." in n], [])

    def test_no_sidecar_without_particles(self):
        self.assertFalse(os.path.exists(self.inputs["throats"][:-3] + ".xdmf"))


if __name__ == "__main__":
    unittest.main()
