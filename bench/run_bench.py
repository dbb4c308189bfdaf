#!/usr/bin/python3
"""percola against LIGGGHTS on the same work (the reference scene of shared/reference/liggghts).

1. Bed stepping: 20 000 steps of the sheared reference bed in each code, percola at 1 and 2
   OpenMP threads, LIGGGHTS at 1 and 2 MPI ranks, alternating in one invocation (the order
   reversed every other round, so that a drift in the machine's load cancels); particle-steps
   per second (median of the rounds), the ratio percola / LIGGGHTS at equal cores, peak
   resident memory of every run.
2. Agreement: one more run of each code with samples every 100 steps; the bed's mean kinetic
   energy, the top wall's shear and normal stress and the band's phi, averaged over the second
   half with standard errors (block averages), side by side.

Writes OUT/bench.json and OUT/bench.md; raw logs stay in OUT/cache/. Run by
`make -f Makefile.study bench` (which builds percola and installs LIGGGHTS first).
"""
import argparse
import datetime
import hashlib
import json
import math
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import time

import numpy as np

D = 0.005                 # bed diameter of the reference scene (m)
YOUNGS, POISSON = 5e6, 0.4
DT, SKIN = 6e-5, 0.001    # s, m (0.2 d)
GAMMA_DOT = 5.0           # 1/s
P_TOP = 1000.0            # Pa, the extra load of fix aveforce
G = 9.81
BAND = (0.2, 0.8)         # of the gap h, above the bottom plane
SAMPLE_EVERY = 100        # steps between samples in the agreement runs
DUMP_EVERY = 200          # steps between LIGGGHTS position dumps (phi)
BLOCKS = 10               # blocks for the standard errors


def log(msg):
    print(f"bench: {msg}", file=sys.stderr, flush=True)


def loadavg():
    with open("/proc/loadavg") as f:
        return float(f.read().split()[0])


