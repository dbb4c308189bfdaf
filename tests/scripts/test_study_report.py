"""scripts/figures.py end to end on a small synthetic study.

The study: R = 2 (P_p = 0.17, the low-shear model with c2 = 1 up to the peak at gd* = 0.14)
and R = 7 (free sifting, vp* = c1), each with a static run and five sheared runs; above
gd* = 0.4 vp* = A_R / gd* exactly (a = 1) while vrms* = 1.2 gd*^1.5 (so vrms* is not
proportional to gd*, and b = 2/3). The static R = 2 run has no passes (vp* NaN). The
throats table has P_p(2) = 0.17 (the published value) and P_p(6) = 0.80 (published 0.93).
fit.h5 is made by percola-fit itself (PERCOLA_BIN_DIR). The checks: every figure exists as
PNG and PDF, report.md has its tables with no empty cell, and the comparison marks what
the data were made to agree with as "agrees" and the rest as "disagrees" or not measured.
"""

import math
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

import h5py
import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(REPO, "scripts", "figures.py")
PYTHON = "/usr/bin/python3" if os.path.exists("/usr/bin/python3") else sys.executable
FIGURES = ("fig1_vp_vs_gd", "fig2_universal", "fig3_high_shear", "fig4_trapping_time", "fig5_velocity_profiles",
           "fig6_beds", "fig7_trajectories")
D, G = 0.005, 9.81
GAMMA_DOT_STAR = (0.01, 0.05, 0.14, 0.5, 1.5)
PASSING = {2: 0.17, 7: 1.0}
C2 = 1.0
A = {2: 0.02, 7: 0.06}


def percola_fit():
    bin_dir = os.environ.get("PERCOLA_BIN_DIR", os.path.join(REPO, "build", "bin"))
    return os.path.join(bin_dir, "percola-fit")


def c1(R):
    return 0.09 * math.sqrt(R)


def low_shear_v_p_star(gd, R, passing=None, c2=C2):
    """Letter Eq. 2 in scaled form (lib/fit/models.hpp)."""
    log_pp = math.log((passing or PASSING)[R])
    if log_pp == 0:
        return c1(R)
    x = -c1(R) * c2 * log_pp / gd
    return c1(R) * -math.expm1(-x) / x


def provenance(f, stage, config):
    f.attrs["stage"] = np.bytes_(stage)
    f.attrs["format_version"] = np.int64(1)
    f.attrs["percola_version"] = np.bytes_("0.1.0")
    f.attrs["config"] = np.bytes_(config)


def write_state_groups(f):
    """The checkpoint groups the report reads the scene from."""
    box = f.create_group("box")
    for k, v in dict(Lx=20 * D, Lz=10 * D, y_bottom=0.0, y_top=20.3 * D, d=D).items():
        box.attrs[k] = np.float64(v)
    mat = f.create_group("material")
    for kind in ("bed", "fine", "bottom_wall", "top_wall"):
        mat.attrs["youngs_modulus_" + kind] = 5e7
        mat.attrs["poisson_" + kind] = 0.3
        mat.attrs["density_" + kind] = 2500.0
    for pair in ("bed_bed", "bed_fine", "wall_bed", "wall_fine"):
        mat.attrs["restitution_" + pair] = 0.8
        mat.attrs["friction_" + pair] = 0.5
    par = f.create_group("params")
    par.attrs["gravity"] = G
    par.attrs["dt_fraction"] = 0.2
    par.attrs["integrator"] = np.bytes_("improved")


