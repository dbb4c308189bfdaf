"""The study report (report.md): parameters, runs, beds, pore throats, fitted parameters and
the comparison with the published numbers (docs/model.md, section Published results).

Used by scripts/figures.py, which writes the figures and then this report; everything
here reads the Study that python/percola/h5.py loaded from the HDF5 files.

The comparison rule: a published number agrees when |this study - published| <= 2 sigma,
sigma^2 = sigma_study^2 + sigma_published^2. sigma_study is the larger of the unscaled and
the chi2-scaled standard error of a fitted parameter (the binomial error of a facet
fraction, the standard error of a mean); the published numbers carry no error bars, so
sigma_published is half a unit of their last quoted digit (0.17 -> 0.005) and 0 for the
exact laws (exponents a = b = 1).
"""

import math
import os
import re
import sys
from dataclasses import dataclass

import numpy as np

# The reader of percola's files: python/percola (installable, or used in place).
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "python"))
from percola.h5 import NAN, as_float, is_finite, number, same_value  # noqa: E402

AGREES, DISAGREES = "agrees", "disagrees"


# ---- numbers -------------------------------------------------------------------------------


def fmt(v, digits=4):
    if v is None or not is_finite(float(v)):
        return "—"
    return "%.*g" % (digits, v)


def fmt_pm(v, err, digits=2):
    """value ± error, the value rounded to the error's last significant digit."""
    if v is None or not is_finite(v):
        return "—"
    if err is None or not is_finite(err) or err <= 0:
        return fmt(v) + (" ± 0" if err == 0 else "")
    decimals = max(0, digits - 1 - int(math.floor(math.log10(err))))
    if decimals > 8 or abs(v) >= 1e5 or (v != 0 and abs(v) < 1e-4):
        return "%.3g ± %.2g" % (v, err)
    return "%.*f ± %.*f" % (decimals, v, decimals, err)


def study_error(param):
    """The error quoted for a fitted (value, stderr, stderr_scaled): the larger of the two."""
    _, err, scaled = param
    errs = [e for e in (err, scaled) if is_finite(e)]
    return max(errs) if errs else NAN


def published_error(text):
    """Half a unit of the last quoted digit of a published number written as text."""
    if "." not in text:
        return 0.5
    return 0.5 * 10.0 ** (-len(text.split(".")[1]))


# ---- the fines' fluctuation law vrms* = D_R gd*^s, as percola-fit fits it ----------------


@dataclass
class PowerLaw:
    fitted: bool
    reason: str = ""
    exponent: float = NAN
    exponent_stderr: float = NAN
    exponent_stderr_scaled: float = NAN
    prefactors: dict = None  # group label -> (value, stderr)
    chi2_red: float = NAN
    n_points: int = 0
    x_min: float = 0.4


def fluctuation_law(study):
    """vrms* = D_R gd*^s for gd* >= 0.4 (docs/model.md, "Fitted models"), read from the fit
    file's /fluctuation_rate (s) and each group's fluctuation_rate (D_R)."""
    fit = study.fit
    if fit is None:
        return PowerLaw(False, "no fit file")
    node = fit.root.sub("fluctuation_rate")
    x_min = as_float(node.attrs.get("range_min"), 0.4)
    n = int(as_float(node.attrs.get("n_points"), 0))
    if not node.attrs:
        return PowerLaw(False, "the fit file has no vrms* = D_R gd*^s fit (made by an older percola-fit)", x_min=x_min)
    if not node.fitted() or node.param("s") is None:
        return PowerLaw(False, node.reason(), n_points=n, x_min=x_min)
    v, e, es = node.param("s")
    pref = {}
    for g in fit.groups:
        p = g.node.sub("fluctuation_rate").param("D")
        if p is not None:
            pref[g.label] = (p[0], p[1])
    return PowerLaw(True, exponent=v, exponent_stderr=e, exponent_stderr_scaled=es, prefactors=pref,
                    chi2_red=as_float(node.attrs.get("chi2_red")), n_points=n, x_min=x_min)


# ---- the comparison with the published numbers --------------------------------------------


@dataclass
class Comparison:
    quantity: str
    published: str
    value: str
    verdict: str
    note: str = ""


def not_measured(reason):
    return "not measured in this study (" + reason + ")"


def verdict(value, sigma_study, published, sigma_published):
    sigma = math.hypot(sigma_study if is_finite(sigma_study) else 0.0, sigma_published)
    return AGREES if abs(value - published) <= 2 * sigma else DISAGREES


def group_at(study, R):
    """The group at this R with the most runs (the study's default d, g, e)."""
    cands = [g for g in study.groups if same_value(g.R, R)]
    return max(cands, key=lambda g: len(g.runs)) if cands else None


def plain_throats(study):
    return [t for t in study.throats if t.triangulation == "delaunay"]


def throats_definition(t):
    """The constriction definition a throats file's /P_p table follows ("tangent" or
    "in-facet"); None for files written before the stage recorded it."""
    d = t.file.summary.get("constriction")
    return str(d) if d is not None else None


def passing_probability_of(t, R, definition="tangent"):
    """P_p(R) of one throats file under one constriction definition: the stage's
    P_p_tangent_<R> / P_p_in_facet_<R> attribute, else its /P_p table where the table follows
    that definition (a file that does not record its definition counts as tangent); None
    when the file has no such number."""
    prefix = "P_p_" + definition.replace("-", "_") + "_"
    for key, value in t.file.summary.items():
        if key.startswith(prefix):
            try:
                r = float(key[len(prefix):])
            except ValueError:
                continue
            if same_value(r, R) and is_finite(as_float(value)):
                return as_float(value)
    table = throats_definition(t)
    if table == definition or (table is None and definition == "tangent"):
        return t.at(R)
    return None


def passing_probability_at(study, R, definition="tangent"):
    """Mean P_p(R) over the plain-Delaunay throats files, under one constriction definition,
    its error (binomial and the spread between files) and a note; or (None, reason)."""
    tables = plain_throats(study)
    if not study.throats:
        return None, "no throats-stage file"
    if not tables:
        return None, "no plain-Delaunay throats file (only " + ", ".join(sorted({t.triangulation for t in study.throats})) + ")"
    # P_p is nearly shear-independent only for gd* <~ 0.1 (docs/model.md, section Published results): prefer the beds sheared so.
    slow = [t for t in tables if study.bed_for(t.source) is not None
            and study.bed_for(t.source).file.num("gamma_dot_star") <= 0.1]
    tables = slow or tables
    values, variances = [], []
    for t in tables:
        p = passing_probability_of(t, R, definition)
        if p is None:
            continue
        values.append(p)
        variances.append(p * (1 - p) / t.n_facets if t.n_facets > 0 else NAN)
    if not values and any(t.at(R) is not None for t in tables):
        return None, f"no {definition} P_p in the throats files"
    if not values:
        lo = min(t.R[0] for t in tables)
        hi = max(t.R[-1] for t in tables)
        return None, f"R = {number(R)} outside the throats tables' R range [{number(lo)}, {number(hi)}]"
    n = len(values)
    mean = float(np.mean(values))
    var = float(np.nanmean(variances)) / n if any(is_finite(v) for v in variances) else 0.0
    if n > 1:
        var += float(np.var(values, ddof=1)) / n
    phis = []
    for t in tables:
        bed = study.bed_for(t.source)
        if bed is not None and is_finite(bed.file.num("phi")):
            phis.append(bed.file.num("phi"))
    if phis:
        note = "bed phi = " + (fmt(phis[0], 3) if len(phis) == 1 else f"{fmt(min(phis), 3)}–{fmt(max(phis), 3)}")
    else:
        note = "bed phi unknown (its equilibrate file is not among the inputs)"
    note += f"; {n} throats file(s)" + (", beds at gd* <= 0.1" if slow else "")
    return (mean, math.sqrt(var)), note


