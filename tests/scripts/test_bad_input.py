"""Bad input is refused by every stage with one error line and nothing written.

The contract (README "Stages"): any error gives exit status 1 and, with --quiet, exactly one
line on stderr starting `percola-<stage>: error: `; no output file appears (no OUT, no
OUT.tmp.*, no OUT.ckpt.h5, no fit table) and every input file is left as it was. That holds
for option-parse errors (unknown option, a bad number, --threads 0), for config files with
an unknown key, for physically meaningless values, for input files that are not beds or
hold a negative radius or a NaN position, for an --out that is an input (also through
another spelling of its path) or a folder, and for an --out in a missing folder, which must
be refused before any work (timed, with a long run requested). Values that would exhaust
memory or time (--lx 1e6, --batches 1e9, --sample-interval 1e-12) must be refused at once.

Each case runs the stage in a fresh folder, snapshots (sha256) every file of that folder
and of the shared input folder before and after, and checks: exit status 1, one stderr line
with the stage's prefix, every stderr line shorter than 400 characters (no 300-digit
numbers), no file created, removed or changed. One control case per stage runs the same
base command without the bad option and must succeed, so that each refusal is the bad
option's doing. Run: `PERCOLA_BIN_DIR=build/bin /usr/bin/python3 tests/scripts/test_bad_input.py`.
"""

import hashlib
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time

import h5py
import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.environ.get("PERCOLA_BIN_DIR", os.path.join(REPO, "build", "bin"))
STAGES = ("prepare", "equilibrate", "shear", "throats", "fit")
TIMEOUT = 30  # s, per run that must succeed
CASE_TIMEOUT = 10  # s, per run that must be refused: a hang is a failure, not a stuck suite
MEMORY_LIMIT = 4 << 30  # bytes of address space: a run that tries to exhaust memory fails instead

TINY_BED = ["--lx", "3", "--lz", "3", "--height", "4", "--seed", "1"]
EQUILIBRATE = ["--gamma-dot", "5", "--spinup-strain", "0.2", "--window-strain", "0.1", "--verify-strain", "0.3",
               "--max-windows", "10"]
SHEAR = ["--R", "3", "--coupling", "tracer", "--passes", "3", "--max-time", "0.3", "--active-fines", "2"]


# ---- running stages ------------------------------------------------------------------------

def exe(stage):
    return os.path.join(BIN, "percola-" + stage)


_quiet_cache = {}


def takes_quiet(stage):
    """Whether the stage has --quiet (prepare, equilibrate, shear do; throats and fit may)."""
    if stage not in _quiet_cache:
        try:
            r = subprocess.run([exe(stage), "--help"], capture_output=True, text=True, timeout=TIMEOUT)
            _quiet_cache[stage] = "--quiet" in r.stdout + r.stderr
        except OSError:
            _quiet_cache[stage] = False
    return _quiet_cache[stage]


def common(stage):
    return (["--quiet"] if takes_quiet(stage) else []) + ["--threads", "1"]


def limit_memory():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


class Result:
    def __init__(self, cmd, rc, stdout, stderr, elapsed):
        self.cmd, self.rc, self.stdout, self.stderr, self.elapsed = cmd, rc, stdout, stderr, elapsed

    def describe(self):
        tail = self.stderr.strip().splitlines()[-3:]
        return f"rc={self.rc} in {self.elapsed:.2f} s; cmd: {' '.join(self.cmd)}; stderr: {tail}"


def run(stage, args, cwd=None, timeout=TIMEOUT, env_extra=None):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    env.pop("PERCOLA_FAULT", None)
    env.update(env_extra or {})
    cmd = [exe(stage)] + list(args)
    t0 = time.monotonic()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, errors="replace", timeout=timeout, cwd=cwd,
                           env=env, preexec_fn=limit_memory)
        rc, out, err = p.returncode, p.stdout, p.stderr
    except subprocess.TimeoutExpired as e:
        rc, out, err = "timeout", str(e.stdout or ""), str(e.stderr or "")
    except OSError as e:
        rc, out, err = f"cannot run ({e})", "", ""
    return Result(cmd, rc, out, err, time.monotonic() - t0)