def write_shear(path, R, gd, vp, vp_err, vrms, n_passes=100, trap_scale=2.0, durations=False, d=D, e=0.8,
                rho=2500.0, extra=None):
    v = math.sqrt(G * d)
    gamma_dot = gd * math.sqrt(G / d)
    with h5py.File(path, "w") as f:
        provenance(f, "shear", f'in="eq.h5"\nR={R}\ngamma-dot={gamma_dot}\ncoupling="two-way"\npasses={n_passes}\nkappa=1\n')
        s = f.create_group("summary")
        trap = trap_scale / gamma_dot if gamma_dot > 0 else float("nan")
        values = dict(
            R=R, d=d, g=G, gamma_dot=gamma_dot, gamma_dot_star=gamma_dot * math.sqrt(d / G), v_p=-vp * v,
            v_p_star=vp, v_p_stderr=vp_err * v, v_p_star_stderr=vp_err, v_d_star=vp, v_d_star_stderr=vp_err, v_rms=vrms * v, v_rms_star=vrms,
            v_rms_star_stderr=0.03 * vrms, v_rms_bed=0.5 * gd * v, v_rms_bed_star=0.5 * gd, mean_trap_time=trap,
            phi=0.575, P0=50.0 * (1 + 10 * gd), restitution_bed_fine=e, fine_density=rho,
            max_overlap_ratio=0.01, dt_bed=2e-5, dt_fine=2e-5 / R, dt_fraction=0.2, kappa=1.0, wall_seconds=30.0,
        )
        values.update(extra or {})
        for k, x in values.items():
            s.attrs[k] = np.float64(x)
        s.attrs["n_passes"] = np.int64(n_passes)
        s.attrs["coupling"] = np.bytes_("two-way")
        if durations and math.isfinite(trap):
            f["trapping/duration"] = trap * np.linspace(0.5, 1.5, 21)


def write_study(cache):
    """Shear, equilibrate and throats files; returns (shear files, files that percola-fit takes)."""
    shear, fittable = [], []
    for R in (2, 7):
        for gd in GAMMA_DOT_STAR:
            vp = low_shear_v_p_star(gd, R) if gd < 0.4 else A[R] / gd
            if R == 7 and gd == 0.14:
                vp = 0.2
            vrms = 0.2 if gd < 0.4 else 1.2 * gd ** 1.5
            path = os.path.join(cache, f"shear_R{R}_gd{gd}.h5")
            write_shear(path, R, gd, vp, 0.03 * vp, vrms, trap_scale=2.0 if R == 2 else 0.5, durations=(gd == 0.05))
            shear.append(path)
            fittable.append(path)
    # Static runs: R = 2 traps every fine (no pass, vp* NaN); R = 7 sifts at vp* = c1.
    path = os.path.join(cache, "shear_R2_static.h5")
    write_shear(path, 2, 0.0, float("nan"), float("nan"), float("nan"), n_passes=0, extra=dict(n_held=40))
    shear.append(path)
    path = os.path.join(cache, "shear_R7_static.h5")
    write_shear(path, 7, 0.0, c1(7), 0.03 * c1(7), 0.3, extra=dict(n_held=2))
    shear.append(path)
    fittable.append(path)

    bed = os.path.join(cache, "eq.h5")
    with h5py.File(bed, "w") as f:
        provenance(f, "equilibrate", 'in="bed.h5"\ngamma-dot=0.44\nkappa=1\n')
        write_state_groups(f)
        s = f.create_group("summary")
        for k, x in dict(gamma_dot=0.44, gamma_dot_star=0.01, P0=50.0, phi=0.578, phi_stderr=0.001, h=20.3 * D,
                         inertial_number=1e-3, P0_over_Y=1e-6, max_overlap_ratio=0.01, profile_linearity_error=0.02,
                         kappa=1.0, control_force_ratio=0.1, v_rms_bed=1e-4, strain=3.5, dt=2e-5,
                         dt_fraction=0.2, wall_seconds=100.0).items():
            s.attrs[k] = np.float64(x)
        s.attrs["phi_controlled"] = np.int64(0)
        s.attrs["converged"] = np.int64(1)
        s.attrs["message"] = np.bytes_("quasi-static: P0 at its floor")
        t = np.linspace(0, 1, 11)
        f["history/time"], f["history/h"] = t, 20.3 * D * np.ones_like(t)
        f["history/phi"], f["history/P0"] = 0.578 * np.ones_like(t), 50.0 * np.ones_like(t)
        y = np.linspace(0, 20 * D, 20)
        f["profiles/y"], f["profiles/phi"], f["profiles/vx"], f["profiles/vx_affine"] = y, 0.58 + 0 * y, 0.44 * y, 0.44 * y

    throats = os.path.join(cache, "throats.h5")
    with h5py.File(throats, "w") as f:
        provenance(f, "throats", 'R="[2,3,4,5,6,6.5,7]"\n')
        f["P_p/R"] = np.array([2, 3, 4, 5, 6, 6.5, 7.0])
        f["P_p/value"] = np.array([PASSING[2], 0.4, 0.6, 0.7, 0.80, 0.95, PASSING[7]])
        f["constrictions/diameter_over_d"] = np.linspace(0.1, 0.5, 100)
        f["histogram/edges_over_d"] = np.linspace(0, 0.5, 6)
        f["histogram/counts"] = np.array([0, 10, 30, 40, 20])
        s = f.create_group("summary")
        for k, x in {"d": D, "R_t": 6.8, "R_at_P_p_0.5": 3.5, "R_at_P_p_0.9": 6.2, "R_at_P_p_0.99": 6.7}.items():
            s.attrs[k] = np.float64(x)
        s.attrs["n_facets"] = np.int64(30000)
        s.attrs["triangulation"] = np.bytes_("delaunay")
        s.attrs["source"] = np.bytes_(bed)
    return shear, fittable, bed, throats