def comparisons(study, law_vrms):
    rows = []
    fit = study.fit
    no_fit = "no fit file" if fit is None else None

    # P_p at R = 2 and R = 6 (plain Delaunay, phi = 0.58), with the tangent constriction (the
    # literature's); the in-facet one beside it, where the throats files hold it.
    for R, pub in ((2, "0.17"), (6, "0.93")):
        q = f"P_p(R = {R}) at phi = 0.58 (plain Delaunay, tangent constriction)"
        got, note = passing_probability_at(study, R, "tangent")
        if got is None:
            rows.append(Comparison(q, pub, "—", not_measured(note)))
        else:
            v, e = got
            other, _ = passing_probability_at(study, R, "in-facet")
            value = fmt_pm(v, e) if e > 0 else fmt(v)
            if other is not None:
                value += f" (in-facet: {fmt_pm(other[0], other[1]) if other[1] > 0 else fmt(other[0])})"
            if any(throats_definition(t) is None for t in plain_throats(study)):
                note += "; a throats file without a recorded constriction definition is taken as tangent"
            rows.append(Comparison(q, pub, value, verdict(v, e, float(pub), published_error(pub)), note))

    # Free sifting: R_t and P_p = 1 above 6.5.
    tables = plain_throats(study) or study.throats
    if not tables:
        rows.append(Comparison("free-sifting threshold R_t", "≈ 6.5", "—", not_measured("no throats-stage file")))
        rows.append(Comparison("P_p = 1 (free sifting) for R > 6.5", "1", "—", not_measured("no throats-stage file")))
    else:
        # The practical threshold, the R at which P_p reaches 0.99 (tangent where recorded),
        # beside R_t = d / the smallest open constriction, an extreme value.
        def practical(t):
            v = t.file.num("R_at_P_p_0.99_tangent")
            return v if is_finite(v) else t.file.num("R_at_P_p_0.99")
        rts = [practical(t) for t in tables if is_finite(practical(t))]
        extremes = [t.file.num("R_t") for t in tables if is_finite(t.file.num("R_t"))]
        if rts:
            rt = float(np.mean(rts))
            err = float(np.std(rts, ddof=1) / math.sqrt(len(rts))) if len(rts) > 1 else 0.0
            note = f"R at P_p = 0.99; {len(rts)} throats file(s)"
            if extremes:
                note += f"; d / smallest open constriction: {fmt(float(np.mean(extremes)), 3)}"
            note += static_hold_note(study)
            rows.append(Comparison("free-sifting threshold R_t", "≈ 6.5", fmt_pm(rt, err) if err > 0 else fmt(rt, 3),
                                   verdict(rt, err, 6.5, published_error("6.5")), note))
        else:
            rows.append(Comparison("free-sifting threshold R_t", "≈ 6.5", "—",
                                   not_measured("R at P_p = 0.99 not recorded in the throats files")))
        above = sorted({float(R) for t in tables for R in t.R if R > 6.5})
        if not above:
            rows.append(Comparison("P_p = 1 (free sifting) for R > 6.5", "1", "—",
                                   not_measured("the throats tables hold no R > 6.5")))
        for R in above:
            got, note = passing_probability_at(study, R) if plain_throats(study) else (None, "")
            if got is None:
                vals = [t.at(R) for t in tables if t.at(R) is not None]
                got = (float(np.mean(vals)), 0.0)
                note = tables[0].triangulation + " triangulation"
            v, e = got
            rows.append(Comparison(f"P_p(R = {number(R)}) (free sifting: 1)", "1", fmt(v, 4),
                                   AGREES if v == 1.0 or verdict(v, e, 1.0, 0.0) == AGREES else DISAGREES, note))

    # Peaks of vp*(gd*).
    for R, pub in ((2, "0.14"), (6.5, "0.03")):
        q = f"gd* of the peak of vp*, R = {number(R)}"
        g = group_at(study, R)
        if g is None:
            rows.append(Comparison(q, pub, "—", not_measured(f"no runs at R = {number(R)}")))
        elif no_fit:
            rows.append(Comparison(q, pub, "—", not_measured(no_fit)))
        elif g.fit is None:
            rows.append(Comparison(q, pub, "—", not_measured(f"R = {g.label} is not in the fit file")))
        else:
            peak = g.fit.node.sub("peak")
            if peak.fitted() and peak.param("gamma_dot_star"):
                p = peak.param("gamma_dot_star")
                e = study_error(p)
                rows.append(Comparison(q, pub, fmt_pm(p[0], e), verdict(p[0], e, float(pub), published_error(pub)),
                                       f"parabola in ln gd*; measured maximum at gd* = {fmt(as_float(peak.attrs.get('measured_gamma_dot_star')), 3)}"))
            else:
                rows.append(Comparison(q, pub, "—", not_measured("peak not fitted: " + peak.reason())))

    # High-shear exponents.
    for name, node_name, q, rng in (
        ("a", "high_shear_rate", "exponent a of vp* ∝ gd*^-a", "gd* >= 0.4"),
        ("b", "high_shear_fluctuation", "exponent b of vp* ∝ vrms*^-b", "vrms* >= 0.4"),
    ):
        if no_fit:
            rows.append(Comparison(q, "1", "—", not_measured(no_fit)))
            continue
        node = fit.root.sub(node_name)
        if node.fitted() and node.param(name):
            p = node.param(name)
            e = study_error(p)
            rng = f"{node.attrs.get('law', '')}, range >= {fmt(as_float(node.attrs.get('range_min')), 3)}"
            rows.append(Comparison(q, "1", fmt_pm(p[0], e), verdict(p[0], e, 1.0, 0.0),
                                   f"{rng}; {int(as_float(node.attrs.get('n_points'), 0))} points; the transit reads "
                                   "above the bulk drift by the band bias, which grows with gd* (section High shear)"))
        else:
            rows.append(Comparison(q, "1", "—", not_measured("not fitted: " + node.reason())))

    q = "exponent s of vrms* ∝ gd*^s (gd* >= 0.4)"
    if law_vrms.fitted:
        e = max(law_vrms.exponent_stderr, law_vrms.exponent_stderr_scaled if is_finite(law_vrms.exponent_stderr_scaled) else 0)
        rows.append(Comparison(q, "1", fmt_pm(law_vrms.exponent, e), verdict(law_vrms.exponent, e, 1.0, 0.0),
                               f"percola-fit (weighted least squares, one exponent for all R); {law_vrms.n_points} points"))
    else:
        rows.append(Comparison(q, "1", "—", not_measured(law_vrms.reason)))

    rows.extend(bulk_drift_exponents(study))
    rows.append(monotonic_in_R(study))
    rows.append(c2_decreasing(study))
    rows.append(collapse_onto_eq3(study))
    rows.extend(static_c1(study))
    rows.append(scaling_with_d_and_g(study))
    rows.append(fine_density_effect(study))
    rows.append(restitution_on_fluctuation_law(study))
    return rows


# Defaults of percola-shear (docs/model.md): the base runs that the variants are set against.
DEFAULT_RESTITUTION, DEFAULT_FINE_DENSITY = 0.8, 2500.0


def same_or_both_unknown(a, b):
    return (not is_finite(a) and not is_finite(b)) or (is_finite(a) and is_finite(b) and same_value(a, b))


def default_density(x):
    """The default fine density, or none recorded (older files)."""
    return not is_finite(x) or same_value(x, DEFAULT_FINE_DENSITY)


def static_hold_note(study):
    """The static beds' evidence on the threshold: per R, the fraction of the ended passes held
    in closed pores (docs/model.md, "Held fines"); '' without static runs that record it."""
    parts = []
    for R in sorted({float(r.R) for r in study.runs if r.is_static}):
        runs = [r for r in study.runs if r.is_static and float(r.R) == R and is_finite(r.n_held)]
        held = sum(int(r.n_held) for r in runs)
        ended = held + sum(max(0, r.n_passes) for r in runs)
        if ended > 0:
            parts.append(f"R = {fmt(R, 3)}: {held} of {ended}")
    return "; static beds, fines held of those ended: " + ", ".join(parts) if parts else ""


def base_runs(study):
    """The runs of the study's default d, g, bed-fine restitution and fine density (those of
    its largest group of equal d and g), sheared and with a drift."""
    runs = [r for r in study.runs if not r.is_static]
    if not runs:
        return []
    dg = max({(number(r.d), number(r.g)) for r in runs},
             key=lambda k: sum(1 for r in runs if (number(r.d), number(r.g)) == k))
    return [r for r in runs if (number(r.d), number(r.g)) == dg
            and same_value(r.restitution_bed_fine, DEFAULT_RESTITUTION)
            and default_density(r.fine_density)]