def error_problems(stage, r):
    """What is wrong with r as a refusal: [] when it is exit 1 with one proper error line."""
    problems = []
    if r.rc != 1:
        problems.append(f"exit status {r.rc}, expected 1")
    lines = r.stderr.splitlines()
    prefix = f"percola-{stage}: error: "
    errors = [l for l in lines if l.startswith(prefix)]
    if takes_quiet(stage):
        if len(lines) != 1 or not lines[0].startswith(prefix):
            problems.append(f"stderr has {len(lines)} line(s), expected exactly one starting {prefix!r}")
    elif len(errors) != 1 or not lines or lines[-1] != errors[0]:
        problems.append(f"expected one last stderr line starting {prefix!r}")
    if errors and len(errors[0]) <= len(prefix):
        problems.append("empty error message")
    long = [l for l in lines if len(l) >= 400]
    if long:
        problems.append(f"a stderr line of {len(long[0])} characters (must be < 400)")
    return problems


# ---- file snapshots ------------------------------------------------------------------------

def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def snapshot(*roots):
    """{path: sha256 or 'dir'} of everything under the roots."""
    snap = {}
    for root in roots:
        if not os.path.isdir(root):
            continue
        for dirpath, dirnames, filenames in os.walk(root):
            for d in dirnames:
                snap[os.path.join(dirpath, d)] = "dir"
            for n in filenames:
                p = os.path.join(dirpath, n)
                snap[p] = sha256(p) if os.path.isfile(p) else "special"
    return snap


def snapshot_changes(before, after):
    problems = []
    for p in sorted(set(after) - set(before)):
        problems.append(f"created {p}")
    for p in sorted(set(before) - set(after)):
        problems.append(f"removed {p}")
    for p in sorted(set(before) & set(after)):
        if before[p] != after[p]:
            problems.append(f"changed {p}")
    return problems


# ---- the test runner -----------------------------------------------------------------------

class Failure(Exception):
    pass


TESTS = []


def report_and_exit():
    passed = failed = 0
    t_start = time.monotonic()
    for name, fn in TESTS:
        try:
            fn()
            passed += 1
            print(f"ok    {name}", flush=True)
        except Exception as e:  # noqa: BLE001 - every failure is reported, none stops the run
            failed += 1
            what = str(e) if isinstance(e, Failure) else f"{type(e).__name__}: {e}"
            print(f"FAIL  {name}\n      {what}", flush=True)
    print(f"({time.monotonic() - t_start:.1f} s)")
    print(f"{passed} passed, {failed} failed")
    sys.exit(1 if failed else 0)


# ---- inputs --------------------------------------------------------------------------------

def write_synthetic_shear(path, R, gd_star, vp_star, d=0.005, g=9.81):
    """A shear-stage output as percola-fit reads it (the format of tests/scripts/test_study_report.py)."""
    v = (g * d) ** 0.5
    gamma_dot = gd_star * (g / d) ** 0.5
    with h5py.File(path, "w") as f:
        f.attrs["stage"] = np.bytes_("shear")
        f.attrs["format_version"] = np.int64(1)
        f.attrs["percola_version"] = np.bytes_("0.1.0")
        f.attrs["config"] = np.bytes_(f'in="eq.h5"\nR={R}\ngamma-dot={gamma_dot}\ncoupling="tracer"\n')
        s = f.create_group("summary")
        values = dict(R=R, d=d, g=g, gamma_dot=gamma_dot, gamma_dot_star=gd_star, v_p=-vp_star * v, v_p_star=vp_star,
                      v_p_stderr=0.03 * vp_star * v, v_p_star_stderr=0.03 * vp_star, v_rms=0.2 * v, v_rms_star=0.2,
                      v_rms_star_stderr=0.006, v_rms_bed=0.5 * gd_star * v, v_rms_bed_star=0.5 * gd_star,
                      mean_trap_time=1.0 / gamma_dot, phi=0.575, P0=50.0, restitution_bed_fine=0.8,
                      fine_density=2500.0, max_overlap_ratio=0.01, dt_bed=2e-5, dt_fine=2e-5 / R, dt_fraction=0.2,
                      kappa=150.0, wall_seconds=1.0)
        for k, x in values.items():
            s.attrs[k] = np.float64(x)
        s.attrs["n_passes"] = np.int64(100)
        s.attrs["coupling"] = np.bytes_("tracer")


