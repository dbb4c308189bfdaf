#!/usr/bin/python3
"""Does the profile control set the results? The sensitivity table of the profile control.

On one bed (percola-prepare --lx 12 --lz 8 --height 16 --seed 1, percola's default material),
each control equilibrated at gd* = 0.03 and 1 (percola-equilibrate, its own P0 search):
the layer control at 0.5, 1 and 2 times its scheduled gain, and the per-particle drag at
kappa = 15 and 150. Every control is then sheared at ONE P0 per gd*, the gain-1 bed's (at
gd* = 0.03 every bed stays at the top wall's weight alone; at gd* = 1 the searches end at
7.4-14.5 kPa, and P0 moves vrms* by itself), with two kinds of fines:

- R = 8, tracer coupling, 64 active fines, 300 passes;
- R = 3, two-way coupling, 64 active fines, 150 passes at gd* = 0.03; at gd* = 1, where the fines
  diffuse far more than they drift (vrms*/vp* about 40) and a run of 40 s with 64 fines collects
  about 50 passes, independent runs of 40 s: seed 5 with 64 active fines and seed 9 with 256
  for every control, and seed 6 with 64 for gains 0.5 and 1 (run first; the 256-fine runs
  replaced more 64-fine ones) (the fines never meet one another, and 256 of them are 0.6 % of the bed's volume; the
  bed's cost sets the run's, so four times the fines cost about 1.1 times as much). A cell's
  runs are combined with weights fixed before they run, proportional to their active fines
  (64 fines: 1): sum(w_i x_i) / sum(w_i), standard error sqrt(sum(w_i^2 SE_i^2)) / sum(w_i).
  Weights from the runs' own standard errors, or from their durations (a run also stops at
  its pass count), would be biased here, since both move with the run's vp*.

Reported per run: vd*, vp* (band transit), vrms* of the fines and of the bed, the trapping
time (R = 3), the control's force ratio and the CPU time; across the three gains the largest
pairwise difference in combined standard errors and a chi^2 (2 degrees of freedom) against
their weighted mean with its p value; for the drag, how far each quantity moves from the
gain-1 run, in percent and in combined standard errors.

    bench/control_sensitivity.py --work DIR [--bin build/bin] [--jobs 2]   runs what is missing
    bench/control_sensitivity.py --work DIR --render OUT.md                writes the tables

A run is skipped when its summary exists (the JSON line of the stage). Costs CPU hours: see
the table's cost column.
"""
import argparse
import json
import math
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

D, G = 0.005, 9.81
SCENE = ["--lx", "12", "--lz", "8", "--height", "16", "--seed", "1"]
GDSTARS = ("0.03", "1")
CONTROLS = ("g0.5", "g1", "g2", "k15", "k150")
GAINS = ("g0.5", "g1", "g2")
# (tag, R, coupling, passes at gd* 0.03, passes at gd* 1, seeds at gd* 1)
# The runs at gd* = 1 as (seed, active fines); at gd* = 0.03 one run, seed 5, 64 fines.
HALVES = (("r8", 8, "tracer", 300, 300, ((5, 64),)), ("r3", 3, "two-way", 150, 200, ((5, 64), (6, 64), (9, 256))))
# Runs made for only some controls: (tag, seed) -> those controls.
ONLY = {("r3", 6): ("g0.5", "g1")}
QUANTITIES = (("v_d_star", "vd*"), ("v_p_star", "vp*"), ("v_rms_star", "vrms* fines"), ("trap_time_star", "t_trap*"))


def control_options(c):
    return ["--control", "layer", "--control-gain", c[1:]] if c[0] == "g" else ["--control", "drag", "--kappa", c[1:]]


def control_name(c):
    return f"layer, gain {c[1:]}" if c[0] == "g" else f"drag, kappa {c[1:]}"


def last_json(path):
    try:
        return json.loads(open(path).read().strip().splitlines()[-1])
    except (OSError, ValueError, IndexError):
        return None


def run(cmd, out_json):
    """A stage under /usr/bin/time; its summary to out_json (written last, so a killed run
    leaves none), its CPU seconds added to the summary."""
    tmp = out_json + ".tmp"
    timing = out_json + ".time"
    with open(tmp, "w") as f:
        p = subprocess.run(["/usr/bin/time", "-f", "%e %U %S", "-o", timing] + cmd, stdout=f, stderr=subprocess.PIPE,
                           text=True)
    if p.returncode != 0:
        os.remove(tmp)
        raise SystemExit(f"control_sensitivity: error: {os.path.basename(cmd[0])} failed: {p.stderr.strip()[-400:]}")
    j = last_json(tmp)
    wall, user, system = map(float, open(timing).read().split()[-3:])
    j.update({"process_wall_seconds": wall, "cpu_seconds": user + system})
    with open(tmp, "w") as f:
        f.write(json.dumps(j) + "\n")
    os.replace(tmp, out_json)


