"""What the stage scripts share: running build/bin/percola-* and judging a run, tiny inputs, the tally.

Imported by tests/scripts/test_bad_input.py, test_disk.py and test_integrity.py (not a test itself:
ctest runs only test_*.py). PERCOLA_BIN_DIR names the folder of the stage executables
(default: build/bin of this checkout).
"""

import hashlib
import os
import re
import resource
import subprocess
import sys
import time

import h5py
import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.environ.get("PERCOLA_BIN_DIR", os.path.join(REPO, "build", "bin"))
STAGES = ("prepare", "equilibrate", "shear", "throats", "fit")
TIMEOUT = 30  # s, per run unless the caller says otherwise (and for --help)
CRASHES = (139, -11, -6, 134)  # exit statuses of a segfault or an abort

# A tiny bed and short runs on it: each stage takes well under a second.
BED_SIZE = ["--lx", "3", "--lz", "3", "--height", "4"]
TINY_BED = BED_SIZE + ["--seed", "1"]
EQUILIBRATE = ["--gamma-dot", "5", "--spinup-strain", "0.2", "--window-strain", "0.1", "--verify-strain", "0.3",
               "--max-windows", "10"]
SHEAR = ["--R", "3", "--coupling", "tracer", "--passes", "3", "--max-time", "0.3", "--active-fines", "2"]
# --checkpoint-every (simulated s) giving ~5 checkpoints per tiny run: prepare settles in ~0.52 s,
# equilibrate shears ~0.2 s, shear runs 0.3 s.
CHECKPOINTS = {"prepare": "0.1", "equilibrate": "0.04", "shear": "0.06"}
# Runs of minutes (appended to the tiny commands): a refusal that comes only after the work would
# take seconds, not milliseconds.
LONG = {
    "prepare": ["--lx", "12", "--lz", "12", "--height", "12", "--max-time", "1000", "--settle-ke", "1e-12"],
    "equilibrate": ["--max-windows", "100000", "--verify-strain", "1000"],
    "shear": ["--passes", "0", "--max-time", "1000"],
}


# ---- running stages ------------------------------------------------------------------------

def exe(stage):
    return os.path.join(BIN, "percola-" + stage)


def require_executables(stages=STAGES):
    """Exits with one failure when a stage executable is missing."""
    missing = [s for s in stages if not os.access(exe(s), os.X_OK)]
    if missing:
        print(f"FAIL  stage executables missing in {BIN}: {missing} (build them, or set PERCOLA_BIN_DIR)")
        print("0 passed, 1 failed")
        sys.exit(1)


_quiet_cache = {}


def takes_quiet(stage):
    """Whether the stage's --help lists --quiet (every stage has it; a build from before may not)."""
    if stage not in _quiet_cache:
        try:
            r = subprocess.run([exe(stage), "--help"], capture_output=True, text=True, timeout=TIMEOUT)
            _quiet_cache[stage] = "--quiet" in r.stdout + r.stderr
        except OSError:
            _quiet_cache[stage] = False
    return _quiet_cache[stage]


def common(stage):
    return (["--quiet"] if takes_quiet(stage) else []) + ["--threads", "1"]


class Result:
    def __init__(self, cmd, rc, stdout, stderr, elapsed, fault=None):
        self.cmd, self.rc, self.stdout, self.stderr, self.elapsed, self.fault = cmd, rc, stdout, stderr, elapsed, fault

    def describe(self):
        tail = self.stderr.strip().splitlines()[-3:]
        fault = f"PERCOLA_FAULT={self.fault} " if self.fault else ""
        return f"rc={self.rc} in {self.elapsed:.2f} s; cmd: {fault}{' '.join(self.cmd)}; stderr: {tail}"


def run(stage, args, timeout=TIMEOUT, fault=None, env_extra=None, memory_limit=None, cwd=None):
    """Runs percola-<stage> with args; never raises. PERCOLA_FAULT is set only to `fault`;
    memory_limit (bytes of address space) makes a run that tries to exhaust memory fail instead."""
    env = dict(os.environ)
    env.pop("PERCOLA_FAULT", None)
    if fault:
        env["PERCOLA_FAULT"] = fault
    env.update(env_extra or {})
    preexec = None
    if memory_limit:
        def preexec():
            resource.setrlimit(resource.RLIMIT_AS, (memory_limit, memory_limit))
    cmd = [exe(stage)] + list(args)
    t0 = time.monotonic()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, errors="replace", timeout=timeout, cwd=cwd,
                           env=env, preexec_fn=preexec)
        rc, out, err = p.returncode, p.stdout, p.stderr
    except subprocess.TimeoutExpired as e:
        rc, out, err = "timeout", str(e.stdout or ""), str(e.stderr or "")
    except OSError as e:
        rc, out, err = f"cannot run ({e})", "", ""
    return Result(cmd, rc, out, err, time.monotonic() - t0, fault)