def edited_copy(src, dst, dataset, edit):
    shutil.copyfile(src, dst)
    with h5py.File(dst, "r+") as f:
        data = f[dataset][()]
        edit(data)
        f[dataset][...] = data


class Inputs:
    """The shared input folder: a tiny bed, its equilibrated state, throats, fit inputs, bad files."""

    def __init__(self, root):
        self.dir = os.path.join(root, "inputs")
        os.makedirs(os.path.join(self.dir, "sub"))
        p = {k: os.path.join(self.dir, v) for k, v in dict(
            bed="bed.h5", eq="eq.h5", th="throats.h5", garbage="garbage.h5", negrad="negative_radius.h5",
            nanpos="nan_position.h5", missing="no_such_file.h5").items()}
        self.paths = p
        self.setup_problems = []
        r = run("prepare", TINY_BED + ["--out", p["bed"]] + common("prepare"))
        if r.rc != 0:
            self.setup_problems.append("percola-prepare of the input bed failed: " + r.describe())
        r = run("equilibrate", ["--in", p["bed"], "--out", p["eq"]] + EQUILIBRATE + common("equilibrate"))
        if r.rc != 0:
            self.setup_problems.append("percola-equilibrate of the input bed failed: " + r.describe())
        r = run("throats", ["--in", p["bed"], "--out", p["th"]] + common("throats"))
        if r.rc != 0:
            self.setup_problems.append("percola-throats of the input bed failed: " + r.describe())
        self.shear_files = []
        for i, gd in enumerate((0.01, 0.05, 0.14, 0.5, 1.5)):
            path = os.path.join(self.dir, f"shear_{i}.h5")
            write_synthetic_shear(path, 2.0, gd, 0.3 if gd < 0.4 else 0.05 / gd)
            self.shear_files.append(path)
        p["sh0"] = self.shear_files[0]
        with open(p["garbage"], "wb") as f:
            f.write(b"this is not an HDF5 file\n" * 10)
        if os.path.exists(p["bed"]):
            def negate_first(r):
                r[0] = -r[0]

            def nan_first(x):
                x[0, 1] = np.nan

            edited_copy(p["bed"], p["negrad"], "/particles/radius", negate_first)
            edited_copy(p["bed"], p["nanpos"], "/particles/position", nan_first)
        p["bed_other_spelling"] = os.path.join(self.dir, "sub", "..", "bed.h5")
        p["eq_other_spelling"] = "./" + os.path.relpath(os.path.join(self.dir, "sub", "..", "eq.h5"))
        for name, text in dict(cfg_lxx="lxx=6\n", cfg_pasess="pasess=5\n", cfg_gd="gamma-dott=5\n",
                               cfg_bins="binz=10\n", cfg_fit="tabel=\"x.md\"\n",
                               cfg_ok="lx=3\nlz=3\nheight=4\nseed=1\n").items():
            p[name] = os.path.join(self.dir, name + ".ini")
            with open(p[name], "w") as f:
                f.write(text)
        p["cfg_missing"] = os.path.join(self.dir, "no_such_config.ini")

    def fit_inputs(self):
        return [a for f in self.shear_files + [self.paths["th"]] for a in ("--in", f)]


# ---- the cases -----------------------------------------------------------------------------

# Long runs: a refusal that comes only after the work would take seconds, not milliseconds.
LONG = {
    "prepare": ["--lx", "12", "--lz", "12", "--height", "12", "--max-time", "1000", "--settle-ke", "1e-12"],
    "equilibrate": ["--max-windows", "100000", "--verify-strain", "1000"],
    "shear": ["--passes", "0", "--max-time", "1000"],
}


