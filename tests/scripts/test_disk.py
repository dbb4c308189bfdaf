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
import functools
import os
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from stage_harness import (CHECKPOINTS, LONG, STAGES, Tally, common, error_problems, make_inputs,  # noqa: E402
                           require_executables, run)
import stage_harness  # noqa: E402

FAST = 1.0  # s: a refusal before any work


# ---- helpers -------------------------------------------------------------------------------

def leftovers(folder):
    return sorted(os.listdir(folder)) if os.path.isdir(folder) else ["(the folder itself is gone)"]


def mount(args):
    r = subprocess.run(["mount"] + args, capture_output=True, text=True)
    if r.returncode != 0:
        raise OSError(f"mount {' '.join(args)} failed: {r.stderr.strip()}")


def unmount(path):
    if subprocess.run(["umount", path], capture_output=True).returncode != 0:
        subprocess.run(["umount", "-l", path], capture_output=True)


def stage_args(stage, inputs, out, long=False, checkpoints=False):
    a = stage_harness.stage_args(stage, inputs, out) + common(stage)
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
    require_executables()
    root = tempfile.mkdtemp(prefix="percola_disk_")
    try:
        inputs, problems = make_inputs(os.path.join(root, "inputs"))
        tally.record("the inputs are made", problems)
        for section in (full_disk, read_only):
            # An exception is reported; the mounts are undone by the sections.
            tally.guard(section.__name__, functools.partial(section, tally, root, inputs))
    finally:
        shutil.rmtree(root, ignore_errors=True)
    tally.finish(t0)


if __name__ == "__main__":
    main()
