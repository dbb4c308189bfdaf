"""Kill-and-resume integrity of prepare, equilibrate and shear, resume guards, config replay.

Fault points: with PERCOLA_FAULT=<point>:<n> a stage sends SIGKILL to itself at the n-th
passage (from 1) of the point: `step` (every integration step), `write` (inside every file
commit, after half of the file image is in the temporary file, before the rename),
`renamed` (just after a commit's rename into place: renamed:k is the k-th checkpoint, the
last one the final output). `--checkpoint-every T` writes OUT.ckpt.h5 every T simulated
seconds, `--resume` continues from it, and a finished run removes it.

1. Kill harness, per stage on a tiny bed with ~5 checkpoints per run: the uninterrupted run
   (with --resume, no checkpoint present) is the reference. Then for each kill point --
   step:1, step:<middle>, write:1, write:2, every renamed:k up to and including the final
   output's, and write:<last> (the final write), and sidecar_write:1 and sidecar_renamed:1
   (the first viewer sidecar, OUT.ckpt.xdmf), and for shear, which records a trajectory of the
   fines and the bed (--trajectory-every, an append-only store beside the checkpoint),
   trajectory_write:1 and :3 (half-way through an append to the store), and for shear with the
   sub-cycled coupling renamed:2 and a step in mid-run -- the stage is killed there (exit -9), rerun
   with the same command (it must exit 0), and its output must equal the reference: every
   dataset bit-identical (dtype, shape, bytes) and every attribute identical except
   wall_seconds, cpu_seconds, slurm_job_id, slurm_step_id and resumed on the root and /summary. No
   OUT.tmp.* and no OUT.ckpt.h5 (or its sidecar) may remain, and OUT.xdmf must exist. A kill point that is never reached (the run
   exits 0) is not counted; at least 30 must be exercised over the three stages.
2. Resume guards: after a kill at renamed:1, resuming with a changed physics option or a
   changed input is refused (exit 1, one error line naming the option, no output, the
   checkpoint kept as it was); a changed stopping option (shear --passes, --max-time) or an
   output-only option (--threads, --quiet) is accepted, the latter giving the same data.
3. Config replay: each output's root `config` attribute, written to a file and given with
   `--config FILE --out OTHER`, reproduces the output (its `out=` line apart, the only
   place where the file records its own name).
Run: `PERCOLA_BIN_DIR=build/bin /usr/bin/python3 tests/scripts/test_integrity.py`.
"""

import functools
import os
import shutil
import sys
import tempfile
import time

import h5py
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from stage_harness import (BED_SIZE, CHECKPOINTS, EQUILIBRATE, SHEAR, TINY_BED, Tally, error_problems,  # noqa: E402
                           require_executables, sha256)
import stage_harness  # noqa: E402

TIMEOUT = 60  # s per run
MIN_KILL_POINTS = 30
MAX_RENAMED = 16  # renamed:k is tried up to this k (the runs commit ~6 files)
SKIPPED_ATTRIBUTES = {"wall_seconds", "cpu_seconds", "slurm_job_id", "slurm_step_id", "resumed"}  # on / and /summary

COMMON = ["--quiet", "--threads", "1"]
# The shear runs record a trajectory (a frame every 0.01 s of the 0.3 s run, the bed's
# particles included), so that every kill point also checks its bit-for-bit resume.
TRAJECTORY = ["--trajectory-every", "0.01", "--trajectory-bed"]

run = functools.partial(stage_harness.run, timeout=TIMEOUT)


# ---- comparing outputs ---------------------------------------------------------------------

def same_value(a, b):
    if isinstance(a, (np.ndarray, np.generic)) or isinstance(b, (np.ndarray, np.generic)):
        a, b = np.asarray(a), np.asarray(b)
        if a.dtype != b.dtype or a.shape != b.shape:
            return False
        if a.dtype.kind == "O":
            return a.tolist() == b.tolist()
        return a.tobytes() == b.tobytes()
    return type(a) is type(b) and a == b


def first_difference(a, b):
    """The first differing line of two text values, or both values shortened."""
    if isinstance(a, bytes) and isinstance(b, bytes):
        a, b = a.decode(errors="replace"), b.decode(errors="replace")
    if isinstance(a, str) and isinstance(b, str):
        la, lb = a.split("\n"), b.split("\n")
        for x, y in zip(la, lb):
            if x != y:
                return f"line {x[:100]!r} against {y[:100]!r}"
        return f"{len(la)} lines against {len(lb)}"
    return f"{str(a)[:100]!r} against {str(b)[:100]!r}"