def base_args(stage, inputs, out):
    p = inputs.paths
    if stage == "prepare":
        return TINY_BED + ["--out", out]
    if stage == "equilibrate":
        return ["--in", p["bed"], "--out", out] + EQUILIBRATE
    if stage == "shear":
        return ["--in", p["eq"], "--out", out] + SHEAR
    if stage == "throats":
        return ["--in", p["bed"], "--out", out]
    return inputs.fit_inputs() + ["--out", out]


# (stage, what, extra arguments appended to the base command (the last value of an option
# wins), options). Placeholders: {name} from Inputs.paths, {case} the case's own folder.
# Options: fast=S: must return within S seconds; long=True: the stage's LONG arguments are
# added; prep=dir: {case}/<dir> is made a folder first; nobase=True: only the extra arguments.
BAD = [
    # prepare
    ("prepare", "--overburden-pressure -100", ["--overburden-pressure", "-100"], {}),
    ("prepare", "--top-wall-mass -1", ["--top-wall-mass", "-1"], {}),
    ("prepare", "--seed -1", ["--seed", "-1"], {}),
    ("prepare", "--overlap-bound -1", ["--overlap-bound", "-1"], {}),
    ("prepare", "--checkpoint-every -1", ["--checkpoint-every", "-1"], {}),
    ("prepare", "--checkpoint-every nan", ["--checkpoint-every", "nan"], {}),
    ("prepare", "--lx 1e6 (refused at once)", ["--lx", "1e6"], {"fast": 2.0}),
    ("prepare", "--lz 1e6 --height 1e6 (refused at once)", ["--lz", "1e6", "--height", "1e6"], {"fast": 2.0}),
    ("prepare", "--lx nan", ["--lx", "nan"], {}),
    ("prepare", "--lx abc", ["--lx", "abc"], {}),
    ("prepare", "--lx inf", ["--lx", "inf"], {}),
    ("prepare", "--height 0", ["--height", "0"], {}),
    ("prepare", "--d -0.005", ["--d", "-0.005"], {}),
    ("prepare", "--polydispersity 1.5", ["--polydispersity", "1.5"], {}),
    ("prepare", "--max-time -1", ["--max-time", "-1"], {}),
    ("prepare", "--restitution 0", ["--restitution", "0"], {}),
    ("prepare", "--friction nan", ["--friction", "nan"], {}),
    ("prepare", "--threads 0", ["--threads", "0"], {}),
    ("prepare", "unknown option --no-such-option", ["--no-such-option", "1"], {}),
    ("prepare", "--integrator bogus", ["--integrator", "bogus"], {}),
    ("prepare", "--out not ending in .h5", ["--out", "{case}/bed.txt"], {}),
    ("prepare", "--out an existing folder", ["--out", "{case}/folder.h5"], {"prep": "folder.h5"}),
    ("prepare", "--out in a missing folder, long run (before any work)", ["--out", "{case}/missing/bed.h5"],
     {"fast": 1.0, "long": True}),
    ("prepare", "--config with unknown key lxx=6", ["--config", "{cfg_lxx}"], {}),
    ("prepare", "--config a missing file", ["--config", "{cfg_missing}"], {}),
    ("prepare", "--from-liggghts-dump a missing file", ["--from-liggghts-dump", "{missing}"], {}),
    # equilibrate
    ("equilibrate", "--spinup-strain -1", ["--spinup-strain", "-1"], {}),
    ("equilibrate", "--P0 -500", ["--P0", "-500"], {}),
    ("equilibrate", "--P0-floor -1", ["--P0-floor", "-1"], {}),
    ("equilibrate", "--max-windows 0", ["--max-windows", "0"], {}),
    ("equilibrate", "--gamma-dot nan", ["--gamma-dot", "nan"], {}),
    ("equilibrate", "--window-strain 0", ["--window-strain", "0"], {}),
    ("equilibrate", "--kappa -1", ["--kappa", "-1"], {}),
    ("equilibrate", "--phi-min above --phi-max", ["--phi-min", "0.6", "--phi-max", "0.5"], {}),
    ("equilibrate", "--checkpoint-every -1", ["--checkpoint-every", "-1"], {}),
    ("equilibrate", "--threads 0", ["--threads", "0"], {}),
    ("equilibrate", "--in with a negative radius", ["--in", "{negrad}"], {}),
    ("equilibrate", "--in with a NaN position", ["--in", "{nanpos}"], {}),
    ("equilibrate", "--in not an HDF5 file", ["--in", "{garbage}"], {}),
    ("equilibrate", "--in a missing file", ["--in", "{missing}"], {}),
    ("equilibrate", "--out equal to --in", ["--out", "{bed}"], {}),
    ("equilibrate", "--out equal to --in through dir/../", ["--out", "{bed_other_spelling}"], {}),
    ("equilibrate", "--in eq.h5 --out ./dir/../eq.h5", ["--in", "{eq}", "--out", "{eq_other_spelling}"], {}),
    ("equilibrate", "--out an existing folder", ["--out", "{case}/folder.h5"], {"prep": "folder.h5"}),
    ("equilibrate", "--out in a missing folder, long run (before any work)", ["--out", "{case}/missing/eq.h5"],
     {"fast": 1.0, "long": True}),
    ("equilibrate", "--config with unknown key gamma-dott", ["--config", "{cfg_gd}"], {}),
    # shear
    ("shear", "--sample-interval 1e-12", ["--sample-interval", "1e-12"], {"fast": 5.0}),
    ("shear", "--batches 1000000000", ["--batches", "1000000000"], {"fast": 5.0}),
    ("shear", "--active-fines 1000000000", ["--active-fines", "1000000000"], {"fast": 5.0}),
    ("shear", "--R 0.5", ["--R", "0.5"], {}),
    ("shear", "--R nan", ["--R", "nan"], {}),
    ("shear", "--max-time nan", ["--max-time", "nan"], {}),
    ("shear", "--passes -1", ["--passes", "-1"], {}),
    ("shear", "--coupling bogus", ["--coupling", "bogus"], {}),
    ("shear", "--fine-density -1", ["--fine-density", "-1"], {}),
    ("shear", "--threads 0", ["--threads", "0"], {}),
    ("shear", "--in not an HDF5 file", ["--in", "{garbage}"], {}),
    ("shear", "--in a missing file", ["--in", "{missing}"], {}),
    ("shear", "--in with a negative radius", ["--in", "{negrad}"], {}),
    ("shear", "--out equal to --in", ["--out", "{eq}"], {}),
    ("shear", "--out in a missing folder, long run (before any work)", ["--out", "{case}/missing/run.h5"],
     {"fast": 1.0, "long": True}),
    ("shear", "--config with unknown key pasess=5", ["--config", "{cfg_pasess}"], {}),
    # throats
    ("throats", "--R 0.5", ["--R", "0.5"], {}),
    ("throats", "--R ,", ["--R", ","], {}),
    ("throats", "--R abc", ["--R", "abc"], {}),
    ("throats", "--hist-max -1", ["--hist-max", "-1"], {}),
    ("throats", "--bins 0", ["--bins", "0"], {}),
    ("throats", "--band-low above --band-high", ["--band-low", "0.9", "--band-high", "0.1"], {}),
    ("throats", "--threads 0", ["--threads", "0"], {}),
    ("throats", "--in a missing file", ["--in", "{missing}"], {}),
    ("throats", "--in not an HDF5 file", ["--in", "{garbage}"], {}),
    ("throats", "--in with a NaN position", ["--in", "{nanpos}"], {}),
    ("throats", "--in with a negative radius", ["--in", "{negrad}"], {}),
    ("throats", "--out equal to --in", ["--out", "{bed}"], {}),
    ("throats", "--out in a missing folder", ["--out", "{case}/missing/throats.h5"], {"fast": 1.0}),
    ("throats", "unknown option", ["--no-such-option"], {}),
    ("throats", "--config with unknown key binz=10", ["--config", "{cfg_bins}"], {}),
    # fit
    ("fit", "--in a missing file", ["--in", "{missing}"], {}),
    ("fit", "--in a pattern matching nothing", ["--in", "{case}/nothing_*.h5"], {}),
    ("fit", "--in not an HDF5 file", ["--in", "{garbage}"], {}),
    ("fit", "--out equal to an --in", ["--out", "{th}"], {}),
    ("fit", "--out equal to an --in (a shear file)", ["--out", "{sh0}"], {}),
    ("fit", "--out in a missing folder", ["--out", "{case}/missing/fit.h5"], {"fast": 1.0}),
    ("fit", "--out an existing folder", ["--out", "{case}/folder.h5"], {"prep": "folder.h5"}),
    ("fit", "--high-shear-min-gd -1", ["--high-shear-min-gd", "-1"], {}),
    ("fit", "--threads 0", ["--threads", "0"], {}),
    ("fit", "unknown option", ["--no-such-option"], {}),
    ("fit", "--config with unknown key tabel", ["--config", "{cfg_fit}"], {}),
]