def joint_power_law(points):
    """y = A_k x^-e with one exponent for all classes k, by weighted least squares in ln y
    (sigma of ln y = sigma_y / y): (e, stderr, stderr scaled by sqrt(chi2_red), chi2_red, n),
    or None with fewer than 2 points in some class or no spread of x."""
    pts = [(k, x, y, sy) for k, x, y, sy in points if x > 0 and y > 0 and is_finite(sy) and sy > 0]
    pts = [p for p in pts if sum(1 for q in pts if q[0] == p[0]) >= 2]
    classes = sorted({k for k, *_ in pts})
    if not classes or len(pts) <= len(classes):
        return None
    A = np.zeros((len(pts), len(classes) + 1))
    b = np.zeros(len(pts))
    for i, (k, x, y, sy) in enumerate(pts):
        w = y / sy
        A[i, classes.index(k)] = w
        A[i, -1] = -math.log(x) * w
        b[i] = math.log(y) * w
    if all(len({x for k2, x, _, _ in pts if k2 == k}) < 2 for k in classes):
        return None
    coef, *_ = np.linalg.lstsq(A, b, rcond=None)
    cov = np.linalg.inv(A.T @ A)
    chi2 = float(np.sum((A @ coef - b) ** 2))
    dof = len(pts) - len(classes) - 1
    chi2_red = chi2 / dof if dof > 0 else NAN
    e = float(math.sqrt(cov[-1, -1]))
    return float(coef[-1]), e, e * math.sqrt(chi2_red) if is_finite(chi2_red) else NAN, chi2_red, len(pts)


def bulk_drift_exponents(study):
    """vd* against gd* and vrms* for gd* >= 0.4 (vrms* >= 0.4), from the bulk drift v_d of each
    run (docs/model.md, "Measurements"); the fit file's a and b are those of the transit v_p."""
    rows = []
    runs = [r for r in base_runs(study) if is_finite(r.v_d_star) and is_finite(r.v_d_star_stderr)]
    for q, xname, lo in (("bulk drift: exponent a of vd* ∝ gd*^-a (gd* >= 0.4)", "gamma_dot_star", 0.4),
                         ("bulk drift: exponent b of vd* ∝ vrms*^-b (vrms* >= 0.4)", "v_rms_star", 0.4)):
        pts = [(number(r.R), getattr(r, xname), r.v_d_star, r.v_d_star_stderr) for r in runs
               if r.gamma_dot_star >= 0.4 and getattr(r, xname) >= lo]
        law = joint_power_law(pts)
        if law is None:
            rows.append(Comparison(q, "1", "—", not_measured("fewer than 2 runs with a bulk drift at some R in the range")))
            continue
        v, e, es, chi2_red, n = law
        err = max(e, es) if is_finite(es) else e
        rows.append(Comparison(q, "1", fmt_pm(v, err), verdict(v, err, 1.0, 0.0),
                               f"one exponent, a prefactor per R; {n} points; chi2_red = {fmt(chi2_red, 3)}"
                               + ("; error scaled by sqrt(chi2_red)" if err > e else "")))
    return rows


def low_shear_groups(study):
    """(group, c2 (value, stderr), C, data) of the fit's groups at the default d, g and e whose
    low-shear fit (Eq. 2) was made."""
    out = []
    base = {id(r) for r in base_runs(study)}
    for g in study.groups:
        if g.fit is None or not any(id(r) in base for r in g.runs):
            continue
        low = g.fit.node.sub("low_shear")
        c2, C = low.param("c2"), low.param("C")
        if low.fitted() and c2 is not None and C is not None and all(is_finite(x) for x in c2[:2]):
            out.append((g, c2, C, g.fit.node.sub("data")))
    return out


def c2_decreasing(study):
    q = "c2 decreases with R (below the threshold)"
    fits = low_shear_groups(study)
    if len(fits) < 2:
        return Comparison(q, "decreasing", "—", not_measured(f"low-shear fits at {len(fits)} R; 2 or more needed"))
    R = np.array([g.R for g, *_ in fits])
    c2 = np.array([c[0] for _, c, *_ in fits])
    w = 1 / np.array([max(c[1], 1e-12) for _, c, *_ in fits]) ** 2
    A = np.vstack([np.ones_like(R), R]).T * np.sqrt(w)[:, None]
    coef, *_ = np.linalg.lstsq(A, c2 * np.sqrt(w), rcond=None)
    cov = np.linalg.inv(A.T @ A)
    slope, err = float(coef[1]), float(math.sqrt(cov[1, 1]))
    chi2 = float(np.sum((A @ coef - c2 * np.sqrt(w)) ** 2))
    if len(fits) > 2 and chi2 / (len(fits) - 2) > 1:
        err *= math.sqrt(chi2 / (len(fits) - 2))
    values = ", ".join(f"{number(r)}: {fmt_pm(c[0], c[1])}" for r, (_, c, *_) in zip(R, fits))
    verdict_text = AGREES if slope + 2 * err < 0 else DISAGREES
    how = "decreasing by more than 2 sigma" if slope + 2 * err < 0 else (
        "increasing" if slope - 2 * err > 0 else "slope within 2 sigma of 0: not shown")
    return Comparison(q, "decreasing", f"dc2/dR = {fmt_pm(slope, err)}", verdict_text,
                      f"weighted straight line through c2(R) ({values}); {how}")


def chi2_survival(x, k):
    """P(chi2_k > x) by the Wilson-Hilferty cube-root normal approximation (at p = 0.01 within
    0.0003 of the exact value for k = 1 to 100)."""
    z = ((x / k) ** (1 / 3) - (1 - 2 / (9 * k))) / math.sqrt(2 / (9 * k))
    return 0.5 * math.erfc(z / math.sqrt(2))


def collapse_onto_eq3(study):
    """The low-shear points of every R rescaled by its fitted C: v_p/v_ps = vp*/c1 against
    gd' = -C gd*, against Eq. 3, v' = gd' (1 - exp(-1/gd')). chi2 over all R, one C per R fitted."""
    q = "collapse of the low-shear points onto Eq. 3 (chi2_red over all R)"
    fits = low_shear_groups(study)
    chi2, n = 0.0, 0
    for g, c2, C, data in fits:
        c1 = 0.09 * math.sqrt(g.R)
        gd, vp, ve, used = (data.data.get(k) for k in ("gamma_dot_star", "v_p_star", "v_p_star_stderr", "used_low_shear"))
        if gd is None or vp is None or ve is None or used is None:
            continue
        for x, y, sy, u in zip(np.ravel(gd), np.ravel(vp), np.ravel(ve), np.ravel(used)):
            if not u or not (x > 0) or not (sy > 0):
                continue
            xp = -C[0] * x
            chi2 += ((y / c1 - xp * -math.expm1(-1 / xp)) / (sy / c1)) ** 2
            n += 1
    dof = n - len(fits)
    if not fits or dof < 1:
        return Comparison(q, "one curve", "—", not_measured(f"{n} low-shear points in {len(fits)} fitted R; more points than R needed"))
    p = chi2_survival(chi2, dof)
    return Comparison(q, "one curve", f"chi2_red = {fmt(chi2 / dof, 3)} ({dof} dof, p = {fmt(p, 2)})",
                      AGREES if p > 0.01 else DISAGREES,
                      f"{n} points at {len(fits)} R, each R's C from percola-fit; agreement: p > 0.01")


def restitution_on_fluctuation_law(study):
    """Runs at another bed-fine restitution (gd* >= 0.4) against the default restitution's
    vp* = B_R vrms*^-b at the same R (the fit file's high_shear_fluctuation)."""
    q = "restitution points on the vp* ∝ 1/vrms* law of their R"
    fit = study.fit
    runs = [r for r in study.runs if not r.is_static and r.has_v_p and r.gamma_dot_star >= 0.4
            and is_finite(r.restitution_bed_fine) and not same_value(r.restitution_bed_fine, DEFAULT_RESTITUTION)]
    if not runs:
        return Comparison(q, "on the law", "—", not_measured("no runs at another bed-fine restitution at gd* >= 0.4"))
    if fit is None:
        return Comparison(q, "on the law", "—", not_measured("no fit file"))
    node = fit.root.sub("high_shear_fluctuation")
    b = node.param("b")
    if not node.fitted() or b is None:
        return Comparison(q, "on the law", "—", not_measured("vp* = B_R vrms*^-b not fitted"))
    checked, bad, worst = 0, [], 0.0
    for r in runs:
        ref = next((g for g in study.groups if same_value(g.R, r.R) and same_value(g.key[1], r.d)
                    and same_value(g.key[2], r.g) and same_value(g.key[3], DEFAULT_RESTITUTION)
                    and same_or_both_unknown(g.key[4], r.fine_density)), None)
        if ref is None or ref.fit is None:
            continue
        B = ref.fit.node.sub("high_shear_fluctuation").param("B")
        if B is None or not is_finite(B[0]):
            continue
        model = B[0] * r.v_rms_star ** -b[0]
        pull = (r.v_p_star - model) / r.v_p_star_stderr
        checked += 1
        worst = max(worst, abs(pull))
        if abs(pull) > 2:
            bad.append(f"e = {number(r.restitution_bed_fine)}, R = {number(r.R)}, gd* = {fmt(r.gamma_dot_star, 3)}: {pull:+.1f} sigma")
    if checked == 0:
        return Comparison(q, "on the law", "—", not_measured("no B_R fitted at the R of the restitution runs"))
    return Comparison(q, "on the law", f"{checked - len(bad)} of {checked} within 2 sigma (the farthest {worst:.1f} sigma)",
                      AGREES if not bad else DISAGREES,
                      "pull = (vp* - B_R vrms*^-b) / its error, B_R and b from the default restitution's fit"
                      + ("; " + "; ".join(bad[:3]) if bad else ""))


