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

3. Percolation run: fines of R = 10 at gd* = 0.1 on the same bed, the same number of passes
   from percola tracer (sub-cycled), percola two-way and LIGGGHTS (fines as a fourth atom type
   that does not interact with itself, the whole system at the fine's timestep), all on one
   core: wall time, peak memory, v_p* and v_rms* with their standard errors (percola's pass
   bookkeeping applied to LIGGGHTS's dumps).
4. Speed against error: percola at timestep fractions 0.05, 0.1, 0.2, 0.3 in both couplings on
   a small bed (wall time, v_p*, v_rms* against the 0.05 two-way run), with the deterministic
   errors of each fraction from percola-dt-errors (binary collision, elastic gas), a table and
   OUT/speed_vs_error.png.
5. The drag control at gd* = 1: the reference bed equilibrated by percola under the per-particle
   drag (kappa = 150), then fines of R = 7 at that P0 from percola tracer, percola two-way and
   LIGGGHTS given the same drag (fix addforce): v_p* and v_rms* side by side.

`--sections 3,4` runs only those and keeps the other sections' results from the existing
bench.json; `--render` only rewrites bench.md. Writes OUT/bench.json and OUT/bench.md; raw logs
stay in OUT/cache/. Run by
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


def git_commit():
    """The commit of the working tree the binaries were built from (with + where it has changes)."""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        c = subprocess.run(["git", "-C", here, "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", here, "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True).stdout.strip()
        return c + ("+" if dirty else "")
    except OSError:
        return "unknown"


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


# libgomp's threads spin about 300 000 times at a barrier before they sleep; on a shared
# machine, where the other thread may have lost its core, every barrier then costs a time
# slice. A short spin keeps the quiet-machine speed and degrades gracefully. The caller's
# own OMP_WAIT_POLICY or GOMP_SPINCOUNT wins.
OMP_ENV = dict(os.environ)
if "OMP_WAIT_POLICY" not in OMP_ENV and "GOMP_SPINCOUNT" not in OMP_ENV:
    OMP_ENV["GOMP_SPINCOUNT"] = "1000"
OMP_NOTE = ", ".join(f"{k}={OMP_ENV[k]}" for k in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT") if k in OMP_ENV)


def percola(args, cwd, tag):
    timefile = os.path.join(cwd, f"time.{tag}")
    t0 = time.monotonic()
    p = subprocess.run(["/usr/bin/time", "-f", "%M %e %U %S", "-o", timefile] + args, cwd=cwd, env=OMP_ENV,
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


# ---- 3. percolation run ----------------------------------------------------------------------

GD_STAR = 0.1             # dimensionless shear rate of sections 3 and 4
R3 = 10                   # size ratio of section 3
FINES3 = 100              # fines of the LIGGGHTS batch = percola's --active-fines
PASSES3 = 80              # passes collected by every code
MAX_TIME3 = 6.0           # s of simulated time at most
JACKKNIFE_BATCHES = 20    # percola-shear's default --batches
TRACER_REPS = 3           # identical tracer runs of section 3; the median wall time is reported
OVERLAP_BOUND = 1.0      # percola-shear --overlap-bound (fraction of the smaller radius, at most 1; it stops
                         # a run on the bed's and two-way fines' overlaps, the tracer's only warn). Its default (10x the
                         # static Hertz overlap under the load, 0.24 here) stopped the two-way run: a fine
                         # squeezed between the top lattice and the bed reached 0.5 of its radius (soft
                         # Y = 5e6 Pa); the reports give the largest fine overlap of every run
RHO = 2500.0


def rayleigh_time(r, rho=RHO, youngs=YOUNGS, nu=POISSON):
    G_ = youngs / (2 * (1 + nu))
    return math.pi * r * math.sqrt(rho / G_) / (0.1631 * nu + 0.8766)


def timed(cmd, cwd, tag, env=None):
    """A command under /usr/bin/time: (stdout, process wall seconds, peak RSS MiB)."""
    timefile = os.path.join(cwd, f"time.{tag}")
    t0 = time.monotonic()
    p = subprocess.run(["/usr/bin/time", "-f", "%M %e %U %S", "-o", timefile] + cmd, cwd=cwd,
                       env=env or OMP_ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wall = time.monotonic() - t0
    with open(os.path.join(cwd, f"screen.{tag}"), "w") as f:
        f.write(p.stdout + p.stderr)
    if p.returncode != 0:
        raise SystemExit(f"bench: error: {os.path.basename(cmd[0])} ({tag}) failed: {p.stderr.strip()[-600:]}")
    rss = float(open(timefile).read().split()[0]) / 1024.0
    return p.stdout, wall, rss


def last_json(stdout):
    return json.loads(stdout.strip().split("\n")[-1])


def percola_bed_from_dump(bin_dir, dump, work):
    """The reference settled dump as a percola checkpoint (percola-prepare re-settles it under
    the same load with the reference material and timestep); the top wall's z then held fixed
    as LIGGGHTS's fix move does (an attribute of the checkpoint). Cached on the dump's hash."""
    import h5py
    os.makedirs(work, exist_ok=True)
    bed, fixed = os.path.join(work, "bed.h5"), os.path.join(work, "bed_fixz.h5")
    stamp = os.path.join(work, "bed.stamp")
    key = sha(dump)
    if not (os.path.exists(stamp) and open(stamp).read() == key and os.path.exists(fixed)):
        _, _, a0 = read_dump(dump)[0]
        t = a0["type"]
        area = 20 * D * 10 * D
        p0 = P_TOP + float(a0["mass"][t == 3].sum()) * G / area
        fraction = DT / rayleigh_time(float(a0["radius"][t == 1].min()))
        log(f"percola-prepare from the settled dump (P0 = {p0:.2f} Pa, dt fraction {fraction:.6f})")
        timed([os.path.join(bin_dir, "percola-prepare"), "--out", bed, "--from-liggghts-dump", dump,
               "--youngs-modulus", str(YOUNGS), "--poisson", str(POISSON), "--restitution", "0.8",
               "--friction", "0.5", "--density", str(RHO), "--skin", "0.2", "--overburden-pressure", repr(p0),
               "--dt-fraction", repr(fraction), "--quiet"], work, "prepare")
        shutil.copyfile(bed, fixed)
        with h5py.File(fixed, "r+") as f:
            f["top_wall"].attrs["free_z"] = 0
            f["top_wall"].attrs["vz"] = 0.0
        with open(stamp, "w") as f:
            f.write(key)
    return fixed


def read_bed(path):
    import h5py
    with h5py.File(path, "r") as f:
        P = f["particles"]
        bed = {"kind": P["kind"][()], "id": P["id"][()], "radius": P["radius"][()], "mass": P["mass"][()],
               "pos": P["position"][()], "vel": P["velocity"][()], "omega": P["angular_velocity"][()]}
        bed.update({k: float(f["box"].attrs[k]) for k in ("Lx", "Lz", "d", "y_bottom")})
        tw = f["top_wall"].attrs
        bed.update({"top_y": float(tw["y"]), "top_mass": float(tw["mass"]), "P0": float(tw["P0"]),
                    "applied_force": float(tw["applied_force"]), "dt_fraction": float(f["params"].attrs["dt_fraction"]),
                    "dt_bed": float(f["params"].attrs["dt"])})
        m = f["material"].attrs
        bed.update({"youngs": float(m["youngs_modulus_bed"]), "poisson": float(m["poisson_bed"]),
                    "material_uniform": all(float(m[f"{q}_{k}"]) == float(m[f"{q}_bed"])
                                            for q in ("youngs_modulus", "poisson", "density")
                                            for k in ("bottom_wall", "top_wall", "fine"))
                    and all(float(v) == x for k, v in m.items() for q, x in (("restitution", 0.8), ("friction", 0.5))
                            if k.startswith(q))})
    return bed


def shear_run(bin_dir, bed, cwd, tag, R, coupling, gamma_dot, p0, passes, fines, max_time, fraction, seed=1, kappa=0.0):
    """percola-shear at 1 thread under /usr/bin/time; its JSON summary plus wall and RSS."""
    cmd = [os.path.join(bin_dir, "percola-shear"), "--in", bed, "--out", f"{tag}.h5", "--R", str(R),
           "--coupling", coupling, "--gamma-dot", repr(gamma_dot), "--P0", repr(p0), "--kappa", repr(kappa) if kappa else "0",
           "--passes", str(passes), "--max-time", str(max_time), "--active-fines", str(fines),
           "--dt-fraction", repr(fraction), "--threads", "1", "--seed", str(seed), "--quiet",
           "--overlap-bound", str(OVERLAP_BOUND)]
    load0 = loadavg()
    out, wall, rss = timed(cmd, cwd, tag)
    j = last_json(out)
    user, system = map(float, open(os.path.join(cwd, f"time.{tag}")).read().split()[2:4])
    j.update({"process_seconds": wall, "cpu_seconds": user + system, "peak_rss_mib": rss, "load_before": load0,
              "load_after": loadavg(), "code": "percola", "cores": 1})
    return j


def liggghts_percolation(bed, work, R, gamma_dot, n_fines, passes, max_time, dt, reuse, kappa=0.0, load=None,
                         planes=False, fixed_gap=False, percola_wall_masses=False):
    """The same run in LIGGGHTS: the percola bed as a data file (both codes start from the same
    state), fines as atom type 4 placed at t = 0 just below the top plane as percola inserts them
    (centre 1.01 fine radii below it, random x, z where they overlap nothing, the top wall's x
    velocity), never interacting with each other (neigh_modify exclude type 4 4), the whole
    system at the fine's timestep; run in chunks until `passes` fines are below the band. With
    kappa > 0 the bed particles (type 1) get percola's per-particle drag, fix addforce with
    kappa gamma_dot m (gamma_dot (y - y_bottom) - v_x); `load` is the top wall's extra force (N,
    default the 1000 Pa of the reference scene). With `planes`, the bed particles and the fines
    also meet percola's two planes behind the walls, as in percola, where every particle meets
    them (fix wall/gran primitive planes: the bottom plane, and the top plane at its initial
    height, moving in x with the wall), so that nothing leaves through the holes of the walls'
    monolayers. LIGGGHTS drops an atom that leaves the box (`lost ignore`, for fines that
    escape upward); a bed atom lost is an error of the set-up, so the run counts the bed
    atoms at the end and reports how many were lost. With `fixed_gap` the top wall does not
    move in y (fix move linear V 0 0, no load) and its plane stays at the bed's top plane. With
    `percola_wall_masses` (for a fixed gap, where the walls' masses move nothing) each wall
    particle's mass is 1e12 times its own: percola's contacts count a wall particle with
    infinite mass, so that m* (and with it the damping) is the other particle's mass; LIGGGHTS
    otherwise takes the moving top-wall particle's own mass and halves m* there."""
    lig = os.path.join(work, "liggghts")
    os.makedirs(lig, exist_ok=True)
    rng = np.random.default_rng(20261213)
    Lx, Lz, d = bed["Lx"], bed["Lz"], bed["d"]
    rf = 0.5 * d / R
    h0 = bed["top_y"] - bed["y_bottom"]
    vw = gamma_dot * h0
    pos, rad, kind = bed["pos"], bed["radius"], bed["kind"]
    yf = bed["top_y"] - 1.01 * rf
    fines = []
    while len(fines) < n_fines:
        x, z = rng.uniform(0, Lx), rng.uniform(0, Lz)
        dx = x - pos[:, 0]
        dx -= Lx * np.round(dx / Lx)
        dz = z - pos[:, 2]
        dz -= Lz * np.round(dz / Lz)
        dy = yf - pos[:, 1]
        if np.all(dx * dx + dy * dy + dz * dz >= (rf + rad) ** 2):
            fines.append((x, yf, z))
    if not bed["material_uniform"]:
        raise SystemExit("bench: error: the LIGGGHTS percolation run needs one material for every kind (e 0.8, mu 0.5)")
    youngs, poisson = bed["youngs"], bed["poisson"]
    n_bed = len(rad)
    lines = ["LIGGGHTS data file: the percola bed of the benchmark plus a batch of fines (bench/run_bench.py)", "",
             f"{n_bed + n_fines} atoms", "4 atom types", "",
             f"0 {Lx!r} xlo xhi", "0 0.25 ylo yhi", f"0 {Lz!r} zlo zhi", "", "Atoms", ""]
    for k in range(n_bed):
        x, y, z = pos[k]
        mk = bed["mass"][k]
        if percola_wall_masses and kind[k] != 0:
            mk *= 1e12
        rho = mk / (4 / 3 * math.pi * rad[k] ** 3)
        lines.append(f"{k + 1} {int(kind[k]) + 1} {2 * rad[k]!r} {rho!r} {x % Lx!r} {y!r} {z % Lz!r}")
    for i, (x, y, z) in enumerate(fines):
        lines.append(f"{n_bed + i + 1} 4 {2 * rf!r} {RHO!r} {x!r} {y!r} {z!r}")
    lines += ["", "Velocities", ""]
    for k in range(n_bed):
        v, w = bed["vel"][k], bed["omega"][k]
        if kind[k] == 2:
            v = (vw, v[1], 0.0)
        lines.append(f"{k + 1} {v[0]!r} {v[1]!r} {v[2]!r} {w[0]!r} {w[1]!r} {w[2]!r}")
    for i in range(n_fines):
        lines.append(f"{n_bed + i + 1} {vw!r} 0 0 0 0 0")
    with open(os.path.join(lig, "perc.data"), "w") as f:
        f.write("\n".join(lines) + "\n")
    sample_every = max(1, round(0.1 * math.sqrt(d / G) / dt))  # percola's sample interval
    chunk = 2000
    max_chunks = int(math.ceil(max_time / dt / chunk))
    y_low = bed["y_bottom"] + BAND[0] * h0 - 0.2 * d
    n_top = int((kind == 2).sum())
    fy = -(P_TOP * Lx * Lz if load is None else load) / n_top
    # The top plane follows the rigid top wall in y: re-placed before every chunk at the wall
    # particles' centre of mass plus its offset at the start (they move as one body).
    top_mask = kind == 2
    offset = bed["top_y"] - float((bed["mass"][top_mask] * pos[top_mask, 1]).sum() / bed["mass"][top_mask].sum())
    top_plane = (f"fix ptop mobile wall/gran model hertz tangential history primitive type 3 yplane ${{ytop}} "
                 f"shear x {vw!r}\n")
    top_motion = (f"fix shM top move linear {vw!r} 0.0 0.0\n" if fixed_gap else
                  f"fix shF top aveforce NULL {fy!r} NULL\nfix shM top move linear {vw!r} NULL 0.0\n")
    drag = "" if not planes else (
        f"fix pbot mobile wall/gran model hertz tangential history primitive type 2 yplane {bed['y_bottom']!r}\n"
        f"variable ytop equal xcm(top,y)+{offset!r}\n" + top_plane)
    replace_plane = "" if not planes or fixed_gap else "unfix ptop\n" + top_plane
    drag += "" if not kappa else (
        f"variable fdrag atom {kappa!r}*{gamma_dot!r}*mass*({gamma_dot!r}*(y-{bed['y_bottom']!r})-vx)\n"
        "fix ctl bed addforce v_fdrag 0.0 0.0\n")
    script = f"""# percolation run of the benchmark (section 3), written by bench/run_bench.py
atom_style   granular
atom_modify  map array
boundary     p f p
newton       off
communicate  single vel yes
units        si
processors   * 1 *
read_data    perc.data
neighbor     {SKIN} bin
neigh_modify delay 0 exclude type 4 4
fix m1 all property/global youngsModulus peratomtype {youngs!r} {youngs!r} {youngs!r} {youngs!r}
fix m2 all property/global poissonsRatio peratomtype {poisson!r} {poisson!r} {poisson!r} {poisson!r}
fix m3 all property/global coefficientRestitution peratomtypepair 4 {' '.join(['0.8'] * 16)}
fix m4 all property/global coefficientFriction    peratomtypepair 4 {' '.join(['0.5'] * 16)}
pair_style   gran model hertz tangential history
pair_coeff   * *
timestep     {dt!r}
fix gravi all gravity 9.81 vector 0.0 -1.0 0.0
group bed type 1
group bot type 2
group top type 3
group fines type 4
group mobile type 1 4
group dumped type 3 4
fix integr mobile nve/sphere
fix frz bot freeze
{top_motion}{drag}region rlow block INF INF INF {y_low!r} INF INF units box
variable done equal {n_fines}-count(fines)+count(fines,rlow)
thermo_style custom step atoms ke v_done cpu
thermo       {chunk}
thermo_modify norm no lost ignore
dump fd dumped custom {sample_every} perc.dump id type y vy
dump_modify fd sort id
variable i loop {max_chunks}
label chunks
{replace_plane}run {chunk}
if "${{done}} >= {passes}" then "jump SELF finished"
next i
jump SELF chunks
label finished
print "percolation: ${{done}} fines below the band after $(step) steps"
print "bed atoms at the end: $(count(bed))"
"""
    with open(os.path.join(lig, "in.perc"), "w") as f:
        f.write(script)
    key = sha(os.path.join(lig, "in.perc")) + sha(os.path.join(lig, "perc.data"))
    stamp, saved = os.path.join(lig, "stamp"), os.path.join(lig, "run.json")
    if reuse and os.path.exists(stamp) and open(stamp).read() == key and os.path.exists(saved):
        log("LIGGGHTS percolation run: reusing the cached run (--reuse-liggghts)")
        run = json.load(open(saved))
        run["reused_from_cache"] = True
    else:
        for old in ("perc.dump", "stamp"):
            if os.path.exists(os.path.join(lig, old)):
                os.remove(os.path.join(lig, old))
        log(f"LIGGGHTS percolation run: 1 rank, {n_fines} fines, until {passes} passes (dt {dt:.4g} s)")
        load0 = loadavg()
        wall = mpirun(1, "-in in.perc", lig, "perc")
        text = open(os.path.join(lig, "log.perc")).read()
        loops = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", text)
        rss = float(open(os.path.join(lig, "rss.perc.rank0")).read().split()[0]) / 1024.0
        bed_end = re.findall(r"^bed atoms at the end: (\d+)", text, re.M)
        run = {"code": "LIGGGHTS", "bed_atoms_lost": int((kind == 0).sum()) - int(bed_end[-1]) if bed_end else None,
               "cores": 1, "process_seconds": wall, "loop_seconds": sum(float(m[0]) for m in loops),
               "steps": sum(int(m[2]) for m in loops), "peak_rss_mib": rss, "load_before": load0,
               "load_after": loadavg(), "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
               "reused_from_cache": False}
        with open(saved, "w") as f:
            json.dump(run, f, indent=1)
        with open(stamp, "w") as f:
            f.write(key)
    rss_file = os.path.join(lig, "rss.perc.rank0")  # /usr/bin/time: peak KiB, wall, user, system
    if os.path.exists(rss_file):
        run["cpu_seconds"] = sum(map(float, open(rss_file).read().split()[2:4]))
    run.update({"dt_s": dt, "sample_every_steps": sample_every, "fines": n_fines, "wall_speed_m_s": vw,
                "fine_radius_m": rf, "chunk_steps": chunk})
    run.update(liggghts_passes(os.path.join(lig, "perc.dump"), bed, dt, passes, d, rigid_top=planes))
    return run


def jackknife_ratio(num, den, batches=JACKKNIFE_BATCHES):
    """statistics.cpp's ratio_of_sums: delete-one-batch jackknife over samples in order."""
    parts = [(a, b) for a, b in zip(num, den) if b > 0]
    return _jackknife(parts, batches, lambda t: t[0] / t[1] if t[1] > 0 else float("nan"))


def jackknife_rms(count, s1, s2, batches=JACKKNIFE_BATCHES):
    """statistics.cpp's rms_about_mean."""
    parts = [(c, a, b) for c, a, b in zip(count, s1, s2) if c > 0]
    return _jackknife(parts, batches, lambda t: math.sqrt(max(0.0, t[2] / t[0] - (t[1] / t[0]) ** 2)))


def _jackknife(parts, batches, est):
    n = len(parts)
    total = np.sum(np.array(parts), axis=0) if n else None
    value = est(total) if n else float("nan")
    B = min(batches, n)
    if B < 2:
        return value, float("nan")
    loo = []
    for b in range(B):
        batch = np.sum(np.array(parts[b * n // B:(b + 1) * n // B]), axis=0)
        loo.append(est(total - batch))
    loo = np.array(loo)
    return value, float(math.sqrt((B - 1) / B * np.sum((loo - loo.mean()) ** 2)))


def liggghts_passes(dump_path, bed, dt, passes, d, rigid_top=False):
    """percola's pass bookkeeping (lib/percolation/measurement.cpp) applied to the dumped fines:
    heights above the bottom plane, band [0.2 h, 0.8 h] with h(t) from the top lattice (its top
    = the top plane), each segment between frames clipped to the band linearly in time, a pass
    completed on first reaching the band's bottom after entering it; the run ends at the frame
    of the `passes`-th completion, open passes included as percola includes them. v_rms from
    the fines inside the band at each frame (the frames are percola's sample interval apart).
    A fine above the top plane has escaped (percola's rule; LIGGGHTS's lattice has holes of
    0.41 d and no plane behind it, so a fine inserted among the top lattice spheres can rise
    through); when it comes back below the plane it starts a new pass there, as percola
    re-inserts an escaped fine below the top wall. With `rigid_top` the top plane is percola's:
    its start height moved with the wall particles' mean height (a random monolayer's highest
    sphere top is not the plane)."""
    frames = read_dump(dump_path)
    yb = bed["y_bottom"]
    r_top = float(bed["radius"][bed["kind"] == 2].max())
    y3_start = None
    current, records = {}, []
    completed = escaped = 0
    t_end = None

    def new_pass(t, yi, lo, hi):
        inside = lo <= yi <= hi
        rec = {"t": t, "y": yi, "disp": 0.0, "time": 0.0, "entered": inside, "inside": inside,
               "entry_time": t if inside else float("nan"), "status": "open", "n": 0.0, "s1": 0.0, "s2": 0.0,
               "left_upward": 0}
        records.append(rec)
        return rec

    for step, _, a in frames:
        t = step * dt
        typ, ids, y, vy = a["type"], a["id"], a["y"], a["vy"]
        if rigid_top:
            if y3_start is None:
                y3_start = float(y[typ == 3].mean())
            top = bed["top_y"] + float(y[typ == 3].mean()) - y3_start
        else:
            top = (y[typ == 3]).max() + r_top
        h = top - yb
        lo, hi = yb + BAND[0] * h, yb + BAND[1] * h
        fm = typ == 4
        for i, yi, vi in zip(ids[fm].astype(int), y[fm], vy[fm]):
            s = current.get(i)
            if s is None:
                current[i] = new_pass(t, yi, lo, hi)
                continue
            if s["status"] == "completed":
                continue
            if s["status"] == "escaped":
                if yb <= yi <= top:
                    current[i] = new_pass(t, yi, lo, hi)
                continue
            if yi < yb or yi > top:
                s["status"] = "escaped"
                escaped += 1
                continue
            t0, y0, y1 = s["t"], s["y"], yi
            if y1 != y0:
                A, Bc = min(max(y0, lo), hi), min(max(y1, lo), hi)
                s["disp"] += Bc - A
                s["time"] += (t - t0) * (Bc - A) / (y1 - y0)
            elif lo <= y0 <= hi:
                s["time"] += t - t0
            if not s["entered"] and y1 <= hi:
                s["entered"] = True
                s["entry_time"] = t0 + (t - t0) * (y0 - hi) / (y0 - y1) if y0 > hi else t0
            if s["inside"] and y1 > hi:
                s["left_upward"] += 1
            s["inside"] = lo <= y1 <= hi
            s["t"], s["y"] = t, y1
            if s["entered"] and y1 < lo:
                s["status"] = "completed"
                completed += 1
                continue
            if s["inside"]:
                s["n"] += 1
                s["s1"] += vi
                s["s2"] += vi * vi
        if completed >= passes:
            t_end = t
            break
    t_first = frames[0][0] * dt
    recs = sorted((s for s in records if s["time"] > 0), key=lambda s: s["entry_time"])
    vp, vp_se = jackknife_ratio([s["disp"] for s in recs], [s["time"] for s in recs])
    samp = sorted((s for s in records if s["n"] > 0), key=lambda s: s["entry_time"])
    vr, vr_se = jackknife_rms([s["n"] for s in samp], [s["s1"] for s in samp], [s["s2"] for s in samp])
    scale = math.sqrt(G * d)
    open_ = [s for s in records if s["status"] == "open"]
    return {"n_passes": completed, "n_escaped": escaped, "n_inserted": len(records),
            "frames_used": len(frames) if t_end is None else sum(1 for fr in frames if fr[0] * dt <= t_end),
            "simulated_time": (t_end if t_end is not None else frames[-1][0] * dt) - t_first,
            "v_p": vp, "v_p_stderr": vp_se, "v_p_star": -vp / scale, "v_p_star_stderr": vp_se / scale,
            "v_rms_star": vr / scale, "v_rms_star_stderr": vr_se / scale,
            "n_inside_at_end": sum(1 for s in open_ if s["inside"]),
            "n_never_reached_band": sum(1 for s in open_ if not s["entered"])}


def combined(a, sa, b, sb):
    return (a - b) / math.hypot(sa, sb)


def section3(bin_dir, dump, work, reuse):
    """R = 10 at gd* = 0.1 on the reference bed: the same number of passes from percola tracer,
    percola two-way and LIGGGHTS, all on one core."""
    w3 = os.path.join(work, "percolation")
    bed_path = percola_bed_from_dump(bin_dir, dump, w3)
    bed = read_bed(bed_path)
    d = bed["d"]
    gamma_dot = GD_STAR * math.sqrt(G / d)
    runs = {}

    def percola_runs(coupling, reps, first):
        done = []
        for rep in range(first, first + reps):
            log(f"section 3: percola-shear {coupling}, R = {R3}, {FINES3} active fines, {PASSES3} passes, 1 thread"
                + (f" (run {rep + 1}/{TRACER_REPS})" if coupling == "tracer" else ""))
            done.append(shear_run(bin_dir, bed_path, w3, f"shear_{coupling}", R3, coupling, gamma_dot,
                                  bed["P0"], PASSES3, FINES3, MAX_TIME3, bed["dt_fraction"]))
        return done

    def median_run(done):
        done = sorted(done, key=lambda j: j["process_seconds"])
        chosen = dict(done[len(done) // 2])
        chosen["repeat_process_seconds"] = [j["process_seconds"] for j in done]
        chosen["repeat_cpu_seconds"] = [j["cpu_seconds"] for j in done]
        return chosen

    # The tracer run is short: TRACER_REPS identical runs (the same seed, bit-identical results), the median
    # wall time reported, as this shared machine's speed drifts by tens of percent within minutes; half of them
    # before the two-way and LIGGGHTS runs and half after, so that they span the same stretch of time.
    before = (TRACER_REPS + 1) // 2
    tracer = percola_runs("tracer", before, 0)
    runs["percola_two-way"] = median_run(percola_runs("two-way", 1, 0))
    dt_fine = runs["percola_two-way"]["dt_fine"]
    runs["LIGGGHTS"] = liggghts_percolation(bed, w3, R3, gamma_dot, FINES3, PASSES3, MAX_TIME3, dt_fine, reuse)
    tracer += percola_runs("tracer", TRACER_REPS - before, before)
    runs["percola_tracer"] = median_run(tracer)
    L = runs["LIGGGHTS"]
    for k in ("percola_tracer", "percola_two-way"):
        P = runs[k]
        P["speedup_vs_liggghts"] = L["process_seconds"] / P["process_seconds"]
        P["speedup_vs_liggghts_loop"] = L["loop_seconds"] / P["wall_seconds"]  # run loops only
        P["v_p_star_difference_in_combined_se_vs_liggghts"] = combined(P["v_p_star"], P["v_p_star_stderr"],
                                                                        L["v_p_star"], L["v_p_star_stderr"])
        P["v_rms_star_difference_in_combined_se_vs_liggghts"] = combined(P["v_rms_star"], P["v_rms_star_stderr"],
                                                                          L["v_rms_star"], L["v_rms_star_stderr"])
    T, W = runs["percola_tracer"], runs["percola_two-way"]
    T["v_p_star_difference_in_combined_se_vs_two_way"] = combined(T["v_p_star"], T["v_p_star_stderr"],
                                                                   W["v_p_star"], W["v_p_star_stderr"])
    return {"R": R3, "gamma_dot_star": GD_STAR, "gamma_dot": gamma_dot, "P0_Pa": bed["P0"], "fines": FINES3,
            "passes": PASSES3, "max_time_s": MAX_TIME3, "dt_bed_s": bed["dt_bed"], "dt_fraction": bed["dt_fraction"],
            "bed": os.path.relpath(bed_path, os.path.dirname(work)), "runs": runs}


# ---- 5. the drag control at the top of the range ------------------------------------------------

GD5 = 1.0                 # gd* of section 5
R5 = 7
KAPPA5 = 150.0            # the per-particle drag's gain (percola-equilibrate --control drag default)
FINES5 = 150
PASSES5 = 100
MAX_TIME5 = 20.0


SCENE5 = ["--lx", "12", "--lz", "8", "--height", "16", "--seed", "1"]  # the sensitivity table's scene


def equilibrated_drag_bed(bin_dir, bed_path, work, gamma_dot):
    """percola-equilibrate of a bed at gamma_dot under the per-particle drag (its P0 search and
    verification), the top wall then held at its height and z (the gap the drag's P0 gives).
    Cached on the input's hash and the options."""
    import h5py
    os.makedirs(work, exist_ok=True)
    eq, fixed, stamp = (os.path.join(work, n) for n in ("eq.h5", "eq_fixed_gap.h5", "eq.stamp"))
    opts = ["--gamma-dot", repr(gamma_dot), "--control", "drag", "--kappa", repr(KAPPA5), "--threads", "1", "--quiet"]
    key = sha(bed_path) + " ".join(opts) + " fixed gap"
    if not (os.path.exists(stamp) and open(stamp).read() == key and os.path.exists(fixed)):
        log(f"section 5: percola-equilibrate at gd* = {GD5} under the drag (kappa {KAPPA5:g})")
        out, _, _ = timed([os.path.join(bin_dir, "percola-equilibrate"), "--in", bed_path, "--out", eq] + opts, work,
                          "equilibrate")
        with open(os.path.join(work, "eq.json"), "w") as f:
            f.write(out.strip().split("\n")[-1] + "\n")
        shutil.copyfile(eq, fixed)
        with h5py.File(fixed, "r+") as f:
            for q in ("free_y", "free_z"):
                f["top_wall"].attrs[q] = 0
            f["top_wall"].attrs["vy"] = 0.0
            f["top_wall"].attrs["vz"] = 0.0
        with open(stamp, "w") as f:
            f.write(key)
    return fixed, json.load(open(os.path.join(work, "eq.json")))


def section5(bin_dir, work, reuse):
    """R = 7 at gd* = 1 under the per-particle drag, in both codes at the P0 percola-equilibrate
    finds for it: percola tracer, percola two-way and LIGGGHTS (fix addforce). The scene is the
    sensitivity table's 12 d x 8 d x 16 d bed of percola's default material: on the reference
    bed (Y = 5e6 Pa) the drag's P0 at gd* = 1 is about 6 kPa, P0 / Y = 1.2e-3, where bed
    overlaps reach 0.4 of a radius and a two-way fine pressed between the top wall and a bed
    sphere reached its whole radius (percola's overlap bound stopped the run)."""
    w5 = os.path.join(work, "control")
    bed0 = prepared_bed(bin_dir, w5, "bed", SCENE5, "section 5")
    d = read_bed(bed0)["d"]
    gamma_dot = GD5 * math.sqrt(G / d)
    bed_path, eq = equilibrated_drag_bed(bin_dir, bed0, w5, gamma_dot)
    bed = read_bed(bed_path)
    runs = {}
    for coupling in ("tracer", "two-way"):
        # Reused with --reuse-liggghts when the bed and percola-shear are those of the saved run.
        saved = os.path.join(w5, f"shear_{coupling}.run.json")
        key = sha(bed_path) + sha(os.path.join(bin_dir, "percola-shear")) + f"{R5} {FINES5} {PASSES5} {MAX_TIME5} {KAPPA5}"
        if reuse and os.path.exists(saved) and json.load(open(saved)).get("cache_key") == key:
            log(f"section 5: percola-shear {coupling}: reusing the saved run")
            runs[f"percola_{coupling}"] = json.load(open(saved))
            continue
        log(f"section 5: percola-shear {coupling}, R = {R5}, {FINES5} active fines, {PASSES5} passes, drag, 1 thread")
        runs[f"percola_{coupling}"] = shear_run(bin_dir, bed_path, w5, f"shear_{coupling}", R5, coupling, gamma_dot,
                                                bed["P0"], PASSES5, FINES5, MAX_TIME5, bed["dt_fraction"], kappa=KAPPA5)
        runs[f"percola_{coupling}"]["cache_key"] = key
        with open(saved, "w") as f:
            json.dump(runs[f"percola_{coupling}"], f)
    dt_fine = runs["percola_two-way"]["dt_fine"]
    runs["LIGGGHTS"] = liggghts_percolation(bed, w5, R5, gamma_dot, FINES5, PASSES5, MAX_TIME5, dt_fine, reuse,
                                            kappa=KAPPA5, load=bed["applied_force"], planes=True, fixed_gap=True,
                                            percola_wall_masses=True)
    L = runs["LIGGGHTS"]
    for k in ("percola_tracer", "percola_two-way"):
        P = runs[k]
        for q in ("v_p_star", "v_rms_star"):
            P[f"{q}_difference_in_combined_se_vs_liggghts"] = combined(P[q], P[f"{q}_stderr"], L[q], L[f"{q}_stderr"])
    return {"R": R5, "gamma_dot_star": GD5, "gamma_dot": gamma_dot, "kappa": KAPPA5, "P0_Pa": bed["P0"],
            "scene": " ".join(SCENE5), "youngs_modulus_Pa": bed["youngs"], "poisson": bed["poisson"],
            "equilibrate": {k: eq.get(k) for k in ("P0", "phi", "phi_controlled", "control", "kappa",
                                                   "control_force_ratio", "profile_linearity_error", "v_rms_bed_star")},
            "percola_commit": git_commit(), "fines": FINES5, "passes": PASSES5, "max_time_s": MAX_TIME5, "dt_bed_s": bed["dt_bed"],
            "bed": os.path.relpath(bed_path, os.path.dirname(work)), "runs": runs}


# ---- 4. speed against error ----------------------------------------------------------------

FRACTIONS4 = (0.05, 0.1, 0.2, 0.3)
R4 = 10
FINES4 = 20
PASSES4 = 60
MAX_TIME4 = 6.0
SMALL_BED = ["--lx", "10", "--lz", "5", "--height", "10", "--seed", "3"]


def prepared_bed(bin_dir, work, name, opts, what):
    """A percola-prepared bed, cached on its options: WORK/NAME.h5."""
    os.makedirs(work, exist_ok=True)
    path, stamp = os.path.join(work, f"{name}.h5"), os.path.join(work, f"{name}.stamp")
    opts = opts + ["--quiet"]
    key = " ".join(opts)
    if not (os.path.exists(stamp) and open(stamp).read() == key and os.path.exists(path)):
        log(f"{what}: percola-prepare of the bed")
        timed([os.path.join(bin_dir, "percola-prepare"), "--out", path] + opts, work, f"prepare_{name}")
        with open(stamp, "w") as f:
            f.write(key)
    return path


def small_bed(bin_dir, work):
    """A small percola-prepared bed (10 d x 5 d x 10 d) of the reference material under its top
    wall's weight."""
    return prepared_bed(bin_dir, work, "small", SMALL_BED + [
        "--youngs-modulus", str(YOUNGS), "--poisson", str(POISSON), "--restitution", "0.8", "--friction", "0.5",
        "--density", str(RHO)], "section 4")


def section4(bin_dir, work):
    w4 = os.path.join(work, "speed_vs_error")
    path = small_bed(bin_dir, w4)
    bed = read_bed(path)
    d = bed["d"]
    gamma_dot = GD_STAR * math.sqrt(G / d)
    rows = []
    for coupling in ("two-way", "tracer"):
        for fr in FRACTIONS4:
            log(f"section 4: {coupling}, dt fraction {fr}")
            j = shear_run(bin_dir, path, w4, f"{coupling}_{fr}", R4, coupling, gamma_dot, bed["P0"], PASSES4,
                          FINES4, MAX_TIME4, fr)
            j["dt_fraction_requested"] = fr
            rows.append(j)
    det = {}
    for fr in FRACTIONS4:
        log(f"section 4: percola-dt-errors at {fr}")
        out, wall, _ = timed([os.path.join(bin_dir, "percola-dt-errors"), "--dt-fraction", str(fr),
                              "--youngs-modulus", str(YOUNGS), "--poisson", str(POISSON)], w4, f"dt_errors_{fr}")
        det[str(fr)] = last_json(out)
    ref = next(r for r in rows if r["coupling"] == "two-way" and r["dt_fraction_requested"] == min(FRACTIONS4))
    for r in rows:
        for q in ("v_p_star", "v_rms_star"):
            r[f"{q}_difference_vs_reference"] = r[q] - ref[q]
            r[f"{q}_difference_in_combined_se"] = (0.0 if r is ref else
                                                  combined(r[q], r[f"{q}_stderr"], ref[q], ref[f"{q}_stderr"]))
    plot_speed_vs_error(rows, det, os.path.join(os.path.dirname(work), "speed_vs_error.png"))
    return {"R": R4, "gamma_dot_star": GD_STAR, "gamma_dot": gamma_dot, "P0_Pa": bed["P0"], "fines": FINES4,
            "passes": PASSES4, "max_time_s": MAX_TIME4, "bed": os.path.relpath(path, os.path.dirname(work)),
            "bed_particles": int(len(bed["radius"])), "bed_spheres": int((bed["kind"] == 0).sum()),
            "h_over_d": (bed["top_y"] - bed["y_bottom"]) / d, "reference": "two-way at dt fraction 0.05",
            "runs": rows, "deterministic": det}


def plot_speed_vs_error(rows, det, path):
    """Wall time against the statistical errors (signed, relative to the reference run, bars the
    combined standard error) and against the deterministic errors of the same dt fraction."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ref = next(x for x in rows if x["coupling"] == "two-way" and x["dt_fraction_requested"] == min(FRACTIONS4))
    fig, ax = plt.subplots(1, 2, figsize=(11, 5.2))
    for coupling, mk, ls in (("two-way", "o", "-"), ("tracer", "s", "--")):
        rs = [r for r in rows if r["coupling"] == coupling]
        w = [r["process_seconds"] for r in rs]
        for q, col, dx in (("v_p_star", "C0", 1.0), ("v_rms_star", "C1", 1.03)):
            rel = [r[f"{q}_difference_vs_reference"] / ref[q] for r in rs]
            se = [(r[f"{q}_stderr"] if r is ref else math.hypot(r[f"{q}_stderr"], ref[f"{q}_stderr"])) / ref[q] for r in rs]
            ax[0].errorbar([x * dx for x in w], rel, yerr=se, marker=mk, color=col, ls=ls, capsize=2,
                           label=f"{q.replace('_star', '*')} {coupling}")
            if q == "v_p_star":
                for r, x, y in zip(rs, w, rel):
                    ax[0].annotate(f"{r['dt_fraction_requested']:g}", (x, y), fontsize=7, xytext=(3, 4), textcoords="offset points")
        fr = [r["dt_fraction_requested"] for r in rs]
        for key, col, lab in (("e0.80_restitution_error", "C2", "restitution e = 0.8"),
                              ("e0.50_restitution_error", "C3", "restitution e = 0.5"),
                              ("e0.80_contact_time_error", "C4", "contact time e = 0.8"),
                              ("gas_max_relative_energy_error", "C5", "elastic gas energy drift")):
            ax[1].plot(w, [abs(det[str(f)][key]) for f in fr], marker=mk, color=col, ls=ls, label=f"{lab}, {coupling}")
    ax[0].axhline(0, color="k", lw=0.6)
    ax[0].set_xscale("log")
    ax[0].set_xlabel("wall time of the run (s, 1 thread)")
    ax[0].set_ylabel("(value - reference) / reference")
    ax[0].set_title("v_p*, v_rms* against two-way at 0.05 t_R (labels: dt fraction;\nbars: combined standard error)", fontsize=9)
    ax[1].set_xscale("log")
    ax[1].set_yscale("log")
    ax[1].set_xlabel("wall time of the percolation run at that dt fraction (s, 1 thread)")
    ax[1].set_ylabel("|relative error|")
    ax[1].set_title("deterministic errors of the same dt fraction (percola-dt-errors)", fontsize=9)
    ax[1].legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    ax[0].legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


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
    ap.add_argument("--render", action="store_true", help="only rewrite bench.md from an existing bench.json")
    ap.add_argument("--sections", default="1,2,3,4,5",
                    help="comma-separated sections to run (1 stepping, 2 agreement, 3 percolation run, 4 speed "
                         "against error, 5 the drag control at gd* = 1); the others keep their results from the "
                         "existing bench.json")
    ap.add_argument("--reuse-liggghts", action="store_true",
                    help="sections 3 and 5: reuse the cached LIGGGHTS percolation run if its inputs are unchanged")
    a = ap.parse_args()
    sections = {int(x) for x in a.sections.split(",") if x.strip()}
    if not sections <= {1, 2, 3, 4, 5}:
        raise SystemExit(f"bench: error: --sections takes numbers from 1 to 5, not {a.sections}")
    if a.render:
        with open(os.path.join(a.out, "bench.json")) as f:
            res = json.load(f)
        if "speed_vs_error" in res:
            s4 = res["speed_vs_error"]
            plot_speed_vs_error(s4["runs"], s4["deterministic"], os.path.join(a.out, "speed_vs_error.png"))
        write_markdown(res, os.path.abspath(a.out), a.profile_notes)
        return

    bin_dir = os.path.abspath(a.bin)
    bench = os.path.join(bin_dir, "percola-bench")
    needed = (["percola-bench"] if sections & {1, 2} else []) + (["percola-prepare", "percola-shear"] if sections & {3, 4, 5} else []) \
        + (["percola-equilibrate"] if 5 in sections else []) \
        + (["percola-dt-errors"] if 4 in sections else [])
    for exe in needed:
        if not os.path.exists(os.path.join(bin_dir, exe)):
            raise SystemExit(f"bench: error: {os.path.join(bin_dir, exe)} not found (build percola first)")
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

    old = {}
    if os.path.exists(os.path.join(out, "bench.json")) and sections != {1, 2, 3, 4, 5}:
        with open(os.path.join(out, "bench.json")) as f:
            old = json.load(f)
    result = dict(old)
    dates = dict(old.get("section_dates", {}))
    seconds = dict(old.get("section_seconds", {}))
    for k in ("1", "2"):  # a bench.json from before the sections were separate
        if "date" in old and "summary" in old and k not in dates:
            dates[k] = old["date"]
    now = lambda: datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    if sections & {1, 2}:
        t_sec = time.monotonic()
        # ---- 1. timed rounds ---------------------------------------------------------------
        if 1 in sections:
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

            result.update({"rounds": a.reps, "percola_openmp_environment": OMP_NOTE,
                           "liggghts_mpirun": "mpirun --bind-to core --mca btl self,vader (as shared/reference/liggghts/run_bench.sh)",
                           "runs": runs, "summary": summary, "percola_state_hashes": hashes})
            seconds["1"], dates["1"] = time.monotonic() - t_sec, now()
            t_sec = time.monotonic()
        if 2 in sections:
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

            result.update({"agreement": agreement,
                           "agreement_note": {"window": "second half of the run", "sample_every_steps": SAMPLE_EVERY,
                                              "phi_dump_every_steps_liggghts": DUMP_EVERY, "blocks": BLOCKS,
                                              "phi_at_start_python": phi0_python, "phi_at_start_percola": phi0_percola}})
            seconds["2"], dates["2"] = time.monotonic() - t_sec, now()

    if 3 in sections:
        t_sec = time.monotonic()
        result["percolation"] = section3(bin_dir, dump, work, a.reuse_liggghts)
        seconds["3"], dates["3"] = time.monotonic() - t_sec, now()
    if 4 in sections:
        t_sec = time.monotonic()
        result["speed_vs_error"] = section4(bin_dir, work)
        seconds["4"], dates["4"] = time.monotonic() - t_sec, now()
    if 5 in sections:
        t_sec = time.monotonic()
        result["control_check"] = section5(bin_dir, work, a.reuse_liggghts)
        seconds["5"], dates["5"] = time.monotonic() - t_sec, now()

    _, _, a0 = read_dump(dump)[0]
    t0 = a0["type"]
    result.update({
        "issue": 8,
        "date": now(),
        "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine(),
                    "note": "shared machine: other work ran at the same time (load averages per run)"},
        "scene": {"particles": int(len(t0)), "bed": int((t0 == 1).sum()), "bottom_wall": int((t0 == 2).sum()),
                  "top_wall": int((t0 == 3).sum()), "youngs_modulus_Pa": YOUNGS, "poisson": POISSON,
                  "dt_s": DT, "skin_m": SKIN, "gamma_dot": GAMMA_DOT, "wall_speed_m_s": vw,
                  "applied_pressure_Pa": P_TOP, "steps": a.steps if sections & {1, 2} else old.get("scene", {}).get("steps", a.steps),
                  "start": os.path.relpath(dump, out),
                  "settle_reproduced_reference_dump": same_dump},
        "sections_run_last": sorted(sections), "section_dates": dates, "section_seconds": seconds,
        "bench_seconds": time.monotonic() - t_start,
    })
    with open(os.path.join(out, "bench.json.tmp"), "w") as f:
        json.dump(result, f, indent=1)
    os.replace(os.path.join(out, "bench.json.tmp"), os.path.join(out, "bench.json"))
    write_markdown(result, out, a.profile_notes)
    log(f"wrote {os.path.join(out, 'bench.md')} and bench.json in {result['bench_seconds']:.0f} s")




def fmt_opt(v, spec=".2f"):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def markdown_percolation(res):
    L = []
    p = res.get("percolation")
    L.append("## 3. Percolation run\n")
    if not p:
        L.append("Not run yet (`bench/run_bench.py --sections 3`).\n")
        return L
    r = p["runs"]
    T, W, G_ = r["percola_tracer"], r["percola_two-way"], r["LIGGGHTS"]
    L.append(f"Fines of R = {p['R']} (d_f = d/R, rho_f = rho, bed-fine e = 0.8, mu = 0.5, never interacting with "
             f"each other) at gd* = {p['gamma_dot_star']} (gamma_dot = {p['gamma_dot']:.4f} 1/s) on the reference bed "
             f"(Y = {YOUNGS:g} Pa, nu = {POISSON}, lattice walls, P0 = {p['P0_Pa']:.1f} Pa = the 1000 Pa load plus the top "
             f"wall's weight, no stabilising force, the top wall's z held fixed, skin 0.2 d). Both codes start from the "
             f"same state: percola's re-settling of the reference dump (`{p['bed']}`, by `percola-prepare "
             f"--from-liggghts-dump`), which LIGGGHTS reads as a data file. Every code collects {p['passes']} passes "
             f"(a pass: a fine that entered the band 0.2 h - 0.8 h and reached its bottom) with {p['fines']} fines in "
             f"the bed, on ONE core (percola `--threads 1`, LIGGGHTS 1 MPI rank):\n")
    L.append(f"- percola tracer: the bed at dt = {T['dt_bed']:.4g} s ({T['dt_fraction']:.3f} of its Rayleigh time, the "
             f"reference dt), the fines sub-cycled at {T['dt_fine']:.4g} s, no reaction on the bed; {p['fines']} active "
             f"fines, each re-inserted below the top wall when its pass ends;")
    L.append(f"- percola two-way: the whole system at the fine's timestep {W['dt_fine']:.4g} s, fines pushing back; "
             f"the same insertion;")
    L.append(f"- LIGGGHTS 3.8: fines as atom type 4 (`neigh_modify exclude type 4 4`), one batch of {G_['fines']} placed at "
             f"t = 0 as percola inserts them (centre 1.01 fine radii below the top plane, random x, z where they overlap "
             f"nothing, the top wall's x velocity), the whole system at percola two-way's timestep {G_['dt_s']:.4g} s; "
             f"the top wall at the constant speed {G_['wall_speed_m_s']:.4f} m/s (gamma_dot h0, plane to plane), y from "
             f"`fix aveforce` with the 1000 Pa load, bottom lattice frozen; positions and vertical velocities of the fines "
             f"dumped every {G_['sample_every_steps']} steps (percola's sample interval 0.1 sqrt(d/g)); run in chunks of "
             f"{G_['chunk_steps']} steps until {p['passes']} fines are below the band. The script applies percola's pass "
             f"bookkeeping (lib/percolation/measurement.cpp) to the dumps: band residence clipped linearly between frames, "
             f"v_p = total band displacement / total band time over every fine that has entered the band (those still "
             f"inside at the P-th pass included), the standard errors by the same 20-batch jackknife over passes in order "
             f"of band entry; v_rms from the fines inside the band at each frame.\n")
    L.append("| code | passes | simulated s | wall s (process) | speed-up vs LIGGGHTS | CPU s | v_p* | v_p* vs LIGGGHTS (comb. SE) | v_rms* | peak RSS MiB | load before |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, k in (("percola tracer", "percola_tracer"), ("percola two-way", "percola_two-way"), ("LIGGGHTS 3.8", "LIGGGHTS")):
        x = r[k]
        sp = f"{x['speedup_vs_liggghts']:.1f}x" if "speedup_vs_liggghts" in x else "1"
        dv = f"{x['v_p_star_difference_in_combined_se_vs_liggghts']:+.2f}" if k != "LIGGGHTS" else "-"
        L.append(f"| {name} | {x['n_passes']} | {x['simulated_time']:.3f} | {x['process_seconds']:.1f} | {sp} | {fmt_opt(x.get('cpu_seconds'), '.1f')} | "
                 f"{x['v_p_star']:.4f} ± {x['v_p_star_stderr']:.4f} | {dv} | {x['v_rms_star']:.4f} ± {x['v_rms_star_stderr']:.4f} | "
                 f"{x['peak_rss_mib']:.1f} | {x['load_before']:.1f} |")
    L.append("")
    if "repeat_process_seconds" in T:
        L.append(f"The tracer row is the median of {len(T['repeat_process_seconds'])} identical runs (same seed, "
                 f"bit-identical results; {(len(T['repeat_process_seconds']) + 1) // 2} before the two-way and LIGGGHTS "
                 f"runs, the rest after them): wall " + ", ".join(f"{x:.1f}" for x in T["repeat_process_seconds"]) +
                 " s, CPU " + ", ".join(f"{x:.1f}" for x in T["repeat_cpu_seconds"]) + " s; against LIGGGHTS's "
                 f"{G_['process_seconds']:.1f} s these are " +
                 ", ".join(f"{G_['process_seconds'] / x:.1f}x" for x in T["repeat_process_seconds"]) + ".\n")
    ok = abs(T["v_p_star_difference_in_combined_se_vs_liggghts"]) < 3 and abs(W["v_p_star_difference_in_combined_se_vs_liggghts"]) < 3
    L.append(f"Targets (measured, not asserted): percola tracer at least 20x faster than LIGGGHTS on the same number of "
             f"passes: **{T['speedup_vs_liggghts']:.1f}x** ({'met' if T['speedup_vs_liggghts'] >= 20 else 'NOT met'}); "
             f"two-way {W['speedup_vs_liggghts']:.1f}x. v_p* within three combined standard errors of LIGGGHTS: tracer "
             f"{T['v_p_star_difference_in_combined_se_vs_liggghts']:+.2f}, two-way "
             f"{W['v_p_star_difference_in_combined_se_vs_liggghts']:+.2f} ({'met' if ok else 'NOT met'}); tracer against "
             f"two-way {T['v_p_star_difference_in_combined_se_vs_two_way']:+.2f}. v_rms* against LIGGGHTS: tracer "
             f"{T['v_rms_star_difference_in_combined_se_vs_liggghts']:+.2f}, two-way "
             f"{W['v_rms_star_difference_in_combined_se_vs_liggghts']:+.2f} combined SE.\n")
    L.append(f"LIGGGHTS's loop time (sum of its chunks) was {G_['loop_seconds']:.1f} s of its {G_['process_seconds']:.1f} s "
             f"({G_['steps']} steps); percola's own timer (`wall_seconds`, the run without start-up and output): tracer "
             f"{T['wall_seconds']:.1f} s, two-way {W['wall_seconds']:.1f} s; on these loop times the speed-ups are "
             f"{G_['loop_seconds'] / T['wall_seconds']:.1f}x (tracer) and {G_['loop_seconds'] / W['wall_seconds']:.1f}x "
             f"(two-way)." + (
                 f" On CPU time (user + system, which the other work on the machine disturbs less than wall time) "
                 f"they are {G_['cpu_seconds'] / T['cpu_seconds']:.1f}x and {G_['cpu_seconds'] / W['cpu_seconds']:.1f}x; "
                 f"per step, LIGGGHTS spent {1e3 * G_['cpu_seconds'] / G_['steps']:.2f} ms of CPU on its {G_['steps']} steps "
                 f"of the whole system, percola tracer {1e3 * T['cpu_seconds'] / (T['simulated_time'] / T['dt_bed']):.2f} ms "
                 f"per bed step with its fine sub-steps ({T['simulated_time'] / T['dt_bed']:.0f} bed steps), so the "
                 f"speed-up is about R x the per-step ratio x the ratio of simulated times."
                 if all("cpu_seconds" in x for x in (T, W, G_)) else "") + f" Largest overlap / smaller radius of the run (always a fine's): tracer "
             f"{fmt_opt(T.get('max_overlap_ratio'))}, two-way {fmt_opt(W.get('max_overlap_ratio'))} "
             f"(percola-shear run with `--overlap-bound {OVERLAP_BOUND}`). "
             f"Other counts: inserted tracer {T['n_inserted']}, two-way {W['n_inserted']}; escaped tracer {T['n_escaped']}, "
             f"two-way {W['n_escaped']}, LIGGGHTS {G_['n_escaped']}; still inside the band at the end tracer "
             f"{T['n_inside_at_end']}, two-way {W['n_inside_at_end']}, LIGGGHTS {G_['n_inside_at_end']}."
             + (" The LIGGGHTS run was REUSED from the cache (`--reuse-liggghts`), timed on " + G_["date"] + "."
                if G_.get("reused_from_cache") else "") + "\n")
    L.append("Differences of set-up: percola drives the top wall at gamma_dot h(t) (h the current plane gap), LIGGGHTS at "
             "the constant gamma_dot h0; percola re-inserts a fine when its pass ends (so the open passes at the end are "
             "mostly re-inserted fines near the top of the band), LIGGGHTS has one batch (its open passes at the end are "
             "the slowest fines of the batch); percola's top-wall contacts use the wall's body mass, LIGGGHTS's the lattice "
             "sphere's (section 2); with fines, percola's planes behind the lattices matter (section 2's bed never touches "
             "them): the lattices' holes (about 0.41 d across) pass a fine of d/10, and a fine inserted among the top "
             "lattice's spheres can rise through them, which percola's top plane stops and LIGGGHTS does not (the "
             f"{G_['n_escaped']} upward escapes of LIGGGHTS's fines above; each one starts a new pass when the fine comes "
             "back below the plane, as percola would re-insert it).\n")
    return L


def markdown_speed_vs_error(res):
    L = []
    s = res.get("speed_vs_error")
    L.append("## 4. Speed against error\n")
    if not s:
        L.append("Not run yet (`bench/run_bench.py --sections 4`).\n")
        return L
    L.append(f"A smaller percolation case: a percola-prepared bed (`{s['bed']}`: {s['bed_spheres']} bed spheres, "
             f"{s['bed_particles']} particles with the random wall monolayers, 10 d x 5 d, h = {s['h_over_d']:.1f} d) of the "
             f"reference material under its top wall's weight (P0 = {s['P0_Pa']:.1f} Pa), no stabilising force, R = {s['R']} "
             f"at gd* = {s['gamma_dot_star']}, {s['fines']} active fines, {s['passes']} passes per run, 1 thread; the "
             f"timestep fraction of the Rayleigh time swept in both couplings (tracer: the bed's and the fine's step are "
             f"both that fraction of their own Rayleigh times). Statistical errors: v_p* and v_rms* against the "
             f"reference run ({s['reference']}), in combined standard errors (|z| < 2: within noise). Deterministic "
             f"errors of the same fraction from `percola-dt-errors` (head-on collision of two 5 mm spheres at 1 m/s, "
             f"averaged over {next(iter(s['deterministic'].values()))['phases']} impact phases: restitution error "
             f"(measured - e)/e, which is zero in continuous time, and contact time against the same collision at 0.002 "
             f"t_R; elastic frictionless gas of 500 spheres over 0.03 s: largest relative energy drift).\n")
    L.append("| coupling | dt fraction | dt fine (s) | wall s | CPU s | passes | v_p* | diff (comb. SE) | v_rms* | diff (comb. SE) | max overlap / r | peak RSS MiB | load |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in s["runs"]:
        ref = r["dt_fraction_requested"] == min(FRACTIONS4) and r["coupling"] == "two-way"
        zp = "reference" if ref else f"{r['v_p_star_difference_vs_reference']:+.4f} ({r['v_p_star_difference_in_combined_se']:+.1f})"
        zr = "reference" if ref else f"{r['v_rms_star_difference_vs_reference']:+.4f} ({r['v_rms_star_difference_in_combined_se']:+.1f})"
        L.append(f"| {r['coupling']} | {r['dt_fraction_requested']:g} | {r['dt_fine']:.3g} | {r['process_seconds']:.1f} | "
                 f"{fmt_opt(r.get('cpu_seconds'), '.1f')} | {r['n_passes']} | {r['v_p_star']:.4f} ± {r['v_p_star_stderr']:.4f} | {zp} | "
                 f"{r['v_rms_star']:.4f} ± {r['v_rms_star_stderr']:.4f} | {zr} | {fmt_opt(r.get('max_overlap_ratio'))} | {r['peak_rss_mib']:.1f} | {r['load_before']:.1f} |")
    L.append("")
    L.append("| dt fraction | restitution error e = 0.8 | e = 0.5 | contact-time error e = 0.8 | e = 0.5 | elastic gas max energy drift |")
    L.append("|---|---|---|---|---|---|")
    for fr, j in sorted(s["deterministic"].items(), key=lambda kv: float(kv[0])):
        L.append(f"| {float(fr):g} | {j['e0.80_restitution_error']:+.2e} | {j['e0.50_restitution_error']:+.2e} | "
                 f"{j['e0.80_contact_time_error']:+.2e} | {j['e0.50_contact_time_error']:+.2e} | "
                 f"{j['gas_max_relative_energy_error']:.2e} |")
    L.append("")
    noisy = [r for r in s["runs"] if not (r["coupling"] == "two-way" and r["dt_fraction_requested"] == min(FRACTIONS4))]
    within = [f"{r['coupling']} {r['dt_fraction_requested']:g}" for r in noisy
              if abs(r["v_p_star_difference_in_combined_se"]) < 2 and abs(r["v_rms_star_difference_in_combined_se"]) < 2]
    outside = [f"{r['coupling']} {r['dt_fraction_requested']:g}" for r in noisy if r not in [x for x in noisy if f"{x['coupling']} {x['dt_fraction_requested']:g}" in within]]
    L.append("Within noise (both |z| < 2): " + (", ".join(within) if within else "none") + "; outside: "
             + (", ".join(outside) if outside else "none") + ".\n")
    det = s["deterministic"]
    fr = sorted(det, key=float)
    L.append("Reading the tables: the deterministic errors fall with the timestep as they should, the restitution and "
             "contact-time errors about in proportion to dt (first order) and the elastic gas's energy drift about as "
             "dt^2 (" + ", ".join(f"{det[f]['gas_max_relative_energy_error']:.1e}" for f in fr) + " at " + ", ".join(fr)
             + "), except the restitution of e = 0.8, whose phase-averaged error at the largest fraction is smaller than at "
             "0.2 (a contact resolved by a handful of steps; the worst phase is in bench.json). ")
    ref_run = next(r for r in s["runs"] if r["coupling"] == "two-way" and r["dt_fraction_requested"] == min(FRACTIONS4))
    ok_runs = [r for r in noisy if f"{r['coupling']} {r['dt_fraction_requested']:g}" in within]
    if not outside:
        tail = ("The statistical differences of v_p* and v_rms* are all within noise at these run lengths (a few per cent "
                "standard error): no timestep-fraction or coupling error is resolvable here, so on this case the cheapest "
                "run gives the same answer as the most expensive (two-way at " + f"{min(FRACTIONS4):g}) at ")
    else:
        worst = max((r for r in noisy if f"{r['coupling']} {r['dt_fraction_requested']:g}" in outside),
                    key=lambda r: max(abs(r["v_p_star_difference_in_combined_se"]), abs(r["v_rms_star_difference_in_combined_se"])))
        tail = (f"Outside the noise ({', '.join(outside)}) the difference is resolved at these run lengths (the "
                f"largest, {worst['coupling']} at {worst['dt_fraction_requested']:g}: v_p* "
                f"{worst['v_p_star_difference_in_combined_se']:+.1f}, v_rms* {worst['v_rms_star_difference_in_combined_se']:+.1f} "
                "combined SE), so such a run is no substitute for the reference; the cheapest run within noise gives the "
                "same answer as the most expensive (two-way at " + f"{min(FRACTIONS4):g}) at ")
    cheapest = min(ok_runs, key=lambda r: r["process_seconds"]) if ok_runs else None
    L[-1] += tail + (f"{ref_run['process_seconds'] / cheapest['process_seconds']:.0f}x less wall time ({cheapest['coupling']} at "
                     f"{cheapest['dt_fraction_requested']:g})" if cheapest else "-") + \
        ". Wall times were measured on the shared machine (load column).\n"
    L.append("![wall time against error](speed_vs_error.png)\n")
    return L


def markdown_control(res):
    L = ["## 5. The drag control at gd* = 1\n"]
    p = res.get("control_check")
    if not p:
        L.append("Not run yet (`bench/run_bench.py --sections 5`).\n")
        return L
    r, e = p["runs"], p["equilibrate"]
    G_ = r["LIGGGHTS"]
    L.append(f"An independent check of the top of the Letter's range: at gd* = {p['gamma_dot_star']:g} (gamma_dot = "
             f"{p['gamma_dot']:.3f} 1/s) a bed with no control shears in a band under the top wall (the reference bed "
             f"stays at phi 0.609, its vrms* 0.22), so both codes get the same per-particle drag on the bed particles, F_x = kappa gamma_dot m (gamma_dot (y - y_bottom) "
             f"- v_x) with kappa = {p['kappa']:g} (percola `--control drag`; LIGGGHTS `fix addforce` with an atom-style "
             f"variable). The bed is the sensitivity table's scene (`percola-prepare {p['scene']}`: percola's default "
             f"material, Y = {p['youngs_modulus_Pa']:g} Pa, nu = {p['poisson']:g}, e = 0.8, mu = 0.5, random monolayer "
             f"walls), not the reference bed: at gd* = 1 the drag's P0 on the reference bed (Y = 5e6 Pa) is about 6 kPa, "
             f"P0 / Y = 1.2e-3, where a two-way fine pressed between the top wall and a bed sphere reached its whole "
             f"radius. It is equilibrated by percola-equilibrate under that drag (`{p['bed']}`: "
             f"P0 = {p['P0_Pa']:.1f} Pa, band phi {fmt_opt(e.get('phi'), '.4f')}, phi_controlled "
             f"{e.get('phi_controlled')}, profile linearity error {fmt_opt(e.get('profile_linearity_error'), '.4f')}, "
             f"bed vrms* {fmt_opt(e.get('v_rms_bed_star'), '.3f')}, control force ratio {fmt_opt(e.get('control_force_ratio'), '.3f')}), then "
             f"sheared at the gap that P0 gives, the top wall held at its height in both codes (percola: the wall "
             f"not free in y or z, so its speed gamma_dot h is constant; LIGGGHTS: `fix move linear` at that speed), "
             f"with fines of R = {p['R']} "
             f"as in section 3: {p['fines']} fines, {p['passes']} passes, one core each, the same pass bookkeeping; "
             f"in LIGGGHTS the bed particles and the fines also meet percola's two planes behind the walls (`fix "
             f"wall/gran` primitive planes, the top one moving in x at the wall's speed), as every particle does in "
             f"percola, and each wall particle carries 1e12 times its mass, so that a wall contact's effective mass is "
             f"the other particle's as in percola (`fix move` would otherwise halve it). Bed atoms LIGGGHTS lost during "
             f"the run: {G_.get('bed_atoms_lost', 'not counted')}. The top wall moves at "
             f"gamma_dot h = {p['runs']['LIGGGHTS']['wall_speed_m_s']:.2f} m/s. percola "
             f"built from commit {p.get('percola_commit', 'unknown')}. "
             f"If the codes agree and vp* stays flat at high gd*, the cause is the scene or the control, not the engine.\n")
    L.append("| code | passes | simulated s | CPU s | v_p* | vs LIGGGHTS (comb. SE) | v_rms* | vs LIGGGHTS (comb. SE) | max overlap / r |")
    L.append("|---|---|---|---|---|---|---|---|---|")
    for name, k in (("percola tracer", "percola_tracer"), ("percola two-way", "percola_two-way"), ("LIGGGHTS 3.8", "LIGGGHTS")):
        x = r[k]
        dp = f"{x['v_p_star_difference_in_combined_se_vs_liggghts']:+.2f}" if k != "LIGGGHTS" else "-"
        dr = f"{x['v_rms_star_difference_in_combined_se_vs_liggghts']:+.2f}" if k != "LIGGGHTS" else "-"
        L.append(f"| {name} | {x['n_passes']} | {x['simulated_time']:.3f} | {fmt_opt(x.get('cpu_seconds'), '.1f')} | "
                 f"{x['v_p_star']:.4f} ± {x['v_p_star_stderr']:.4f} | {dp} | {x['v_rms_star']:.4f} ± "
                 f"{x['v_rms_star_stderr']:.4f} | {dr} | {fmt_opt(x.get('max_overlap_ratio'))} |")
    L.append("")
    ok = {k: all(abs(r[k][f"{q}_difference_in_combined_se_vs_liggghts"]) < 3 for q in ("v_p_star", "v_rms_star"))
          for k in ("percola_tracer", "percola_two-way")}
    T = r["percola_tracer"]
    L.append(f"Target (measured, not asserted): vp* and vrms* within three combined standard errors of LIGGGHTS: "
             f"percola two-way **{'met' if ok['percola_two-way'] else 'NOT met'}**, percola tracer "
             f"**{'met' if ok['percola_tracer'] else 'NOT met'}**. Set-up differences left: percola re-inserts each fine "
             f"whose pass ends, LIGGGHTS keeps its one batch ({r['LIGGGHTS']['n_inserted']} pass records from "
             f"{p['fines']} fines); LIGGGHTS's fines escaped upward {G_['n_escaped']} times; percola's top plane "
             f"counts the top wall's mass in m*, LIGGGHTS's plane an infinite one (plane contacts only)." +
             (" The LIGGGHTS run was REUSED from the cache (`--reuse-liggghts`)." if G_.get("reused_from_cache") else "")
             + "\n")
    if not ok["percola_tracer"] and ok["percola_two-way"]:
        L.append(f"The tracer's vrms* is {100 * (T['v_rms_star'] / G_['v_rms_star'] - 1):+.1f} % "
                 f"({T['v_rms_star_difference_in_combined_se_vs_liggghts']:+.1f} SE) off LIGGGHTS and off percola's own "
                 f"two-way run: the bias of a coupling without reaction on the bed (its fines were pressed to "
                 f"{fmt_opt(T.get('max_overlap_ratio'))} of their radius), not of the engine; the two-way run, the "
                 f"physical model, agrees.\n")
    L.append("What the check found on the way: in the first version of this set-up the planes behind the walls met "
             "only LIGGGHTS's fines, so its bed particles left through the holes of the top monolayer, which the "
             "wall drives at 4 m/s, and LIGGGHTS dropped them silently (`thermo_modify lost ignore`): 67 of 1697 in "
             "one second of a bed-only run. The thinning bed's vrms* fell to 0.73 against percola's 0.79 (each "
             "converged in dt), and the fines' vp* and vrms* read 0.156 and 1.263. The planes now meet every "
             "particle, as in percola, and the run counts the bed atoms it ends with.\n")
    return L


def write_markdown(res, out, notes_path):
    sc, sm = res["scene"], res["summary"]
    L = []
    L.append("# percola against LIGGGHTS on the reference scene\n")
    dates = res.get("section_dates", {})
    when = "; ".join(f"section {k} on {v}" for k, v in sorted(dates.items())) or res["date"]
    L.append(f"Generated by `make -f Makefile.study bench` (`bench/run_bench.py`): {when}; "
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
    L.append(f"Runtime settings: LIGGGHTS as `{res['liggghts_mpirun']}`; percola with `{res['percola_openmp_environment']}` "
             "(libgomp's threads otherwise spin about 300 000 times at each barrier before sleeping, and on a shared "
             "machine a barrier whose other thread has lost its core then costs a whole time slice).\n")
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
    L.append("Remaining differences in the contact law and set-up (percola's choices are docs/model.md, section Contact law):\n")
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
    L += markdown_percolation(res)
    L += markdown_speed_vs_error(res)
    L += markdown_control(res)
    if notes_path and os.path.exists(notes_path):
        L.append(open(notes_path).read().rstrip() + "\n")
    with open(os.path.join(out, "bench.md.tmp"), "w") as f:
        f.write("\n".join(L))
    os.replace(os.path.join(out, "bench.md.tmp"), os.path.join(out, "bench.md"))


if __name__ == "__main__":
    main()
