#!/usr/bin/python3
"""Figures and report of a percola study, made from its HDF5 stage outputs only.

Writes into the study folder (each file under a temporary name, then renamed):
  fig1_vp_vs_gd.{png,pdf}        vp* against gd* per R with the low-shear model (Letter Fig. 1)
  fig2_universal.{png,pdf}       v_p/v_ps against gd' with Eq. 3; inset P_p and c2 against R (Fig. 2)
  fig3_high_shear.{png,pdf}      (a) vp*-gd*, (b) vrms*-gd* with the bed, (c) vp*-vrms* (Fig. 3)
  fig4_trapping_time.{png,pdf}   trapping time (survival tail) against gd* with a 1/gd* guide
  fig5_velocity_profiles.{png,pdf}  each equilibrated bed's mean streamwise profile against the target
  fig6_beds.{png,pdf}            side views of the equilibrated beds with their profiles
  fig7_trajectories.{png,pdf}    fine trajectories (depth against time, x-y paths) per class of shear runs
  report.md                      parameters, runs, fits, comparison with the published numbers

Run with Debian's Python (/usr/bin/python3: matplotlib, h5py, numpy). Exit status 0, or 1
with a one-line `figures.py: error: ...` on stderr (no shear file, an unreadable file).
"""

import argparse
import json
import math
import os
import sys
import textwrap
from dataclasses import dataclass, field

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
# The reader of percola's files: python/percola (installable, or used in place).
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "python"))

import matplotlib  # noqa: E402

if "MPLBACKEND" not in os.environ:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import report  # noqa: E402
from percola import h5 as percola_h5  # noqa: E402
from percola import open_run as percola_open_run  # noqa: E402
from percola.h5 import InputError, as_float, is_finite, number  # noqa: E402

PROG = "figures.py"
MARKERS = ["o", "s", "^", "D", "v", "P", "X", "*", "<", ">", "h", "p"]
GD = r"$\dot\gamma^* = \dot\gamma\sqrt{d/g}$"
VP = r"$v_p^* = -v_p/\sqrt{gd}$"
VRMS = r"$v_\mathrm{rms}^* = v_\mathrm{rms}/\sqrt{gd}$"


@dataclass
class Figure:
    name: str
    title: str
    caption: str
    notes: list = field(default_factory=list)

    @property
    def png(self):
        return self.name + ".png"

    @property
    def pdf(self):
        return self.name + ".pdf"


# ---- helpers -------------------------------------------------------------------------------


def style(study):
    """Colour and marker per group; fills open for tracer runs where the coupling varies."""
    cmap = plt.get_cmap("tab10")
    Rs = sorted({g.R for g in study.groups})
    out = {}
    for i, g in enumerate(study.groups):
        out[g.label] = dict(color=cmap(i % 10), marker=MARKERS[Rs.index(g.R) % len(MARKERS)])
    return out


def coupling_varies(study):
    return len({r.coupling for r in study.runs}) > 1


def coupling_legend(ax, study):
    """A legend entry for the open markers of tracer runs, where the coupling varies."""
    if coupling_varies(study):
        ax.plot([], [], ls="none", marker="o", mfc="white", mec="0.3", label="open: tracer coupling (filled: two-way)")


def legend(ax, **kw):
    """A legend only where something carries a label (no warning for empty panels)."""
    if ax.get_legend_handles_labels()[1]:
        ax.legend(**kw)
        return True
    return False


def positive(values):
    a = np.asarray(values, dtype=float)
    return np.isfinite(a) & (a > 0)


def errorbar(ax, x, y, yerr, st, label, study, runs=None, **kw):
    x, y = np.asarray(x, float), np.asarray(y, float)
    yerr = None if yerr is None else np.asarray(yerr, float)
    ok = positive(x) & positive(y)
    if not ok.any():
        return 0
    if yerr is not None:
        yerr = np.where(np.isfinite(yerr), yerr, 0.0)[ok]
        # On a log axis the lower bar may not cross zero.
        yerr = np.vstack([np.minimum(yerr, 0.95 * y[ok]), yerr])
    base = dict(color=st["color"], marker=st["marker"], ms=6, ls="none", capsize=2, lw=1, label=label)
    base.update(kw)
    xs, ys = x[ok], y[ok]
    if runs is not None and coupling_varies(study):
        # Tracer runs open, two-way runs filled; one legend entry per group.
        tracer = np.array([r.coupling == "tracer" for r, k in zip(runs, ok) if k])
        for sel, mfc in ((~tracer, base.get("mfc", st["color"])), (tracer, "white")):
            if sel.any():
                ax.errorbar(xs[sel], ys[sel], yerr=None if yerr is None else yerr[:, sel], **{**base, "mfc": mfc})
                base["label"] = None
    else:
        ax.errorbar(xs, ys, yerr=yerr, **base)
    return int(ok.sum())


def add_notes(fig, notes, y=-0.01, width=110):
    if not notes:
        return
    text = "\n".join(textwrap.fill(n, width, subsequent_indent="   ") for n in notes)
    fig.text(0.01, y, text, ha="left", va="top", fontsize=7.5, color="0.25")