def drop_out_line(text):
    if isinstance(text, bytes):
        return b"\n".join(l for l in text.split(b"\n") if not l.startswith(b"out="))
    return "\n".join(l for l in text.split("\n") if not l.startswith("out="))


def h5_differences(path_a, path_b, ignore_out_in_config=False, attributes=True, limit=6):
    """How the two files differ (at most `limit` items); [] when identical under the contract's comparison."""
    diffs = []
    try:
        with h5py.File(path_a, "r") as fa, h5py.File(path_b, "r") as fb:
            objects_a, objects_b = {"/": fa}, {"/": fb}
            fa.visititems(lambda n, o: objects_a.__setitem__("/" + n, o))
            fb.visititems(lambda n, o: objects_b.__setitem__("/" + n, o))
            for name in sorted(set(objects_a) ^ set(objects_b)):
                diffs.append(f"{name} only in {'the first' if name in objects_a else 'the second'} file")
            for name in sorted(set(objects_a) & set(objects_b)):
                oa, ob = objects_a[name], objects_b[name]
                if isinstance(oa, h5py.Dataset) != isinstance(ob, h5py.Dataset):
                    diffs.append(f"{name}: a dataset in one file, a group in the other")
                    continue
                if isinstance(oa, h5py.Dataset):
                    if oa.dtype != ob.dtype or oa.shape != ob.shape:
                        diffs.append(f"{name}: {oa.dtype}{oa.shape} against {ob.dtype}{ob.shape}")
                    elif not same_value(oa[()], ob[()]):
                        diffs.append(f"dataset {name} differs")
                if not attributes:
                    continue
                skip = SKIPPED_ATTRIBUTES if name in ("/", "/summary") else set()
                keys_a, keys_b = set(oa.attrs) - skip, set(ob.attrs) - skip
                for k in sorted(keys_a ^ keys_b):
                    diffs.append(f"attribute {name}@{k} only in {'the first' if k in keys_a else 'the second'} file")
                for k in sorted(keys_a & keys_b):
                    va, vb = oa.attrs[k], ob.attrs[k]
                    if ignore_out_in_config and name == "/" and k == "config":
                        va, vb = drop_out_line(va), drop_out_line(vb)
                    if not same_value(va, vb):
                        diffs.append(f"attribute {name}@{k} differs: {first_difference(va, vb)}")
    except OSError as e:
        diffs.append(f"cannot compare {path_a} with {path_b}: {e}")
    return diffs[:limit] + ([f"... and {len(diffs) - limit} more"] if len(diffs) > limit else [])


# ---- the stages under test -----------------------------------------------------------------

def clock_step(path):
    try:
        with h5py.File(path, "r") as f:
            return int(f["clock"].attrs["step"])
    except (OSError, KeyError):
        return 0


class Stage:
    def __init__(self, name, folder, args, input_path=None):
        self.name, self.dir = name, folder
        self.out = os.path.join(folder, "out.h5")
        self.ckpt = self.out + ".ckpt.h5"
        self.physics_args = args
        self.input_path = input_path
        os.makedirs(folder, exist_ok=True)

    def args(self, extra=(), quiet=True, replace=()):
        """The command; `replace`: (option, new value) pairs changing the physics arguments' values."""
        physics = list(self.physics_args)
        for old, new in replace:
            physics[physics.index(old) + 1] = new
        a = physics + ["--out", self.out, "--resume", "--threads", "1"] + (["--quiet"] if quiet else [])
        return a + list(extra)

    def run(self, extra=(), fault=None, quiet=True, replace=()):
        return run(self.name, self.args(extra, quiet, replace), fault=fault)

    def clean(self):
        for n in os.listdir(self.dir):
            p = os.path.join(self.dir, n)
            shutil.rmtree(p) if os.path.isdir(p) and not os.path.islink(p) else os.remove(p)

    def temporaries(self):
        return sorted(n for n in os.listdir(self.dir) if ".tmp." in n)


