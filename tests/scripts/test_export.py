"""percola-export (docs/model.md, "Stages and files"): one frame of a particle file as a
LAMMPS/LIGGGHTS text dump or legacy VTK.

- Round trip: a prepared bed exported as a dump and read back by percola-prepare
  --from-liggghts-dump --no-settle gives every particle's id, kind, radius, mass and
  position exactly (the dump carries 17 significant digits), its velocities to rounding.
- The VTK file, read by Debian's python3-meshio, has the file's points and radii.
- A tracer run's fines are exported with the bed, as kind 3 (LIGGGHTS type 4).
- A file without particles is refused with one error line and no output.
- --trajectory: a shear run's /trajectory (bed included) as one dump of every frame, each
  frame's positions exact, and as a VTK series of one file per frame (meshio reads it).
Run: `PERCOLA_BIN_DIR=build/bin /usr/bin/python3 tests/scripts/test_export.py`.
"""

import os
import sys
import tempfile
import unittest

import h5py
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from stage_harness import common, exe, make_tracer_run, require_executables, run  # noqa: E402

try:
    import meshio
except ImportError:  # scripts/setup.sh installs python3-meshio
    meshio = None


def particles(path):
    with h5py.File(path, "r") as f:
        p = f["particles"]
        order = np.argsort(p["id"][()])
        return {k: p[k][()][order] for k in ("id", "kind", "radius", "mass", "position", "velocity",
                                             "angular_velocity")}


class Export(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        require_executables()
        if not os.access(exe("export"), os.X_OK):
            raise AssertionError(f"{exe('export')} is missing: build it")
        cls.tmp = tempfile.TemporaryDirectory(prefix="percola_export_")
        cls.dir = cls.tmp.name
        cls.inputs, cls.shear = make_tracer_run(cls.dir, ["--trajectory-every", "0.05", "--trajectory-bed"])

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def export(self, src, out, fmt, extra=()):
        r = run("export", ["--in", src, "--out", out, "--format", fmt] + list(extra))
        self.assertEqual(r.rc, 0, r.describe())
        return r

    def test_trajectory(self):
        with h5py.File(self.shear, "r") as f:
            t = {k: f["trajectory/" + k][()] for k in ("time", "fine_position", "bed_position", "bed_id")}
        frames = len(t["time"])
        self.assertGreater(frames, 3)
        dump = os.path.join(self.dir, "trajectory.dump")
        self.export(self.shear, dump, "lammps-dump", ["--trajectory"])
        with open(dump) as f:
            blocks = f.read().split("ITEM: TIMESTEP\n")[1:]
        self.assertEqual(len(blocks), frames)
        for q, block in enumerate(blocks):
            lines = block.splitlines()
            self.assertEqual(int(lines[0]), q)
            self.assertEqual(lines[7], "ITEM: ATOMS id type radius x y z")
            rows = np.array([l.split() for l in lines[8:]], dtype=float)
            n_bed = len(t["bed_id"])
            np.testing.assert_array_equal(rows[:n_bed, 0].astype(np.uint64), t["bed_id"])
            np.testing.assert_array_equal(rows[:n_bed, 3:6], t["bed_position"][q])
            np.testing.assert_array_equal(rows[n_bed:, 3:6], t["fine_position"][q])
            self.assertTrue((rows[n_bed:, 1] == 4).all())  # fines: LIGGGHTS type 4
        self.export(self.shear, os.path.join(self.dir, "series.vtk"), "vtk", ["--trajectory"])
        series = sorted(n for n in os.listdir(self.dir) if n.startswith("series_") and n.endswith(".vtk"))
        self.assertEqual(len(series), frames)
        if meshio is None:
            self.fail("python3-meshio is not installed (scripts/setup.sh installs it)")
        last = meshio.read(os.path.join(self.dir, series[-1]))
        np.testing.assert_array_equal(last.points[len(t["bed_id"]):], t["fine_position"][-1])

    def test_dump_round_trip_is_exact(self):
        dump = os.path.join(self.dir, "bed.dump")
        self.export(self.inputs["bed"], dump, "lammps-dump")
        back = os.path.join(self.dir, "back.h5")
        r = run("prepare", ["--from-liggghts-dump", dump, "--no-settle", "--out", back] + common("prepare"))
        self.assertEqual(r.rc, 0, r.describe())
        a, b = particles(self.inputs["bed"]), particles(back)
        for k in ("id", "kind", "radius", "mass", "position"):
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
        # Velocities as read; the rigid top wall's are its body's, re-formed from the
        # particles' (a mean), which may round in the last bit.
        for k in ("velocity", "angular_velocity"):
            np.testing.assert_allclose(b[k], a[k], rtol=1e-15, atol=1e-18, err_msg=k)

    def test_vtk_has_the_points_and_radii(self):
        vtk = os.path.join(self.dir, "eq.vtk")
        self.export(self.inputs["eq"], vtk, "vtk")
        if meshio is None:
            self.fail("python3-meshio is not installed (scripts/setup.sh installs it)")
        m = meshio.read(vtk)
        with h5py.File(self.inputs["eq"], "r") as f:
            np.testing.assert_array_equal(m.points, f["particles/position"][()])
            np.testing.assert_array_equal(m.point_data["radius"].ravel(), f["particles/radius"][()])
            np.testing.assert_array_equal(m.point_data["kind"].ravel(), f["particles/kind"][()])

    def test_tracer_fines_are_exported_as_kind_3(self):
        shear = self.shear
        dump = os.path.join(self.dir, "shear.dump")
        self.export(shear, dump, "lammps-dump")
        with h5py.File(shear, "r") as f:
            n_bed, n_fines = len(f["particles/radius"]), len(f["tracer/radius"])
        with open(dump) as f:
            lines = f.read().splitlines()
        atoms = lines[lines.index("ITEM: ATOMS id type radius mass x y z vx vy vz omegax omegay omegaz") + 1:]
        types = [int(line.split()[1]) for line in atoms]
        self.assertEqual(len(types), n_bed + n_fines)
        self.assertEqual(types.count(4), n_fines)

    def test_file_without_particles_is_refused(self):
        out = os.path.join(self.dir, "throats.dump")
        r = run("export", ["--in", self.inputs["throats"], "--out", out])
        self.assertEqual(r.rc, 1, r.describe())
        self.assertIn("no /particles", r.stderr)
        self.assertEqual(len(r.stderr.strip().splitlines()), 1, r.stderr)
        self.assertFalse(os.path.exists(out))


if __name__ == "__main__":
    unittest.main()