def error_problems(stage, r, names=(), quiet=None):
    """What is wrong with r as a refusal: [] when it is exit 1 with one proper `percola-<stage>: error: `
    line naming each option of `names`. quiet: the run had --quiet, so stderr must be exactly that
    line (None: when takes_quiet(stage)); otherwise it must be the last of stderr's lines."""
    problems = []
    if r.rc != 1:
        problems.append(f"exit status {r.rc}, expected exactly 1" + (" (a crash)" if r.rc in CRASHES else ""))
    lines = r.stderr.splitlines()
    prefix = f"percola-{stage}: error: "
    errors = [l for l in lines if l.startswith(prefix)]
    if quiet is None:
        quiet = takes_quiet(stage)
    if quiet:
        if len(lines) != 1 or not lines[0].startswith(prefix):
            problems.append(f"stderr has {len(lines)} line(s), expected exactly one starting {prefix!r}")
    elif len(errors) != 1 or not lines or lines[-1] != errors[0]:
        problems.append(f"expected one last stderr line starting {prefix!r}")
    if errors and len(errors[0]) <= len(prefix):
        problems.append("empty error message")
    long = [l for l in lines if len(l) >= 400]
    if long:
        problems.append(f"a stderr line of {len(long[0])} characters (must be < 400)")
    for name in names:
        word = re.compile(r"(?<![A-Za-z0-9_-])(--)?" + re.escape(name) + r"(?![A-Za-z0-9_])")
        if not any(word.search(l) for l in lines):
            problems.append(f"the error does not name the option {name!r}")
    return problems


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# ---- the tally -----------------------------------------------------------------------------

class Failure(Exception):
    """Raised by a check of Tally.check: its message is the failure's whole report."""


class Tally:
    def __init__(self):
        self.passed = self.failed = 0

    def record(self, name, problems, detail=""):
        if problems:
            self.failed += 1
            print(f"FAIL  {name}\n      " + "; ".join(problems) + (f"\n      {detail}" if detail else ""), flush=True)
        else:
            self.passed += 1
            print(f"ok    {name}", flush=True)

    def guard(self, name, fn):
        """Runs fn() (which records its own results); an exception is one failure named `name`."""
        try:
            fn()
        except Exception as e:  # noqa: BLE001 - every failure is reported, none stops the run
            self.record(name, [str(e) if isinstance(e, Failure) else f"{type(e).__name__}: {e}"])

    def check(self, name, fn):
        """Runs fn(): one case named `name`, passed when fn returns, failed when it raises."""
        def case():
            fn()
            self.record(name, [])
        self.guard(name, case)

    def finish(self, t0):
        """Prints the time since t0 (time.monotonic()) and the counts; exits 1 on any failure."""
        print(f"({time.monotonic() - t0:.1f} s)")
        print(f"{self.passed} passed, {self.failed} failed")
        sys.exit(1 if self.failed else 0)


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


def make_inputs(folder, runner=run):
    """In `folder` (made if missing): the tiny bed bed.h5, its equilibrated state eq.h5 and throats
    throats.h5 (run by `runner`, like run), and five synthetic shear outputs shear_<i>.h5 for
    percola-fit. Returns ({bed, eq, throats: path, shear: [paths]}, problems)."""
    os.makedirs(folder, exist_ok=True)
    p = {k: os.path.join(folder, k + ".h5") for k in ("bed", "eq", "throats")}
    problems = []
    for stage, args in (("prepare", TINY_BED + ["--out", p["bed"]]),
                        ("equilibrate", ["--in", p["bed"], "--out", p["eq"]] + EQUILIBRATE),
                        ("throats", ["--in", p["bed"], "--out", p["throats"]])):
        r = runner(stage, args + common(stage))
        if r.rc != 0:
            problems.append(f"making {args[args.index('--out') + 1]} failed: {r.describe()}")
    p["shear"] = []
    for i, gd in enumerate((0.01, 0.05, 0.14, 0.5, 1.5)):
        path = os.path.join(folder, f"shear_{i}.h5")
        write_synthetic_shear(path, 2.0, gd, 0.3 if gd < 0.4 else 0.05 / gd)
        p["shear"].append(path)
    return p, problems


def make_tracer_run(folder, extra=()):
    """make_inputs in `folder`, then the tiny tracer shear run of its eq.h5 as shear.h5 (with
    `extra` options). Returns (inputs, shear path); a failed step raises AssertionError."""
    inputs, problems = make_inputs(folder)
    if problems:
        raise AssertionError("; ".join(problems))
    shear = os.path.join(folder, "shear.h5")
    r = run("shear", stage_args("shear", inputs, shear) + common("shear") + list(extra))
    if r.rc != 0:
        raise AssertionError(r.describe())
    return inputs, shear


def stage_args(stage, inputs, out):
    """The tiny run of `stage` on make_inputs' files `inputs`, writing `out` (no --quiet, --threads)."""
    if stage == "prepare":
        return TINY_BED + ["--out", out]
    if stage == "equilibrate":
        return ["--in", inputs["bed"], "--out", out] + EQUILIBRATE
    if stage == "shear":
        return ["--in", inputs["eq"], "--out", out] + SHEAR
    if stage == "throats":
        return ["--in", inputs["bed"], "--out", out]
    return [a for f in inputs["shear"] + [inputs["throats"]] for a in ("--in", f)] + ["--out", out]