def make_stages(root):
    """The input beds and the three stages' commands; returns (stages, problems)."""
    inputs = os.path.join(root, "inputs")
    os.makedirs(inputs)
    bed, bed2, eq = (os.path.join(inputs, n) for n in ("bed.h5", "bed_seed2.h5", "eq.h5"))
    problems = []
    for stage, args in (("prepare", TINY_BED + ["--out", bed]),
                        ("prepare", BED_SIZE + ["--seed", "2", "--out", bed2]),
                        ("equilibrate", ["--in", bed, "--out", eq] + EQUILIBRATE)):
        r = run(stage, args + COMMON)
        if r.rc != 0:
            problems.append(f"making the input {args[args.index('--out') + 1]} failed: {r.describe()}")
    stages = [
        Stage("prepare", os.path.join(root, "prepare"), TINY_BED + ["--checkpoint-every", CHECKPOINTS["prepare"]]),
        Stage("equilibrate", os.path.join(root, "equilibrate"),
              ["--in", bed] + EQUILIBRATE + ["--checkpoint-every", CHECKPOINTS["equilibrate"]], bed),
        Stage("shear", os.path.join(root, "shear"),
              ["--in", eq] + SHEAR + TRAJECTORY + ["--checkpoint-every", CHECKPOINTS["shear"]], eq),
    ]
    return stages, problems, dict(bed=bed, bed2=bed2, eq=eq)


def make_reference(tally, stage, ref_dir):
    """Runs the stage uninterrupted; returns the reference file's path, or None."""
    stage.clean()
    r = stage.run()
    problems = [] if r.rc == 0 else [f"exit status {r.rc}, expected 0"]
    if not os.path.isfile(stage.out):
        problems.append("no output")
    if os.path.exists(stage.ckpt):
        problems.append("the checkpoint remains after the finished run")
    if stage.temporaries():
        problems.append(f"temporary files remain: {stage.temporaries()}")
    tally.record(f"{stage.name}: uninterrupted reference run", problems, r.describe() if problems else "")
    if problems:
        return None
    ref = os.path.join(ref_dir, stage.name + ".h5")
    shutil.move(stage.out, ref)
    return ref


def kill_point(tally, stage, ref, fault, counts, required=False, expect_after_kill=None):
    """Kills the stage at `fault`, resumes, compares with `ref`. Returns False when the point was not reached."""
    stage.clean()
    killed = stage.run(fault=fault)
    name = f"{stage.name}: kill at {fault}, resume"
    if killed.rc == 0:
        if required:
            tally.record(name, [f"the run finished without reaching {fault} (PERCOLA_FAULT not honoured?)"],
                         killed.describe())
        return False
    if killed.rc != -9:
        tally.record(name, [f"the faulted run gave exit status {killed.rc}, expected -9 (SIGKILL)"], killed.describe())
        return True
    problems = list(expect_after_kill(stage)) if expect_after_kill else []
    resumed = stage.run()
    counts["kill points"] += 1
    if resumed.rc != 0:
        problems.append(f"the resumed run gave exit status {resumed.rc}, expected 0")
    if not os.path.isfile(stage.out):
        problems.append("no output after the resumed run")
    else:
        diffs = h5_differences(ref, stage.out)
        problems += diffs
        if not diffs:
            counts["identical"] += 1
    if stage.temporaries():
        problems.append(f"temporary files remain after the resumed run: {stage.temporaries()}")
    if os.path.exists(stage.ckpt):
        problems.append("the checkpoint remains after the resumed run")
    if os.path.isfile(stage.out) and not os.path.isfile(stage.out[:-3] + ".xdmf"):
        problems.append("no XDMF sidecar beside the output after the resumed run")
    left = [n for n in os.listdir(stage.dir) if ".ckpt." in n and ".tmp." not in n]
    if left:
        problems.append(f"checkpoint files remain after the resumed run: {left}")
    tally.record(name, problems, resumed.describe() if problems else "")
    return True


def after_write_kill(final):
    def check(stage):
        if not stage.temporaries():
            yield "no temporary file after a kill inside a write"
        if final and os.path.exists(stage.out):
            yield "the output exists after a kill inside its write (before its rename)"
    return check


def after_renamed_kill(stage):
    if not os.path.exists(stage.ckpt) and not os.path.exists(stage.out):
        yield "neither the checkpoint nor the output exists after a kill just after a rename"


