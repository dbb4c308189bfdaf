#!/usr/bin/python3
"""The sub-cycled coupling against two-way and the tracer (docs/model.md, "Fines"), three tables
for results/bench/subcycled.md:

  cost       CPU seconds per simulated second of percola-shear with each coupling on the same
             equilibrated state, the same active fines and seed, side by side (the median of
             --repeats alternating runs), and the ratios two-way / sub-cycled and sub-cycled /
             tracer, per R.
  stability  sub-cycled and tracer runs per R on one state: whether the sub-cycled run stays
             finite and its fines' largest overlap bounded (fine-bed contacts ever shorter
             against the fixed bed step as R grows), and v_rms* beside the tracer's.
  agreement  pairs of finished shear outputs (two-way reference, sub-cycled): v_p*, v_rms*, D_y*
             and the trapping time with their jackknife standard errors, the difference in
             combined standard errors, and the chi-squared over all of them with its p-value.

Usage:
  bench/subcycled.py cost --in EQ.h5 --R 3 5 10 [--max-time 0.05] [--fines 48] [--repeats 3]
  bench/subcycled.py stability --in EQ.h5 --R 10 20 30 50 [--max-time 1] [--fines 16]
  bench/subcycled.py agreement --pair TWO_WAY.h5 SUBCYCLED.h5 [--pair ...]
Each prints a Markdown table on stdout; runs go to --work (default /tmp/percola_subcycled).
"""

import argparse
import json
import math
import os
import statistics
import subprocess
import sys

import h5py

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.environ.get("PERCOLA_BIN_DIR", os.path.join(REPO, "build", "bin"))
COUPLINGS = ("two-way", "tracer", "subcycled")


def shear(args, out, work):
    """percola-shear with `args`; returns (summary dict, user CPU seconds)."""
    timefile = os.path.join(work, os.path.basename(out) + ".time")
    cmd = ["/usr/bin/time", "-f", "%U", "-o", timefile, os.path.join(BIN, "percola-shear"), "--quiet", "--threads", "1",
           "--out", out] + args
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        return None, float("nan"), p.stderr.strip().splitlines()[-1] if p.stderr.strip() else f"exit {p.returncode}"
    return json.loads(p.stdout.strip().splitlines()[-1]), float(open(timefile).read().split()[-1]), ""


def cost(a):
    rows = []
    for R in a.R:
        cpu = {c: [] for c in COUPLINGS}
        for rep in range(a.repeats):
            for c in COUPLINGS:
                out = os.path.join(a.work, f"cost-R{R:g}-{c}-{rep}.h5")
                s, user, err = shear(["--in", a.input, "--R", str(R), "--coupling", c, "--passes", "0", "--max-time",
                                      str(a.max_time), "--active-fines", str(a.fines), "--seed", "3"], out, a.work)
                if s is None:
                    sys.exit(f"subcycled.py: error: R = {R:g}, {c}: {err}")
                cpu[c].append(user / s["simulated_time"])
        m = {c: statistics.median(v) for c, v in cpu.items()}
        rows.append((R, m["two-way"], m["tracer"], m["subcycled"]))
    print(f"CPU s per simulated s ({a.fines} active fines, {a.max_time:g} s runs from {os.path.basename(a.input)}, "
          f"median of {a.repeats} alternating runs, 1 thread)\n")
    print("| R | two-way | tracer | sub-cycled | two-way / sub-cycled | 0.5 R | sub-cycled / tracer |")
    print("|---|---|---|---|---|---|---|")
    for R, tw, tr, sc in rows:
        print(f"| {R:g} | {tw:.1f} | {tr:.1f} | {sc:.1f} | {tw / sc:.2f} | {0.5 * R:.1f} | {sc / tr:.2f} |")


def stability(a):
    print(f"Sub-cycled and tracer runs of {a.max_time:g} s with {a.fines} active fines from {os.path.basename(a.input)}\n")
    print("| R | fine sub-steps per bed step | sub-cycled: finished | largest fine overlap / r_f | v_rms* | tracer: largest "
          "fine overlap / r_f | v_rms* |")
    print("|---|---|---|---|---|---|---|")
    for R in a.R:
        res = {}
        for c in ("subcycled", "tracer"):
            out = os.path.join(a.work, f"stab-R{R:g}-{c}.h5")
            res[c] = shear(["--in", a.input, "--R", str(R), "--coupling", c, "--passes", "0", "--max-time", str(a.max_time),
                            "--active-fines", str(a.fines), "--seed", "3"], out, a.work)
        s, _, err = res["subcycled"]
        t, _, _ = res["tracer"]
        steps = round(s["dt_bed"] / s["dt_fine"]) if s else float("nan")
        fmt = lambda x: "n/a" if x is None or not math.isfinite(x) else f"{x:.3f}"  # noqa: E731
        print(f"| {R:g} | {steps} | {'yes' if s else 'no: ' + err} | {fmt(s and s['max_fine_overlap_ratio'])} | "
              f"{fmt(s and s['v_rms_star'])} | {fmt(t and t['max_fine_overlap_ratio'])} | {fmt(t and t['v_rms_star'])} |")


