#!/usr/bin/env python3
"""The trapping time against the detector's window and cutoff (docs/model.md,
"Measurements"): one shear run per (window W, cutoff c) on each equilibrated bed, the same
seed throughout (the detector does not change the motion), and a table of the detector's
mean beside the survival tail time, with each tail time's distance from their mean in
combined standard errors.

    bench/trapping_windows.py --bin build/bin --eq eq-gd0.03.h5 --eq eq-gd0.1.h5 --out DIR
        [--R 3] [--windows 2.5,5,10] [--cutoffs 2,4] [--max-time 8] [--fines 48] [--reuse]

The stage raises each cutoff to the tail time itself where that is longer; the table gives
the cutoff used.
"""
import argparse
import json
import math
import os
import subprocess
import sys


def run(args, eq, w, c):
    name = f"tw-{os.path.splitext(os.path.basename(eq))[0]}-W{w}-c{c}"
    out = os.path.join(args.out, name + ".h5")
    js = os.path.join(args.out, name + ".json")
    if not (args.reuse and os.path.exists(js)):
        cmd = [os.path.join(args.bin, "percola-shear"), "--in", eq, "--out", out, "--R", str(args.R), "--coupling",
               "two-way", "--passes", "0", "--max-time", str(args.max_time), "--active-fines", str(args.fines),
               "--seed", "3", "--trap-window", str(w), "--trap-cutoff", str(c), "--quiet"]
        with open(js, "w") as fh:
            subprocess.run(cmd, stdout=fh, check=True)
    with open(js) as fh:
        return json.loads(fh.read().strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", required=True)
    ap.add_argument("--eq", action="append", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--R", type=float, default=3)
    ap.add_argument("--windows", default="2.5,5,10")
    ap.add_argument("--cutoffs", default="2,4")
    ap.add_argument("--max-time", type=float, default=8)
    ap.add_argument("--fines", type=int, default=48)
    ap.add_argument("--reuse", action="store_true", help="read the JSON lines of earlier runs in --out")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    print("Times in fine collision times t_c = sqrt(d_f/g).\n")
    print("| gd* | W (t_c) | cutoff asked (W) | cutoff used (t_c) | detector mean | tail time | SE | tail events "
          "| from the others' mean (comb. SE) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for eq in args.eq:
        rows = []
        for w in args.windows.split(","):
            for c in args.cutoffs.split(","):
                rows.append((w, c, run(args, eq, w, c)))
        unit = math.sqrt(rows[0][2]["d"] / rows[0][2]["R"] / rows[0][2]["g"])
        tails = [(r["trap_time"], r["trap_time_stderr"]) for _, _, r in rows if r["trap_time"] is not None]

        def from_others(t, se):
            """Distance from the inverse-variance mean of the other tail times, in combined SE."""
            others = [(u, e) for u, e in tails if (u, e) != (t, se)]
            if not others:
                return math.nan
            w = [1 / e ** 2 for _, e in others]
            mean = sum(wi * u for wi, (u, _) in zip(w, others)) / sum(w)
            return (t - mean) / math.hypot(se, 1 / math.sqrt(sum(w)))
        for w, c, r in rows:
            t, se = r["trap_time"], r["trap_time_stderr"]
            z = "n/a" if t is None else f"{from_others(t, se):+.2f}"
            tail = r["trapping"] if t is None else f"{t / unit:.2f}"
            print(f"| {r['gamma_dot_star']:.3g} | {w} | {c} | {r['trap_cutoff'] / unit:.2f} | "
                  f"{r['mean_trap_time'] / unit:.2f} | {tail} | {'' if se is None else f'{se / unit:.2f}'} | "
                  f"{r['n_trap_tail']} | {z} |")
        pairs = [(abs(a[0] - b[0]) / math.hypot(a[1], b[1]), i, j) for i, a in enumerate(tails)
                 for j, b in enumerate(tails) if i < j]
        if pairs:
            z, i, j = max(pairs)
            print(f"\nLargest pairwise difference: {z:.2f} combined SE (tail times {tails[i][0] / unit:.2f} and "
                  f"{tails[j][0] / unit:.2f}), over {len(tails)} tail times.\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