def kill_harness(tally, stage, ref):
    counts = {"kill points": 0, "identical": 0}
    kill_point(tally, stage, ref, "step:1", counts, required=True)
    commits = 0
    for k in range(1, MAX_RENAMED + 1):
        if not kill_point(tally, stage, ref, f"renamed:{k}", counts, required=(k == 1),
                          expect_after_kill=after_renamed_kill):
            break
        commits = k
    if commits == MAX_RENAMED:
        tally.record(f"{stage.name}: number of commits", [f"renamed:{MAX_RENAMED} still reached: too many checkpoints"])
    tally.record(f"{stage.name}: at least one checkpoint and the output are committed",
                 [] if commits >= 2 else [f"{commits} rename(s) reached, expected at least 2"])
    writes = [1, 2, commits] if commits >= 2 else [1]
    for n in sorted(set(writes)):
        kill_point(tally, stage, ref, f"write:{n}", counts, required=True,
                   expect_after_kill=after_write_kill(final=(n == commits and commits >= 2)))
    # The viewer sidecars (their own fault points, so that write:k counts the HDF5 files):
    # killed inside the first sidecar's write and just after its rename, then resumed.
    kill_point(tally, stage, ref, "sidecar_write:1", counts, required=True,
               expect_after_kill=after_write_kill(final=False))
    kill_point(tally, stage, ref, "sidecar_renamed:1", counts, required=True)
    if "--trajectory-every" in stage.physics_args:
        # Half-way through an append to the trajectory's store: the resumed run cuts the
        # store back to its checkpoint's frames.
        for n in (1, 3):
            kill_point(tally, stage, ref, f"trajectory_write:{n}", counts, required=True)
    steps = clock_step(ref) - (clock_step(stage.input_path) if stage.input_path else 0)
    if steps > 2:
        kill_point(tally, stage, ref, f"step:{steps // 2}", counts, required=True)
    print(f"{stage.name}: kill points: {counts['kill points']}, identical: {counts['identical']}", flush=True)
    return counts


# ---- resume guards -------------------------------------------------------------------------

def killed_after_first_checkpoint(stage):
    """Problems ([] on success) of leaving the stage killed just after its first checkpoint."""
    stage.clean()
    r = stage.run(fault="renamed:1")
    if r.rc != -9:
        return [f"the run with PERCOLA_FAULT=renamed:1 gave exit status {r.rc}, expected -9"], r
    if not os.path.isfile(stage.ckpt):
        return ["no checkpoint after the kill at renamed:1"], r
    return [], r


def refused_resume(tally, stage, name, replace, names=()):
    """Resuming with the arguments changed by `replace` (old -> new pairs of the base arguments) is refused."""
    def test():
        problems, r = killed_after_first_checkpoint(stage)
        if problems:
            tally.record(name, problems, r.describe())
            return
        digest = sha256(stage.ckpt)
        r = stage.run(replace=replace)
        problems = error_problems(stage.name, r, names, quiet=True)
        if os.path.exists(stage.out):
            problems.append("an output was written")
        if not os.path.isfile(stage.ckpt):
            problems.append("the checkpoint was removed")
        elif sha256(stage.ckpt) != digest:
            problems.append("the checkpoint was changed")
        if stage.temporaries():
            problems.append(f"temporary files remain: {stage.temporaries()}")
        tally.record(name, problems, r.describe() if problems else "")
    tally.guard(name, test)


def accepted_resume(tally, stage, name, replace=(), extra=(), quiet=True, ref=None):
    """Resuming with a changed stopping or output-only option works; with ref, the data equal ref's."""
    def test():
        problems, r = killed_after_first_checkpoint(stage)
        if problems:
            tally.record(name, problems, r.describe())
            return
        r = stage.run(extra=extra, quiet=quiet, replace=replace)
        problems = [] if r.rc == 0 else [f"exit status {r.rc}, expected 0"]
        if not os.path.isfile(stage.out):
            problems.append("no output")
        elif ref:
            # The config attribute records the changed option: compare the data only.
            problems += h5_differences(ref, stage.out, attributes=False)
        if os.path.exists(stage.ckpt):
            problems.append("the checkpoint remains after the finished run")
        if stage.temporaries():
            problems.append(f"temporary files remain: {stage.temporaries()}")
        tally.record(name, problems, r.describe() if problems else "")
    tally.guard(name, test)