def run_fit(inputs, out):
    r = subprocess.run([percola_fit(), "--in", *inputs, "--out", out], capture_output=True, text=True, timeout=60)
    if r.returncode != 0:
        raise AssertionError(f"percola-fit failed ({r.returncode}): {r.stderr.strip()}")


def run_script(*args):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([PYTHON, SCRIPT, *args], capture_output=True, text=True, timeout=120, env=env, cwd=REPO)


def read_text(path):
    with open(path, encoding="utf-8") as f:
        return f.read()


def section(text, title):
    start = text.index("## " + title)
    end = text.find("\n## ", start + 3)
    return text[start:] if end < 0 else text[start:end]


def tables(text):
    """Every Markdown table: a list of rows (lists of cells), header first, separator dropped."""
    out, current = [], None
    for line in text.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if current is None:
                current = []
                out.append(current)
            if not all(set(c) <= {"-"} and c for c in cells):
                current.append(cells)
        else:
            current = None
    return out


def comparison_rows(report_text):
    rows = tables(section(report_text, "Comparison with the published study"))[0]
    assert rows[0][:4] == ["quantity", "published", "this study", "agreement"], rows[0]
    return rows[1:]


def verdict_of(rows, quantity_start):
    found = [r for r in rows if r[0].startswith(quantity_start)]
    assert len(found) == 1, f"{len(found)} rows start with {quantity_start!r}"
    return found[0][3]