def save(fig, directory, name):
    """PNG and PDF, each written under a temporary name and renamed into place."""
    for ext in ("png", "pdf"):
        final = os.path.join(directory, f"{name}.{ext}")
        tmp = os.path.join(directory, f".{name}.{ext}.tmp.{os.getpid()}")
        try:
            fig.savefig(tmp, format=ext, dpi=150 if ext == "png" else None, bbox_inches="tight")
            os.replace(tmp, final)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
    plt.close(fig)


def log_limits(values, pad=1.6, default=(1e-3, 1.0)):
    v = np.asarray([x for x in values if is_finite(x) and x > 0], float)
    if v.size == 0:
        return default
    return v.min() / pad, v.max() * pad


def no_data(ax, text="no data"):
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4")


def fit_note(group, node_name, what):
    """A note for a fit not made (None where it was made)."""
    if group.fit is None:
        return f"{group.display()}: {what} not drawn (group not in the fit file)"
    node = group.fit.node.sub(node_name)
    if node.fitted():
        return None
    return f"{group.display()}: {what} not fitted — {node.reason()}"


def data(node, name):
    v = node.data.get(name)
    return v if isinstance(v, np.ndarray) else None


# ---- Fig. 1 ------------------------------------------------------------------------------


def figure_vp_gd(study, directory):
    f = Figure("fig1_vp_vs_gd", "vp* against gd* with the low-shear model",
               "Scaled percolation velocity against scaled shear rate for every size ratio, with standard errors, "
               "and the fitted low-shear model (Eq. 2, c2 per R; solid over the fitted points, dashed beyond, band: "
               "c2 ± 1 sigma). Static beds (gd* = 0) cannot sit on a log axis: they are drawn in the column "
               "left of the dotted line. Points with vp* <= 0 or without passes are not drawn.")
    st = style(study)
    fig, ax = plt.subplots(figsize=(7.2, 5.2))
    sheared = [r.gamma_dot_star for r in study.runs if not r.is_static]
    lo, hi = log_limits(sheared, pad=1.5)
    x_static = lo / 2.5
    any_static = any(r.is_static and r.has_v_p and r.v_p_star > 0 for r in study.runs)
    hidden = 0
    for g in study.groups:
        s = st[g.label]
        runs = [r for r in g.sheared if r.has_v_p]
        n = errorbar(ax, [r.gamma_dot_star for r in runs], [r.v_p_star for r in runs],
                     [r.v_p_star_stderr for r in runs], s, g.display(), study, runs)
        hidden += len(g.sheared) - n
        stat = [r for r in g.static if r.has_v_p]
        ns = errorbar(ax, [x_static] * len(stat), [r.v_p_star for r in stat], [r.v_p_star_stderr for r in stat], s,
                      None if n else g.display(), study, stat, mfc="white")
        hidden += len(g.static) - ns
        if g.fit is None:
            if study.fit is not None:
                f.notes.append(fit_note(g, "low_shear", "low-shear model"))
            continue
        low = g.fit.node.sub("low_shear")
        cx, cy = data(low, "curve_gamma_dot_star"), data(low, "curve_v_p_star")
        if cx is not None and cy is not None:
            keep = cx > x_static * 1.6  # never into the static column
            cx, cy = cx[keep], cy[keep]
            xmax = as_float(low.attrs.get("gamma_dot_star_max"))
            if g.fit.free_sifting:
                ax.plot(cx, cy, color=s["color"], ls=":", lw=1.5)
                f.notes.append(f"{g.display()}: P_p = 1 (free sifting) — dotted line vp* = c1 = {report.fmt(cy[0], 3)}, no c2")
            else:
                inside = cx <= xmax * (1 + 1e-9) if is_finite(xmax) else np.ones_like(cx, bool)
                ax.plot(cx[inside], cy[inside], color=s["color"], lw=1.6)
                ax.plot(cx[~inside], cy[~inside], color=s["color"], lw=1.0, ls="--", alpha=0.7)
                lo_b, hi_b = data(low, "curve_v_p_star_lower"), data(low, "curve_v_p_star_upper")
                if lo_b is not None and hi_b is not None and len(lo_b) == len(keep):
                    ax.fill_between(cx, lo_b[keep], hi_b[keep], color=s["color"], alpha=0.15, lw=0)
        if not low.fitted() and not g.fit.free_sifting:
            f.notes.append(fit_note(g, "low_shear", "low-shear model"))
    if study.fit is None:
        f.notes.append("no fit file: data only, no model curves")
    if hidden:
        f.notes.append(f"{hidden} point(s) with vp* <= 0, NaN or no passes are not drawn (log axis)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    if any_static:
        ax.set_xlim(x_static / 1.8, hi)
        ax.axvline(x_static * 1.6, color="0.5", ls=":", lw=1)
        ax.text(x_static, 1.0, "static\n" + r"($\dot\gamma^* = 0$)", transform=ax.get_xaxis_transform(), ha="center", va="bottom",
                fontsize=8, color="0.3")
        ax.plot([], [], ls="none", marker="o", mfc="white", mec="0.3", label=r"open, left column: static bed ($\dot\gamma^* = 0$)")
    else:
        ax.set_xlim(lo, hi)
    if not study.runs or not any(r.has_v_p for r in study.runs):
        no_data(ax)
    ax.plot([], [], color="0.3", lw=1.6, label="low-shear model (Eq. 2), fitted c2")
    coupling_legend(ax, study)
    ax.set_xlabel(GD)
    ax.set_ylabel(VP)
    ax.set_title(f"{study.name}: percolation velocity")
    legend(ax, fontsize=8, loc="best")
    ax.grid(True, which="major", alpha=0.3)
    add_notes(fig, [n for n in f.notes if n])
    f.notes = [n for n in f.notes if n]
    save(fig, directory, f.name)
    return f


# ---- Fig. 2 ------------------------------------------------------------------------------


def figure_universal(study, directory):
    f = Figure("fig2_universal", "v_p/v_ps against gd' with the universal curve",
               "Percolation velocity scaled by the untrapped static-bed velocity, v_p/v_ps = vp*/c1, against the "
               "rescaled shear rate gd' = -C gd* (1/C = c1 c2 ln P_p), with Eq. 3, v_p/v_ps = gd'(1 - exp(-1/gd')). "
               "Free-sifting groups (P_p = 1) have gd' = infinity and are drawn at the right edge. "
               "Inset: P_p (left axis) and the fitted c2 (right axis) against R.")
    st = style(study)
    fig, ax = plt.subplots(figsize=(7.2, 5.2))
    fit = study.fit
    if fit is not None and "universal" in fit.root.groups:
        ux, uy = data(fit.root.sub("universal"), "gamma_dot_prime"), data(fit.root.sub("universal"), "v_p_prime")
    else:
        ux = np.logspace(-3, 3, 301)
        uy = ux * -np.expm1(-1 / ux)
    xs, free = [], []
    for g in study.groups:
        if g.fit is None:
            continue
        low = g.fit.node.sub("low_shear")
        gp, vp, ve = data(low, "gamma_dot_prime"), data(low, "v_p_prime"), data(low, "v_p_prime_stderr")
        if vp is None:
            f.notes.append(fit_note(g, "low_shear", "rescaling") or f"{g.display()}: no rescaled data in the fit file")
            continue
        if gp is None:
            free.append((g, vp, ve))
            continue
        xs.extend(gp.tolist())
        errorbar(ax, gp, vp, ve, st[g.label], g.display(), study)
    lo, hi = log_limits(xs + [1e-2, 1e1], pad=2.0)
    x_inf = hi * 1.5
    for g, vp, ve in free:
        s = st[g.label]
        errorbar(ax, np.full(len(vp), x_inf), vp, ve, s, f"{g.display()} " + r"($P_p = 1$, $\dot\gamma' = \infty$)", study, marker=">")
    if free:
        ax.axvline(hi * 1.15, color="0.5", ls=":", lw=1)
        ax.text(x_inf, 1.01, r"$\dot\gamma' = \infty$", transform=ax.get_xaxis_transform(), ha="center", va="bottom", fontsize=8, color="0.3")
    sel = (ux >= lo) & (ux <= hi * 1.1)
    ax.plot(ux[sel], uy[sel], color="red", lw=1.8, label=r"Eq. 3: $\dot\gamma'\,(1 - e^{-1/\dot\gamma'})$")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(lo, x_inf * 1.6 if free else hi)
    if fit is None:
        f.notes.append("no fit file: C is unknown, no data can be rescaled; the curve alone is shown")
        no_data(ax, "no fit file")
    elif not xs and not free:
        no_data(ax, "no low-shear fit made")
    ax.set_xlabel(r"$\dot\gamma' = -C\,\dot\gamma^*$")
    ax.set_ylabel(r"$v_p / v_{p,s} = v_p^* / c_1$")
    ax.set_title(f"{study.name}: universal form of the low-shear model")
    legend(ax, fontsize=8, loc="lower right")
    ax.grid(True, which="major", alpha=0.3)

    # Inset: P_p and c2 against R.
    ins = ax.inset_axes([0.07, 0.64, 0.22, 0.25])
    tables = report.plain_throats(study) or study.throats
    for t in tables[:1]:
        ins.plot(t.R, t.P_p, color="0.6", lw=1, zorder=1)
    Rs, Pp, c2R, c2, c2e = [], [], [], [], []
    if fit is not None:
        for g in fit.groups:
            if g.passing_probability is not None:
                Rs.append(g.key[0])
                Pp.append(g.passing_probability)
            p = g.node.sub("low_shear").param("c2")
            if g.node.sub("low_shear").fitted() and p:
                c2R.append(g.key[0])
                c2.append(p[0])
                c2e.append(report.study_error(p))
    if not Rs and tables:
        Rs = [g.R for g in study.groups if tables[0].at(g.R) is not None]
        Pp = [tables[0].at(R) for R in Rs]
    ins.plot(Rs, Pp, "ko", ms=4, zorder=2)
    ins.set_xlabel("R", fontsize=7, labelpad=1)
    ins.set_ylabel(r"$P_p$", fontsize=7, labelpad=1)
    ins.set_ylim(0, 1.05)
    ins.tick_params(labelsize=6)
    twin = ins.twinx()
    if c2:
        twin.errorbar(c2R, c2, yerr=c2e, fmt="^", color="red", ms=4, capsize=2, lw=1)
        top = max(v + (e if is_finite(e) else 0) for v, e in zip(c2, c2e))
        twin.set_ylim(0, 1.3 * top if top > 0 else 1)
    else:
        twin.text(0.5, 0.5, "no c2 fitted", transform=twin.transAxes, ha="center", fontsize=6, color="red")
    twin.set_ylabel(r"$c_2$", fontsize=7, color="red", labelpad=1)
    twin.tick_params(labelsize=6, colors="red")
    add_notes(fig, f.notes)
    save(fig, directory, f.name)
    return f


# ---- Fig. 3 ------------------------------------------------------------------------------


def figure_high_shear(study, directory):
    law_vrms = report.fluctuation_law(study)
    f = Figure("fig3_high_shear", "high-shear laws: vp*, vrms* and gd*",
               "(a) vp* against gd* with the fitted vp* = A_R gd*^-a (gd* >= 0.4); (b) vrms* of the fines against gd*, "
               "with the bed particles' vrms* (crosses) and the fitted vrms* = D_R gd*^s (gd* >= 0.4); "
               "(c) vp* against vrms* with the fitted vp* = B_R vrms*^-b (vrms* >= 0.4), coloured by the bed-fine "
               "restitution where it varies. Static runs are not shown.")
    st = style(study)
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(15.5, 4.9))
    fit = study.fit
    joint = {}
    for node_name, name in (("high_shear_rate", "a"), ("high_shear_fluctuation", "b")):
        node = fit.root.sub(node_name) if fit is not None else percola_h5.Node()
        p = node.param(name) if node.fitted() else None
        joint[name] = p
        if fit is None:
            continue
        if p is None:
            f.notes.append(f"({'a' if name == 'a' else 'c'}) {node.attrs.get('law', node_name)} not fitted — {node.reason()}")
    if fit is None:
        f.notes.append("no fit file: (a) and (c) show data only")

    # (a)
    for g in study.groups:
        runs = [r for r in g.sheared if r.has_v_p]
        errorbar(a, [r.gamma_dot_star for r in runs], [r.v_p_star for r in runs], [r.v_p_star_stderr for r in runs],
                 st[g.label], g.display(), study, runs)
        if g.fit is not None and joint["a"] is not None:
            node = g.fit.node.sub("high_shear_rate")
            cx, cy = data(node, "curve_gamma_dot_star"), data(node, "curve_v_p_star")
            if cx is not None and cy is not None:
                a.plot(cx, cy, color=st[g.label]["color"], lw=1.4)
            elif not node.fitted():
                f.notes.append(f"(a) {g.display()}: A_R not fitted — {node.reason()}")
    if joint["a"] is not None:
        a.plot([], [], color="0.3", lw=1.4, label=r"$A_R\,\dot\gamma^{*\,-a}$" + f", a = {report.fmt_pm(joint['a'][0], report.study_error(joint['a']))}")
    a.axvline(0.4, color="0.6", ls=":", lw=1)
    a.set_xlabel(GD)
    a.set_ylabel(VP)
    a.set_title("(a)")

    # (b)
    bed_x, bed_y = [], []
    for g in study.groups:
        runs = [r for r in g.sheared if is_finite(r.v_rms_star)]
        errorbar(b, [r.gamma_dot_star for r in runs], [r.v_rms_star for r in runs], [r.v_rms_star_stderr for r in runs],
                 st[g.label], g.display(), study, runs)
        for r in g.sheared:
            bed_x.append(r.gamma_dot_star)
            bed_y.append(r.v_rms_bed_scaled)
        if law_vrms.fitted and g.label in law_vrms.prefactors:
            xs = [r.gamma_dot_star for r in runs if r.gamma_dot_star >= 0.4]
            gx = np.logspace(math.log10(0.4), math.log10(2 * max(xs)), 50)
            b.plot(gx, law_vrms.prefactors[g.label][0] * gx ** law_vrms.exponent, color=st[g.label]["color"], lw=1.4)
    ok = positive(bed_x) & positive(bed_y)
    if ok.any():
        b.plot(np.asarray(bed_x)[ok], np.asarray(bed_y)[ok], "x", color="red", ms=6, label="bed particles")
    else:
        f.notes.append("(b) the bed particles' vrms* is not recorded in the shear files")
    if law_vrms.fitted:
        b.plot([], [], color="0.3", lw=1.4,
               label=r"$D_R\,\dot\gamma^{*\,s}$" + f", s = {report.fmt_pm(law_vrms.exponent, max(law_vrms.exponent_stderr, law_vrms.exponent_stderr_scaled))}")
    else:
        f.notes.append(f"(b) vrms* = D_R gd*^s not fitted — {law_vrms.reason}")
    b.axvline(0.4, color="0.6", ls=":", lw=1)
    b.set_xlabel(GD)
    b.set_ylabel(VRMS)
    b.set_title("(b)")

    # (c)
    es = [r.restitution_bed_fine for r in study.runs if not r.is_static]
    e_varies = len({number(e) for e in es if is_finite(e)}) > 1
    norm = plt.Normalize(min(es), max(es)) if e_varies else None
    cmap = plt.get_cmap("viridis")
    for g in study.groups:
        runs = [r for r in g.sheared if r.has_v_p and is_finite(r.v_rms_star)]
        s = dict(st[g.label])
        if e_varies:
            s["color"] = cmap(norm(g.key[3]))
        errorbar(c, [r.v_rms_star for r in runs], [r.v_p_star for r in runs], [r.v_p_star_stderr for r in runs],
                 s, g.display(), study, runs)
        if g.fit is not None and joint["b"] is not None:
            node = g.fit.node.sub("high_shear_fluctuation")
            cx, cy = data(node, "curve_v_rms_star"), data(node, "curve_v_p_star")
            if cx is not None and cy is not None:
                c.plot(cx, cy, color=s["color"], lw=1.4)
            elif not node.fitted():
                f.notes.append(f"(c) {g.display()}: B_R not fitted — {node.reason()}")
    if joint["b"] is not None:
        c.plot([], [], color="0.3", lw=1.4, label=r"$B_R\,v_\mathrm{rms}^{*\,-b}$" + f", b = {report.fmt_pm(joint['b'][0], report.study_error(joint['b']))}")
    if e_varies:
        sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
        fig.colorbar(sm, ax=c, label="bed–fine restitution e")
    c.axvline(0.4, color="0.6", ls=":", lw=1)
    c.set_xlabel(VRMS)
    c.set_ylabel(VP)
    c.set_title("(c)")
    for ax in (a, b, c):
        coupling_legend(ax, study)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.grid(True, which="major", alpha=0.3)
        if not any(r.has_v_p or is_finite(r.v_rms_star) for r in study.runs if not r.is_static):
            no_data(ax)
        legend(ax, fontsize=7, loc="best")
    fig.suptitle(f"{study.name}: high-shear regime", y=1.01)
    fig.tight_layout()
    add_notes(fig, f.notes, width=170)
    save(fig, directory, f.name)
    return f