def as_older_checkpoint(path, option, attribute):
    """Makes the checkpoint look written by a percola from before `option`: its line goes from
    the record of the physics options and `attribute` from /shear_state."""
    with h5py.File(path, "r+") as f:
        text = f.attrs["physics_options"]
        text = text.decode() if isinstance(text, bytes) else str(text)
        lines = text.splitlines(keepends=True)
        kept = [l for l in lines if not l.startswith(option + "=")]
        if len(kept) != len(lines) - 1:
            return [f"the checkpoint's physics_options has no single {option}= line"]
        f.attrs["physics_options"] = "".join(kept).encode()
        if attribute in f["shear_state"].attrs:
            del f["shear_state"].attrs[attribute]
    return []


def older_checkpoint_resume(tally, stage, ref):
    """A checkpoint from before an option existed resumes at the option's default (what the
    older run did), to the same data, and is refused with the option set otherwise."""
    for extra, accepted in (([], True), (["--hold-after", "2"], False)):
        name = ("shear: a checkpoint from before --hold-after resumes at its default, same data" if accepted
                else "shear: a checkpoint from before --hold-after is refused with --hold-after 2")

        def test(extra=extra, accepted=accepted, name=name):
            problems, r = killed_after_first_checkpoint(stage)
            if not problems:
                problems = as_older_checkpoint(stage.ckpt, "hold-after", "hold_after")
            if problems:
                tally.record(name, problems, r.describe())
                return
            r = stage.run(extra=extra)
            if accepted:
                problems = [] if r.rc == 0 else [f"exit status {r.rc}, expected 0"]
                problems += h5_differences(ref, stage.out, attributes=False) if os.path.isfile(stage.out) else ["no output"]
            else:
                problems = error_problems(stage.name, r, ["hold-after"], quiet=True)
                if os.path.exists(stage.out):
                    problems.append("an output was written")
            tally.record(name, problems, r.describe() if problems else "")
        tally.guard(name, test)


# ---- config replay -------------------------------------------------------------------------

def config_replay(tally, stage, ref, folder):
    name = f"{stage.name}: the output's config attribute replays through --config to the same output"

    def test():
        with h5py.File(ref, "r") as f:
            config = f.attrs["config"]
        if isinstance(config, bytes):
            config = config.decode()
        cfg = os.path.join(folder, stage.name + ".ini")
        with open(cfg, "w") as f:
            f.write(config)
        other = os.path.join(folder, stage.name + "_replayed.h5")
        r = run(stage.name, ["--config", cfg, "--out", other])
        problems = [] if r.rc == 0 else [f"exit status {r.rc}, expected 0"]
        if os.path.isfile(other):
            problems += h5_differences(ref, other, ignore_out_in_config=True)
        else:
            problems.append(f"no output {other}")
        if os.path.exists(stage.out):
            problems.append("the config's own out= was written, not the command line's --out")
        tally.record(name, problems, r.describe() if problems else "")
    tally.guard(name, test)


