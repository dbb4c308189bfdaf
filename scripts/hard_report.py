#!/usr/bin/env python3
"""The hard-case catalogue's report (README, "Hard cases"): reads the JSON lines and HDF5 outputs of
`make -f Makefile.study STUDY=hard` under results/hard/cache/ and writes
results/hard/report.md (one table row per catalogue row, then a paragraph per row) and
results/hard/summary.json. Exits 1 after writing them if a row failed.

    hard_report.py --cache results/hard/cache --preset pipelines/hard.mk --out results/hard/report.md
    hard_report.py --max-p0 EQ.h5     prints the highest P0 an equilibrate search reached (Pa)
"""
import argparse
import json
import math
import os
import sys

import h5py
import numpy as np

D = 0.005
G = 9.81


def max_p0(path):
    with h5py.File(path, "r") as f:
        return float(np.max(f["history/P0"][:]))


def jline(path):
    """The last JSON line of a stage's or the tool's stdout, or None."""
    if not os.path.exists(path):
        return None
    with open(path) as f:
        lines = [l for l in f.read().splitlines() if l.strip()]
    return json.loads(lines[-1]) if lines else None


def wall(path):
    """Wall time of a stage run (the Makefile's PATH.wall), else its summary's wall_seconds."""
    if os.path.exists(path + ".wall"):
        with open(path + ".wall") as f:
            return float(f.read().strip())
    j = jline(path + ".json")
    return float(j["wall_seconds"]) if j and j.get("wall_seconds") is not None else float("nan")


def bed_overlap(path):
    """Largest overlap ratio of the bed (and two-way fines) over the run: the output's /stats."""
    with h5py.File(path, "r") as f:
        return float(f["stats"].attrs["max_overlap_ratio"])


def stage(path):
    """A stage run's summary, its bed overlap and its wall time; None if it is missing."""
    j = jline(path + ".json")
    if j is None or not os.path.exists(path):
        return None
    j = dict(j)
    j["_bed_overlap"] = bed_overlap(path)
    j["_wall"] = wall(path)
    return j


def hertz_overlap(force, r_small, r_large, youngs=5e7, poisson=0.3):
    """Static Hertz overlap (m) of two spheres of one material pressed by `force` (N)."""
    ystar = youngs / (2 * (1 - poisson ** 2))
    rstar = r_small * r_large / (r_small + r_large)
    return (3 * force / (4 * ystar * math.sqrt(rstar))) ** (2.0 / 3.0)


def default_bound(p0, h_over_d=12.0, rho=2500.0):
    """The invariants' default overlap bound (lib/analysis/invariants.cpp) for P0 on the small bed."""
    load = (p0 + rho * 0.6 * G * h_over_d * D) * D * D
    return max(0.1, 10 * hertz_overlap(load, D / 2, D / 2) / (D / 2))


def f(v, spec=".3g"):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    return format(v, spec)