class StudyReport(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        if not os.access(percola_fit(), os.X_OK):
            raise AssertionError(f"percola-fit not found at {percola_fit()}: build it first "
                                 "(cmake --build build), or set PERCOLA_BIN_DIR")
        cls.tmp = tempfile.mkdtemp(prefix="percola_report_test_")
        cls.study = os.path.join(cls.tmp, "results", "synthetic")
        cls.cache = os.path.join(cls.study, "cache")
        os.makedirs(cls.cache)
        cls.shear, fittable, cls.bed, cls.throats = write_study(cls.cache)
        cls.fit = os.path.join(cls.cache, "fit.h5")
        run_fit(fittable + [cls.throats], cls.fit)
        cls.result = run_script("--study-dir", cls.study, "--study-name", "synthetic", "--fit", cls.fit,
                                "--shear", *cls.shear, "--throats", cls.throats, "--equilibrate", cls.bed)
        path = os.path.join(cls.study, "report.md")
        cls.report = read_text(path) if os.path.exists(path) else ""

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def test_script_succeeds(self):
        self.assertEqual(self.result.returncode, 0, self.result.stderr)

    def test_every_figure_is_written_as_png_and_pdf(self):
        for name in FIGURES:
            for ext, magic in (("png", b"\x89PNG"), ("pdf", b"%PDF")):
                path = os.path.join(self.study, f"{name}.{ext}")
                self.assertTrue(os.path.isfile(path), f"{path} missing")
                self.assertGreater(os.path.getsize(path), 1000, f"{path} is (nearly) empty")
                with open(path, "rb") as f:
                    self.assertEqual(f.read(4), magic, f"{path} is not a {ext.upper()} file")
        leftovers = [n for n in os.listdir(self.study) if ".tmp." in n]
        self.assertEqual(leftovers, [], "temporary files left behind")

    def test_report_has_every_section_and_no_empty_cell(self):
        for title in ("Study parameters", "Runs", "Equilibrated beds", "Pore throats", "Fitted parameters",
                      "Comparison with the published study", "Figures"):
            self.assertIn("## " + title, self.report)
            self.assertTrue(tables(section(self.report, title)) or title == "Figures", f"no table in {title}")
        all_tables = tables(self.report)
        self.assertGreaterEqual(len(all_tables), 7)
        for rows in all_tables:
            width = len(rows[0])
            for row in rows:
                self.assertEqual(len(row), width, f"ragged row {row} under {rows[0]}")
                for cell in row:
                    self.assertNotEqual(cell, "", f"empty cell in row {row} under {rows[0]}")
                    self.assertNotIn("nan", cell.lower().split(), f"NaN in row {row}")
        for name in FIGURES:
            self.assertIn(f"({name}.png)", self.report)
            self.assertIn(f"({name}.pdf)", self.report)

    def test_run_table_has_every_run_and_says_which_has_no_passes(self):
        rows = tables(section(self.report, "Runs"))[0]
        self.assertEqual(len(rows) - 1, len(self.shear))
        static_r2 = [r for r in rows if r[-1] == "shear_R2_static.h5"]
        self.assertEqual(len(static_r2), 1)
        self.assertIn("no passes", static_r2[0][rows[0].index("vp* (transit)")])

    def test_study_parameters_come_from_the_files(self):
        params = section(self.report, "Study parameters")
        self.assertIn("20 d × 10 d", params)  # /box of the equilibrated bed
        self.assertIn("5e+07 Pa", params)  # Young's modulus from /material
        self.assertIn("two-way", params)

    def test_fitted_parameters_are_reported(self):
        fits = section(self.report, "Fitted parameters")
        row = [r for r in tables(fits)[0] if r[0] == "2"][0]
        self.assertTrue(row[3].startswith("1.000 ±"), row[3])  # c2 = 1 recovered
        self.assertIn("free sifting", fits)  # the R = 7 low-shear fit is not made, and says why
        self.assertIn("a = 1.000 ±", fits)
        # vrms* = D_R gd*^s comes from percola-fit's file: s = 1.5 and D_R = 1.2 exactly.
        self.assertIn("s = 1.500 ±", fits)
        self.assertTrue(row[-2].startswith("1.200 ±"), row[-2])

    def test_comparison_marks_agreement_and_disagreement(self):
        rows = comparison_rows(self.report)
        self.assertEqual(verdict_of(rows, "exponent a "), "agrees")  # vp* = A_R / gd* exactly
        self.assertEqual(verdict_of(rows, "exponent b "), "disagrees")  # b = 2/3 by construction
        self.assertEqual(verdict_of(rows, "exponent s "), "disagrees")  # vrms* ~ gd*^1.5
        self.assertEqual(verdict_of(rows, "P_p(R = 2)"), "agrees")  # 0.17 as published
        self.assertEqual(verdict_of(rows, "P_p(R = 6)"), "disagrees")  # 0.80 against 0.93
        self.assertEqual(verdict_of(rows, "P_p(R = 7)"), "agrees")
        self.assertEqual(verdict_of(rows, "static free-sifting vp*"), "agrees")  # vp* = 0.09 sqrt(7)
        # The threshold's row names what the static beds held: all 40 at R = 2, 2 of 102 at R = 7.
        row = next(r for r in rows if r[0] == "free-sifting threshold R_t")
        self.assertIn("static beds, fines held of those ended: R = 2: 40 of 40, R = 7: 2 of 102", row[4])
        self.assertEqual(verdict_of(rows, "vp* grows monotonically"), "agrees")
        # The bulk drift equals vp* here: a = 1 exactly, b = 2/3.
        self.assertEqual(verdict_of(rows, "bulk drift: exponent a "), "agrees")
        self.assertEqual(verdict_of(rows, "bulk drift: exponent b "), "disagrees")
        # R = 2 follows Eq. 2 exactly: its low-shear points collapse onto Eq. 3; one R has no c2 trend.
        self.assertEqual(verdict_of(rows, "collapse of the low-shear points"), "agrees")
        self.assertTrue(verdict_of(rows, "c2 decreases with R").startswith("not measured in this study ("))
        self.assertTrue(verdict_of(rows, "restitution points").startswith("not measured in this study ("))
        self.assertTrue(verdict_of(rows, "gd* of the peak of vp*, R = 6.5").startswith("not measured in this study ("))
        for r in rows:
            self.assertTrue(r[3] in ("agrees", "disagrees") or r[3].startswith("not measured in this study ("), r)
            if r[3].startswith("not measured"):
                self.assertEqual(r[2], "—", f"a value given for a quantity not measured: {r}")


class StudyReportWithoutFits(unittest.TestCase):
    """No fit file at all, and a fit made without throats (no low-shear fit): nothing crashes."""

    @classmethod
    def setUpClass(cls):
        if not os.access(percola_fit(), os.X_OK):
            raise AssertionError(f"percola-fit not found at {percola_fit()}: build it first, or set PERCOLA_BIN_DIR")
        cls.tmp = tempfile.mkdtemp(prefix="percola_report_test_")
        cls.cache = os.path.join(cls.tmp, "cache")
        os.makedirs(cls.cache)
        cls.shear, cls.fittable, cls.bed, cls.throats = write_study(cls.cache)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def study_dir(self, name):
        path = os.path.join(self.tmp, name)
        os.makedirs(path)
        return path

    def test_missing_fit_file_is_reported(self):
        out = self.study_dir("nofit")
        r = run_script("--study-dir", out, "--fit", os.path.join(self.cache, "absent_fit.h5"), "--shear", *self.shear,
                       os.path.join(self.cache, "absent_run.h5"))
        self.assertEqual(r.returncode, 0, r.stderr)
        text = read_text(os.path.join(out, "report.md"))
        self.assertIn("absent_fit.h5", section(text, "Missing inputs"))
        self.assertIn("absent_run.h5", section(text, "Missing inputs"))
        self.assertIn("does not exist", section(text, "Fitted parameters"))
        rows = comparison_rows(text)
        self.assertEqual(verdict_of(rows, "exponent a "), "not measured in this study (no fit file)")
        self.assertTrue(verdict_of(rows, "P_p(R = 2)").startswith("not measured in this study ("))
        for name in FIGURES:
            self.assertGreater(os.path.getsize(os.path.join(out, name + ".png")), 1000)

    def test_fits_not_made_are_reported(self):
        fit = os.path.join(self.tmp, "fit_no_throats.h5")
        run_fit(self.fittable, fit)
        out = self.study_dir("nolowshear")
        r = run_script("--study-dir", out, "--fit", fit, "--shear", *self.shear)
        self.assertEqual(r.returncode, 0, r.stderr)
        text = read_text(os.path.join(out, "report.md"))
        self.assertIn("P_p unknown", section(text, "Fitted parameters"))
        self.assertIn("not fitted", section(text, "Figures"))
        for rows in tables(text):
            for row in rows:
                self.assertNotIn("", row)

    def test_real_errors_exit_non_zero_with_one_line(self):
        garbage = os.path.join(self.tmp, "garbage.h5")
        with open(garbage, "wb") as f:
            f.write(b"not an HDF5 file\n")
        out = self.study_dir("errors")
        for args, words in (
            (["--study-dir", out], "no shear-stage file"),
            (["--study-dir", out, "--shear", os.path.join(self.tmp, "absent.h5")], "none of the 1"),
            (["--study-dir", out, "--shear", garbage], "garbage.h5"),
            (["--study-dir", out, "--shear", self.throats], "'throats'-stage output"),
            (["--study-dir", os.path.join(self.tmp, "no_such_dir"), "--shear", *self.shear], "no such folder"),
        ):
            r = run_script(*args)
            self.assertNotEqual(r.returncode, 0, args)
            lines = r.stderr.strip().splitlines()
            self.assertEqual(len(lines), 1, r.stderr)
            self.assertTrue(lines[0].startswith("figures.py: error: "), lines[0])
            self.assertIn(words, lines[0])
        self.assertFalse(os.path.exists(os.path.join(out, "report.md")))


class StudyReportVariants(unittest.TestCase):
    """The comparison rows that need several R below the threshold or variants of the default
    runs: R = 2 (c2 = 1) and R = 4 (c2 = 0.5) follow Eq. 2 exactly up to their peaks and
    vp* = A_R / gd*, vrms* = 1.2 gd*^1.5 above (so that vp* = B_R vrms*^-2/3); a run at
    d = 10 mm at R = 2 and gd* = 0.03 (between the default's rates) lies on the default's
    Eq. 2 curve; runs at bed-fine restitution 0.4 at R = 2 lie 30 % (10 sigma) below the
    default's vp* = B_R vrms*^-b; runs at fine density 250 at R = 4 have a 3 % higher vrms*.
    Verdicts: c2 decreasing, the collapse, the d point, the density: agree; the restitution
    points: disagree."""

    PASSING = {2: 0.17, 4: 0.6}
    C2 = {2: 1.0, 4: 0.5}
    A = {2: 0.01, 4: 0.05}  # below each R's low-shear peak (0.028 at gd* = 0.05 for R = 2)

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="percola_report_variants_")
        cls.study = os.path.join(cls.tmp, "results", "variants")
        cache = os.path.join(cls.study, "cache")
        os.makedirs(cache)
        shear = []

        def run(name, R, gd, vp, vrms, **kw):
            path = os.path.join(cache, name + ".h5")
            write_shear(path, R, gd, vp, 0.03 * vp, vrms, **kw)
            shear.append(path)

        for R in (2, 4):
            for gd in (0.005, 0.01, 0.02, 0.05, 0.5, 1.0, 1.5):
                vp = low_shear_v_p_star(gd, R, cls.PASSING, cls.C2[R]) if gd < 0.4 else cls.A[R] / gd
                run(f"R{R}_gd{gd}", R, gd, vp, 0.2 if gd < 0.4 else 1.2 * gd ** 1.5)
        run("R2_gd0.03_d10", 2, 0.03, low_shear_v_p_star(0.03, 2, cls.PASSING, 1.0), 0.2, d=0.01)
        # A run whose passes outlast it: 3 of 64 insertions done; its drift is the depth slope.
        slow = low_shear_v_p_star(0.003, 2, cls.PASSING, 1.0)
        run("R2_gd0.003_slow", 2, 0.003, slow, 0.2, n_passes=3,
            extra=dict(n_inserted=64, v_depth_star=slow, v_depth_star_stderr=0.1 * slow, depth_fit_from=30.0,
                       depth_fit_to=120.0, v_depth=-slow * math.sqrt(G * D)))
        for gd in (0.5, 1.5):
            run(f"R2_gd{gd}_e0.4", 2, gd, 0.7 * cls.A[2] / gd, 1.2 * gd ** 1.5, e=0.4)
            run(f"R4_gd{gd}_rho250", 4, gd, cls.A[4] / gd, 1.03 * 1.2 * gd ** 1.5, rho=250.0)
        throats = os.path.join(cache, "throats.h5")
        with h5py.File(throats, "w") as f:
            provenance(f, "throats", 'R="[2,4,6.5]"\n')
            f["P_p/R"] = np.array([2, 4, 6.5])
            f["P_p/value"] = np.array([cls.PASSING[2], cls.PASSING[4], 1.0])
            s = f.create_group("summary")
            s.attrs["d"] = np.float64(D)
            s.attrs["R_t"] = np.float64(6.5)
            s.attrs["n_facets"] = np.int64(1000)
            s.attrs["triangulation"] = np.bytes_("delaunay")
        fit = cls.fit = os.path.join(cache, "fit.h5")
        run_fit(shear + [throats], fit)
        cls.result = run_script("--study-dir", cls.study, "--fit", fit, "--shear", *shear, "--throats", throats)
        path = os.path.join(cls.study, "report.md")
        cls.report = read_text(path) if os.path.exists(path) else ""
        cls.rows = comparison_rows(cls.report) if cls.report else []

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def test_script_succeeds(self):
        self.assertEqual(self.result.returncode, 0, self.result.stderr)

    def test_c2_falling_with_R_agrees(self):
        self.assertEqual(verdict_of(self.rows, "c2 decreases with R"), "agrees")

    def test_points_on_eq2_collapse_onto_eq3(self):
        self.assertEqual(verdict_of(self.rows, "collapse of the low-shear points"), "agrees")

    def test_d_point_on_the_default_curve_agrees(self):
        self.assertEqual(verdict_of(self.rows, "vp* unchanged by d"), "agrees")
        row = next(r for r in self.rows if r[0].startswith("vp* unchanged by d"))
        self.assertIn("1 of 1 within 2 sigma", row[2])
        self.assertIn("1 against the default's low-shear fit", row[4])

    def test_fine_density_changing_vrms_by_3_percent_agrees(self):
        self.assertEqual(verdict_of(self.rows, "fine density over two decades"), "agrees")
        row = next(r for r in self.rows if r[0].startswith("fine density over two decades"))
        self.assertIn("largest change 3.0", row[2])

    def test_density_variant_is_a_group_of_its_own(self):
        # percola-fit and the report group by the fine density too (the R = 4 default fits
        # hold only the default runs).
        fitted = tables(section(self.report, "Fitted parameters"))[0]
        labels = [row[0] for row in fitted[1:]]
        self.assertIn("4,d=0.005,e=0.8,rho=250", labels)
        self.assertIn("4,d=0.005,e=0.8,rho=2500", labels)

    def test_a_run_whose_passes_outlast_it_reports_the_depth_slope(self):
        runs = section(self.report, "Runs")
        row = next(l for l in runs.splitlines() if "R2_gd0.003_slow.h5" in l)
        self.assertIn("(depth slope)", row)
        self.assertIn("their vd* is the mean-depth slope", runs)
        self.assertIn("30–120 s (R2_gd0.003_slow.h5)", runs)
        # A run with its passes done keeps the lagged-displacement drift.
        row = next(l for l in runs.splitlines() if "R2_gd0.005.h5" in l)
        self.assertNotIn("depth slope", row)
        # percola-fit fits the slow run on its depth slope, and marks it.
        with h5py.File(self.fit, "r") as f:
            marked = [(float(x), int(m)) for g in f["groups"].values() if "data" in g
                      for x, m in zip(g["data/gamma_dot_star"][()], g["data/drift_from_depth_slope"][()]) if m]
        self.assertEqual([round(x, 4) for x, _ in marked], [0.003])

    def test_restitution_points_off_the_law_disagree(self):
        self.assertEqual(verdict_of(self.rows, "restitution points"), "disagrees")
        row = next(r for r in self.rows if r[0].startswith("restitution points"))
        self.assertIn("0 of 2 within 2 sigma", row[2])