def main():
    t0 = time.monotonic()
    tally = Tally()
    require_executables(("prepare", "equilibrate", "shear"))
    root = tempfile.mkdtemp(prefix="percola_integrity_")
    try:
        stages, problems, beds = make_stages(root)
        tally.record("the input beds are made", problems)
        ref_dir = os.path.join(root, "reference")
        replay_dir = os.path.join(root, "replay")
        os.makedirs(ref_dir)
        os.makedirs(replay_dir)
        refs = {s.name: make_reference(tally, s, ref_dir) for s in stages}

        total = {"kill points": 0, "identical": 0}
        for s in stages:
            if refs[s.name]:
                def harness(s=s):
                    c = kill_harness(tally, s, refs[s.name])
                    for k in total:
                        total[k] += c[k]
                tally.guard(f"{s.name}: kill harness", harness)
        print(f"all stages: kill points: {total['kill points']}, identical: {total['identical']}")
        tally.record(f"at least {MIN_KILL_POINTS} kill points exercised over the three stages, all identical",
                     [] if total["kill points"] >= MIN_KILL_POINTS and total["identical"] == total["kill points"]
                     else [f"{total['kill points']} exercised, {total['identical']} identical"])

        # The sub-cycled coupling (its fines' reactions travel in the checkpoint): killed after
        # its second checkpoint and in mid-run, resumed, equal to its uninterrupted run.
        sub = Stage("shear", os.path.join(root, "shear_subcycled"),
                    [a if a != "tracer" else "subcycled" for a in stages[2].physics_args], beds["eq"])
        os.makedirs(ref_dir + "_subcycled")
        sub_ref = make_reference(tally, sub, ref_dir + "_subcycled")
        if sub_ref:
            counts = {"kill points": 0, "identical": 0}
            for fault in ("renamed:2", f"step:{max(2, (clock_step(sub_ref) - clock_step(beds['eq'])) // 2)}"):
                kill_point(tally, sub, sub_ref, fault, counts, required=True)
            print(f"shear (subcycled): kill points: {counts['kill points']}, identical: {counts['identical']}", flush=True)

        # The precision stop (the pass count it commits to travels in the checkpoint): a run
        # that stops by --target-stderr, killed at 90 % of its steps (after it committed, at
        # 100 of its 125 passes) and resumed, equal to its uninterrupted run.
        prec = Stage("shear", os.path.join(root, "shear_precision"),
                     ["--in", beds["eq"], "--R", "3", "--coupling", "tracer", "--passes", "0", "--max-time", "5",
                      "--active-fines", "64", "--target-stderr", "0.3", "--sample-interval", "0.0005",
                      "--seed", "2", "--checkpoint-every", "0.5"], beds["eq"])
        os.makedirs(ref_dir + "_precision")
        prec_ref = make_reference(tally, prec, ref_dir + "_precision")
        if prec_ref:
            with h5py.File(prec_ref, "r") as f:
                stopped = f["summary"].attrs["stopped_by"]
            stopped = stopped.decode() if isinstance(stopped, bytes) else str(stopped)
            tally.record("shear: the precision run stops by --target-stderr",
                         [] if stopped == "target-stderr" else [f"it stopped by {stopped}"])
            counts = {"kill points": 0, "identical": 0}
            steps = clock_step(prec_ref) - clock_step(beds["eq"])
            kill_point(tally, prec, prec_ref, f"step:{9 * steps // 10}", counts, required=True)
            print(f"shear (precision stop): kill points: {counts['kill points']}, identical: {counts['identical']}",
                  flush=True)

        prepare, equilibrate, shear = stages
        # (a) a changed physics option
        refused_resume(tally, prepare, "prepare: resume with a changed --seed is refused", [("--seed", "2")], ["seed"])
        refused_resume(tally, prepare, "prepare: resume with a changed --lx is refused", [("--lx", "4")], ["lx"])
        refused_resume(tally, equilibrate, "equilibrate: resume with a changed --gamma-dot is refused",
                       [("--gamma-dot", "6")], ["gamma-dot"])
        refused_resume(tally, shear, "shear: resume with a changed --R is refused", [("--R", "4")], ["R"])
        refused_resume(tally, shear, "shear: resume with a changed --coupling is refused",
                       [("--coupling", "two-way")], ["coupling"])
        # (b) a changed input
        refused_resume(tally, equilibrate, "equilibrate: resume with a different --in bed is refused",
                       [("--in", beds["bed2"])])
        refused_resume(tally, shear, "shear: resume with a different --in bed is refused", [("--in", beds["bed"])])
        # (c) a changed stopping option
        accepted_resume(tally, shear, "shear: resume with a larger --passes is accepted", [("--passes", "5")])
        accepted_resume(tally, shear, "shear: resume with a larger --max-time is accepted", [("--max-time", "0.4")])
        # (d) output-only options: accepted, and the data do not change
        accepted_resume(tally, prepare, "prepare: resume with --threads 2 is accepted, same data",
                        extra=["--threads", "2"], ref=refs["prepare"])
        accepted_resume(tally, equilibrate, "equilibrate: resume without --quiet is accepted, same data",
                        quiet=False, ref=refs["equilibrate"])
        accepted_resume(tally, shear, "shear: resume with --threads 2 and without --quiet is accepted, same data",
                        extra=["--threads", "2"], quiet=False, ref=refs["shear"])

        if refs["shear"]:
            older_checkpoint_resume(tally, shear, refs["shear"])

        for s in stages:
            if refs[s.name]:
                s.clean()
                config_replay(tally, s, refs[s.name], replay_dir)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    tally.finish(t0)


if __name__ == "__main__":
    main()