def summary(path):
    with h5py.File(path, "r") as f:
        s = dict(f["summary"].attrs)
    return {k: (v.decode() if isinstance(v, bytes) else v) for k, v in s.items()}


def agreement(a):
    rows, chi2, dof = [], 0.0, 0
    for ref, sub in a.pair:
        r, s = summary(ref), summary(sub)
        for name, value, se in (("v_p*", "v_p_star", "v_p_star_stderr"), ("v_rms*", "v_rms_star", "v_rms_star_stderr"),
                                ("D_y*", "D_y_star", None), ("trap time (s)", "trap_time", "trap_time_stderr")):
            x, y = float(r[value]), float(s[value])
            if se is None:  # D_y*: its error from D_y's
                ex = float(r["D_y_stderr"]) / float(r["D_y"]) * abs(x) if float(r["D_y"]) else float("nan")
                ey = float(s["D_y_stderr"]) / float(s["D_y"]) * abs(y) if float(s["D_y"]) else float("nan")
            else:
                ex, ey = float(r[se]), float(s[se])
            comb = math.hypot(ex, ey)
            z = (y - x) / comb if comb > 0 else float("nan")
            if math.isfinite(z):
                chi2 += z * z
                dof += 1
            rows.append((r["R"], r["gamma_dot_star"], name, x, ex, y, ey, z))
    print("| R | gd* | quantity | two-way | SE | sub-cycled | SE | difference / combined SE |")
    print("|---|---|---|---|---|---|---|---|")
    for R, gd, name, x, ex, y, ey, z in rows:
        print(f"| {R:g} | {gd:.3g} | {name} | {x:.4g} | {ex:.2g} | {y:.4g} | {ey:.2g} | {z:+.2f} |")
    # chi-squared survival function for integer dof (regularised upper gamma).
    p = chi2_sf(chi2, dof)
    print(f"\nchi2 = {chi2:.2f} over {dof} differences, p = {p:.3f}")
    # The fines' sampled overlaps (percola-shear's fine_overlap_q999: at every sample, each
    # fine's largest overlap over its radius; the quantile over the touching samples), over
    # the simulated time each run had; the issue asks for a ratio within 1.5x.
    print("\n| R | gd* | simulated s, two-way / sub-cycled | 99.9 % overlap / r_f, two-way | sub-cycled | ratio | within 1.5x |")
    print("|---|---|---|---|---|---|---|")
    for ref, sub in a.pair:
        r, s = summary(ref), summary(sub)
        x, y = (float(v.get("fine_overlap_q999", float("nan"))) for v in (r, s))
        ratio = y / x if x > 0 else float("nan")
        ok = "yes" if math.isfinite(ratio) and 1 / 1.5 <= ratio <= 1.5 else ("no" if math.isfinite(ratio) else "not recorded")
        print(f"| {float(r['R']):g} | {float(r['gamma_dot_star']):.3g} | {float(r['simulated_time']):.3g} / "
              f"{float(s['simulated_time']):.3g} | {x:.3g} | {y:.3g} | {ratio:.2f} | {ok} |")


def chi2_sf(x, k):
    if k <= 0:
        return float("nan")
    # Q(k/2, x/2) by its series for the lower incomplete gamma.
    a, t = 0.5 * k, 0.5 * x
    term = total = 1.0 / a
    n = 1
    while term > 1e-15 * total and n < 10000:
        term *= t / (a + n)
        total += term
        n += 1
    lower = math.exp(-t + a * math.log(t) - math.lgamma(a)) * total if t > 0 else 0.0
    return max(0.0, 1.0 - lower)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="what", required=True)
    for name, t, n in (("cost", 0.05, 48), ("stability", 1.0, 16)):
        q = sub.add_parser(name)
        q.add_argument("--in", dest="input", required=True, help="equilibrated bed (percola-equilibrate output)")
        q.add_argument("--R", type=float, nargs="+", required=True)
        q.add_argument("--max-time", type=float, default=t, help="simulated s per run")
        q.add_argument("--fines", type=int, default=n, help="active fines")
        q.add_argument("--repeats", type=int, default=3)
        q.add_argument("--work", default="/tmp/percola_subcycled")
    q = sub.add_parser("agreement")
    q.add_argument("--pair", nargs=2, action="append", required=True, metavar=("TWO_WAY", "SUBCYCLED"))
    a = p.parse_args()
    if a.what != "agreement":
        os.makedirs(a.work, exist_ok=True)
    {"cost": cost, "stability": stability, "agreement": agreement}[a.what](a)


if __name__ == "__main__":
    main()