def levels(runs, tol=1e-3):
    """Runs bucketed by gd* (relative tolerance tol; gd* = 0 its own level)."""
    out = []
    for r in sorted(runs, key=lambda r: r.gamma_dot_star):
        x = r.gamma_dot_star
        if out and (x == out[-1][0] == 0 or (x > 0 and out[-1][0] > 0 and abs(x - out[-1][0]) <= tol * x)):
            out[-1][1].append(r)
        else:
            out.append((x, [r]))
    return out


def monotonic_in_R(study):
    q = "vp* grows monotonically with R at every gd*"
    # Compare only runs that differ in R alone (the default d, g, e of the study).
    by_rest = {}
    for r in study.runs:
        if r.has_v_p and is_finite(r.v_p_star_stderr):
            k = next((k for k in by_rest if all(same_value(a, b) for a, b in zip(k, r.key[1:]))), r.key[1:])
            by_rest.setdefault(k, []).append(r)
    checked, violations = 0, []
    for runs in by_rest.values():
        for gd, rs in levels(runs):
            Rs = sorted({r.R for r in rs})
            if len(Rs) < 2:
                continue
            checked += 1
            # Mean vp* per R at this level.
            per_R = []
            for R in Rs:
                pts = [r for r in rs if same_value(r.R, R)]
                w = [1 / r.v_p_star_stderr ** 2 if r.v_p_star_stderr > 0 else 0 for r in pts]
                if sum(w) > 0:
                    v = sum(wi * r.v_p_star for wi, r in zip(w, pts)) / sum(w)
                    e = 1 / math.sqrt(sum(w))
                else:
                    v, e = float(np.mean([r.v_p_star for r in pts])), 0.0
                per_R.append((R, v, e))
            for (R1, v1, e1), (R2, v2, e2) in zip(per_R, per_R[1:]):
                if v2 < v1 - 2 * math.hypot(e1, e2):
                    violations.append(f"gd* = {fmt(gd, 3)}: vp*(R = {number(R2)}) = {fmt_pm(v2, e2)} < vp*(R = {number(R1)}) = {fmt_pm(v1, e1)}")
    if checked == 0:
        return Comparison(q, "monotonic", "—", not_measured("no gd* has runs at two or more R"))
    if violations:
        return Comparison(q, "monotonic", f"{checked - len(set(v.split(':')[0] for v in violations))} of {checked} gd* levels ordered",
                          DISAGREES, "; ".join(violations[:3]) + (" …" if len(violations) > 3 else ""))
    return Comparison(q, "monotonic", f"{checked} of {checked} gd* levels ordered", AGREES,
                      "pairs of neighbouring R compared within 2 sigma")


def static_c1(study):
    q = "static free-sifting vp* = c1 = 0.09 sqrt(R)"
    rows = []
    for g in study.groups:
        free = g.fit.free_sifting if g.fit is not None else None
        if free is None:
            tables = plain_throats(study) or study.throats
            vals = [t.at(g.R) for t in tables if t.at(g.R) is not None]
            free = bool(vals) and min(vals) == 1.0
        if not free:
            continue
        pts = [r for r in g.static if r.has_v_p and is_finite(r.v_p_star_stderr) and r.v_p_star_stderr > 0]
        if not pts:
            continue
        w = [1 / r.v_p_star_stderr ** 2 for r in pts]
        v = sum(wi * r.v_p_star for wi, r in zip(w, pts)) / sum(w)
        e = 1 / math.sqrt(sum(w))
        c1 = 0.09 * math.sqrt(g.R)
        note = f"{len(pts)} static run(s), P_p = 1"
        held = [(int(r.n_held), int(r.n_held + r.n_passes)) for r in pts if is_finite(r.n_held) and r.n_held > 0]
        if held:  # docs/model.md, "Held fines"
            note += f"; {sum(h for h, _ in held)} of {sum(n for _, n in held)} fines held in closed pores, left out of vp*"
        rows.append(Comparison(f"{q}, {g.display()}", f"{c1:.4f}", fmt_pm(v, e),
                               verdict(v, e, c1, 0.005 * math.sqrt(g.R)), note))
    if not rows:
        rows.append(Comparison(q, "0.09 sqrt(R)", "—", not_measured("no static run (gd* = 0, with passes) at a free-sifting R")))
    return rows


def data(node, name):
    v = node.data.get(name)
    return np.asarray(v, dtype=float).ravel() if isinstance(v, np.ndarray) else None


def scaling_with_d_and_g(study):
    """Runs at another d or g against the default d and g at the same R: the run at the same gd*
    where there is one, else the default's low-shear fit (Eq. 2 with its c2; vp* = c1 where
    P_p = 1) within the fitted range of gd*."""
    q = "vp* unchanged by d (2.5–15 mm) and g (4.9–29 m/s²) at fixed R, gd*"
    base = base_runs(study)
    if not base:
        return Comparison(q, "unchanged", "—", not_measured("no sheared runs"))
    d0, g0 = base[0].d, base[0].g
    others = [r for r in study.runs if not r.is_static and r.has_v_p and is_finite(r.v_p_star_stderr)
              and same_value(r.restitution_bed_fine, DEFAULT_RESTITUTION)
              and not (same_value(r.d, d0) and same_value(r.g, g0))]
    checked, bad, by_curve = 0, [], 0
    for r in others:
        same = [b for b in base if same_value(b.R, r.R) and b.has_v_p and is_finite(b.v_p_star_stderr)
                and abs(b.gamma_dot_star - r.gamma_dot_star) <= 1e-3 * r.gamma_dot_star]
        if same:
            ref, sigma = same[0].v_p_star, math.hypot(r.v_p_star_stderr, same[0].v_p_star_stderr)
        else:
            grp = next((g for g in study.groups if same_value(g.R, r.R) and same_value(g.key[1], d0)
                        and same_value(g.key[2], g0) and same_value(g.key[3], DEFAULT_RESTITUTION)
                        and default_density(g.key[4])), None)
            low = grp.fit.node.sub("low_shear") if grp is not None and grp.fit is not None else None
            if low is None:
                continue
            if grp.fit.free_sifting:
                ref = 0.09 * math.sqrt(r.R)
            else:
                x, y = data(low, "curve_gamma_dot_star"), data(low, "curve_v_p_star")
                top = as_float(low.attrs.get("gamma_dot_star_max"))
                if not low.fitted() or x is None or y is None or (is_finite(top) and r.gamma_dot_star > top * 1.001):
                    continue
                ref = float(np.exp(np.interp(math.log(r.gamma_dot_star), np.log(x), np.log(y))))
            sigma = r.v_p_star_stderr
            by_curve += 1
        checked += 1
        if abs(r.v_p_star - ref) > 2 * sigma:
            bad.append(f"R = {number(r.R)}, d = {number(r.d)} m, g = {number(r.g)}: {(r.v_p_star - ref) / sigma:+.1f} sigma")
    if checked == 0:
        return Comparison(q, "unchanged", "—", not_measured(
            "no run at another d or g with a run or a low-shear fit of the default d and g to compare with"))
    return Comparison(q, "unchanged", f"{checked - len(bad)} of {checked} within 2 sigma", AGREES if not bad else DISAGREES,
                      f"{checked - by_curve} against a run at the same gd*, {by_curve} against the default's low-shear fit"
                      + ("; " + "; ".join(bad[:3]) if bad else ""))