# ---- Fig. 4 ------------------------------------------------------------------------------


def figure_trapping(study, directory):
    f = Figure("fig4_trapping_time", "trapping time against gd*",
               "Trapping time of the fines in units of sqrt(d/g), t_trap* = t_trap sqrt(g/d): the tail time of the "
               "trapped durations beyond the detector's cutoff, which the detector's window does not set; against gd* per "
               "group (errors: standard error of the mean where the durations are stored), with a 1/gd* guide line "
               "(the low-shear model's rearrangement time t_b = c2/gamma_dot scales so) and, where c2 was fitted, "
               "the model's t_b* = c2/gd*. Static runs (gd* = 0) are not shown.")
    st = style(study)
    fig, ax = plt.subplots(figsize=(7.2, 5.2))
    xs, prods = [], []
    for g in study.groups:
        pts = [(r.gamma_dot_star, *r.trap_time_scaled) for r in g.sheared]
        pts = [p for p in pts if is_finite(p[1]) and p[1] > 0 and p[0] > 0]
        if not pts:
            if g.sheared:
                f.notes.append(f"{g.display()}: no trapping time recorded (no fine was trapped, or NaN)")
            continue
        x, t, e = map(np.asarray, zip(*pts))
        errorbar(ax, x, t, e, st[g.label], g.display(), study)
        xs.extend(x.tolist())
        prods.extend((x * t).tolist())
        if g.fit is not None:
            low = g.fit.node.sub("low_shear")
            p = low.param("c2") if low.fitted() else None
            if p is not None:
                gx = np.logspace(math.log10(min(x) / 1.5), math.log10(max(x) * 1.5), 50)
                ax.plot(gx, p[0] / gx, color=st[g.label]["color"], lw=1.2, ls="--")
    if xs:
        lo, hi = log_limits(xs, pad=1.5)
        gx = np.logspace(math.log10(lo), math.log10(hi), 50)
        ax.plot(gx, math.exp(np.mean(np.log(prods))) / gx, color="black", lw=1.2, ls=":", label=r"guide $\propto 1/\dot\gamma^*$")
        if any(g.fit is not None and g.fit.node.sub("low_shear").fitted() for g in study.groups):
            ax.plot([], [], color="0.3", lw=1.2, ls="--", label=r"low-shear fit: $t_b^* = c_2/\dot\gamma^*$")
        ax.set_xscale("log")
        ax.set_yscale("log")
        legend(ax, fontsize=8, loc="best")
    else:
        ax.set_xscale("log")
        ax.set_yscale("log")
        no_data(ax, "no trapping times recorded")
    ax.set_xlabel(GD)
    ax.set_ylabel(r"$t_\mathrm{trap}^* = t_\mathrm{trap}\sqrt{g/d}$")
    ax.set_title(f"{study.name}: trapping time (survival tail)")
    ax.grid(True, which="major", alpha=0.3)
    add_notes(fig, f.notes)
    save(fig, directory, f.name)
    return f


