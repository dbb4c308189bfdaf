"""A full disk and a read-only output folder: every stage fails cleanly and leaves nothing.

(a) Full disk: a tmpfs of 64 KiB is mounted (`mount -t tmpfs -o size=64k`); the tiny beds'
    files are smaller than 64 KiB, so a filler file at the mount's root takes all but
    FREE bytes of it and the output folder is the folder `out` on the same tmpfs. Each of
    prepare, equilibrate, shear, throats and fit writing there must exit with status 1
    exactly (no crash: never 139 or a signal), print one `percola-<stage>: error: ` line,
    and leave the output folder empty: no OUT, no OUT.tmp.*, no OUT.ckpt.h5, no OUT.lock,
    no fit table. Done with 8 KiB free (the write starts and fails part-way), with nothing
    free, and for the integrating stages with a checkpoint cadence (a checkpoint's write
    is the first to fail).
(b) Read-only folder: a folder bind-mounted read-only (`mount --bind SRC DST && mount -o
    remount,ro,bind DST`) as the output folder: exit 1, one error line, nothing written, and
    the refusal comes before any work: within a second although a long run is requested.

Needs root (mount); without it the script prints a skip line and exits 0. As root, a mount
that fails is a failure. Every mount is undone in a finally block.
Run: `PERCOLA_BIN_DIR=build/bin /usr/bin/python3 tests/scripts/test_disk.py` (as root).
"""

import errno
import os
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
TIMEOUT = 30  # s per run
FAST = 1.0  # s: a refusal before any work

TINY_BED = ["--lx", "3", "--lz", "3", "--height", "4", "--seed", "1"]
EQUILIBRATE = ["--gamma-dot", "5", "--spinup-strain", "0.2", "--window-strain", "0.1", "--verify-strain", "0.3",
               "--max-windows", "10"]
SHEAR = ["--R", "3", "--coupling", "tracer", "--passes", "3", "--max-time", "0.3", "--active-fines", "2"]
CHECKPOINTS = {"prepare": "0.1", "equilibrate": "0.04", "shear": "0.06"}  # s: ~5 checkpoints per run
LONG = {  # runs of minutes: a refusal after the work would take far longer than FAST
    "prepare": ["--lx", "12", "--lz", "12", "--height", "12", "--max-time", "1000", "--settle-ke", "1e-12"],
    "equilibrate": ["--max-windows", "100000", "--verify-strain", "1000"],
    "shear": ["--passes", "0", "--max-time", "1000"],
}


# ---- running stages ------------------------------------------------------------------------

def exe(stage):
    return os.path.join(BIN, "percola-" + stage)


_quiet_cache = {}


def takes_quiet(stage):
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
    def __init__(self, cmd, rc, stdout, stderr, elapsed):
        self.cmd, self.rc, self.stdout, self.stderr, self.elapsed = cmd, rc, stdout, stderr, elapsed

    def describe(self):
        tail = self.stderr.strip().splitlines()[-3:]
        return f"rc={self.rc} in {self.elapsed:.2f} s; cmd: {' '.join(self.cmd)}; stderr: {tail}"


def run(stage, args, timeout=TIMEOUT):
    env = dict(os.environ)
    env.pop("PERCOLA_FAULT", None)
    cmd = [exe(stage)] + list(args)
    t0 = time.monotonic()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, errors="replace", timeout=timeout, env=env)
        rc, out, err = p.returncode, p.stdout, p.stderr
    except subprocess.TimeoutExpired as e:
        rc, out, err = "timeout", str(e.stdout or ""), str(e.stderr or "")
    except OSError as e:
        rc, out, err = f"cannot run ({e})", "", ""
    return Result(cmd, rc, out, err, time.monotonic() - t0)


def error_problems(stage, r):
    problems = []
    if r.rc != 1:
        problems.append(f"exit status {r.rc}, expected exactly 1" + (" (a crash)" if r.rc in (139, -11, -6, 134) else ""))
    lines = r.stderr.splitlines()
    prefix = f"percola-{stage}: error: "
    errors = [l for l in lines if l.startswith(prefix)]
    if takes_quiet(stage):
        if len(lines) != 1 or not lines[0].startswith(prefix):
            problems.append(f"stderr has {len(lines)} line(s), expected exactly one starting {prefix!r}")
    elif len(errors) != 1 or not lines or lines[-1] != errors[0]:
        problems.append(f"expected one last stderr line starting {prefix!r}")
    if any(len(l) >= 400 for l in lines):
        problems.append("a stderr line of 400 characters or more")
    return problems


def leftovers(folder):
    return sorted(os.listdir(folder)) if os.path.isdir(folder) else ["(the folder itself is gone)"]


# ---- the test runner -----------------------------------------------------------------------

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


def mount(args):
    r = subprocess.run(["mount"] + args, capture_output=True, text=True)
    if r.returncode != 0:
        raise OSError(f"mount {' '.join(args)} failed: {r.stderr.strip()}")


def unmount(path):
    if subprocess.run(["umount", path], capture_output=True).returncode != 0:
        subprocess.run(["umount", "-l", path], capture_output=True)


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