def fine_density_effect(study):
    q = "fine density over two decades changes v_rms by < 7 %"
    changes = []
    keyed = {}
    for r in study.runs:
        if is_finite(r.v_rms) and r.v_rms > 0:
            keyed.setdefault(tuple(number(x) for x in r.key[:4]), []).append(r)  # all but the density
    for runs in keyed.values():
        for gd, rs in levels(runs):
            dens = sorted({r.fine_density for r in rs if is_finite(r.fine_density)})
            if len(dens) < 2:
                continue
            v = [r.v_rms for r in rs]
            e = [r.v_rms_star_stderr * r.velocity_scale for r in rs]
            lo, hi = int(np.argmin(v)), int(np.argmax(v))
            change = (v[hi] - v[lo]) / v[lo]
            err = math.hypot(e[hi] / v[lo], v[hi] * e[lo] / v[lo] ** 2) if all(is_finite(x) for x in e) else 0.0
            changes.append((change, err, rs[0].R, gd, dens[-1] / dens[0]))
    if not changes:
        return Comparison(q, "< 7 %", "—", not_measured("the fine density is not varied at a common R and gd*"))
    worst = max(changes, key=lambda c: c[0])
    ok = all(c[0] - 2 * c[1] < 0.07 for c in changes)
    return Comparison(q, "< 7 %", f"largest change {100 * worst[0]:.1f} ± {100 * worst[1]:.1f} %",
                      AGREES if ok else DISAGREES,
                      f"worst at R = {number(worst[2])}, gd* = {fmt(worst[3], 3)} (density ratio {fmt(worst[4], 3)}); {len(changes)} set(s)")


# ---- Markdown ------------------------------------------------------------------------------


def cell(text):
    s = str(text).replace("|", "\\|").replace("\n", " ").strip()
    return s if s else "—"


def table(header, rows):
    out = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        out.append("| " + " | ".join(cell(c) for c in row) + " |")
    return "\n".join(out) + "\n"


def distinct(values):
    seen = []
    for v in values:
        if v not in seen:
            seen.append(v)
    return seen


def values_text(values, formatter=lambda v: fmt(v, 4)):
    vs = distinct([v for v in values if not (isinstance(v, float) and math.isnan(v))])
    if not vs:
        return "not recorded"
    return ", ".join(formatter(v) if isinstance(v, float) else str(v) for v in vs)


def parameters_section(study):
    lines = ["## Study parameters\n"]
    runs = study.runs
    d = distinct(number(r.d) for r in runs)
    rows = []
    box_file = study.first_with("box")
    if box_file is not None:
        b = box_file.box
        dd = as_float(b.get("d", runs[0].d))
        h = as_float(b.get("y_top", NAN)) - as_float(b.get("y_bottom", NAN))
        rows.append(("box Lx × Lz (periodic)", f"{fmt(as_float(b.get('Lx')) / dd, 4)} d × {fmt(as_float(b.get('Lz')) / dd, 4)} d "
                     f"({fmt(as_float(b.get('Lx')), 4)} m × {fmt(as_float(b.get('Lz')), 4)} m)", os.path.basename(box_file.path)))
        if is_finite(h):
            rows.append(("gap h between the wall planes", f"{fmt(h / dd, 4)} d", os.path.basename(box_file.path) + " (/box)"))
    else:
        rows.append(("box", "not recorded (no input file holds a /box group)", "—"))
    rows.append(("bed diameter d", ", ".join(f"{x} m" for x in d), "shear /summary"))
    rows.append(("gravity g", values_text([r.g for r in runs]) + " m/s²", "shear /summary"))
    mat_file = study.first_with("material")
    if mat_file is not None:
        m = mat_file.material
        rows.append(("Young's modulus Y (bed)", fmt(as_float(m.get("youngs_modulus_bed"))) + " Pa", os.path.basename(mat_file.path) + " (/material)"))
        rows.append(("Poisson ratio nu (bed)", fmt(as_float(m.get("poisson_bed"))), os.path.basename(mat_file.path) + " (/material)"))
        rows.append(("density bed / fine", f"{fmt(as_float(m.get('density_bed')))} / {fmt(as_float(m.get('density_fine')))} kg/m³",
                     os.path.basename(mat_file.path) + " (/material)"))
        for pair in ("bed_bed", "bed_fine", "wall_bed", "wall_fine"):
            e, mu = as_float(m.get("restitution_" + pair)), as_float(m.get("friction_" + pair))
            rows.append((f"restitution e / friction mu, {pair.replace('_', '–')}", f"{fmt(e)} / {fmt(mu)}",
                         os.path.basename(mat_file.path) + " (/material)"))
    else:
        rows.append(("material (Y, nu, e, mu)", "not recorded (no input file holds a /material group)", "—"))
    rows.append(("bed–fine restitution (shear runs)", values_text([r.restitution_bed_fine for r in runs]), "shear /summary"))
    rows.append(("fine density (shear runs)", values_text([r.fine_density for r in runs]) + " kg/m³", "shear /summary"))
    rows.append(("size ratios R", values_text(sorted({r.R for r in runs}), number), "shear /summary"))
    rows.append(("shear rates gd*", values_text(sorted({r.gamma_dot_star for r in runs}), lambda v: fmt(v, 3)), "shear /summary"))
    rows.append(("coupling", values_text([r.coupling for r in runs]), "shear /summary"))
    rows.append(("profile control", values_text([run_control_label(r.file).split(" (")[0] for r in runs], str),
                 "shear /summary"))
    rows.append(("timestep fraction of the Rayleigh time", values_text([r.dt_fraction for r in runs]), "shear /summary"))
    dtb, dtf = [r.dt_bed for r in runs if is_finite(r.dt_bed)], [r.dt_fine for r in runs if is_finite(r.dt_fine)]
    if dtb:
        rows.append(("timestep bed / fine", f"{fmt(min(dtb), 3)}–{fmt(max(dtb), 3)} s / " +
                     (f"{fmt(min(dtf), 3)}–{fmt(max(dtf), 3)} s" if dtf else "not recorded"), "shear /summary"))
    passes = [r.n_passes for r in runs]
    rows.append(("fine passes per run", f"{min(passes)}–{max(passes)} (total {sum(p for p in passes if p > 0)})", "shear /summary"))
    params_file = study.first_with("params")
    if params_file is not None and "integrator" in params_file.params:
        rows.append(("integrator", str(params_file.params["integrator"]), os.path.basename(params_file.path) + " (/params)"))
    versions = distinct([r.file.percola_version for r in runs] + [t.file.percola_version for t in study.throats]
                        + [b.file.percola_version for b in study.beds] + ([study.fit.file.percola_version] if study.fit else []))
    rows.append(("percola version", ", ".join(versions), "root attribute"))
    rows.append(("files read", f"{len(runs)} shear, {len(study.beds)} equilibrate, {len(study.throats)} throats, "
                 f"{1 if study.fit else 0} fit", "—"))
    lines.append(table(("parameter", "value", "from"), rows))

    # The shear configuration: what every run shares, and which keys vary.
    configs = [r.file.config for r in runs]
    keys = distinct(k for c in configs for k in c)
    shared, varying = [], []
    for k in keys:
        vals = distinct(c.get(k, "(absent)") for c in configs)
        if k.split(".")[-1] in ("in", "out", "config", "threads", "quiet"):
            continue
        (shared if len(vals) == 1 else varying).append((k, vals))
    if shared:
        lines.append("\nConfiguration shared by every shear run (`config` root attribute):\n")
        lines.append(table(("option", "value"), [(k, v[0] if v[0] != "" else '""') for k, v in shared]))
    if varying:
        lines.append("\nOptions that differ between shear runs: " + ", ".join(f"`{k}` ({len(v)} values)" for k, v in varying) + ".\n")
    return "\n".join(lines)


MIN_PASSES_FOR_TRANSIT = 100  # the precision stop's least passes (lib/percolation/measurement.hpp)


def uses_depth_slope(r):
    """A sheared run whose passes outlast it: fewer passes than a precision look needs, most of its
    insertions still open at the end, and a mean-depth slope in its summary."""
    return (not r.is_static and 0 <= r.n_passes < MIN_PASSES_FOR_TRANSIT and is_finite(r.n_inserted)
            and r.n_passes < 0.5 * r.n_inserted and is_finite(r.v_depth_star) and is_finite(r.v_depth_star_stderr))


