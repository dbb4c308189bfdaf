"""The XDMF sidecars of the particle files (docs/model.md, "Stages and files"), opened with a
real XDMF reader: Debian's python3-meshio.

prepare, equilibrate and shear (with checkpoints) write OUT.xdmf beside OUT.h5, and a tracer
run OUT.fines.xdmf for its fines (/tracer). Each sidecar,
read by meshio, must give the file's particle count, positions, radii, kinds and ids exactly
(h5py on the same file), the velocities as 3-vectors, and must name its HDF5 file relatively
(the pair can be moved together). A finished run leaves no checkpoint sidecar. throats
(no particles) writes none.

A shear run with --trajectory-every writes OUT.trajectory.xdmf, a temporal collection in XDMF 2
(one grid per frame, its geometry a hyperslab of /trajectory/fine_position; meshio reads no
hyperslab): its grids are resolved here, hyperslab by hyperslab, and must give every frame's
time, positions and passes exactly; where ParaView's pvpython is installed (python3-paraview,
not a dependency), its XDMF Reader must read the same frames.
Run: `PERCOLA_BIN_DIR=build/bin /usr/bin/python3 tests/scripts/test_xdmf.py`.
"""

import os
import shutil
import subprocess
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


def resolve(item, folder):
    """The values of an XDMF DataItem: HDF (file:/dataset, relative to the sidecar) or a
    HyperSlab (start, stride, count rows, then the HDF item it cuts)."""
    if item.get("ItemType") == "HyperSlab":
        spec, source = list(item)
        rank = int(spec.get("Dimensions").split()[1])
        start, stride, count = np.array(spec.text.split(), dtype=np.int64).reshape(3, rank)
        data = resolve(source, folder)
        cut = data[tuple(slice(a, a + s * c, s) for a, s, c in zip(start, stride, count))]
        return cut.reshape([int(d) for d in item.get("Dimensions").split()])
    assert item.get("Format") == "HDF", item.attrib
    name, dataset = item.text.strip().split(":")
    with h5py.File(os.path.join(folder, name), "r") as f:
        return f[dataset][()]


# Reads frames 0 and 7 of a trajectory sidecar with ParaView's XDMF Reader (XDMF 2).
PV_SCRIPT = """
import sys
from paraview.simple import XDMFReader
from paraview import servermanager
r = XDMFReader(FileNames=[sys.argv[1]])
times = list(r.TimestepValues)
for q in (0, 7):
    r.UpdatePipeline(times[q])
    d = servermanager.Fetch(r)
    fines, bed = d.GetBlock(0), d.GetBlock(1)
    print("frame", q, fines.GetNumberOfPoints(), bed.GetNumberOfPoints(), repr(fines.GetPoint(0)[0]))
"""


class Sidecars(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        require_executables()
        cls.tmp = tempfile.TemporaryDirectory(prefix="percola_xdmf_")
        cls.dir = cls.tmp.name
        cls.inputs, cls.shear = make_tracer_run(cls.dir, ["--checkpoint-every", stage_harness.CHECKPOINTS["shear"],
                                                          "--trajectory-every", "0.01", "--trajectory-bed"])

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

    def test_trajectory_sidecar(self):
        xdmf = self.shear[:-3] + ".trajectory.xdmf"
        self.assertTrue(os.path.isfile(xdmf), "no trajectory sidecar")
        root = ET.parse(xdmf).getroot()
        folder = os.path.dirname(xdmf)
        with h5py.File(self.shear, "r") as f:
            t = f["trajectory"]
            time = t["time"][()]
            expected = {"fines": (t["fine_position"][()], t["fine_pass"][()]), "bed": (t["bed_position"][()], None)}
        self.assertGreater(len(time), 20)
        collections = {g.get("Name"): g for g in root.find("Domain") if g.get("CollectionType") == "Temporal"}
        self.assertEqual(sorted(collections), ["bed", "fines"])
        for name, (positions, passes) in expected.items():
            grids = list(collections[name])
            self.assertEqual(len(grids), len(time), name)
            for q, grid in enumerate(grids):
                self.assertEqual(float(grid.find("Time").get("Value")), time[q])
                np.testing.assert_array_equal(resolve(grid.find("Geometry/DataItem"), folder), positions[q])
                if passes is not None:
                    item = [a for a in grid.findall("Attribute") if a.get("Name") == "pass"][0].find("DataItem")
                    np.testing.assert_array_equal(resolve(item, folder), passes[q])
        pvpython = shutil.which("pvpython")
        if pvpython is None:
            print("trajectory sidecar: pvpython not installed, ParaView's XDMF Reader not tried", file=sys.stderr)
            return
        script = os.path.join(self.dir, "pv_frames.py")
        with open(script, "w") as f:
            f.write(PV_SCRIPT)
        r = subprocess.run([pvpython, script, os.path.abspath(xdmf)], capture_output=True, text=True, timeout=300)
        self.assertEqual(r.returncode, 0, r.stderr[-2000:])
        lines = [l for l in r.stdout.splitlines() if l.startswith("frame")]
        self.assertEqual(len(lines), 2, r.stdout[-2000:])
        for line in lines:
            _, q, n_fines, n_bed, x = line.split()
            q = int(q)
            self.assertEqual(int(n_fines), expected["fines"][0].shape[1])
            self.assertEqual(int(n_bed), expected["bed"][0].shape[1])
            self.assertEqual(float(x), expected["fines"][0][q][0][0])

    def test_no_sidecar_without_particles(self):
        self.assertFalse(os.path.exists(self.inputs["throats"][:-3] + ".xdmf"))


if __name__ == "__main__":
    unittest.main()
