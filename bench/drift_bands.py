#!/usr/bin/env python3
"""The bulk drift v_d of one shear run read through several bands, and its profile across
the gap, from the lagged-displacement sums the shear stage stores (/drift/sums of an
output, or /shear_state/measurement/drift of a checkpoint). docs/model.md, "Measurements".

Each band (a union of the profile's bins of h/10) gives v_d as the least-squares slope of
the mean displacement of its origins against the lag, over the stage's fit lags; errors by
the stage's delete-one-group jackknife over contiguous blocks of origin samples, and the
difference of two bands by the same jackknife (the bands share fines, so their errors are
correlated).

    bench/drift_bands.py RUN.h5 [--bands 0.2-0.8,0.3-0.7,0.4-0.6] [--batches 20]
"""
import argparse
import math
import sys

import h5py
import numpy as np


def load(path):
    f = h5py.File(path, "r")
    for g in ("drift/sums", "shear_state/measurement/drift"):
        if g in f:
            d = f[g]
            a = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in d.attrs.items()}
            prof = d["profile_sums"][()]
            h = None
            scale = math.sqrt(9.81 * 0.005)
            if "summary" in f:
                s = f["summary"].attrs
                scale = math.sqrt(float(s["g"]) * float(s["d"]))
            return a, prof, scale
    sys.exit(f"{path}: no drift sums (a shear output or checkpoint of this percola)")


def slope(x, y):
    ok = np.isfinite(y)
    if ok.sum() < 2:
        return math.nan
    x, y = x[ok], y[ok]
    return float(np.sum((x - x.mean()) * (y - y.mean())) / np.sum((x - x.mean()) ** 2))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run")
    ap.add_argument("--bands", default="0.2-0.8,0.3-0.7,0.4-0.6")
    ap.add_argument("--batches", type=int, default=20)
    args = ap.parse_args()
    a, prof, scale = load(args.run)
    lags, stride, fit_from, bins = int(a["lags"]), int(a["stride"]), int(a["fit_from"]), int(a["bins"])
    lag = np.arange(1, lags + 1) * stride * float(a["interval"])
    fit = slice(fit_from - 1, lags)
    prof = prof.reshape(-1, bins, lags, 2)
    used = np.nonzero(prof[:, :, :, 0].sum(axis=(1, 2)) > 0)[0]
    groups = min(args.batches, len(used))
    group_of = np.full(prof.shape[0], -1)
    for u, b in enumerate(used):
        group_of[b] = u * groups // len(used)
    # Per group: bins x lags x (n, sum).
    per_group = np.array([prof[group_of == g].sum(axis=0) for g in range(groups)])
    total = per_group.sum(axis=0)

    def v_of(sums, lo_bin, hi_bin):
        n = sums[lo_bin:hi_bin, :, 0].sum(axis=0)
        s1 = sums[lo_bin:hi_bin, :, 1].sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            m = np.where(n >= 2, s1 / n, np.nan)
        return slope(lag[fit], m[fit])

    def jack(fn):
        full = fn(total)
        leave = np.array([fn(total - per_group[g]) for g in range(groups)])
        se = math.sqrt((groups - 1) / groups * np.sum((leave - leave.mean()) ** 2)) if groups > 1 else math.nan
        return full, se

    print(f"# {args.run}: lags {lag[0]:.4g}-{lag[-1]:.4g} s, fit from {lag[fit_from - 1]:.4g} s, "
          f"{groups} jackknife groups; vd* = -v_d / sqrt(g d)\n")
    print("| bin (fraction of h) | vd* | SE | origins |\n|---|---|---|---|")
    for i in range(bins):
        v, se = jack(lambda s: v_of(s, i, i + 1))
        n = int(total[i, -1, 0])
        print(f"| {i / bins:.1f}-{(i + 1) / bins:.1f} | {-v / scale:.4f} | {se / scale:.4f} | {n} |" if n else
              f"| {i / bins:.1f}-{(i + 1) / bins:.1f} | - | - | 0 |")
    bands = []
    for text in args.bands.split(","):
        lo, hi = (float(x) for x in text.split("-"))
        bands.append((text, int(round(lo * bins)), int(round(hi * bins))))
    print("\n| band | vd* | SE | SE (%) |\n|---|---|---|---|")
    for text, lo, hi in bands:
        v, se = jack(lambda s: v_of(s, lo, hi))
        print(f"| {text} h | {-v / scale:.4f} | {se / scale:.4f} | {100 * se / abs(v):.1f} |")
    print("\n| bands | difference of vd* | SE of the difference | in SE |\n|---|---|---|---|")
    ref = bands[0]
    for text, lo, hi in bands[1:]:
        d, se = jack(lambda s: v_of(s, lo, hi) - v_of(s, ref[1], ref[2]))
        print(f"| {text} - {ref[0]} | {-d / scale:+.4f} | {se / scale:.4f} | {-d / se if se > 0 else math.nan:+.2f} |")


if __name__ == "__main__":
    main()