def fill(args, inputs, case_dir):
    values = dict(inputs.paths, case=case_dir)
    return [a.format(**values) for a in args]


def make_bad_case(root, inputs, index, stage, extra, opts):
    def test():
        if inputs.setup_problems:
            raise Failure("; ".join(inputs.setup_problems))
        case_dir = os.path.join(root, f"case{index:03d}")
        os.makedirs(case_dir)
        if "prep" in opts:
            os.makedirs(os.path.join(case_dir, opts["prep"]))
        # The bad option comes last: a single-valued option takes its last value.
        args = base_args(stage, inputs, os.path.join(case_dir, "out.h5")) + common(stage)
        if opts.get("long"):
            args += LONG[stage]
        args += fill(extra, inputs, case_dir)
        before = snapshot(inputs.dir, case_dir)
        r = run(stage, args, timeout=max(3.0, 2 * opts["fast"]) if "fast" in opts else CASE_TIMEOUT)
        problems = error_problems(stage, r)
        problems += snapshot_changes(before, snapshot(inputs.dir, case_dir))
        if "bad_alloc" in r.stderr:
            problems.append("refused only by running out of memory (bad_alloc), not by a check")
        if "fast" in opts and r.elapsed > opts["fast"]:
            problems.append(f"took {r.elapsed:.2f} s, must be refused within {opts['fast']} s")
        if problems:
            raise Failure("; ".join(problems) + "\n      " + r.describe())
    return test