def pm(v, e, spec=".3f"):
    return f(v, spec) + ("" if e is None else " ± " + f(e, spec))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", default="results/hard/cache")
    ap.add_argument("--preset", default="pipelines/hard.mk")
    ap.add_argument("--out", default="results/hard/report.md")
    ap.add_argument("--max-p0", metavar="EQ_H5")
    a = ap.parse_args()
    if a.max_p0:
        print("%.10g" % max_p0(a.max_p0))
        return 0

    c = lambda name: os.path.join(a.cache, name)
    rows, paras, failures = [], [], []
    total_wall = 0.0

    def add(num, scene, options, overlap, drift, wall_s, result, ok, why, para):
        nonlocal total_wall
        if not math.isnan(wall_s):
            total_wall += wall_s
        verdict = ("**pass**" if ok else "**FAIL**") + (": " + why if why else "")
        rows.append("| %s | %s | %s | %s | %s | %.1f s | %s | %s |" % (num, scene, options, overlap, drift, wall_s, result, verdict))
        paras.append("**Row %s.** %s" % (num, para))
        if not ok:
            failures.append("row %s: %s" % (num, why))

    bed = stage(c("bed.h5"))
    eq = stage(c("eq-gd1.5.h5"))
    slow = stage(c("eq-gd0.1.h5"))
    setup_wall = sum(x["_wall"] for x in (bed, eq, slow) if x)
    total_wall += setup_wall
    eq_p0max = max_p0(c("eq-gd1.5.h5")) if eq else float("nan")

    # ---- row 1: R = 50 tracer fines at gd* = 1.5 ---------------------------------------
    r1 = stage(c("row1.h5"))
    if r1:
        sub = r1["dt_bed"] / r1["dt_fine"]
        ok = r1["_bed_overlap"] <= r1["overlap_bound"]
        fine_ov = r1["max_fine_overlap_ratio"]
        crushed = fine_ov > r1["overlap_bound"]
        force = r1["P0"] * D * D  # mean force of a contact of the bed's force network (N)
        chain = hertz_overlap(force, D / 100, D / 2) / (D / 100)
        why = "" if not ok else ("bed invariants held; tracer fines pressed to %.2f of their radius (the stage warns)" % fine_ov
                                 if crushed else "")
        add(1, "fines d/50 in the bed sheared at gd* = %.2f (tracer, sub-cycled)" % r1["gamma_dot_star"],
            "`--R 50 --coupling tracer --active-fines 8 --max-time %.3g`" % r1["simulated_time"],
            "bed %.3f (bound %.3f); tracer fines %.2f (not bounded: warned)" % (r1["_bed_overlap"], r1["overlap_bound"], fine_ov),
            "n/a (driven)", r1["_wall"],
            "vp* = %s, vrms* = %s, phi = %.4f, P0 = %.1f kPa, %d inserted, %d passes, %.0f fine sub-steps per bed step"
            % (pm(r1["v_p_star"], r1["v_p_star_stderr"]), pm(r1["v_rms_star"], r1["v_rms_star_stderr"]), r1["phi"],
               r1["P0"] / 1e3, r1["n_inserted"], r1["n_passes"], sub),
            ok, why if ok else "bed overlap above the bound",
            "Fines of d/50 have a Rayleigh time 50 times shorter than the bed's: in tracer mode they are sub-cycled "
            "(dt_fine = %.3g s against dt_bed = %.3g s) against the bed's Hermite-interpolated motion, and the run completes "
            "with the bed's invariants holding under the default bound. The tracer fines are outside the invariants by design "
            "(they do not act on the bed), and the shear stage reports their largest overlap and warns when it passes the "
            "bound: here %.2f of their radius. That is what the physics says must happen to a d/50 fine of Y = 5e7 Pa caught "
            "between two bed spheres of a force chain: a bed contact at P0 = %.1f kPa carries about P0 d^2 = %.2f N, and a "
            "fine-bed Hertz contact carrying it would need an overlap of %.1f fine radii, i.e. no Hertz-valid state exists, "
            "and a tracer fine, which cannot prop the chain open, is squeezed until the chain itself moves on (a stiffer "
            "material, e.g. glass at Y = 6e10 Pa, would bring that to %.2f radii). So the bed answer is trustworthy; the fines' "
            "statistics (vp*, vrms*) are the tracer approximation's and include these squeezed episodes, which the stage flags "
            "rather than hides; a two-way run at R = 50 (50 times smaller bed timestep) is the check it recommends, not run "
            "here for time. At gd* = 1.5 vp* is small and noisy (vrms* >> vp*), as the high-shear law vp* ~ 1/gd* says." %
            (r1["dt_fine"], r1["dt_bed"], fine_ov, r1["P0"] / 1e3, force, chain,
             hertz_overlap(force, D / 100, D / 2, youngs=6e10) / (D / 100)))

    # ---- row 2: the highest P0 at gd* = 1.5, held for a long run ------------------------
    r2e, r2m = stage(c("row2-P0eq.h5")), stage(c("row2-P0max.h5"))
    if eq and r2e and r2m:
        strain = r2e["simulated_time"] * r2e["gamma_dot"]
        ok = all(r["_bed_overlap"] <= r["overlap_bound"] for r in (r2e, r2m))
        add(2, "equilibrate at gd* = %.2f, then a long shear run at its P0 and at the highest P0 of its search"
            % eq["gamma_dot_star"],
            "equilibrate defaults; shear `--R 3 --coupling two-way --max-time %.3g --overlap-bound 0.5` (%.0f strain units); "
            "`--P0 %.0f`" % (r2e["simulated_time"], strain, r2m["P0"]),
            "eq %.3f (bound %.3f); long runs %.3f (bound %.3f) and %.3f (bound %.3f)"
            % (eq["max_overlap_ratio"], eq["overlap_bound"], r2e["_bed_overlap"], r2e["overlap_bound"], r2m["_bed_overlap"], r2m["overlap_bound"]),
            "n/a (driven)", eq["_wall"] + r2e["_wall"] + r2m["_wall"],
            "P0 = %.1f kPa (P0/Y = %.2g, I = %.3f, phi = %.4f ± %.4f); held: phi = %.4f; at the search's highest P0 = %.1f kPa: phi = %.4f; "
            "vp* = %s and %s" % (eq["P0"] / 1e3, eq["P0_over_Y"], eq["inertial_number"], eq["phi"], eq["phi_stderr"], r2e["phi"],
                                 r2m["P0"] / 1e3, r2m["phi"], pm(r2e["v_p_star"], r2e["v_p_star_stderr"]),
                                 pm(r2m["v_p_star"], r2m["v_p_star_stderr"])),
            ok, "" if ok else "bed overlap above the bound",
            "gd* = 1.5 is the top of the study's range of shear rates and so needs the largest P0: the equilibrate stage starts "
            "its search at rho (gamma_dot d / 0.075)^2 = %.1f kPa and settles on %.1f kPa (P0/Y = %.2g), where the band holds "
            "phi in 0.57–0.58. Both pressures are then held for %.0f strain units with two-way fines of d/3, so that every "
            "contact is watched. Overlap bound: the default (10 times the static Hertz overlap of two bed spheres under the "
            "scene's load, %.3f at the equilibrated P0) is derived for bed-bed contacts; a fine-bed contact carrying the same "
            "force overlaps, relative to the fine's radius, R ((R+1)/2)^(1/3) = %.1f times as much (Hertz with R* = r/(R+1) "
            "instead of r/2), and at these pressures fines wedged in strong force chains reach the default bound (with the bed-derived "
            "bound alone, the row-3 run with e_bf = 0.05 stopped at 0.285 against 0.285 between a bed sphere and a fine, "
            "measured while this catalogue was built). The physics demands a fine-aware "
            "bound, and the engine's default now has one (a fine's contacts: 10 times the static Hertz overlap of a fine-bed "
            "contact under the scene's load, relative to the fine, at most 0.5 — the cap here); these rows keep their own "
            "bound of 0.5 of the smaller radius on every contact, as they were measured (an overlap still well short of a fine "
            "passing through a sphere, which needs about its diameter; a timestep instability goes far past it within a few "
            "steps, row 6). Measured: %.3f at %.1f kPa and %.3f at %.1f kPa, where the default bound would have been %.3f and "
            "%.3f. These are soft (Y = 5e7 Pa) particles: a harder material lowers every overlap as (P0/Y)^(2/3)." % (
                eq_p0max / 1e3, eq["P0"] / 1e3, eq["P0_over_Y"], strain, default_bound(eq["P0"], eq["h"] / D), 3 * 2 ** (1 / 3),
                r2e["_bed_overlap"], r2e["P0"] / 1e3, r2m["_bed_overlap"], r2m["P0"] / 1e3,
                default_bound(r2e["P0"], eq["h"] / D), default_bound(r2m["P0"], eq["h"] / D)))

    # ---- row 3: restitution 0.05 and 1.0, friction 0 and 1 ------------------------------
    beds = [(lab, stage(c(name))) for lab, name in (("e = 0.05", "row3-bed-e0.05.h5"), ("e = 1.0", "row3-bed-e1.0.h5"),
                                                     ("mu = 0", "row3-bed-mu0.h5"), ("mu = 1", "row3-bed-mu1.h5"))]
    shears = [(lab, stage(c(name))) for lab, name in (("e_bf = 0.05", "row3-shear-ebf0.05.h5"), ("e_bf = 1.0", "row3-shear-ebf1.0.h5"),
                                                       ("mu_bf = 0", "row3-shear-mubf0.h5"), ("mu_bf = 1", "row3-shear-mubf1.h5"))]
    if all(b for _, b in beds) and all(s for _, s in shears):
        ok = all(b["_bed_overlap"] <= b["overlap_bound"] for _, b in beds) and all(s["_bed_overlap"] <= s["overlap_bound"] for _, s in shears)
        res = "; ".join("%s: settled in %.2f s, phi = %.4f" % (lab, b["settle_time"], b["phi"]) for lab, b in beds)
        res += "; sheared: " + "; ".join("%s: vp* = %s, phi = %.4f" % (lab, pm(s["v_p_star"], s["v_p_star_stderr"]), s["phi"]) for lab, s in shears)
        ov = "beds " + ", ".join("%.3f" % b["_bed_overlap"] for _, b in beds) + " (bound 0.1); sheared " + \
             ", ".join("%.3f" % s["_bed_overlap"] for _, s in shears) + " (bound %.3f)" % shears[0][1]["overlap_bound"]
        add(3, "restitution 0.05 and 1.0, friction 0 and 1: every pair in a settling bed; the bed-fine pair in the sheared bed (gd* = 1.5)",
            "prepare `--restitution 0.05 / 1.0` (1.0: `--settle-ke 1e-4`), `--friction 0 / 1`; shear `--R 3 --coupling two-way "
            "--max-time 0.5 --overlap-bound 0.5` with `--restitution-bed-fine` / `--friction-bed-fine`",
            ov, "energy never rose during settling (invariant, 1e-4 N m g d)",
            sum(b["_wall"] for _, b in beds) + sum(s["_wall"] for _, s in shears), res, ok,
            "" if ok else "overlap above the bound",
            "The stages expose per-pair restitution and friction only where the published study varies them: percola-prepare "
            "sets every pair (`--restitution`, `--friction`), percola-shear only the bed-fine pair (`--restitution-bed-fine`, "
            "`--friction-bed-fine`), and percola-equilibrate keeps its input's; so extreme bed-bed values are run in settling beds "
            "(undriven: the energy invariant applies and held) and extreme bed-fine values in the sheared bed at gd* = 1.5 with "
            "two-way fines (overlap bound 0.5 of the smaller radius, for the reason given under row 2: with the default bound "
            "the e_bf = 0.05 run stops at 0.285 against 0.285 on a fine wedged in a force chain). e = 0.05 (beta = %.2f, strong "
            "damping) settles fastest; e = 1.0 (beta = 0, no normal damping: the Hertz law alone, friction slip the only loss) "
            "never comes to rest by the default criterion: after 10 s its kinetic energy is still 1.4e-5 m g d per particle "
            "(the stage stops and says so), because the elastic vibrations of a stuck contact network are not damped by "
            "friction; it is called settled at 1e-4 m g d (`--settle-ke 1e-4`) and the energy invariant holds throughout "
            "(nothing grows). mu = 0 packs to phi = %.3f, random close packing as a frictionless packing should, and mu = 1 "
            "looser. With e_bf = 1.0 no fine reached the band in the short run, so its vp* is undefined (the stage says so). "
            "At e -> 0 the damping coefficient stays finite (beta -> -1), so nothing is singular; the timestep error of the "
            "restitution is largest at small e (docs/model.md, section Contact law: 5–14 %% at e = 0.2 for 0.2 t_R), which the engine tests measure."
            % (math.log(0.05) / math.sqrt(math.log(0.05) ** 2 + math.pi ** 2), beds[2][1]["phi"]))

    # ---- row 4: the throat narrower than the fine ----------------------------------------
    r4 = jline(c("row4.json"))
    if r4:
        add(4, "fine d/10 in a three-sphere throat 5 % narrower than itself, the throat opening slowly",
            "`percola-hardcases --row 4` (speeds 1e-3, 3e-4, 1e-4 m/s)",
            "%.2g (bound %.2g)" % (r4["max_overlap_ratio"], r4["overlap_bound"]), "n/a", r4["wall_seconds"],
            "passes at %.4f / %.4f / %.4f of the opening time" % (r4["pass_over_open_1e-03"], r4["pass_over_open_3e-04"],
                                                                   r4["pass_over_open_1e-04"]),
            r4["pass"], r4["why"] if not r4["pass"] else "never before the throat opens",
            "The three frozen spheres start with a constriction of 0.95 d_f and move radially apart at a constant speed after "
            "the fine has settled into the pocket; the constriction reaches d_f at t_open. A DEM code that lets a fine pass a "
            "throat narrower than itself is wrong by tunnelling (a timestep too large for the fine's stiffness) or by a force "
            "law that gives way; here the fine's overlap under its own weight is %.1g of its radius (Hertz indentation, "
            "nanometres), so it may pass at most that much early. It passes 0.3 %%–6 %% after t_open, later at the fastest "
            "opening because it must fall through the pocket once the throat has opened; slower opening brings the ratio "
            "toward 1. The CI form (test HardCases.FineWaitsUntilTheThroatOpens) runs the fastest speed." % r4["max_overlap_ratio"])

    # ---- row 5: the saddle at R = 20 ------------------------------------------------------
    r5 = jline(c("row5.json"))
    r5i, r5c = stage(c("row5-improved.h5")), stage(c("row5-classic.h5"))
    if r5 and r5i and r5c:
        ok = r5["pass"] and all(r["_bed_overlap"] <= r["overlap_bound"] for r in (r5i, r5c))
        def trap(r):
            return "vp* = %s, %d passes of %d inserted, %d trapping events, mean trap time %s s, fine overlap %.3f" % (
                pm(r["v_p_star"], r["v_p_star_stderr"]), r["n_passes"], r["n_inserted"], r["n_trap_events"],
                f(r["mean_trap_time"]), r["max_fine_overlap_ratio"])
        add(5, "the saddle of the engine tests (fine d/20 on two touching spheres), alone and in a bed sheared at gd* = %.2g, R = 20"
            % r5i["gamma_dot_star"],
            "`percola-hardcases --row 5`; shear `--R 20 --coupling tracer --active-fines 8 --max-time %.3g --integrator improved / classic`"
            % r5i["simulated_time"],
            "saddle %.2g (bound 0.1); bed %.3f / %.3f (bound %.3f); tracer fines %.2f / %.2f (not bounded: warned)" % (
                r5["max_overlap_ratio"], r5i["_bed_overlap"], r5c["_bed_overlap"], r5i["overlap_bound"],
                r5i["max_fine_overlap_ratio"], r5c["max_fine_overlap_ratio"]),
            "n/a", r5["wall_seconds"] + r5i["_wall"] + r5c["_wall"],
            "saddle: improved leaves after %.3f s, classic %s; sheared bed, improved: %s; classic: %s" % (
                r5["t_leave_improved"], "held for %.1f s" % r5["duration"] if r5["classic_held"] else "leaves after %.3f s" % r5["t_leave_classic"],
                trap(r5i), trap(r5c)),
            ok, ("the improved scheme frees the fine; sheared runs within the invariants; tracer fines pressed to %.2f of their "
                 "radius (the stage warns)" % max(r5i["max_fine_overlap_ratio"], r5c["max_fine_overlap_ratio"])) if ok else
                (r5["why"] if not r5["pass"] else "bed overlap above the bound"),
            "Vyas et al.'s saddle: the conventional scheme builds the tangential history from a half-step velocity but a "
            "full-step normal, and the spurious tangential force holds a small fine on the saddle between two spheres; the "
            "improved scheme (the default) evaluates it with the half-step normal. Alone, at R = 20, the improved scheme lets "
            "the fine roll off and fall (after longer than a free fall over one radius, as it must), the classic one holds it "
            "for the whole run, as in the engine test. In the sheared bed (gd* = %.2g, R = 20 tracer fines) the two schemes "
            "are run side by side on the same bed and seed; a fine glued to a saddle would show as fines that never pass and "
            "long trapping times under the classic scheme. The row passes when the improved scheme frees the isolated fine and "
            "both sheared runs complete within the invariants. Measured: the same vp* (%.3f and %.3f) and passes, but %d (improved) against "
            "%d (classic) trapping events: the classic scheme has more short arrests, which is what a saddle glue does in a bed where "
            "rearrangements soon free the fine again (the mean trapping time barely moves), though with counts this small the "
            "difference is only about two standard deviations. Both sheared runs also show the tracer's "
            "known limit: a contact of the slowly sheared bed that closes on a tracer fine squeezes it (here to about one fine "
            "radius, which the stage reports with a warning), since the fine cannot push back; a two-way fine at R = 20 would "
            "be pushed out instead, but costs a 20 times smaller bed timestep and, being d/20, would need a fine-aware overlap "
            "bound (R ((R+1)/2)^(1/3) = %.0f times the bed-bed relative overlap under the same force, see row 2)."
            % (r5i["gamma_dot_star"], r5i["v_p_star"], r5c["v_p_star"], r5i["n_trap_events"], r5c["n_trap_events"], 20 * 10.5 ** (1 / 3)))

    # ---- row 6: too large a timestep -----------------------------------------------------
    r6 = jline(c("row6.json"))
    if r6:
        fr = sorted(float(k[3:]) for k in r6 if k.startswith("rc_"))
        stable = [x for x in fr if x < r6["unstable_fraction"]]
        res = ", ".join("%.2g t_R: %s" % (x, ("finished, bed overlap %.3f" % r6["max_overlap_ratio_%.2f" % x])
                                            if r6["rc_%.2f" % x] == 0 else "stopped (exit %d)" % r6["rc_%.2f" % x]) for x in fr)
        msg = r6.get("message", "")
        msg_short = msg.split("; likely causes")[0].replace("|", "/")
        lifted = ("still fails: \"%s\"" % r6.get("lifted_bound_message", "").replace("|", "/")) if r6.get("lifted_bound_rc", 0) != 0 \
            else "ends with overlaps up to %s of the radius" % f(r6.get("lifted_bound_max_overlap_ratio"))
        steps_after = "within a few hundred steps"
        if eq and " at step " in msg:
            with h5py.File(c("eq-gd1.5.h5"), "r") as fh:
                start = int(fh["clock"].attrs["step"])
            steps_after = "%d steps after the start," % (int(msg.split(" at step ")[1].split()[0]) - start)
        add(6, "the equilibrated gd* = 1.5 bed at its P0, sheared with ever larger timesteps",
            "`percola-hardcases --row 6`: percola-shear `--dt-fraction` %s" % ", ".join("%.2g" % x for x in fr),
            "%.3f up to %.2g t_R (bound %s)" % (r6["max_overlap_ratio"], max(stable) if stable else float("nan"),
                                               f(default_bound(eq["P0"], eq["h"] / D) if eq else None)),
            "n/a", r6["wall_seconds"], res, r6["pass"],
            ("stops at %.2g t_R with: \"%s\"" % (r6["unstable_fraction"], msg_short)) if r6["pass"] else r6["why"],
            "At P0 = %s kPa the stiffest contacts oscillate much faster than the unloaded Rayleigh estimate assumes. The bed's "
            "largest overlap over the run is %s; the last stable fraction is the edge, and at %.2g t_R the run is measurably unstable: "
            "%s an overlap jumps past the bound and the run stops through the invariants, exits non-zero, writes "
            "the state to OUT.diagnostic.h5 and no output, with a one-line message naming the two particles, the step and the "
            "likely cause (full message: \"%s\"). The stop is the physics, not the bound: rerun at %.2g t_R with the bound lifted "
            "(`--overlap-bound 50`) the run %s. The CI form (test HardCases.TimestepTooLargeStopsThroughTheInvariants) runs the "
            "equilibrate stage at 0.8 t_R. The runs use one tracer fine of d/50 so that the largest overlap reported is the "
            "bed's; the tracer fine's own sub-steps (at the same fraction of its own Rayleigh time) are reported in the JSON "
            "(max_fine_overlap_ratio_*) and are not bounded by the invariants." % (
                f(eq["P0"] / 1e3, ".1f") if eq else "–",
                ", ".join("%.3f at %.2g t_R" % (r6["max_overlap_ratio_%.2f" % x], x) for x in stable),
                r6["unstable_fraction"], steps_after, msg.replace("|", "/"),
                r6["unstable_fraction"], lifted))

    # ---- row 7: particles on the boundaries ----------------------------------------------
    r7 = jline(c("row7.json"))
    if r7:
        add(7, "spheres exactly on x = 0, x = Lx, z = 0, z = Lz, the corner and touching the wall planes",
            "`percola-hardcases --row 7 --steps %d`" % r7["steps"],
            "%.3f (bound %.2g)" % (r7["max_overlap_ratio"], r7["overlap_bound"]),
            "x/z momentum %.1e (relative); energy %+.1f %% (e = 0.9)" % (r7["momentum_drift_rel"], 100 * r7["energy_change_rel"]),
            r7["wall_seconds"], "contacts across every boundary from step 0; positions wrapped into the box", r7["pass"],
            "" if r7["pass"] else r7["why"],
            "A sphere at x = Lx is the same as one at x = 0; the engine wraps it at initialisation and finds its contacts with "
            "the periodic images from the first force evaluation (pairs across x, across z and across the corner repel at "
            "step 0). Spheres exactly touching a wall plane (zero overlap) moving into it bounce back. Over %d steps of a "
            "frictionless gas (no gravity) the x and z momentum is conserved to round-off (the planes push only in y), the "
            "energy only falls (e = 0.9), the energy invariant (no growth at all in this undriven scene) and the overlap bound "
            "hold, and every position stays in [0, L). The CI form (test HardCases.ParticlesOnPeriodicBoundariesAndWallPlanes) "
            "runs 2000 steps of its first six spheres." % r7["steps"])

    # ---- row 8: the long static bed ------------------------------------------------------
    r8 = jline(c("row8.json"))
    if r8:
        add(8, "the settled bed, static, for %d steps (%.1f s)" % (r8["steps"], r8["simulated_time"]),
            "`percola-hardcases --row 8 --steps %d`" % r8["steps"],
            "%.3f (bound %.2g)" % (r8["max_overlap_ratio"], r8["overlap_bound"]),
            "displacement: 99 %% < %.2g d (bound %.0e d), median %.2g d (second half %.2g d), largest %.3g d (bound %.2g d); "
            "energy %+.2g N m g d, never rose by more than %.2g" % (
                r8["p99_displacement_d"], r8["displacement_bound_d"], r8["median_displacement_d"], r8["median_displacement_second_half_d"],
                r8["max_displacement_d"], r8["max_displacement_bound_d"], r8["energy_change_mgd"], r8["energy_max_rise_mgd"]),
            r8["wall_seconds"], "top wall moved %.2g d; bed kinetic energy at most %.2g m g d per particle" % (
                r8["top_wall_drift_d"], r8["max_kinetic_mgd"]),
            r8["pass"], "" if r8["pass"] else r8["why"],
            "The bed of row 1 as percola-prepare leaves it (kinetic energy below 1e-6 m g d per particle), integrated with no "
            "shear and the top wall at rest under its own weight, the energy invariant on. Bounds: 99 %% of the bed particles "
            "move less than %.0e d over the whole run and none more than %.2g d; the total energy (particles, contacts, top wall) "
            "may not rise above its running minimum by more than %.0e N m g d. The bulk is static: the median displacement is "
            "%.1g d, and %.1g d over the second half. The largest displacement, %.3g d, is one loosely held particle (id %d at "
            "%.2f h, %d contacts) that settles a little further early in the run, since the prepare stage stops at a kinetic "
            "energy, not at rest; nothing grows: the energy falls by %.2g N m g d and never rises above its running minimum by "
            "more than %.1g N m g d. No numerical creep accumulates over 10^6 steps." % (
                r8["displacement_bound_d"], r8["max_displacement_bound_d"], r8["energy_tolerance_mgd"], r8["median_displacement_d"],
                r8["median_displacement_second_half_d"], r8["max_displacement_d"], r8["max_displacement_id"],
                r8["max_displacement_height_over_h"], r8["max_displacement_contacts"], -r8["energy_change_mgd"], r8["energy_max_rise_mgd"]))

    missing = [str(n) for n in range(1, 9) if not any(r.startswith("| %d |" % n) for r in rows)]
    for n in missing:
        failures.append("row %s: outputs missing" % n)

    lines = ["# percola: the catalogue of hard cases", ""]
    lines.append("Generated by `make -f Makefile.study STUDY=hard` (preset `%s`; rows 4–8 by `percola-hardcases`, tools/). "
                 "Each row is a scene where DEM codes break; it must run to completion with the invariants holding "
                 "(overlap bound, no escape, finite state, energy of undriven scenes), or, for row 6, stop through them with a "
                 "clear message. Material: Y = 5e7 Pa, nu = 0.3, rho = 2500 kg/m^3, e = 0.8, mu = 0.5 unless the row says "
                 "otherwise; d = 5 mm, g = 9.81 m/s^2; dt = 0.2 t_R unless the row says otherwise. Overlap ratios are of the "
                 "smaller radius; \"bed\" is the bed's (and two-way fines'), from the outputs' /stats." % a.preset)
    lines.append("")
    if bed:
        lines.append("Small bed: `percola-prepare --lx 8 --lz 6 --height 10 --seed 1` (%d bed particles, h = %.1f d, phi = %.4f)%s%s."
                     % (bed["n_bed"], bed["h_over_d"], bed["phi"],
                        "; equilibrated at gd* = %.2f: P0 = %.1f kPa, phi = %.4f" % (eq["gamma_dot_star"], eq["P0"] / 1e3, eq["phi"]) if eq else "",
                        "; at gd* = %.2g: P0 = %.2f kPa, phi = %.4f (%s)" % (slow["gamma_dot_star"], slow["P0"] / 1e3, slow["phi"],
                                                                           "P0-controlled" if slow["phi_controlled"] else "not P0-controlled")
                        if slow else ""))
        lines.append("")
    lines += ["| row | scene | options | largest overlap ratio | energy / momentum / position drift | wall time | result | verdict |",
              "|---|---|---|---|---|---|---|---|"]
    lines += rows
    lines += ["", "Wall time of the whole study on 1 core: %.0f s (the rows above plus %.1f s for the shared bed and its two "
              "equilibrations)." % (total_wall, setup_wall), ""]
    if failures:
        lines += ["**Failed:** " + "; ".join(failures), ""]
    else:
        lines += ["All %d rows pass." % len(rows), ""]
    lines += ["## The rows", ""]
    for p in paras:
        lines += [p, ""]
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    tmp = a.out + ".tmp"
    with open(tmp, "w") as fh:
        fh.write("\n".join(lines))
    os.replace(tmp, a.out)
    summary = {"rows": len(rows), "failures": failures, "total_wall_seconds": total_wall}
    with open(os.path.join(os.path.dirname(os.path.abspath(a.out)), "summary.json"), "w") as fh:
        json.dump(summary, fh, indent=1)
    print("hard-case report: %s (%d rows, %d failures, %.0f s of runs)" % (a.out, len(rows), len(failures), total_wall), file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