# ---- Fig. 5 ------------------------------------------------------------------------------


def figure_profiles(study, directory):
    f = Figure("fig5_velocity_profiles", "mean streamwise velocity profiles of the equilibrated beds",
               "Each equilibrated bed's streamwise velocity v_x(y), averaged over its verification, scaled by the top "
               "wall's speed gamma_dot h, against y/h; the line is the prescribed linear profile and the shaded band "
               "the measurement band; slabs with a bed volume fraction below 0.05 (next to the walls, no centre) are left "
               "out. The legend gives gd*, the control and the profile's linearity error (the largest deviation "
               "inside the band, in units of gamma_dot h).")
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    beds = sorted(study.beds, key=lambda b: b.file.num("gamma_dot_star"))
    cmap = plt.get_cmap("viridis")
    drawn = 0
    for i, b in enumerate(beds):
        y, vx = b.profiles.get("y"), b.profiles.get("vx")
        s = b.file
        gd, h = s.num("gamma_dot"), s.num("h")
        if y is None or vx is None or not (gd > 0 and h > 0):
            f.notes.append(f"{os.path.basename(b.path)}: no velocity profile stored")
            continue
        label = (f"gd* = {report.fmt(s.num('gamma_dot_star'), 3)}, {report.control_label(s).split(' (')[0]}, "
                 f"error {report.fmt(s.num('profile_linearity_error'), 2)}")
        # Bins that hold no bed-particle centre (phi ~ 0 next to the walls) have no velocity.
        phi = b.profiles.get("phi")
        keep = np.ones(len(y), bool) if phi is None else np.asarray(phi) > 0.05
        ax.plot(np.asarray(vx)[keep] / (gd * h), np.asarray(y)[keep] / h, marker="o", ms=3, lw=1.2,
                color=cmap(i / max(1, len(beds) - 1)), label=label)
        drawn += 1
    ax.plot([0, 1], [0, 1], color="black", lw=1, ls="--", label="linear profile")
    if beds:
        lo, hi = beds[0].file.num("band_low"), beds[0].file.num("band_high")
        if is_finite(lo) and is_finite(hi):
            ax.axhspan(lo, hi, color="0.9", zorder=0)
    if not drawn:
        no_data(ax, "no equilibrated bed with a profile")
    ax.set_xlabel(r"$v_x / (\dot\gamma h)$")
    ax.set_ylabel(r"$y / h$")
    ax.set_xlim(-0.05, 1.05)
    ax.set_ylim(0, 1)
    ax.set_title(f"{study.name}: streamwise velocity profiles")
    ax.grid(True, alpha=0.3)
    legend(ax, fontsize=7, loc="upper left")
    add_notes(fig, f.notes)
    save(fig, directory, f.name)
    return f


