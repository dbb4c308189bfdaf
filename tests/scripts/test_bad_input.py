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

import os
import shutil
import sys
import tempfile
import time

import h5py
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from stage_harness import (LONG, STAGES, TIMEOUT, Failure, Tally, common, error_problems, make_inputs,  # noqa: E402
                           require_executables, sha256, stage_args)
import stage_harness  # noqa: E402

CASE_TIMEOUT = 10  # s, per run that must be refused: a hang is a failure, not a stuck suite
MEMORY_LIMIT = 4 << 30  # bytes of address space: a run that tries to exhaust memory fails instead


def run(stage, args, timeout=TIMEOUT):
    return stage_harness.run(stage, args, timeout=timeout, env_extra={"OMP_NUM_THREADS": "1"},
                             memory_limit=MEMORY_LIMIT)


# ---- file snapshots ------------------------------------------------------------------------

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


# ---- inputs --------------------------------------------------------------------------------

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
        p, self.setup_problems = make_inputs(self.dir, runner=run)
        p.update({k: os.path.join(self.dir, v) for k, v in dict(
            garbage="garbage.h5", negrad="negative_radius.h5", nanpos="nan_position.h5",
            missing="no_such_file.h5").items()})
        self.paths = p
        p["sh0"] = p["shear"][0]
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


# ---- the cases -----------------------------------------------------------------------------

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
    ("shear", "--trap-frame bogus", ["--trap-frame", "bogus"], {}),
    ("shear", "--trap-exit below --trap-fraction", ["--trap-exit", "0.05"], {}),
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
    ("fit", "--out equal to an --in", ["--out", "{throats}"], {}),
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
        args = stage_args(stage, inputs.paths, os.path.join(case_dir, "out.h5")) + common(stage)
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
        r = run(stage, stage_args(stage, inputs.paths, out) + fill(list(extra), inputs, case_dir) + common(stage))
        problems = [] if r.rc == 0 else [f"exit status {r.rc}, expected 0"]
        if not os.path.isfile(out):
            problems.append("no output file")
        left = [n for n in os.listdir(case_dir) if n not in ("out.h5", "out.md", "out.xdmf", "out.fines.xdmf")]
        if left:
            problems.append(f"left behind: {left}")
        problems += snapshot_changes(before, snapshot(inputs.dir))
        if problems:
            raise Failure("; ".join(problems) + "\n      " + r.describe())
    return test


def main():
    require_executables()
    root = tempfile.mkdtemp(prefix="percola_bad_input_")
    try:
        inputs = Inputs(root)
        tests = [(f"control: {stage} base command succeeds", make_control_case(root, inputs, stage))
                 for stage in STAGES]
        tests.append(("control: prepare --config with known keys succeeds",
                      make_control_case(root, inputs, "prepare", ["--config", "{cfg_ok}"])))
        for i, (stage, what, extra, opts) in enumerate(BAD):
            tests.append((f"{stage}: {what}", make_bad_case(root, inputs, i, stage, extra, opts)))
        n_bad = len(BAD)
        assert n_bad >= 40, n_bad
        t_start = time.monotonic()
        tally = Tally()
        for name, fn in tests:
            tally.check(name, fn)
        tally.finish(t_start)
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
