"""One thread against two in three machine states, side by side (alternating runs, medians):
quiet; one core busy with a busy loop; one core busy and GOMP_SPINCOUNT=1000 (the bench's old
setting). Two measures:
- bed stepping: percola-bench (no governor) on an equilibrated bed, particle-steps per second;
- a stage: percola-shear (with its thread governor, docs/model.md "Threads"), simulated
  seconds per wall second of a tracer run.

    bench/threads.py --bed EQ.h5 --shear-in EQ.h5 [--reps 3] [--out results/bench/threads.md]
"""

import argparse
import json
import multiprocessing
import os
import statistics
import subprocess
import sys
import tempfile
import time

BIN = os.environ.get("PERCOLA_BIN_DIR", os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "build", "bin"))


def busy():
    while True:
        pass


def bench_rate(bed, threads, env, steps):
    out = subprocess.run([os.path.join(BIN, "percola-bench"), "--in", bed, "--steps", str(steps), "--threads", str(threads),
                          "--gamma-dot", "44.287"], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True).stdout
    for line in out.splitlines():
        if '"particle_steps_per_second"' in line:
            return json.loads(line)["particle_steps_per_second"]
    raise RuntimeError(out[-500:])


def shear_rate(eq, threads, env, t, tmp):
    out = os.path.join(tmp, f"s{threads}.h5")
    t0 = time.monotonic()
    p = subprocess.run([os.path.join(BIN, "percola-shear"), "--in", eq, "--out", out, "--R", "8", "--coupling", "tracer",
                        "--active-fines", "16", "--passes", "0", "--max-time", str(t), "--seed", "1", "--quiet",
                        "--threads", str(threads)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wall = time.monotonic() - t0
    os.remove(out)
    return t / wall, "going on with 1 thread" in p.stderr


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bed", required=True)
    ap.add_argument("--shear-in", required=True)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--shear-time", type=float, default=0.3)
    ap.add_argument("--out")
    a = ap.parse_args()
    base = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
    states = [("quiet", False, {}), ("one core busy", True, {}), ("one core busy, GOMP_SPINCOUNT=1000", True,
                                                                   {"GOMP_SPINCOUNT": "1000"})]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, loaded, extra in states:
            env = dict(base, **extra)
            loop = None
            if loaded:
                loop = multiprocessing.Process(target=busy, daemon=True)
                loop.start()
            try:
                b = {1: [], 2: []}
                s = {1: [], 2: []}
                dropped = 0
                for _ in range(a.reps):
                    for th in (1, 2):
                        b[th].append(bench_rate(a.bed, th, env, a.steps))
                        r, d = shear_rate(a.shear_in, th, env, a.shear_time, tmp)
                        s[th].append(r)
                        dropped += d and th == 2
            finally:
                if loop:
                    loop.terminate()
                    loop.join()
            med = lambda v: statistics.median(v)
            rows.append((name, med(b[1]) / 1e6, med(b[2]) / 1e6, med(b[2]) / med(b[1]), med(s[1]), med(s[2]),
                         med(s[2]) / med(s[1]), dropped, a.reps))
            print(rows[-1], file=sys.stderr, flush=True)
    lines = ["| machine state | bed stepping, 1 thread (M particle-steps/s) | 2 threads | 2 / 1 | shear stage, 1 thread "
             "(simulated s per wall s) | 2 threads | 2 / 1 | 2-thread runs the governor dropped to 1 |",
             "|---|---|---|---|---|---|---|---|"]
    for n, b1, b2, br, s1, s2, sr, d, reps in rows:
        lines.append(f"| {n} | {b1:.2f} | {b2:.2f} | {br:.2f} | {s1:.4f} | {s2:.4f} | {sr:.2f} | {d} of {reps} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text)


if __name__ == "__main__":
    main()