def runs_section(study):
    rows = []
    for g in study.groups:
        for r in g.runs:
            t, terr = r.trap_time_scaled
            vp = fmt_pm(r.v_p_star, r.v_p_star_stderr) if r.has_v_p else ("n/a (no passes)" if r.n_passes == 0 else "n/a (NaN)")
            vrms = fmt_pm(r.v_rms_star, r.v_rms_star_stderr) if is_finite(r.v_rms_star) else "n/a"
            vd = fmt_pm(r.v_d_star, r.v_d_star_stderr) if is_finite(r.v_d_star) else "n/a"
            if uses_depth_slope(r):
                vd = fmt_pm(r.v_depth_star, r.v_depth_star_stderr) + " (depth slope)"
            label = str(r.file.summary.get("trapping", ""))
            trap = (fmt_pm(t, terr) if is_finite(t) else label if label in ("none beyond the window",
                    "too few events beyond the cutoff") else "n/a")
            rows.append((
                g.display(), "0 (static)" if r.is_static else fmt(r.gamma_dot_star, 4), fmt(r.P0, 4), fmt(r.phi, 4), vd, vp,
                fmt(r.D_y_star, 3) if is_finite(r.D_y_star) else "n/a", fmt(r.Pe, 3) if is_finite(r.Pe) else "n/a", vrms,
                fmt(r.v_rms_bed_scaled, 3), r.n_passes, trap, r.coupling,
                run_control_label(r.file), fmt(r.wall_seconds, 4), os.path.basename(r.path),
            ))
    text = ["## Runs\n",
            "One row per shear-stage file. vd* = -v_d / sqrt(g d), the bulk drift (slope of the fines' lagged "
            "displacements); vp* = -v_p / sqrt(g d), the Letter-comparable band-transit velocity, which reads high by "
            "about 1 / (1 - (1 - exp(-Pe)) / Pe); D_y* = D_y / (d sqrt(g d)), the fines' vertical diffusivity; "
            "Pe = |v_d| L / D_y over the band height L; vrms* = v_rms / sqrt(g d) (fines), "
            "vrms*_bed the same for bed particles; t_trap* = trapping time × sqrt(g/d), the tail time of the trapped "
            "durations beyond the detector's cutoff, in the frame of the fine's cage (docs/model.md, \"Trapping time\"; "
            "\"none beyond the window\" where fewer than 10 fines stay trapped beyond the cutoff asked for); "
            "errors are standard errors.\n",
            table(("group", "gd*", "P0 (Pa)", "phi", "vd*", "vp* (transit)", "D_y*", "Pe", "vrms*", "vrms*_bed", "passes",
                   "t_trap*", "coupling", "control (force ratio)", "wall (s)", "file"), rows)]
    slope = [r for r in study.runs if uses_depth_slope(r)]
    if slope:
        text.append(f"\n{len(slope)} run(s) ended with fewer than {MIN_PASSES_FOR_TRANSIT} passes and most of their "
                    "insertions still open at the end, their passes outlasting the run: their vd* is the mean-depth slope, the slope of the open passes' mean depth below the insertion "
                    "height against their age (docs/model.md, \"Measurements\"), fitted over the ages "
                    + ", ".join(f"{fmt(r.depth_fit_from, 3)}–{fmt(r.depth_fit_to, 3)} s ({os.path.basename(r.path)})"
                                for r in slope) + "; the fits do not use it.\n")
    no_passes = [r for r in study.runs if not r.has_v_p]
    if no_passes:
        text.append(f"\n{len(no_passes)} run(s) have no percolation velocity (no fine crossed the band, or vp* is NaN); "
                    "they appear in the table but in no figure or fit: "
                    + ", ".join(os.path.basename(r.path) for r in no_passes) + ".\n")
    return "\n".join(text)


def run_control_label(s):
    """A shear run's profile control with its RMS force over the RMS contact force on the bed."""
    if not s.num("gamma_dot") > 0:
        return "none (static)"
    if "control" not in s.summary:
        return f"drag, kappa {fmt(s.num('kappa'), 3)}"
    if str(s.get("control", "")) == "layer":
        label = f"layer, gain {fmt(s.num('control_gain'), 3)}"
    else:
        label = f"drag, kappa {fmt(s.num('kappa'), 3)}"
    return label + f" ({fmt(s.num('control_force_ratio'), 2)})"


def control_label(s):
    """The profile control of an equilibrated bed: the layer law and its gain, or the drag and kappa."""
    control = str(s.get("control", "drag"))
    if control == "layer":
        return f"layer, gain {fmt(s.num('control_gain'), 3)} (K_p {fmt(s.num('control_proportional_gain'), 3)} 1/s)"
    return f"drag, kappa {fmt(s.num('kappa'), 3)}"


def beds_section(study):
    text = ["## Equilibrated beds\n"]
    if not study.beds:
        text.append("No equilibrate-stage file was given: the beds' P0 search is not reported here "
                    "(P0 and phi of each run are in the run table).\n")
        return "\n".join(text)
    rows = []
    for b in sorted(study.beds, key=lambda b: b.file.num("gamma_dot_star")):
        s = b.file
        rows.append((
            fmt(s.num("gamma_dot_star"), 4), fmt(s.num("P0"), 4), fmt_pm(s.num("phi"), s.num("phi_stderr")),
            "yes" if s.num("phi_controlled") == 1 else "no", "yes" if s.num("converged") == 1 else "no",
            fmt(s.num("inertial_number"), 3), fmt(s.num("P0_over_Y"), 3), fmt(s.num("max_overlap_ratio"), 3),
            fmt(s.num("profile_linearity_error"), 3), control_label(s),
            fmt(s.num("control_force_ratio") if "control_force_ratio" in s.summary else s.num("stabilising_force_ratio"), 3),
            fmt(s.num("strain"), 3),
            fmt(s.num("wall_seconds"), 4), str(s.get("message", "")) or "—", os.path.basename(b.path),
        ))
    text.append(table(("gd*", "P0 (Pa)", "phi", "phi P0-controlled", "converged", "I", "P0/Y", "max overlap/d",
                       "profile linearity error", "control", "RMS control / contact force", "strain", "wall (s)",
                       "message", "file"), rows))
    return "\n".join(text)


def throats_section(study):
    text = ["## Pore throats\n"]
    if not study.throats:
        text.append("No throats-stage file was given: P_p(R) is not measured, and no low-shear fit can be made.\n")
        return "\n".join(text)
    Rs = sorted({float(R) for t in study.throats for R in t.R})
    rows = []
    for t in study.throats:
        bed = study.bed_for(t.source)
        src = os.path.basename(t.source) if t.source else "—"
        if bed is not None:
            src += f" (gd* = {fmt(bed.file.num('gamma_dot_star'), 3)}, phi = {fmt(bed.file.num('phi'), 3)})"
        rows.append([os.path.basename(t.path), t.triangulation, throats_definition(t) or "not recorded",
                     fmt(t.file.num("fraction_centre_outside"), 3), t.n_facets, fmt(t.file.num("R_t"), 4),
                     fmt(t.file.num("R_at_P_p_0.5"), 4), fmt(t.file.num("R_at_P_p_0.9"), 4), fmt(t.file.num("R_at_P_p_0.99"), 4)]
                    + [fmt(t.at(R), 3) if t.at(R) is not None else "n/a" for R in Rs] + [src])
    text.append("P_p(R): the fraction of facets whose constriction is wider than d/R, under the file's constriction "
                "definition (tangent: the circle externally tangent to the three sphere sections; in-facet: the "
                "largest disc centred in the triangle); outside: the fraction of facets whose tangent centre lies "
                "outside the triangle. R_t = d / the smallest open constriction; the practical threshold is the R "
                "at P_p = 0.99.\n")
    text.append(table(["file", "triangulation", "constriction", "outside", "facets", "R_t", "R at P_p = 0.5",
                       "R at P_p = 0.9", "R at P_p = 0.99"]
                      + [f"P_p({number(R)})" for R in Rs] + ["bed"], rows))
    return "\n".join(text)


def trapping_check_section(study):
    """The low-shear model's rearrangement time t_b = c2 / gamma_dot against the trapping time."""
    text = ["## Trapping time and the low-shear model\n",
            "The low-shear model's rearrangement time is t_b = c2 / gamma_dot, so gd* t_trap* estimates c2 from the "
            "trapping time alone (docs/model.md, \"Trapping time\"), independently of the fit of vp* that gives the "
            "fitted c2. Runs at gd* <= 0.5 with a trapping time; the estimate is their inverse-variance mean.\n"]
    fitted = {}
    if study.fit is not None:
        for g in study.fit.groups:
            low = g.node.sub("low_shear")
            if low.fitted() and low.param("c2") is not None:
                fitted[g.label] = low.param("c2")
    rows = []
    for g in study.groups:
        pts = [(r.gamma_dot_star, *r.trap_time_scaled) for r in g.sheared if r.gamma_dot_star <= 0.5 * (1 + 1e-6)]
        pts = [(x * t, x * e) for x, t, e in pts if is_finite(t) and is_finite(e) and e > 0]
        if not pts:
            continue
        w = [1 / e ** 2 for _, e in pts]
        mean = sum(wi * c for wi, (c, _) in zip(w, pts)) / sum(w)
        err = 1 / math.sqrt(sum(w))
        chi2 = sum(((c - mean) / e) ** 2 for c, e in pts)
        c2 = fitted.get(g.label)
        rows.append((g.display(), ", ".join(fmt(c, 3) for c, _ in pts), fmt_pm(mean, err),
                     fmt(chi2 / (len(pts) - 1), 3) if len(pts) > 1 else "—",
                     fmt_pm(c2[0], c2[1]) if c2 else "not fitted"))
    if not rows:
        text.append("No run has a trapping time at gd* <= 0.5.\n")
        return "\n".join(text)
    text.append(table(("group", "gd* t_trap* per run", "c2 from trapping", "chi2_red (1/gd* law)", "c2 fitted (vp*)"),
                      rows))
    return "\n".join(text)


