"""Two threads on a busy machine: a shear run asked for --threads 2 while a busy loop holds
one core finishes within its time cap and is bit-identical to the 1-thread run (every
dataset, and every summary value but the wall and CPU times). The stage's thread governor
(lib/stage/thread_governor.hpp) may drop to one thread meanwhile; whether it did is printed,
not judged (the speed belongs to the benchmark)."""

import multiprocessing
import os
import sys
import tempfile

import h5py

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import stage_harness  # noqa: E402
from stage_harness import require_executables, run  # noqa: E402
from test_integrity import h5_differences  # noqa: E402

CAP = 240  # s for the loaded run


def busy():
    while True:
        pass


def main():
    require_executables(("prepare", "equilibrate", "shear"))
    with tempfile.TemporaryDirectory(prefix="percola_threads_") as root:
        bed, eq = os.path.join(root, "bed.h5"), os.path.join(root, "eq.h5")
        for stage, args in (("prepare", ["--lx", "6", "--lz", "5", "--height", "8", "--seed", "1", "--out", bed]),
                            ("equilibrate", ["--in", bed, "--out", eq] + stage_harness.EQUILIBRATE)):
            r = run(stage, args + ["--quiet"], timeout=120)
            if r.rc != 0:
                print(f"FAIL making {args[-1]}: {r.describe()}")
                return 1
        shear = ["--in", eq, "--R", "3", "--coupling", "tracer", "--passes", "0", "--max-time", "1.5",
                 "--active-fines", "8", "--seed", "4", "--quiet"]
        one = run("shear", shear + ["--out", os.path.join(root, "one.h5"), "--threads", "1"], timeout=CAP)
        loop = multiprocessing.Process(target=busy, daemon=True)
        loop.start()
        try:
            two = run("shear", shear + ["--out", os.path.join(root, "two.h5"), "--threads", "2"], timeout=CAP)
        finally:
            loop.terminate()
            loop.join()
        problems = []
        for name, r in (("--threads 1", one), ("--threads 2 with a busy core", two)):
            if r.rc != 0:
                problems.append(f"{name}: {r.describe()}")
        if not problems:
            problems += h5_differences(os.path.join(root, "one.h5"), os.path.join(root, "two.h5"), attributes=False)
            with h5py.File(os.path.join(root, "one.h5")) as a, h5py.File(os.path.join(root, "two.h5")) as b:
                for k, v in a["summary"].attrs.items():
                    if k in ("wall_seconds", "cpu_seconds"):
                        continue
                    w = b["summary"].attrs[k]
                    if not (v == w or (v != v and w != w)):
                        problems.append(f"summary {k}: {v!r} against {w!r}")
        dropped = "going on with 1 thread" in (two.stderr or "")
        print(f"--threads 1: {one.elapsed:.1f} s; --threads 2 with one core busy: {two.elapsed:.1f} s "
              f"(cap {CAP} s); the governor {'dropped to 1 thread' if dropped else 'kept 2 threads'}")
        for p in problems:
            print("FAIL " + p)
        print("ok    the 2-thread run under load is bit-identical to the 1-thread run" if not problems else
              f"{len(problems)} problem(s)")
        return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