# ---- Fig. 6 ------------------------------------------------------------------------------


def figure_beds(study, directory):
    f = Figure("fig6_beds", "side views of the equilibrated beds",
               "For each equilibrated bed (one row, ascending gd*): left, a side view (x-y) of the spheres that cut "
               "the plane z = Lz/2, each drawn as its section by that plane, bed particles coloured by their streamwise velocity v_x / (gamma_dot h) of the final state, "
               "wall particles grey; right, the bed's mean profile v_x(y) over its verification against the "
               "prescribed line gamma_dot y (dashed), in the same colours, the measurement band shaded.")
    beds = sorted(study.beds, key=lambda b: b.file.num("gamma_dot_star"))
    n = max(1, len(beds))
    fig, axes = plt.subplots(n, 2, figsize=(8.0, 3.1 * n + 0.8), squeeze=False, layout="constrained",
                             gridspec_kw={"width_ratios": [1.6, 1]})
    cmap = plt.get_cmap("coolwarm")
    norm = plt.Normalize(0, 1)
    for row, b in zip(axes, beds):
        a, p = row
        s, P = b.file, b.particles
        gd, h = s.num("gamma_dot"), s.num("h")
        title = f"gd* = {report.fmt(s.num('gamma_dot_star'), 3)}, P0 = {report.fmt(s.num('P0'), 4)} Pa, phi = {report.fmt(s.num('phi'), 3)}"
        if not P or not (gd > 0 and h > 0) or not is_finite(P.get("Lz", float("nan"))):
            no_data(a, "no particles stored")
            f.notes.append(f"{os.path.basename(b.path)}: no particles or no shear rate")
        else:
            z0 = 0.5 * P["Lz"]
            dz = P["position"][:, 2] - z0
            dz -= P["Lz"] * np.round(dz / P["Lz"])
            cut = np.abs(dz) < P["radius"]  # the sphere crosses the slice's mid-plane
            sec = np.sqrt(np.maximum(P["radius"][cut] ** 2 - dz[cut] ** 2, 0.0))
            x, y = P["position"][cut, 0] % P["Lx"], P["position"][cut, 1] - P["y_bottom"]
            bed = P["kind"][cut] == 0 if P["kind"] is not None else np.ones(len(x), bool)
            colours = [cmap(norm(v)) if bb else (0.6, 0.6, 0.6, 1.0)
                       for v, bb in zip(P["velocity"][cut, 0] / (gd * h), bed)]
            from matplotlib.collections import PatchCollection
            from matplotlib.patches import Circle
            a.add_collection(PatchCollection([Circle((xi, yi), ri) for xi, yi, ri in zip(x, y, sec)],
                                             facecolor=colours, edgecolor="0.2", linewidth=0.2))
            a.set_xlim(0, P["Lx"])
            a.set_ylim(-float(P["radius"].max()), h + float(P["radius"].max()))
            a.set_aspect("equal")
            a.set_xlabel("x (m)")
            a.set_ylabel("y (m)")
        a.set_title(title, fontsize=8.5, loc="left")
        y, vx, phi = b.profiles.get("y"), b.profiles.get("vx"), b.profiles.get("phi")
        if y is not None and vx is not None and gd > 0 and h > 0:
            keep = np.ones(len(y), bool) if phi is None else np.asarray(phi) > 0.05
            u = np.asarray(vx)[keep] / (gd * h)
            p.scatter(u, np.asarray(y)[keep] / h, c=cmap(norm(u)), s=14, edgecolor="0.2", linewidth=0.3, zorder=3)
            p.plot([0, 1], [0, 1], color="black", lw=1, ls="--")
            lo, hi = s.num("band_low"), s.num("band_high")
            if is_finite(lo) and is_finite(hi):
                p.axhspan(lo, hi, color="0.9", zorder=0)
        else:
            no_data(p, "no profile")
        p.set_xlim(-0.05, 1.05)
        p.set_ylim(0, 1)
        p.set_xlabel(r"$v_x / (\dot\gamma h)$")
        p.set_ylabel(r"$y / h$")
        p.grid(True, alpha=0.3)
    if not beds:
        no_data(axes[0][0], "no equilibrated bed")
        no_data(axes[0][1], "")
        f.notes.append("no equilibrated bed among the inputs")
    fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=axes, location="bottom", shrink=0.6, aspect=40,
                 label=r"$v_x / (\dot\gamma h)$ of the bed particles (walls grey)")
    add_notes(fig, f.notes)
    save(fig, directory, f.name)
    return f