def band_bias(pe):
    """How far the band transit v_p reads above the bulk drift v_d for a drift-diffusion at
    Peclet number Pe over the band (docs/model.md, "Measurements"): 1 / (1 - (1 - exp(-Pe)) / Pe)."""
    return 1.0 / (1.0 - -math.expm1(-pe) / pe) if pe > 0 else NAN


def high_shear_section(study):
    """At gd* >= 0.4: the transit's excess over the bulk drift against the band bias its Pe
    predicts; the transit exponent with that bias divided out; the fines' and the bed's
    fluctuation exponents and the bed's volume fraction. What the comparison's high-shear rows
    rest on."""
    runs = [r for r in base_runs(study) if r.gamma_dot_star >= 0.4 and r.has_v_p and is_finite(r.v_d_star)
            and is_finite(r.v_d_star_stderr) and is_finite(r.Pe) and r.v_d_star > 0]
    if not runs:
        return ""
    text = ["## High shear: the transit, the bulk drift and the fluctuations\n",
            "Runs at gd* >= 0.4 of the default d, g, restitution and fine density. The transit vp* counts only the "
            "time inside the band, so a fine that diffuses back out of its top is not charged for the excursion: "
            "for a drift-diffusion it reads above the bulk drift vd* by the band bias 1 / (1 - (1 - exp(-Pe)) / Pe) "
            "(docs/model.md, \"Measurements\"), which grows as Pe falls with shear. The ratio's error treats vp* and "
            "vd* as independent (they are measured on the same fines, so it is an upper bound); Pe's own error "
            "(a few per cent) is left out.\n"]
    rows, chi2, corrected = [], 0.0, []
    for r in sorted(runs, key=lambda r: (number(r.R), r.gamma_dot_star)):
        ratio = r.v_p_star / r.v_d_star
        err = ratio * math.hypot(r.v_p_star_stderr / r.v_p_star, r.v_d_star_stderr / r.v_d_star)
        bias = band_bias(r.Pe)
        z = (ratio - bias) / err
        chi2 += z * z
        corrected.append((number(r.R), r.gamma_dot_star, r.v_p_star / bias, r.v_p_star_stderr / bias))
        rows.append((fmt(r.R, 3), fmt(r.gamma_dot_star, 3), fmt(r.Pe, 3), fmt_pm(r.v_p_star, r.v_p_star_stderr),
                     fmt_pm(r.v_d_star, r.v_d_star_stderr), fmt_pm(ratio, err), fmt(bias, 4), f"{z:+.2f}",
                     fmt(r.v_rms_star, 4), fmt(r.v_rms_bed_scaled, 4), fmt(r.phi, 4), fmt(r.P0, 4)))
    text.append(table(("R", "gd*", "Pe", "vp* (transit)", "vd* (bulk)", "vp* / vd*", "band bias", "difference / sigma",
                       "vrms*", "vrms*_bed", "phi", "P0 (Pa)"), rows))
    n, p = len(rows), chi2_survival(chi2, len(rows))
    worst = max(abs(float(r[7])) for r in rows)
    text.append((f"The band bias accounts for the transit's excess over the bulk drift: chi2 = {fmt(chi2, 3)} over {n} "
                 f"(p = {fmt(p, 2)}), the largest difference {fmt(worst, 2)} sigma." if p > 0.01 else
                 f"The band bias does not account for the transit's excess over the bulk drift: chi2 = {fmt(chi2, 3)} "
                 f"over {n} (p = {fmt(p, 2)}), the largest difference {fmt(worst, 2)} sigma."))
    lines = []
    law = joint_power_law(corrected)
    if law is not None:
        v, e, es, chi2_red, m = law
        err = max(e, es) if is_finite(es) else e
        lines.append(f"- The transit with the band bias divided out, vp* / bias = A_R gd*^-a: a = {fmt_pm(v, err)} "
                     f"({m} points, chi2_red = {fmt(chi2_red, 3)}), to set beside the bulk drift's a in the comparison.")
    for what, attr in (("fines", "v_rms_star"), ("bed", "v_rms_bed_scaled")):
        pts = [(number(r.R), r.gamma_dot_star, 1 / getattr(r, attr), 1e-3 / getattr(r, attr)) for r in runs
               if is_finite(getattr(r, attr)) and getattr(r, attr) > 0]
        law = joint_power_law(pts)
        if law is not None:
            lines.append(f"- vrms* of the {what} against gd*, one exponent and a prefactor per R, equal weights in "
                         f"ln vrms*: s = {fmt(law[0], 3)} ({law[4]} points).")
    phis = [r.phi for r in runs if is_finite(r.phi)]
    p0s = [r.P0 for r in runs if is_finite(r.P0)]
    if phis and p0s:
        lines.append(f"- The band's volume fraction stays at {fmt(min(phis), 4)}–{fmt(max(phis), 4)} over these runs, "
                     f"held by the overburden pressure of each shear rate's bed, {fmt(min(p0s), 4)} to "
                     f"{fmt(max(p0s), 4)} Pa (docs/model.md, \"Equilibration\").")
    if lines:
        text.append("\n" + "\n".join(lines))
    return "\n".join(text) + "\n"


def fits_section(study, law_vrms):
    text = ["## Fitted parameters\n"]
    fit = study.fit
    if fit is None:
        why = f"the fit file {study.fit_path} does not exist" if study.fit_path else "no fit file was given (--fit)"
        text.append(f"Not fitted: {why}. The figures show the data without model curves.\n")
    else:
        s = fit.root.sub("summary").attrs
        text.append(f"From `{os.path.basename(fit.path)}`. {s.get('error_convention', '')}. "
                    f"Low-shear range: {s.get('low_shear_range', '—')}; c1 = {s.get('c1_law', '—')}. "
                    "Errors quoted: the unscaled 1-sigma error, with the chi2-scaled one in brackets.\n")
        notes = []

        def pe(node, name, what, label):
            if not node.fitted() or node.param(name) is None:
                notes.append(f"R = {label}, {what}: {node.reason()}")
                return f"— [{len(notes)}]"
            v, e, es = node.param(name)
            return fmt_pm(v, e) + (f" [{fmt(es, 2)}]" if is_finite(es) else "")

        rows = []
        for g in fit.groups:
            n = g.node
            low, peak = n.sub("low_shear"), n.sub("peak")
            hr, hf, hv = n.sub("high_shear_rate"), n.sub("high_shear_fluctuation"), n.sub("fluctuation_rate")
            c1 = as_float(n.attrs.get("c1"))
            c1_err = as_float(n.attrs.get("c1_stderr"), 0.0)
            rows.append((
                g.label, fmt(g.passing_probability, 4) if g.passing_probability is not None else "unknown",
                fmt_pm(c1, c1_err) if c1_err > 0 else fmt(c1, 4), pe(low, "c2", "low shear", g.label),
                pe(low, "C", "C (low shear)", g.label) if low.fitted() else "—",
                fmt(as_float(low.attrs.get("chi2_red")), 3) if "chi2_red" in low.attrs else "—",
                int(as_float(low.attrs.get("n_points"), 0)),
                pe(peak, "gamma_dot_star", "peak", g.label),
                pe(peak, "v_p_star", "peak vp*", g.label) if peak.fitted() else "—",
                fmt(as_float(peak.attrs.get("chi2_red")), 3) if "chi2_red" in peak.attrs else "—",
                f"{fmt(as_float(peak.attrs.get('measured_gamma_dot_star')), 3)} / {fmt(as_float(peak.attrs.get('measured_v_p_star')), 3)}",
                pe(hr, "A", "vp* = A_R gd*^-a", g.label), int(as_float(hr.attrs.get("n_points"), 0)),
                pe(hf, "B", "vp* = B_R vrms*^-b", g.label), int(as_float(hf.attrs.get("n_points"), 0)),
                pe(hv, "D", "vrms* = D_R gd*^s", g.label) if hv.attrs else "—", int(as_float(hv.attrs.get("n_points"), 0)),
            ))
        text.append(table(("R", "P_p", "c1", "c2", "C", "chi2_red (low shear)", "n (low shear)", "gd*_peak", "vp*_peak",
                           "chi2_red (peak)", "measured max gd* / vp*", "A_R", "n (A)", "B_R", "n (B)", "D_R", "n (D)"), rows))
        joint = []
        for node_name, name in (("high_shear_rate", "a"), ("high_shear_fluctuation", "b"), ("fluctuation_rate", "s")):
            node = fit.root.sub(node_name)
            if not node.attrs:
                continue  # a fit file from before percola-fit fitted this law
            law = node.attrs.get("law", node_name)
            if node.fitted() and node.param(name):
                v, e, es = node.param(name)
                joint.append((law, f"{name} = {fmt_pm(v, e)} [{fmt(es, 2)}]",
                              fmt(as_float(node.attrs.get("chi2_red")), 3) if "chi2_red" in node.attrs else "—",
                              int(as_float(node.attrs.get("n_points"), 0)), f">= {fmt(as_float(node.attrs.get('range_min')), 3)}"))
            else:
                joint.append((law, "not fitted: " + node.reason(), "—", int(as_float(node.attrs.get("n_points"), 0)),
                              f">= {fmt(as_float(node.attrs.get('range_min')), 3)}"))
        text.append("\nHigh-shear laws (one exponent for all groups):\n")
        text.append(table(("law", "exponent", "chi2_red", "n", "range"), joint))
        if notes:
            text.append("\nNot fitted:\n")
            text.append("\n".join(f"{i + 1}. {n}" for i, n in enumerate(notes)) + "\n")
        unmatched = [g.display() for g in study.groups if g.fit is None]
        if unmatched:
            text.append("\nGroups of shear runs absent from the fit file (no curves drawn): " + "; ".join(unmatched) + ".\n")
    return "\n".join(text)