class HighShearBandBias(unittest.TestCase):
    """The section "High shear": the transit's excess over the bulk drift against the band bias
    1 / (1 - (1 - exp(-Pe)) / Pe) of each run's Pe. Runs at R = 4 and 8, gd* = 0.5, 1 and 1.5,
    bulk drift vd* = A_R / gd* exactly, Pe falling from 20 to 2.5; one study whose transit is
    vd* times the band bias (it accounts for the excess), one whose transit is vd* itself (it
    does not: at Pe = 2.5 that is 1.6 times off, 20 of its 3 % errors)."""

    PE = {0.5: 20.0, 1.0: 5.0, 1.5: 2.5}

    def study(self, name, biased):
        tmp = tempfile.mkdtemp(prefix="percola_report_bias_")
        self.addCleanup(shutil.rmtree, tmp, True)
        out = os.path.join(tmp, "results", name)
        cache = os.path.join(out, "cache")
        os.makedirs(cache)
        shear = []
        for R, A in ((4, 0.05), (8, 0.1)):
            for gd, pe in self.PE.items():
                vd = A / gd
                bias = 1 / (1 - -math.expm1(-pe) / pe)
                vp = vd * bias if biased else vd
                path = os.path.join(cache, f"R{R}_gd{gd}.h5")
                write_shear(path, R, gd, vp, 0.03 * vp, 1.1 * gd, extra=dict(v_d_star=vd, v_d_star_stderr=0.03 * vd, Pe=pe))
                shear.append(path)
        result = run_script("--study-dir", out, "--shear", *shear)
        self.assertEqual(result.returncode, 0, result.stderr)
        return section(read_text(os.path.join(out, "report.md")), "High shear")

    def test_band_bias_values(self):
        sys.path.insert(0, os.path.join(REPO, "scripts"))
        import report  # noqa: E402
        for pe, want in ((10, 1.1111), (3, 1.4636), (1, math.e)):
            self.assertAlmostEqual(report.band_bias(pe), want, places=4)

    def test_transit_with_the_band_bias_is_accounted_for(self):
        text = self.study("biased", True)
        self.assertIn("The band bias accounts for the transit's excess", text)
        self.assertEqual(len(tables(text)[0]) - 1, 6)
        # With the bias divided out the transit falls as 1/gd*, as the bulk drift was made to.
        self.assertRegex(text, r"vp\* / bias = A_R gd\*\^-a: a = 1\.000 ± 0\.0[0-9]+")

    def test_transit_equal_to_the_drift_is_not(self):
        text = self.study("unbiased", False)
        self.assertIn("The band bias does not account for the transit's excess", text)


if __name__ == "__main__":
    unittest.main()