def run_all(a):
    w, b = a.work, a.bin
    os.makedirs(w, exist_ok=True)
    bed = os.path.join(w, "bed.h5")
    if not os.path.exists(bed + ".json"):
        run([os.path.join(b, "percola-prepare"), "--quiet", "--out", bed] + SCENE, bed + ".json")
    eq_jobs = []
    for gd in GDSTARS:
        gamma_dot = float(gd) / math.sqrt(D / G)
        for c in CONTROLS:
            eq = os.path.join(w, f"eq-{c}-gd{gd}.h5")
            if not os.path.exists(eq + ".json"):
                eq_jobs.append(([os.path.join(b, "percola-equilibrate"), "--quiet", "--in", bed, "--out", eq,
                                 "--gamma-dot", repr(gamma_dot), "--verify-strain", "3"] + control_options(c), eq + ".json"))
    with ThreadPoolExecutor(a.jobs) as ex:
        list(ex.map(lambda job: run(*job), eq_jobs))
    shear_jobs = []
    for gd in GDSTARS:
        # The gain-1 bed's P0 to 4 significant digits; at gd* = 0.03 every bed holds the top
        # wall's weight alone (the same P0), which the runs keep.
        p0 = last_json(os.path.join(w, f"eq-g1-gd{gd}.h5.json"))["P0"]
        p0_opt = [] if gd == "0.03" else ["--P0", f"{p0:.4g}"]
        for tag, R, coupling, n03, n1, seeds in HALVES:
            seeds = seeds if gd == "1" else ((5, 64),)
            # The longest-lived runs first (most fines), so that a stopped table is the most even.
            for seed, fines in sorted(seeds[:a.seeds or None], key=lambda sf: -sf[1]):
                for c in ONLY.get((tag, seed), CONTROLS):
                    out = run_path(w, tag, c, gd, seed)
                    if os.path.exists(out + ".json"):
                        continue
                    shear_jobs.append(([os.path.join(b, "percola-shear"), "--quiet", "--in", os.path.join(w, f"eq-{c}-gd{gd}.h5"),
                                        "--out", out, "--R", str(R), "--coupling", coupling, "--active-fines", str(fines),
                                        "--passes", str(n03 if gd == "0.03" else n1), "--max-time", "40", "--seed", str(seed)]
                                       + p0_opt, out + ".json"))
    with ThreadPoolExecutor(a.jobs) as ex:
        list(ex.map(lambda job: run(*job), shear_jobs))


def run_path(w, tag, c, gd, seed):
    return os.path.join(w, f"{tag}-{c}-gd{gd}.h5" if seed == 5 else f"{tag}-{c}-gd{gd}-s{seed}.h5")


def combined_run(w, tag, c, gd, seeds):
    """The runs of one cell (one per seed) as one summary: means of the measured quantities
    weighted by the runs' active fines (fixed before they run, so unbiased), passes and CPU
    summed, the other entries from the first run."""
    runs = []
    for s, fines in seeds:
        j = last_json(run_path(w, tag, c, gd, s) + ".json")
        if j:
            j["weight"] = fines / 64.0
            runs.append(j)
    if len(runs) <= 1:
        return runs[0] if runs else None
    out = dict(runs[0])
    for q, se in (("v_d_star", "v_d_star_stderr"), ("v_p_star", "v_p_star_stderr"), ("v_rms_star", "v_rms_star_stderr"),
                  ("trap_time_star", "trap_time_stderr")):
        triples = [(j[q], j[se] / (math.sqrt(D / j["R"] / G) if q == "trap_time_star" else 1.0), j["weight"]) for j in runs
                   if j.get(q) is not None and j.get(se) and (q != "trap_time_star" or j.get("trapping") == "tail beyond the cutoff")]
        if not triples:
            continue
        wsum = sum(w_ for _, _, w_ in triples)
        out[q] = sum(v * w_ for v, _, w_ in triples) / wsum
        err = math.sqrt(sum((w_ * s_) ** 2 for _, s_, w_ in triples)) / wsum
        out[se] = err * (math.sqrt(D / runs[0]["R"] / G) if q == "trap_time_star" else 1.0)
    for q in ("phi", "v_rms_bed_star", "control_force_ratio"):
        out[q] = sum(j[q] * j["weight"] for j in runs) / sum(j["weight"] for j in runs)
    out["n_passes"] = sum(j["n_passes"] for j in runs)
    out["cpu_seconds"] = sum(j.get("cpu_seconds", j.get("wall_seconds", 0)) for j in runs)
    out["seeds"] = len(runs)
    return out


def fmt(j, q):
    v, s = j.get(q), j.get(q + "_stderr")
    if q == "trap_time_star":
        s = j.get("trap_time_stderr")
        s = s / math.sqrt(D / j["R"] / G) if s is not None else None
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.4f} ± {s:.4f}" if s is not None else f"{v:.4f}"


def value(j, q):
    if q == "trap_time_star":
        v, s = j.get("trap_time_star"), j.get("trap_time_stderr")
        if v is None or s is None or j.get("trapping") != "tail beyond the cutoff":
            return None
        return v, s / math.sqrt(D / j["R"] / G)
    return j[q], j[q + "_stderr"]