def comparison_section(study, law_vrms):
    rows = comparisons(study, law_vrms)
    text = ["## Comparison with the published study\n",
            "The published numbers (docs/model.md, section Published results) carry no error bars: each is taken as exact to half a unit of its "
            "last digit (0.17 means 0.17 ± 0.005; the exponents are exactly 1). A number agrees when "
            "|this study − published| <= 2 sigma, with sigma² the sum of the two squared errors; a fitted parameter's "
            "error is the larger of its unscaled and chi2-scaled standard errors.\n",
            table(("quantity", "published", "this study", "agreement", "note"),
                  [(r.quantity, r.published, r.value, r.verdict, r.note or "—") for r in rows])]
    return "\n".join(text), rows


def figures_section(figures):
    text = ["## Figures\n"]
    for i, fig in enumerate(figures, 1):
        text.append(f"{i}. **{fig.title}** — [{fig.png}]({fig.png}), [{fig.pdf}]({fig.pdf})  \n   {fig.caption}")
        for note in fig.notes:
            text.append(f"   - {note}")
        text.append("")
        text.append(f"   ![{fig.title}]({fig.png})\n")
    return "\n".join(text)


SHEAR_NAME = re.compile(r"^shear-(?P<bed>.+?)-R(?P<R>[0-9.]+)-(?:gd(?P<g>[^-]+)|static)-(?P<v>[^-]+)\.h5$")


def notes_section(study):
    """The named inputs not found. A study still running (more than 10 missing) gets one line
    per bed, variant and R with the shear rates still to do (Makefile.study's file names)."""
    if len(study.missing) <= 10:
        lines = [f"- missing {role} file: `{path}` (named on the command line, not found; left out)"
                 for role, path in study.missing]
        return "## Missing inputs\n\n" + "\n".join(lines) + "\n" if lines else ""
    todo, other = {}, {}
    for role, path in study.missing:
        m = SHEAR_NAME.match(os.path.basename(path)) if role == "shear" else None
        if m:
            # A checkpoint beside it (a cache) or under in-flight/ (records): under way.
            going = os.path.exists(path + ".ckpt.h5") or os.path.exists(
                os.path.join(os.path.dirname(path), "in-flight", os.path.basename(path) + ".ckpt.h5"))
            todo.setdefault((m["bed"], m["v"], float(m["R"])), []).append((m["g"] or "static") + (" (under way)" if going else ""))
        else:
            other[role] = other.get(role, 0) + 1
    n_shear = sum(len(v) for v in todo.values())
    n_going = sum(1 for gs in todo.values() for g in gs if g.endswith("(under way)"))
    lines = [f"{n_shear} of the {n_shear + len(study.runs)} planned shear runs are not done yet "
             f"({n_going} under way: a checkpoint is kept), and the tables and figures show only what is. "
             f"Still to do, by bed, variant and R (gd*):\n"]
    lines += [f"- bed `{bed}`, variant `{v}`, R = {fmt(R, 3)}: {', '.join(gs)}" for (bed, v, R), gs in sorted(todo.items())]
    if other:
        lines.append("\nOther inputs not found: " + ", ".join(f"{n} {role}" for role, n in sorted(other.items())) + ".")
    return "## Runs still to do\n\n" + "\n".join(lines) + "\n"


def cost_section(study, plan_rows):
    """Predicted (scripts/plan.py, a priori) against measured CPU time per shear run."""
    if not plan_rows:
        return ""
    by_name = {os.path.basename(r["out"]): r for r in plan_rows}
    rows, agree, compared = [], 0, 0
    for r in study.runs:
        p = by_name.get(os.path.basename(r.path))
        if p is None:
            continue
        s = r.file.summary
        measured = as_float(s.get("cpu_seconds", NAN))
        basis = "CPU"
        if not is_finite(measured) or measured <= 0:
            measured, basis = as_float(s.get("wall_seconds", NAN)), "wall"
        predicted = float(p.get("cpu", NAN))
        ratio = predicted / measured if is_finite(measured) and measured > 0 and is_finite(predicted) else NAN
        steps = as_float(s.get("n_bed_steps", NAN))
        if is_finite(ratio):
            compared += 1
            agree += (1 / 1.5 <= ratio <= 1.5)
        rows.append((os.path.basename(r.path), str(s.get("stopped_by", "—")), fmt(p["bed_steps"], 3), fmt(steps, 3),
                     fmt(p["sim_time"], 3), fmt(as_float(s.get("simulated_time", NAN)), 3), fmt(predicted, 3),
                     f"{fmt(measured, 3)} ({basis})", fmt(ratio, 3)))
    if not rows:
        return ""
    return "\n".join([
        "## Cost: the plan against the runs\n",
        "The plan (`make -f Makefile.study plan`, scripts/plan.py; docs/model.md, \"The cost model\") made a "
        "priori, from the options alone and this machine's calibrated costs, against each shear run's "
        "reported steps and CPU time. "
        f"**{agree} of {compared} runs agree within a factor 1.5** in CPU time.\n",
        table(("file", "ended by", "bed steps (plan)", "bed steps (run)", "simulated s (plan)", "simulated s (run)",
               "CPU s (plan)", "CPU s (run)", "plan / run"), rows)])


def build_report(study, figures, plan_rows=None):
    law_vrms = fluctuation_law(study)
    comparison, rows = comparison_section(study, law_vrms)
    parts = [f"# percola study `{study.name}`\n",
             f"Figures and tables made from the HDF5 outputs of the study in `{study.directory}` "
             f"({len(study.runs)} shear runs in {len(study.groups)} group(s)). Units: SI; scaled variables "
             "gd* = gamma_dot sqrt(d/g), vp* = -v_p / sqrt(g d), vrms* = v_rms / sqrt(g d).\n",
             notes_section(study), parameters_section(study), runs_section(study), beds_section(study),
             throats_section(study), fits_section(study, law_vrms), trapping_check_section(study),
             high_shear_section(study), comparison,
             cost_section(study, plan_rows), figures_section(figures)]
    if study.preset_path:
        parts.append("## Study definition\n")
        if study.preset_text:
            parts.append(f"The preset `{study.preset_path}`:\n\n```make\n{study.preset_text.rstrip()}\n```\n")
        else:
            parts.append(f"The preset `{study.preset_path}` was named but not found.\n")
    return "\n".join(p for p in parts if p), rows