# ---- Fig. 7 ------------------------------------------------------------------------------

TRAJECTORY_FINES = 3  # fines drawn per run


def trajectory_run(group):
    """The group's sheared run at its middle gd* among those with a trajectory, or None."""
    with_frames = []
    for r in group.sheared:
        run = percola_open_run(r.path)
        # (A compact record, scripts/records.py, keeps the trajectory but not the final state.)
        if run.trajectory and run.trajectory.get("frames", 0) > 1 and "position" in run.particles:
            with_frames.append((r, run))
    return with_frames[len(with_frames) // 2] if with_frames else None


def first_passes(t, d, Lx):
    """For slots 0 .. TRAJECTORY_FINES-1: the frames of the pass each held at the first frame, as
    (time since that pass's first frame, depth below its first height, x, y) arrays, split into
    segments where x wraps around the periodic box."""
    out = []
    time, pos, passes = t["time"], t["fine_position"], t["fine_pass"]
    for k in range(min(TRAJECTORY_FINES, pos.shape[1])):
        same = passes[:, k] == passes[0, k]
        n = len(same) if same.all() else int(np.argmin(same))
        if n < 2:
            continue
        x, y = pos[:n, k, 0] % Lx, pos[:n, k, 1]
        out.append((k, time[:n] - time[0], (y[0] - y) / d, x, y))
    return out


def figure_trajectories(study, directory):
    f = Figure("fig7_trajectories", "fine trajectories",
               f"For each class of shear runs (one row per R; its run at the middle gd* of those that record a "
               f"trajectory, percola-shear --trajectory-every): left, the depth below the insertion height, in d, of "
               f"the first {TRAJECTORY_FINES} fines' first passes against t* = t sqrt(g/d), the measurement band "
               f"shaded; right, their paths in the x-y plane over the spheres of the run's final state that cut the "
               f"plane z of the first fine's insertion (sections, grey), x wrapped into the periodic box.")
    rows = []
    for g in study.groups:
        picked = trajectory_run(g)
        if picked is None:
            f.notes.append(f"{g.display(unicode=False)}: no shear run with a trajectory and its final state")
        else:
            rows.append((g, *picked))
    n = max(1, len(rows))
    fig, axes = plt.subplots(n, 2, figsize=(8.0, 3.0 * n + 0.4), squeeze=False, layout="constrained",
                             gridspec_kw={"width_ratios": [1, 1.4]})
    colours = plt.get_cmap("tab10")
    for (a, p), (g, r, run) in zip(axes, rows):
        t, P = run.trajectory, run.particles
        d, gval = r.file.num("d"), r.file.num("g")
        scale = math.sqrt(gval / d)
        h = P["y_top"] - P["y_bottom"]
        passes = first_passes(t, d, P["Lx"])
        for k, tt, depth, x, y in passes:
            a.plot(tt * scale, depth, lw=1.1, color=colours(k), label=f"fine {k}")
            breaks = np.flatnonzero(np.abs(np.diff(x)) > 0.5 * P["Lx"]) + 1
            for seg_x, seg_y in zip(np.split(x, breaks), np.split(y - P["y_bottom"], breaks)):
                p.plot(seg_x, seg_y, lw=1.0, color=colours(k))
            p.plot(x[:1], y[:1] - P["y_bottom"], "o", ms=4, color=colours(k))
        lo, hi = as_float(run.config.get("band-low")), as_float(run.config.get("band-high"))
        if passes and is_finite(lo) and is_finite(hi):
            y0 = passes[0][4][0] - P["y_bottom"]
            a.axhspan((y0 - hi * h) / d, (y0 - lo * h) / d, color="0.9", zorder=0)
        a.invert_yaxis()
        a.set_xlabel(r"$t\sqrt{g/d}$ since insertion")
        a.set_ylabel("depth below insertion / d")
        a.set_title(f"{g.display(unicode=False)}, gd* = {report.fmt(r.gamma_dot_star, 3)}, {r.coupling}",
                    fontsize=8.5, loc="left")
        a.grid(True, alpha=0.3)
        if passes:
            legend(a, fontsize=7, loc="lower left")
            z0 = t["fine_position"][0, 0, 2]
            dz = P["position"][:, 2] - z0
            dz -= P["Lz"] * np.round(dz / P["Lz"])
            cut = np.abs(dz) < P["radius"]
            sec = np.sqrt(np.maximum(P["radius"][cut] ** 2 - dz[cut] ** 2, 0.0))
            from matplotlib.collections import PatchCollection
            from matplotlib.patches import Circle
            p.add_collection(PatchCollection(
                [Circle((xi % P["Lx"], yi - P["y_bottom"]), ri) for xi, yi, ri in
                 zip(P["position"][cut, 0], P["position"][cut, 1], sec)],
                facecolor="0.85", edgecolor="0.5", linewidth=0.2, zorder=0))
        else:
            no_data(a, "no pass of two frames")
        p.set_xlim(0, P["Lx"])
        p.set_ylim(-float(P["radius"].max()), h + float(P["radius"].max()))
        p.set_aspect("equal")
        p.set_xlabel("x (m)")
        p.set_ylabel("y above the bottom plane (m)")
    if not rows:
        no_data(axes[0][0], "no shear run with a trajectory")
        no_data(axes[0][1], "")
    add_notes(fig, f.notes)
    save(fig, directory, f.name)
    return f


# ---- command line ------------------------------------------------------------------------------


def write_atomic(path, text):
    tmp = os.path.join(os.path.dirname(path) or ".", f".{os.path.basename(path)}.tmp.{os.getpid()}")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def parse_args(argv):
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Figures (PNG and PDF) and report.md of a percola study, made from its HDF5 stage outputs "
                    "only, written into --study-dir. Scaled variables: gd* = gamma_dot sqrt(d/g), "
                    "vp* = -v_p/sqrt(g d), vrms* = v_rms/sqrt(g d). A named file that does not exist is left out "
                    "and listed in the report; a file that cannot be read is an error.",
        epilog="Writes into --study-dir: fig1_vp_vs_gd, fig2_universal, fig3_high_shear, "
               "fig4_trapping_time, fig5_velocity_profiles, fig6_beds and fig7_trajectories (each .png and .pdf) and report.md, each under a temporary name and then "
               "renamed. Exit status 0, or 1 with one line 'figures.py: error: ...' on stderr.")
    p.add_argument("--study-dir", required=True, help="study folder (results/<study>); the outputs go here")
    p.add_argument("--study-name", help="name shown in titles and the report (default: the folder's name)")
    p.add_argument("--shear", nargs="*", default=[], metavar="FILE", help="shear-stage outputs (at least one must exist)")
    p.add_argument("--throats", nargs="*", default=[], metavar="FILE", help="throats-stage outputs")
    p.add_argument("--equilibrate", nargs="*", default=[], metavar="FILE", help="equilibrate-stage outputs")
    p.add_argument("--fit", metavar="FILE", help="fit-stage output (percola-fit --out); without it no model curves")
    p.add_argument("--plan", metavar="FILE", help="the study's a-priori plan (scripts/plan.py --json), compared with the runs' costs")
    p.add_argument("--preset", metavar="FILE", help="the study's preset (pipelines/<name>.mk), quoted in the report")
    return p.parse_args(argv)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        directory = args.study_dir
        if not os.path.isdir(directory):
            raise InputError(f"--study-dir {directory}: no such folder")
        name = args.study_name or os.path.basename(os.path.normpath(directory))
        study = percola_h5.load_study(name, directory, args.shear, args.throats, args.equilibrate, args.fit, args.preset)
        for role, path in study.missing:
            print(f"{PROG}: warning: {role} file {path} does not exist; left out", file=sys.stderr)
        figures = [figure_vp_gd(study, directory), figure_universal(study, directory),
                   figure_high_shear(study, directory), figure_trapping(study, directory),
                   figure_profiles(study, directory), figure_beds(study, directory),
                   figure_trajectories(study, directory)]
        plan_rows = None
        if args.plan and os.path.isfile(args.plan):
            with open(args.plan) as f:
                plan_rows = json.load(f).get("rows")
        text, _ = report.build_report(study, figures, plan_rows)
        write_atomic(os.path.join(directory, "report.md"), text)
    except InputError as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 1
    except OSError as e:
        print(f"{PROG}: error: {e.filename or ''}: {e.strerror or e}", file=sys.stderr)
        return 1
    print(f"{PROG}: wrote {len(figures)} figures (PNG, PDF) and report.md in {directory}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