def make_control_case(root, inputs, stage, extra=()):
    def test():
        if inputs.setup_problems:
            raise Failure("; ".join(inputs.setup_problems))
        case_dir = os.path.join(root, f"control_{stage}_{len(extra)}")
        os.makedirs(case_dir)
        out = os.path.join(case_dir, "out.h5")
        before = snapshot(inputs.dir)
        r = run(stage, base_args(stage, inputs, out) + fill(list(extra), inputs, case_dir) + common(stage))
        problems = [] if r.rc == 0 else [f"exit status {r.rc}, expected 0"]
        if not os.path.isfile(out):
            problems.append("no output file")
        left = [n for n in os.listdir(case_dir) if n not in ("out.h5", "out.md")]
        if left:
            problems.append(f"left behind: {left}")
        problems += snapshot_changes(before, snapshot(inputs.dir))
        if problems:
            raise Failure("; ".join(problems) + "\n      " + r.describe())
    return test


def main():
    missing = [s for s in STAGES if not os.access(exe(s), os.X_OK)]
    if missing:
        print(f"FAIL  stage executables missing in {BIN}: {missing} (build them, or set PERCOLA_BIN_DIR)")
        print("0 passed, 1 failed")
        sys.exit(1)
    root = tempfile.mkdtemp(prefix="percola_bad_input_")
    try:
        inputs = Inputs(root)
        for stage in STAGES:
            TESTS.append((f"control: {stage} base command succeeds", make_control_case(root, inputs, stage)))
        TESTS.append(("control: prepare --config with known keys succeeds",
                      make_control_case(root, inputs, "prepare", ["--config", "{cfg_ok}"])))
        for i, (stage, what, extra, opts) in enumerate(BAD):
            TESTS.append((f"{stage}: {what}", make_bad_case(root, inputs, i, stage, extra, opts)))
        n_bad = len(BAD)
        assert n_bad >= 40, n_bad
        report_and_exit()
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