def make_inputs(folder):
    """bed, eq, throats and fit inputs; returns (paths, problems)."""
    os.makedirs(folder)
    p = {k: os.path.join(folder, k + ".h5") for k in ("bed", "eq", "throats")}
    problems = []
    for stage, args in (("prepare", TINY_BED + ["--out", p["bed"]]),
                        ("equilibrate", ["--in", p["bed"], "--out", p["eq"]] + EQUILIBRATE),
                        ("throats", ["--in", p["bed"], "--out", p["throats"]])):
        r = run(stage, args + common(stage))
        if r.rc != 0:
            problems.append(f"making {args[args.index('--out') + 1]} failed: {r.describe()}")
    p["shear"] = []
    for i, gd in enumerate((0.01, 0.05, 0.14, 0.5, 1.5)):
        path = os.path.join(folder, f"shear_{i}.h5")
        write_synthetic_shear(path, 2.0, gd, 0.3 if gd < 0.4 else 0.05 / gd)
        p["shear"].append(path)
    return p, problems


def stage_args(stage, inputs, out, long=False, checkpoints=False):
    if stage == "prepare":
        a = TINY_BED + ["--out", out]
    elif stage == "equilibrate":
        a = ["--in", inputs["bed"], "--out", out] + EQUILIBRATE
    elif stage == "shear":
        a = ["--in", inputs["eq"], "--out", out] + SHEAR
    elif stage == "throats":
        a = ["--in", inputs["bed"], "--out", out]
    else:
        a = [x for f in inputs["shear"] + [inputs["throats"]] for x in ("--in", f)] + ["--out", out]
    a += common(stage)
    if long and stage in LONG:
        a += LONG[stage]
    if checkpoints:
        a += ["--checkpoint-every", CHECKPOINTS[stage]]
    return a


# ---- (a) full disk -------------------------------------------------------------------------

def fill(path, free):
    """Fills the file system of `path` with the file `path`, leaving `free` bytes."""
    block = b"\0" * 4096
    written = 0
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        while True:
            written += os.write(fd, block)
    except OSError as e:
        if e.errno != errno.ENOSPC:
            raise
    finally:
        os.close(fd)
    os.truncate(path, max(0, written - free))


def full_disk(tally, root, inputs):
    mnt = os.path.join(root, "tmpfs")
    os.makedirs(mnt)
    try:
        mount(["-t", "tmpfs", "-o", "size=64k", "tmpfs", mnt])
    except OSError as e:
        tally.record("full disk: mount a 64 KiB tmpfs", [str(e)])
        return
    try:
        out_dir = os.path.join(mnt, "out")
        os.makedirs(out_dir)
        filler = os.path.join(mnt, "filler")
        variants = [(free, stage, False) for free in (8192, 0) for stage in STAGES]
        variants += [(8192, stage, True) for stage in ("prepare", "equilibrate", "shear")]
        for free, stage, checkpoints in variants:
            name = (f"full disk ({free // 1024} KiB free): {stage}" + (" with checkpoints" if checkpoints else "")
                    + " fails with one error line and leaves the folder empty")
            fill(filler, free)
            r = run(stage, stage_args(stage, inputs, os.path.join(out_dir, "out.h5"), checkpoints=checkpoints))
            problems = error_problems(stage, r)
            left = leftovers(out_dir)
            if left:
                problems.append(f"left in the output folder: {left}")
            tally.record(name, problems, r.describe() if problems else "")
            for n in left:
                p = os.path.join(out_dir, n)
                shutil.rmtree(p) if os.path.isdir(p) else os.remove(p)
    finally:
        unmount(mnt)


# ---- (b) read-only folder ------------------------------------------------------------------

def read_only(tally, root, inputs):
    src, dst = os.path.join(root, "ro_src"), os.path.join(root, "ro_dst")
    os.makedirs(src)
    os.makedirs(dst)
    try:
        mount(["--bind", src, dst])
    except OSError as e:
        tally.record("read-only folder: bind mount", [str(e)])
        return
    try:
        try:
            mount(["-o", "remount,ro,bind", dst])
        except OSError as e:
            tally.record("read-only folder: remount read-only", [str(e)])
            return
        for stage in STAGES:
            name = f"read-only folder: {stage} refuses before any work, with one error line, writing nothing"
            r = run(stage, stage_args(stage, inputs, os.path.join(dst, "out.h5"), long=True), timeout=10)
            problems = error_problems(stage, r)
            if r.elapsed > FAST:
                problems.append(f"took {r.elapsed:.2f} s: the refusal must come before any work (< {FAST} s)")
            left = leftovers(src)
            if left:
                problems.append(f"left in the output folder: {left}")
            tally.record(name, problems, r.describe() if problems else "")
    finally:
        unmount(dst)


def main():
    if os.geteuid() != 0:
        print("skipped: test_disk.py mounts file systems and needs root")
        print("0 passed, 0 failed")
        sys.exit(0)
    t0 = time.monotonic()
    tally = Tally()
    missing = [s for s in STAGES if not os.access(exe(s), os.X_OK)]
    if missing:
        print(f"FAIL  stage executables missing in {BIN}: {missing} (build them, or set PERCOLA_BIN_DIR)")
        print("0 passed, 1 failed")
        sys.exit(1)
    root = tempfile.mkdtemp(prefix="percola_disk_")
    try:
        inputs, problems = make_inputs(os.path.join(root, "inputs"))
        tally.record("the inputs are made", problems)
        for section in (full_disk, read_only):
            try:
                section(tally, root, inputs)
            except Exception as e:  # noqa: BLE001 - reported; the mounts are undone by the sections
                tally.record(section.__name__, [f"{type(e).__name__}: {e}"])
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print(f"({time.monotonic() - t0:.1f} s)")
    print(f"{tally.passed} passed, {tally.failed} failed")
    sys.exit(1 if tally.failed else 0)


if __name__ == "__main__":
    main()