def sha(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


# ---- the scene ---------------------------------------------------------------------------

def read_dump(path):
    """All frames of a LIGGGHTS text dump: list of (step, box, columns dict of arrays)."""
    frames = []
    with open(path) as f:
        lines = f.read().split("\n")
    k = 0
    while k < len(lines):
        if not lines[k].startswith("ITEM: TIMESTEP"):
            k += 1
            continue
        step = int(lines[k + 1])
        n = int(lines[k + 3])
        box = [tuple(map(float, lines[k + 5 + c].split()[:2])) for c in range(3)]
        cols = lines[k + 8].split()[2:]
        data = np.array(" ".join(lines[k + 9:k + 9 + n]).split(), dtype=float).reshape(n, len(cols))
        frames.append((step, box, {c: data[:, i] for i, c in enumerate(cols)}))
        k += 9 + n
    return frames


def wall_speed(dump):
    """gamma_dot times the centre-to-centre gap of the wall lattices (in.shear's V_wall)."""
    _, _, a = read_dump(dump)[0]
    t = a["type"]
    return GAMMA_DOT * (a["y"][t == 3].mean() - a["y"][t == 2].mean())


def sphere_slab_volume(r, yc, y0, y1):
    a = np.maximum(y0 - yc, -r)
    b = np.minimum(y1 - yc, r)
    F = lambda u: math.pi * (r * r * u - u ** 3 / 3)
    return np.where(b > a, F(b) - F(a), 0.0)


def band_phi(a, Lx, Lz):
    """Bed volume fraction of the band, exact sphere-slab volumes; planes as percola puts them
    (bottom plane at the base of the bottom lattice, top plane on top of the top lattice)."""
    t, y, r = a["type"], a["y"], a["radius"]
    y_bottom = (y[t == 2] - r[t == 2]).min()
    y_top = (y[t == 3] + r[t == 3]).max()
    h = y_top - y_bottom
    y0, y1 = y_bottom + BAND[0] * h, y_bottom + BAND[1] * h
    bed = t == 1
    return sphere_slab_volume(r[bed], y[bed], y0, y1).sum() / (Lx * Lz * (y1 - y0))


def block_stats(x):
    """Mean and standard error from BLOCKS block means (correlated samples)."""
    x = np.asarray(x, dtype=float)
    nb = min(BLOCKS, len(x))
    means = [b.mean() for b in np.array_split(x, nb)]
    return float(x.mean()), float(np.std(means, ddof=1) / math.sqrt(nb)), len(x)


# ---- LIGGGHTS -----------------------------------------------------------------------------

MPI_ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")


def mpirun(np_, args, cwd, tag):
    """LIGGGHTS on np_ ranks, each rank under /usr/bin/time (peak RSS). Returns wall seconds."""
    inner = (f"exec /usr/bin/time -f '%M %e %U %S' -o rss.{tag}.rank$OMPI_COMM_WORLD_RANK "
             f"liggghts {args} -log log.{tag}")
    cmd = ["mpirun", "--bind-to", "core", "--mca", "btl", "self,vader", "-np", str(np_),
           "sh", "-c", inner]
    t0 = time.monotonic()
    with open(os.path.join(cwd, f"screen.{tag}"), "w") as out:
        rc = subprocess.run(cmd, cwd=cwd, env=MPI_ENV, stdout=out, stderr=subprocess.STDOUT).returncode
    wall = time.monotonic() - t0
    if rc != 0:
        raise SystemExit(f"bench: error: LIGGGHTS ({tag}) failed with status {rc}; see {cwd}/screen.{tag}")
    return wall


def liggghts_result(cwd, tag, np_, wall):
    text = open(os.path.join(cwd, f"log.{tag}")).read()
    m = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", text)
    loop, procs, steps, atoms = m[-1]
    loop, steps, atoms = float(loop), int(steps), int(atoms)
    rss = []
    for r in range(np_):
        with open(os.path.join(cwd, f"rss.{tag}.rank{r}")) as f:
            rss.append(float(f.read().split()[0]) / 1024.0)  # KiB -> MiB
    pair = re.findall(r"Pair\s+time \(%\) = \S+ \(([0-9.]+)\)", text)
    neigh = re.findall(r"Neigh\s+time \(%\) = \S+ \(([0-9.]+)\)", text)
    builds = re.findall(r"Neighbor list builds = (\d+)", text)
    return {
        "code": "LIGGGHTS", "cores": np_, "steps": steps, "particles": atoms,
        "loop_seconds": loop, "process_seconds": wall,
        "particle_steps_per_second": atoms * steps / loop,
        "peak_rss_mib": sum(rss), "peak_rss_mib_per_rank": rss,
        "pair_percent": float(pair[-1]) if pair else None,
        "neigh_percent": float(neigh[-1]) if neigh else None,
        "neighbour_builds": int(builds[-1]) if builds else None,
    }


def prepare_liggghts(reference, work):
    """Copies the reference scripts; runs the settle stage unless its output is current.
    Returns the settled dump both codes start from and whether it equals the reference's."""
    lig = os.path.join(work, "liggghts")
    for sub in ("settle", "shear"):
        os.makedirs(os.path.join(lig, sub), exist_ok=True)
    for rel in ("common.in", "settle/in.settle", "shear/in.shear"):
        shutil.copyfile(os.path.join(reference, rel), os.path.join(lig, rel))
    stamp = os.path.join(lig, "settle", "stamp")
    key = sha(os.path.join(lig, "common.in")) + sha(os.path.join(lig, "settle", "in.settle"))
    restart = os.path.join(lig, "settle", "settled.restart")
    dump = os.path.join(lig, "settle", "settled.dump")
    current = os.path.exists(stamp) and open(stamp).read() == key and os.path.exists(restart)
    if not current:
        log("LIGGGHTS settle stage (in.settle, 25 000 steps; once, cached)")
        mpirun(1, "-in in.settle", os.path.join(lig, "settle"), "settle")
        with open(stamp, "w") as f:
            f.write(key)
    ref_dump = os.path.join(reference, "settle", "settled.dump")
    same = os.path.exists(ref_dump) and sha(ref_dump) == sha(dump)
    return lig, dump, same


def agreement_script(lig):
    """in.shear with samples in the second half: thermo every SAMPLE_EVERY steps (energies,
    wall stresses, gap) and positions every DUMP_EVERY steps (phi)."""
    text = open(os.path.join(lig, "shear", "in.shear")).read()
    run = re.search(r"^run\s+\$\{nsteps\}\s*$", text, re.M)
    if not run:
        raise SystemExit("bench: error: shear/in.shear has no 'run ${nsteps}' line to split")
    extra = f"""
variable nhalf equal ${{nsteps}}/2
run ${{nhalf}}
compute keb bed ke
compute rkeb bed erotate/sphere
thermo_style custom step atoms ke c_keb c_rkeb v_hgap v_vxt v_tau v_sigy cpu
thermo {SAMPLE_EVERY}
thermo_modify norm no lost error
dump agree all custom {DUMP_EVERY} agree.dump id type radius y
run ${{nhalf}}
"""
    text = text[:run.start()] + extra + text[run.end():]
    path = os.path.join(lig, "shear", "in.agree")
    with open(path, "w") as f:
        f.write(text)
    return "in.agree"


def liggghts_samples(shear_dir, tag, steps, dump_first_step):
    """Second-half series from the agreement run: thermo (every SAMPLE_EVERY) and dumps."""
    text = open(os.path.join(shear_dir, f"log.{tag}")).read()
    # The last thermo block (second run): Step Atoms KinEng keb rkeb hgap vxt tau sigy CPU
    blocks = re.split(r"\n\s*Step\s+Atoms", text)
    rows = []
    for line in blocks[-1].split("\n")[1:]:
        parts = line.split()
        if len(parts) < 10 or not parts[0].isdigit():
            if rows:
                break
            continue
        rows.append([float(v) for v in parts[:10]])
    rows = np.array(rows)
    first = dump_first_step + steps // 2
    keep = rows[:, 0] > first
    rows = rows[keep]
    frames = [fr for fr in read_dump(os.path.join(shear_dir, "agree.dump")) if fr[0] > first]
    return rows, frames


# ---- percola ------------------------------------------------------------------------------

def percola_args(bench, dump, vw, threads, integrator, steps):
    return [bench, "--from-liggghts-dump", dump, "--youngs-modulus", str(YOUNGS), "--poisson", str(POISSON),
            "--dt", str(DT), "--skin-m", str(SKIN), "--gamma-dot", str(GAMMA_DOT), "--kappa", "0",
            "--wall-speed", repr(vw), "--applied-pressure", str(P_TOP), "--fix-top-z",
            "--steps", str(steps), "--threads", str(threads), "--integrator", integrator]


def percola(args, cwd, tag):
    timefile = os.path.join(cwd, f"time.{tag}")
    t0 = time.monotonic()
    p = subprocess.run(["/usr/bin/time", "-f", "%M %e %U %S", "-o", timefile] + args, cwd=cwd,
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wall = time.monotonic() - t0
    with open(os.path.join(cwd, f"screen.{tag}"), "w") as f:
        f.write(p.stdout + p.stderr)
    if p.returncode != 0:
        raise SystemExit(f"bench: error: percola-bench ({tag}) failed: {p.stderr.strip()[-400:]}")
    j = json.loads(p.stdout.strip().split("\n")[-1])
    rss = float(open(timefile).read().split()[0]) / 1024.0
    return {
        "code": "percola", "cores": j["threads"], "integrator": j["integrator"], "steps": j["steps"],
        "particles": j["particles"], "loop_seconds": j["wall_seconds"], "process_seconds": wall,
        "particle_steps_per_second": j["particle_steps_per_second"], "peak_rss_mib": rss,
        "neighbour_builds": j["neighbour_builds"], "pairs_per_particle": j["pairs_per_particle"],
        "state_hash": j["state_hash"],
    }


# ---- report -------------------------------------------------------------------------------

def fmt_m(x):
    return f"{x / 1e6:.2f} M"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", default="build/bin", help="folder with percola-bench")
    ap.add_argument("--reference", default="../shared/reference/liggghts", help="LIGGGHTS reference scene folder")
    ap.add_argument("--out", default="results/bench", help="output folder (bench.json, bench.md, cache/)")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--reps", type=int, default=3, help="timed rounds (the median is reported)")
    ap.add_argument("--profile-notes", default=os.path.join(os.path.dirname(__file__), "profile.md"),
                    help="Markdown appended to bench.md (what the profile showed)")
    a = ap.parse_args()

    bench = os.path.abspath(os.path.join(a.bin, "percola-bench"))
    if not os.path.exists(bench):
        raise SystemExit(f"bench: error: {bench} not found (build percola first)")
    for tool in ("liggghts", "mpirun"):
        if not shutil.which(tool):
            raise SystemExit(f"bench: error: {tool} not found; run as root: apt-get install -y "
                             "--no-install-recommends liggghts openmpi-bin time")
    out = os.path.abspath(a.out)
    work = os.path.join(out, "cache")
    os.makedirs(work, exist_ok=True)
    t_start = time.monotonic()

    lig, dump, same_dump = prepare_liggghts(os.path.abspath(a.reference), work)
    shear = os.path.join(lig, "shear")
    vw = wall_speed(dump)
    pdir = os.path.join(work, "percola")
    os.makedirs(pdir, exist_ok=True)
    restart = "-var restart ../settle/settled.restart"

    # ---- 1. timed rounds ---------------------------------------------------------------
    plan = [("L", 1, None), ("P", 1, "improved"), ("P", 1, "classic"),
            ("L", 2, None), ("P", 2, "improved"), ("P", 2, "classic")]
    runs = []
    for rep in range(a.reps):
        order = plan if rep % 2 == 0 else list(reversed(plan))
        for code, cores, integ in order:
            load0 = loadavg()
            if code == "L":
                tag = f"np{cores}_r{rep}"
                log(f"round {rep + 1}/{a.reps}: LIGGGHTS, {cores} rank(s), {a.steps} steps")
                wall = mpirun(cores, f"-in in.shear -var nsteps {a.steps} {restart}", shear, tag)
                r = liggghts_result(shear, tag, cores, wall)
            else:
                tag = f"t{cores}_{integ}_r{rep}"
                log(f"round {rep + 1}/{a.reps}: percola, {cores} thread(s), {integ}, {a.steps} steps")
                r = percola(percola_args(bench, dump, vw, cores, integ, a.steps), pdir, tag)
            r.update({"round": rep, "load_before": load0, "load_after": loadavg()})
            runs.append(r)
            log(f"  {r['particle_steps_per_second'] / 1e6:.2f} M particle-steps/s, "
                f"{r['peak_rss_mib']:.1f} MiB, load {load0:.1f}")

    def series(code, cores, integ=None):
        return [r for r in runs if r["code"] == code and r["cores"] == cores and
                (integ is None or r.get("integrator") == integ)]

    summary = {}
    for cores in (1, 2):
        L = series("LIGGGHTS", cores)
        entry = {"LIGGGHTS": statistics.median(r["particle_steps_per_second"] for r in L),
                 "LIGGGHTS_rss_mib": max(r["peak_rss_mib"] for r in L)}
        for integ in ("improved", "classic"):
            P = series("percola", cores, integ)
            med = statistics.median(r["particle_steps_per_second"] for r in P)
            paired = [p["particle_steps_per_second"] / l["particle_steps_per_second"]
                      for p, l in zip(sorted(P, key=lambda r: r["round"]), sorted(L, key=lambda r: r["round"]))]
            entry[f"percola_{integ}"] = med
            entry[f"ratio_{integ}"] = med / entry["LIGGGHTS"]
            entry[f"ratio_{integ}_per_round"] = paired
            entry[f"percola_{integ}_rss_mib"] = max(r["peak_rss_mib"] for r in P)
        summary[str(cores)] = entry
    hashes = {integ: sorted({r["state_hash"] for r in runs if r["code"] == "percola" and r["integrator"] == integ})
              for integ in ("improved", "classic")}

    # ---- 2. agreement --------------------------------------------------------------------
    log("agreement: LIGGGHTS (2 ranks) with samples in the second half")
    script = agreement_script(lig)
    mpirun(2, f"-in {script} -var nsteps {a.steps} {restart}", shear, "agree")
    dump_first = read_dump(dump)[0][0]
    rows, frames = liggghts_samples(shear, "agree", a.steps, dump_first)
    _, box0, a0 = read_dump(dump)[0]
    Lx, Lz = box0[0][1] - box0[0][0], box0[2][1] - box0[2][0]
    area = Lx * Lz
    t0 = a0["type"]
    n_bed = int((t0 == 1).sum())
    m_top = float(a0["mass"][t0 == 3].sum())
    lig_series = {
        "bed_ke_per_particle_J": (rows[:, 3] + rows[:, 4]) / n_bed,
        "tau_top_Pa": rows[:, 7],
        # in.shear's sigy is (bed force - wall weight) / area; the bed's normal stress adds the weight back
        "sigma_top_Pa": rows[:, 8] + m_top * G / area,
        "phi_band": [band_phi(fr[2], Lx, Lz) for fr in frames],
    }
    agree_runs = {"LIGGGHTS": lig_series}
    for integ in ("classic", "improved"):
        log(f"agreement: percola ({integ}, 1 thread) with samples")
        csv = os.path.join(pdir, f"samples_{integ}.csv")
        percola(percola_args(bench, dump, vw, 1, integ, a.steps) +
                ["--samples", csv, "--sample-every", str(SAMPLE_EVERY)], pdir, f"agree_{integ}")
        s = np.genfromtxt(csv, delimiter=",", names=True)
        first = s["step"][0]
        if integ == "classic":
            phi0_percola = float(s["phi_band"][0])
        keep = s["step"] > first + a.steps // 2
        agree_runs[f"percola_{integ}"] = {
            "bed_ke_per_particle_J": s["bed_ke_per_particle_J"][keep],
            "tau_top_Pa": s["tau_top_Pa"][keep],
            "sigma_top_Pa": s["sigma_top_Pa"][keep],
            "phi_band": s["phi_band"][keep],
        }
    phi0_python = band_phi(a0, Lx, Lz)
    agreement = {}
    for q in ("bed_ke_per_particle_J", "tau_top_Pa", "sigma_top_Pa", "phi_band"):
        agreement[q] = {k: dict(zip(("mean", "standard_error", "samples"), block_stats(v[q])))
                        for k, v in agree_runs.items()}
        L = agreement[q]["LIGGGHTS"]
        for k in ("percola_classic", "percola_improved"):
            P = agreement[q][k]
            P["difference_in_standard_errors"] = (P["mean"] - L["mean"]) / math.hypot(P["standard_error"], L["standard_error"])

    result = {
        "issue": 8,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine(),
                    "note": "shared machine: other work ran at the same time (load averages per run)"},
        "scene": {"particles": int(len(t0)), "bed": n_bed, "bottom_wall": int((t0 == 2).sum()),
                  "top_wall": int((t0 == 3).sum()), "youngs_modulus_Pa": YOUNGS, "poisson": POISSON,
                  "dt_s": DT, "skin_m": SKIN, "gamma_dot": GAMMA_DOT, "wall_speed_m_s": vw,
                  "applied_pressure_Pa": P_TOP, "steps": a.steps,
                  "start": os.path.relpath(dump, out),
                  "settle_reproduced_reference_dump": same_dump},
        "rounds": a.reps, "runs": runs, "summary": summary, "percola_state_hashes": hashes,
        "agreement": agreement,
        "agreement_note": {"window": "second half of the run", "sample_every_steps": SAMPLE_EVERY,
                           "phi_dump_every_steps_liggghts": DUMP_EVERY, "blocks": BLOCKS,
                           "phi_at_start_python": phi0_python, "phi_at_start_percola": phi0_percola},
        "bench_seconds": time.monotonic() - t_start,
    }
    with open(os.path.join(out, "bench.json.tmp"), "w") as f:
        json.dump(result, f, indent=1)
    os.replace(os.path.join(out, "bench.json.tmp"), os.path.join(out, "bench.json"))
    write_markdown(result, out, a.profile_notes)
    log(f"wrote {os.path.join(out, 'bench.md')} and bench.json in {result['bench_seconds']:.0f} s")


def write_markdown(res, out, notes_path):
    sc, sm = res["scene"], res["summary"]
    L = []
    L.append("# percola against LIGGGHTS on the reference scene (issue 8)\n")
    L.append(f"Generated by `make -f Makefile.study bench` (`bench/run_bench.py`) on {res['date']}; "
             f"raw logs in `results/bench/cache/`.\n")
    L.append(f"Scene: `shared/reference/liggghts` — {sc['particles']} particles ({sc['bed']} bed, "
             f"{sc['bottom_wall']} bottom-wall and {sc['top_wall']} top-wall lattice spheres), "
             f"Y = {sc['youngs_modulus_Pa']:g} Pa, nu = {sc['poisson']}, e = 0.8, mu = 0.5, dt = {sc['dt_s']:g} s, "
             f"skin {sc['skin_m']:g} m (0.2 d), sheared at {sc['gamma_dot']:g} 1/s: top wall at the constant speed "
             f"gamma_dot h0 = {sc['wall_speed_m_s']:.6f} m/s, free in y under its weight and {sc['applied_pressure_Pa']:g} Pa "
             f"(fix aveforce), z fixed; bottom wall frozen (fix freeze in LIGGGHTS, infinitely heavy in both); "
             f"no stabilising force (kappa = 0). Both codes start from the settled state "
             f"(`{sc['start']}`; LIGGGHTS from its restart, percola from the text dump with "
             f"`--from-liggghts-dump`). The settle stage "
             f"{'reproduced the reference `settled.dump` byte for byte' if sc['settle_reproduced_reference_dump'] else 'did NOT reproduce the reference dump; both codes start from the new one'}. "
             f"{sc['steps']} steps per run.\n")
    L.append("## 1. Bed stepping\n")
    L.append(f"Particle-steps per second (all {sc['particles']} particles, the run loop: LIGGGHTS's `Loop time`, "
             f"percola-bench's timed `run`), median of {res['rounds']} rounds; the rounds alternate the codes, "
             "the order reversed every other round. percola: `improved` is its default integrator "
             "(Vyas et al.), `classic` is LIGGGHTS's scheme. Peak resident memory: the largest of the rounds "
             "(LIGGGHTS: the sum over its ranks).\n")
    L.append("| cores | LIGGGHTS 3.8 | percola improved | ratio | percola classic | ratio | peak RSS LIGGGHTS / percola (MiB) |")
    L.append("|---|---|---|---|---|---|---|")
    for c in ("1", "2"):
        e = sm[c]
        L.append(f"| {c} | {fmt_m(e['LIGGGHTS'])} | {fmt_m(e['percola_improved'])} | {e['ratio_improved']:.2f} | "
                 f"{fmt_m(e['percola_classic'])} | {e['ratio_classic']:.2f} | "
                 f"{e['LIGGGHTS_rss_mib']:.0f} / {e['percola_improved_rss_mib']:.0f} |")
    L.append("")
    L.append("Target: at least 2x LIGGGHTS at equal cores. Ratios per round (percola improved / LIGGGHTS, "
             "same round): " + "; ".join(
                 f"{c} core{'s' if c == '2' else ''}: " + ", ".join(f"{x:.2f}" for x in sm[c]["ratio_improved_per_round"])
                 for c in ("1", "2")) + ".\n")
    L.append("Every run:\n")
    L.append("| round | code | cores | integrator | loop s | particle-steps/s | peak RSS MiB | neighbour builds | load before |")
    L.append("|---|---|---|---|---|---|---|---|---|")
    for r in res["runs"]:
        L.append(f"| {r['round'] + 1} | {r['code']} | {r['cores']} | {r.get('integrator', '-')} | {r['loop_seconds']:.2f} | "
                 f"{fmt_m(r['particle_steps_per_second'])} | {r['peak_rss_mib']:.1f} | {r['neighbour_builds']} | "
                 f"{r['load_before']:.1f} |")
    L.append("")
    hs = res["percola_state_hashes"]
    L.append("percola's final state (positions, velocities, spins) hashes to "
             + "; ".join(f"{k}: {', '.join('`' + h + '`' for h in v)}" for k, v in hs.items())
             + " over all its runs: " + ("one hash per integrator, so 1 and 2 threads gave bit-identical trajectories."
                                         if all(len(v) == 1 for v in hs.values()) else
                                         "MORE than one hash per integrator: 1 and 2 threads differ.") + "\n")
    L.append("The machine has 2 cores and was shared with other work while this ran (load averages above): "
             "the numbers are noisy, the 2-core runs most (a rank or thread that loses its core stalls the other), "
             "which is why the codes alternate and medians are reported.\n")
    L.append("## 2. Agreement\n")
    an = res["agreement_note"]
    L.append(f"The same scene in both codes, averaged over the {an['window']} (samples every "
             f"{an['sample_every_steps']} steps; LIGGGHTS's positions for phi every {an['phi_dump_every_steps_liggghts']} "
             f"steps), standard errors from {an['blocks']} block averages. The trajectories do not agree particle by "
             "particle (the start differs in rounding and in the contact histories, and the flow is chaotic); the "
             "averages must agree within their errors. Last column: (percola - LIGGGHTS) / combined standard error.\n")
    names = {"bed_ke_per_particle_J": "bed kinetic energy per particle (J), translation + rotation",
             "tau_top_Pa": "shear stress on the top wall (Pa)",
             "sigma_top_Pa": "normal stress of the bed on the top wall (Pa)",
             "phi_band": "phi of the band 0.2 h - 0.8 h"}
    L.append("| quantity | LIGGGHTS | percola classic | diff / SE | percola improved | diff / SE |")
    L.append("|---|---|---|---|---|---|")
    for q, nm in names.items():
        g = res["agreement"][q]
        f = (lambda v: f"{v['mean']:.4g} ± {v['standard_error']:.2g}")
        L.append(f"| {nm} | {f(g['LIGGGHTS'])} | {f(g['percola_classic'])} | "
                 f"{g['percola_classic']['difference_in_standard_errors']:+.1f} | {f(g['percola_improved'])} | "
                 f"{g['percola_improved']['difference_in_standard_errors']:+.1f} |")
    L.append("")
    L.append(f"Check of the phi measurement: on the start state the script's phi is {an['phi_at_start_python']:.6f}, "
             f"percola's own {an['phi_at_start_percola']:.6f}.\n")
    L.append("Remaining differences in the contact law and set-up (percola's choices are SPEC section 3):\n")
    L.append("- Lever arm of the tangential force: LIGGGHTS takes the contact point at r_i - delta/2 from each "
             "centre (torque and the spin term of the relative velocity), percola at r_i.")
    L.append("- Effective mass of a contact with a top-wall sphere: LIGGGHTS uses that sphere's own mass (fix move "
             "does not make it heavy), percola the mass of the rigid top wall, so LIGGGHTS damps those contacts "
             "with about 0.7 of percola's gamma.")
    L.append("- percola has wall planes behind the lattices (LIGGGHTS's walls are the particles alone); they touch "
             "nothing in this scene.")
    L.append("- Start: LIGGGHTS restarts with its contact histories, percola starts from the dump (6 significant "
             "digits) with none; the first half of each run is discarded.")
    L.append("- percola `classic` is LIGGGHTS's integration of the tangential history; `improved` (percola's "
             "default) evaluates it in the half-step tangent plane.\n")
    L.append("## 3. Percolation run and 4. speed against error\n")
    L.append("Not here yet: both need the shear stage (fines), which is being written; they will be added to "
             "this benchmark when it exists.\n")
    if notes_path and os.path.exists(notes_path):
        L.append(open(notes_path).read().rstrip() + "\n")
    with open(os.path.join(out, "bench.md.tmp"), "w") as f:
        f.write("\n".join(L))
    os.replace(os.path.join(out, "bench.md.tmp"), os.path.join(out, "bench.md"))


if __name__ == "__main__":
    main()