def render(a):
    w = a.work
    L = ["# The profile control's sensitivity table\n",
         "Generated by `bench/control_sensitivity.py` (its docstring gives the protocol). Bed: "
         f"`percola-prepare {' '.join(SCENE)}` (12 d x 8 d x 16 d, percola's default material); each control "
         "equilibrated at each gd* by `percola-equilibrate` (its own P0 search, 3 strains of verification), then "
         "every control sheared at the gain-1 bed's P0 at that gd*. Standard errors: the stage's 20-batch "
         "jackknife over passes (vd*, vp*, vrms*) and the tail estimate's error (t_trap*, in units of the fine's "
         "sqrt(d_f/g)). R = 3 at gd* = 1: independent 40 s runs (seed 5 with 64 active fines and seed 9 with 256 "
         "for every control, seed 6 with 64 for gains 0.5 and 1), combined with weights proportional to their "
         "active fines, fixed before the runs (a run's own standard error moves with its vp* and would bias a "
         "weighted mean). CPU: user + system seconds of the shear run on one core.\n"]
    total = 0.0
    for tag, R, coupling, _, _, seeds in HALVES:
        L.append(f"## R = {R}, {coupling}\n")
        L.append("| gd* | control | eq P0 (Pa) | sheared at P0 (Pa) | phi | vd* | vp* | vrms* fines | vrms* bed | t_trap* | passes | control force ratio | CPU s |")
        L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        runs = {}
        for gd in GDSTARS:
            for c in CONTROLS:
                j = combined_run(w, tag, c, gd, seeds if gd == "1" else ((5, 64),))
                e = last_json(os.path.join(w, f"eq-{c}-gd{gd}.h5.json"))
                if not j or not e:
                    L.append(f"| {gd} | {control_name(c)} | - | - | - | not run | | | | | | | |")
                    continue
                runs[gd, c] = j
                cpu = j.get("cpu_seconds", j.get("wall_seconds", float("nan")))
                total += cpu if math.isfinite(cpu) else 0
                L.append(f"| {gd} | {control_name(c)} | {e['P0']:.4g} | {j['P0']:.4g} | {j['phi']:.4f} | {fmt(j, 'v_d_star')} | "
                         f"{fmt(j, 'v_p_star')} | {fmt(j, 'v_rms_star')} | {j['v_rms_bed_star']:.4f} | "
                         f"{fmt(j, 'trap_time_star') if R == 3 else '-'} | {j['n_passes']}{' (' + str(j['seeds']) + ' runs)' if j.get('seeds', 1) > 1 else ''} | "
                         f"{j['control_force_ratio']:.3f} | {cpu:.0f} |")
        L.append("")
        L.append("Across the three gains of the layer control (target: within 3 combined SE, chi^2 p > 0.01), and how far "
                 "the drag moves each quantity from the gain-1 run:\n")
        L.append("| gd* | quantity | largest pairwise diff (comb. SE) | chi^2 (2 dof) | p | drag kappa 15 vs gain 1 | drag kappa 150 vs gain 1 |")
        L.append("|---|---|---|---|---|---|---|")
        for gd in GDSTARS:
            for q, name in QUANTITIES:
                if q == "trap_time_star" and R != 3:
                    continue
                vals = [value(runs[gd, c], q) if (gd, c) in runs else None for c in GAINS]
                if any(v is None for v in vals):
                    continue
                x, s = [v[0] for v in vals], [v[1] for v in vals]
                wts = [1 / v ** 2 for v in s]
                m = sum(a_ * b_ for a_, b_ in zip(wts, x)) / sum(wts)
                chi2 = sum(((a_ - m) / b_) ** 2 for a_, b_ in zip(x, s))
                z = max(abs(x[i] - x[j]) / math.hypot(s[i], s[j]) for i in range(3) for j in range(i + 1, 3))
                drag = []
                for c in ("k15", "k150"):
                    v = value(runs[gd, c], q) if (gd, c) in runs else None
                    if v is None:
                        drag.append("-")
                        continue
                    ref = vals[1]
                    drag.append(f"{100 * (v[0] - ref[0]) / ref[0]:+.1f} % ({(v[0] - ref[0]) / math.hypot(v[1], ref[1]):+.1f} SE)")
                L.append(f"| {gd} | {name} | {z:.2f} | {chi2:.2f} | {math.exp(-chi2 / 2):.3g} | {drag[0]} | {drag[1]} |")
        L.append("")
    L.append(f"Cost: {total / 3600:.2f} CPU hours of shear runs in all (the equilibrations add about a minute each).\n")
    with open(a.render + ".tmp", "w") as f:
        f.write("\n".join(L))
    os.replace(a.render + ".tmp", a.render)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--work", required=True, help="folder of the runs (cached by their summaries)")
    ap.add_argument("--bin", default="build/bin")
    ap.add_argument("--jobs", type=int, default=2, help="runs at once")
    ap.add_argument("--seeds", type=int, default=0, help="at most this many seeds per R = 3 run at gd* = 1 (0: all)")
    ap.add_argument("--render", metavar="OUT_MD", help="only write the tables from the runs in --work")
    a = ap.parse_args()
    if a.render:
        render(a)
    else:
        run_all(a)
    return 0


if __name__ == "__main__":
    sys.exit(main())
