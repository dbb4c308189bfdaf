"""The study's cost model (docs/model.md, "The cost model"): for every stage run a study asks
for, the predicted bed steps, fine sub-steps and CPU time, with their basis.

    make -f Makefile.study plan STUDY=name      the runs still to do and the total
    scripts/plan.py --commands FILE ...         the same from the recipe lines of `make -n`

A stage run's cost is counted, not timed:
- the scene: bed and wall particles from percola-prepare's options (0.58 of the box's volume
  in spheres of diameter d; each rough wall 0.5 covered by spheres of diameter d), or from the
  bed's file where it exists;
- the timesteps: 0.2 (--dt-fraction) of the Rayleigh time of the smallest particle the step
  integrates (the bed's smallest, (1 - polydispersity / 2) d / 2; in two-way the fine's), and
  for tracer and sub-cycled fines ceil(dt_bed / dt_fine) sub-steps per bed step;
- the simulated time: equilibrate's strains over gamma_dot (spin-up, 4 windows, verification),
  prepare's settling (0.5 s, or the bed's), and for shear the first of --max-time, the time
  for --passes and the time for --target-stderr, from a model of vp* (below);
- CPU seconds per particle-step of the bed and per fine sub-step of each coupling, measured
  once per machine by a short calibration (`--calibrate`) and cached.

vp* (the time a pass takes) from the Letter's laws: the universal form of Eq. 2,
vp* = c1 gd' (1 - exp(-1/gd')), gd' = -C gd*, 1/C = c1 c2 ln P_p, with c1 = 0.09 sqrt(R),
c2 = 1 and P_p(R) linear from 0.17 at R = 2 to 0.93 at R = 6 and 1 from 6.5 (the published
values), falling as (0.1 / gd*)^0.4 above gd* = 0.1 (the default scene's R = 8 runs: 0.209,
0.159, 0.096 and 0.090 at gd* = 0.2, 0.4, 0.8 and 1.5); a static bed below the threshold
holds its fines (the run goes to --max-time). A pass takes the fall from the insertion to the
band's bottom (0.8 h) at vp* plus the drift's follow-up (--drift-lag fine collision times).
The relative standard error after n passes is k / sqrt(n), k = 0.3 + 0.5 gd* (the sensitivity
runs' v_p: 0.27-0.28 at gd* = 0.03, 0.19-0.45 at 0.1, 0.74 at 1; the paper grid's worst of v_d,
v_p and v_rms on the default scene: 0.67 at gd* = 1 and 1.07 at 1.5 for R = 10, 0.88 at 1 for
R = 6.5), and v_d needs 20 jackknife blocks of 256 samples, after which the confirming quarter
more passes takes the run to 1.2 times the blocks' time (1.15-1.24 on that grid). More than 64
fines at once are correlated (they share the band's state): the passes needed grow as
(A / 64)^0.35 (R = 10 at gd* = 1: 1 255 passes with 256 fines against 775 with 64).
"""

import argparse
import json
import math
import os
import re
import shlex
import socket
import subprocess
import sys
import tempfile
import time

G_DEFAULT, D_DEFAULT = 9.81, 0.005
DEFAULTS = dict(young=5e7, poisson=0.3, density=2500.0, dt_fraction=0.2, polydispersity=0.1, wall_coverage=0.5)
PHI_BED = 0.58
WINDOWS_ASSUMED = 4
SETTLE_ASSUMED = 0.5  # s
CALIBRATION_VERSION = 2


# ---- parsing the recipe lines --------------------------------------------------------------

STAGE_LINE = re.compile(r"(\S*/percola-(prepare|equilibrate|shear|throats|fit))\s+(.*?)\s--out\s+(\S+)")


def parse_commands(text):
    """[(stage, {option: [values]}, out)] from the recipe lines `make -n` printed."""
    runs = []
    for line in text.splitlines():
        m = STAGE_LINE.search(line)
        if not m:
            continue
        args = m.group(3)
        args = re.sub(r"--P0\s+\$\$?\(.*?\)\)?(?=\s|$)", "", args)  # SHEAR_P0_BED's substitution
        opts = {}
        words = shlex.split(args)
        i = 0
        while i < len(words):
            w = words[i]
            if w.startswith("--"):
                vals = []
                while i + 1 < len(words) and not words[i + 1].startswith("--"):
                    vals.append(words[i + 1])
                    i += 1
                opts.setdefault(w[2:], []).append(vals)
            i += 1
        runs.append((m.group(2), opts, m.group(4)))
    return runs


def last(opts, name, default=None, cast=float):
    """The last value given for an option (a stage takes the last of an option given twice)."""
    v = opts.get(name)
    if not v or not v[-1]:
        return default
    return cast(v[-1][0])


# ---- the physics of the counts -------------------------------------------------------------


def rayleigh(radius, density, young, poisson):
    shear = young / (2 * (1 + poisson))
    return math.pi * radius * math.sqrt(density / shear) / (0.1631 * poisson + 0.8766)


class Scene:
    """A bed's size and material, from percola-prepare's options or its file's JSON line."""

    def __init__(self, opts, json_line=None):
        self.d = last(opts, "d", D_DEFAULT)
        self.g = last(opts, "gravity", G_DEFAULT)
        lx, lz, height = last(opts, "lx", 20.0), last(opts, "lz", 10.0), last(opts, "height", 20.0)
        self.young = last(opts, "youngs-modulus", DEFAULTS["young"])
        self.poisson = last(opts, "poisson", DEFAULTS["poisson"])
        self.density = last(opts, "density", DEFAULTS["density"])
        self.dt_fraction = last(opts, "dt-fraction", DEFAULTS["dt_fraction"])
        pd = last(opts, "polydispersity", DEFAULTS["polydispersity"])
        cover = last(opts, "wall-coverage", DEFAULTS["wall_coverage"])
        self.n_bed = int(PHI_BED * lx * lz * height * 6 / math.pi)
        self.n_wall = 2 * int(round(cover * lx * lz / (math.pi / 4)))
        self.r_min = (1 - pd / 2) * self.d / 2
        self.h = 1.236 * height * self.d
        self.settle = SETTLE_ASSUMED
        self.source = "prepare options"
        self.dt = self.dt_fraction * rayleigh(self.r_min, self.density, self.young, self.poisson)
        if json_line:  # the bed exists: its counts
            self.n_bed = int(json_line.get("n_bed", self.n_bed))
            self.n_wall = int(json_line.get("n_particles", self.n_bed + self.n_wall)) - self.n_bed
            self.h = float(json_line.get("h", self.h))
            self.dt = float(json_line.get("dt", self.dt))
            self.settle = float(json_line.get("settle_time", self.settle))
            self.source = "the bed's file"

    @property
    def n(self):
        return self.n_bed + self.n_wall

    def fine_dt(self, R, fraction=None):
        f = fraction if fraction is not None else self.dt_fraction
        return f * rayleigh(self.d / (2 * R), self.density, self.young, self.poisson)


def p_p_published(R):
    if R >= 6.5:
        return 1.0
    if R >= 6:
        return 0.93 + (1 - 0.93) * (R - 6) / 0.5
    return max(0.01, 0.17 + (0.93 - 0.17) * (R - 2) / 4)


def vp_star_model(R, gd):
    c1 = 0.09 * math.sqrt(R)
    pp = p_p_published(R)
    if gd <= 0:
        return c1 if pp >= 1 else 0.0
    if pp >= 1:
        v = c1
    else:
        inv_c = c1 * 1.0 * math.log(pp)  # 1/C, c2 = 1
        gdp = -gd / inv_c
        v = c1 * gdp * (1 - math.exp(-1 / gdp))
    return v * (0.1 / gd) ** 0.4 if gd > 0.1 else v


def se_per_pass(gd):
    return 0.3 + 0.5 * gd


# ---- per stage -----------------------------------------------------------------------------


def predict(stage, opts, out, ctx):
    """{'bed_steps', 'fine_steps', 'particles', 'fines', 'coupling', 'sim_time', 'basis'} for one run."""
    if stage == "prepare":
        sc = ctx.scene_for_prepare(opts, out)
        t = min(sc.settle, last(opts, "max-time", 10.0))
        steps = t / sc.dt
        return dict(bed_steps=steps, fine_steps=0, particles=sc.n, fines=0, coupling="", sim_time=t,
                    basis=f"settling {t:.3g} s ({'the bed' if sc.source != 'prepare options' else 'assumed'}), {sc.source}")
    if stage == "equilibrate":
        sc = ctx.scene_of(last(opts, "in", cast=str))
        gdot = last(opts, "gamma-dot", 0.0)
        spin, window, verify = (last(opts, "spinup-strain", 1.0), last(opts, "window-strain", 0.5),
                                last(opts, "verify-strain", 3.0))
        windows = min(WINDOWS_ASSUMED, last(opts, "max-windows", 60, int))
        strain = spin + windows * window + verify
        t = strain / gdot if gdot > 0 else 1.0
        return dict(bed_steps=t / sc.dt, fine_steps=0, particles=sc.n, fines=0, coupling="", sim_time=t,
                    basis=f"strain {strain:.3g} ({windows} windows assumed) at {gdot:.4g} 1/s")
    if stage == "shear":
        return predict_shear(opts, ctx)
    return dict(bed_steps=0, fine_steps=0, particles=0, fines=0, coupling="", sim_time=0, basis="no integration")


def predict_shear(opts, ctx):
    src = last(opts, "in", cast=str)
    sc = ctx.scene_of(src)
    R = last(opts, "R", 5.0)
    coupling = last(opts, "coupling", "two-way", str)
    A = last(opts, "active-fines", 1, int)
    passes = last(opts, "passes", 100, int)
    max_time = last(opts, "max-time", 100.0)
    target = last(opts, "target-stderr", 0.0)
    fraction = last(opts, "dt-fraction", sc.dt_fraction)
    gdot = last(opts, "gamma-dot", None)
    if gdot is None:
        gdot = ctx.gamma_dot_of(src)
    gd = gdot * math.sqrt(sc.d / sc.g)
    interval = last(opts, "sample-interval", 0.0) or 0.1 * math.sqrt(sc.d / sc.g)
    lag = last(opts, "drift-lag", 8.0) * math.sqrt(sc.d / R / sc.g)
    vp = vp_star_model(R, gd)
    basis = []
    t = max_time
    why = "--max-time"
    if vp > 0:
        t_pass = 0.8 * sc.h / (vp * math.sqrt(sc.g * sc.d))
        cycle = t_pass + lag
        def time_for(n):
            return t_pass + cycle * max(0.0, n - A) / A
        if passes > 0 and time_for(passes) < t:
            t, why = time_for(passes), f"{passes} passes"
        if target > 0:
            k = se_per_pass(gd)
            n = max(100.0, (k / target) ** 2 * max(1.0, A / 64) ** 0.35) * 1.25
            # The drift's 20 blocks, then the confirming quarter more passes: 1.15-1.24 times
            # the blocks' time on the paper grid's runs that ended there (1.2 taken).
            tf = max(time_for(n), 1.2 * 20 * 256 * interval)
            if tf < t:
                t, why = tf, f"--target-stderr {target:g} (~{n:.0f} passes)"
        basis.append(f"vp* {vp:.3g} (model)")
    else:
        basis.append("vp* 0: a static bed holds fines below the threshold")
    dt_fine = sc.fine_dt(R, fraction)
    dt_bed = sc.dt * fraction / sc.dt_fraction
    if coupling == "two-way":
        dt_step = min(dt_bed, dt_fine)
        bed_steps = t / dt_step
        fine_steps = bed_steps
    else:
        sub = max(1, math.ceil(dt_bed / dt_fine - 1e-9))
        bed_steps = t / dt_bed
        fine_steps = bed_steps * sub
        basis.append(f"{sub} sub-steps")
    basis.append(f"{t:.3g} s by {why}")
    return dict(bed_steps=bed_steps, fine_steps=fine_steps, particles=sc.n, fines=A, coupling=coupling,
                sim_time=t, basis=", ".join(basis) + f"; {sc.source}")


def cpu_seconds(p, cal):
    """CPU seconds of a predicted run from the calibrated costs."""
    if not cal:
        return math.nan
    if p["coupling"] == "two-way":
        return p["bed_steps"] * (p["particles"] + p["fines"]) * cal["bed_particle_step_two-way"]
    if not p["coupling"]:  # prepare, equilibrate: the bed alone
        return p["bed_steps"] * p["particles"] * cal["bed_particle_step"]
    return (p["bed_steps"] * p["particles"] * cal["bed_particle_step_" + p["coupling"]]
            + p["fine_steps"] * p["fines"] * cal["fine_substep_" + p["coupling"]])


class Context:
    """The study's files, where they exist, and the commands that make the others."""

    def __init__(self, runs, a_priori=False):
        self.by_out = {out: (stage, opts) for stage, opts, out in runs}
        self.a_priori = a_priori

    def _json(self, path):
        if self.a_priori:
            return None
        try:
            with open(path + ".json") as f:
                return json.loads(f.read().strip().splitlines()[-1])
        except (OSError, ValueError, IndexError):
            return None

    def scene_for_prepare(self, opts, out):
        return Scene(opts, self._json(out))

    def scene_of(self, path):
        """The scene of a file: a bed, or the bed an equilibrated state came from."""
        seen = 0
        while path in self.by_out and seen < 10:
            stage, opts = self.by_out[path]
            if stage == "prepare":
                return Scene(opts, self._json(path))
            path = last(opts, "in", cast=str)
            seen += 1
        return Scene({}, self._json(path) if path else None)

    def gamma_dot_of(self, path):
        if path in self.by_out:
            return last(self.by_out[path][1], "gamma-dot", 0.0)
        j = self._json(path)
        return float(j.get("gamma_dot", 0.0)) if j else 0.0


# ---- calibration ---------------------------------------------------------------------------


def machine_key():
    cpu = ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{socket.gethostname()} | {cpu} | {os.cpu_count()} cores"


def child_cpu():
    import resource
    u = resource.getrusage(resource.RUSAGE_CHILDREN)
    return u.ru_utime + u.ru_stime


def calibrate(bin_dir):
    """CPU seconds per bed particle-step and per fine sub-step of each coupling, from short runs
    with 4 and 64 fines (R = 4) on the smoke box (10 x 6 x 12 d)."""
    with tempfile.TemporaryDirectory(prefix="percola-plan-") as tmp:
        def run(*a):
            return subprocess.run([os.path.join(bin_dir, a[0])] + list(a[1:]) + ["--quiet", "--threads", "1"], check=True,
                                  stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True).stdout
        bed, eq = os.path.join(tmp, "bed.h5"), os.path.join(tmp, "eq.h5")
        n = json.loads(run("percola-prepare", "--lx", "10", "--lz", "6", "--height", "12", "--seed", "1",
                           "--out", bed).strip().splitlines()[-1])["n_particles"]
        run("percola-equilibrate", "--in", bed, "--out", eq, "--gamma-dot", "4.43", "--spinup-strain", "0.1",
            "--window-strain", "0.1", "--verify-strain", "0.1", "--max-windows", "1")
        cal = dict(version=CALIBRATION_VERSION, machine=machine_key(), particles=n, when=time.strftime("%Y-%m-%d %H:%M:%S"))
        for coupling, t in (("two-way", 0.02), ("tracer", 0.15), ("subcycled", 0.15)):
            per = {}
            for A in (4, 64):
                c0 = child_cpu()
                out = run("percola-shear", "--in", eq, "--out", os.path.join(tmp, f"{coupling}-{A}.h5"), "--R", "4",
                          "--coupling", coupling, "--passes", "0", "--max-time", str(t), "--active-fines", str(A),
                          "--seed", "1")
                cpu = child_cpu() - c0
                s = json.loads(out.strip().splitlines()[-1])
                per[A] = (cpu, s["n_bed_steps"], s["n_fine_steps"])
            (c4, b4, f4), (c64, b64, f64) = per[4], per[64]
            if coupling == "two-way":  # the fines are System particles
                cal["bed_particle_step_two-way"] = c64 / (b64 * (n + 64))
                continue
            # cpu = steps N c_bed + fine steps A c_fine, from the two runs.
            c_fine = max(0.0, (c64 / b64 - c4 / b4) / (60 * f64 / b64))
            cal["fine_substep_" + coupling] = c_fine
            cal["bed_particle_step_" + coupling] = max(0.0, (c4 - f4 * 4 * c_fine) / (b4 * n))
        cal["bed_particle_step"] = cal["bed_particle_step_two-way"]
    return cal


def load_calibration(path, bin_dir, allow_run=True):
    try:
        with open(path) as f:
            cal = json.load(f)
        if cal.get("version") == CALIBRATION_VERSION and cal.get("machine") == machine_key():
            return cal
    except (OSError, ValueError):
        pass
    if not allow_run:
        return None
    print("percola plan: calibrating this machine's costs (once, about 30 s) ...", file=sys.stderr, flush=True)
    cal = calibrate(bin_dir)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path + ".tmp", "w") as f:
        json.dump(cal, f, indent=1)
    os.replace(path + ".tmp", path)
    return cal


# ---- the table -----------------------------------------------------------------------------


def human(seconds):
    if not math.isfinite(seconds):
        return "—"
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def plan(runs, ctx, cal, todo=None):
    rows = []
    for stage, opts, out in runs:
        if todo is not None and out not in todo:
            continue
        p = predict(stage, opts, out, ctx)
        p.update(stage=stage, out=out, cpu=cpu_seconds(p, cal) if stage in ("prepare", "equilibrate", "shear") else 0.0)
        rows.append(p)
    return rows


def print_plan(rows, study, cal, cores):
    print(f"# plan of study {study}: {len(rows)} stage runs still to do")
    ns = lambda k: f"{cal[k] * 1e9:.0f}"
    print(f"(CPU per bed particle-step: {ns('bed_particle_step_two-way')} ns two-way, {ns('bed_particle_step_tracer')} "
          f"tracer, {ns('bed_particle_step_subcycled')} sub-cycled; per fine sub-step: {ns('fine_substep_tracer')} ns "
          f"tracer, {ns('fine_substep_subcycled')} sub-cycled; calibrated {cal['when']} on {cal['machine']})"
          if cal else "(no calibration: CPU times unknown)")
    print(f"{'target':58s} {'bed steps':>10s} {'fine steps':>11s} {'CPU':>8s}  basis")
    total = 0.0
    for r in rows:
        total += r["cpu"] if math.isfinite(r["cpu"]) else 0.0
        print(f"{os.path.basename(r['out']):58s} {r['bed_steps']:10.3g} {r['fine_steps']:11.3g} {human(r['cpu']):>8s}  "
              f"{r['basis']}")
    print(f"total: {human(total)} of CPU; on {cores} cores, {human(total / max(1, cores))} if the runs spread evenly "
          f"(the longest run: {human(max([r['cpu'] for r in rows], default=0))})")
    return total


def wall_request(rows, tasks):
    """HH:MM:SS for the rows' CPU on `tasks` parallel runs (each run on one core's worth of
    CPU; threads only shorten it): the larger of the total over the tasks and the longest run,
    times 1.5, rounded up to the quarter hour, at least 15 minutes."""
    cpu = [r["cpu"] for r in rows if isinstance(r.get("cpu"), (int, float)) and math.isfinite(r["cpu"])]
    need = 1.5 * max(sum(cpu) / max(1, tasks), max(cpu, default=0.0))
    quarters = max(1, math.ceil(need / 900))
    minutes = quarters * 15
    return f"{minutes // 60:02d}:{minutes % 60:02d}:00"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--commands", help="the recipe lines of `make -n` for the study")
    ap.add_argument("--request", metavar="PLAN_JSON", help="print the SLURM wall time (HH:MM:SS) a plan's runs need "
                    "on --tasks x --cpus cores, and exit")
    ap.add_argument("--tasks", type=int, default=1)
    ap.add_argument("--cpus", type=int, default=1)
    ap.add_argument("--todo", help="file listing the targets still to do (default: every run in --commands)")
    ap.add_argument("--study", default="study")
    ap.add_argument("--bin", default="build/bin")
    ap.add_argument("--calibration", default="build/plan-calibration.json")
    ap.add_argument("--no-calibration", action="store_true", help="counts only, no CPU times")
    ap.add_argument("--cores", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--a-priori", action="store_true", help="predict from the options alone, ignoring existing files")
    ap.add_argument("--json", help="also write the rows here")
    a = ap.parse_args(argv)
    if a.request:
        with open(a.request) as f:
            print(wall_request(json.load(f)["rows"], a.tasks))
        return
    if not a.commands:
        ap.error("--commands is required")
    with open(a.commands) as f:
        runs = parse_commands(f.read())
    todo = None
    if a.todo:
        with open(a.todo) as f:
            todo = {line.strip() for line in f if line.strip()}
    cal = None if a.no_calibration else load_calibration(a.calibration, a.bin)
    rows = plan(runs, Context(runs, a.a_priori), cal, todo)
    total = print_plan(rows, a.study, cal, a.cores)
    if a.json:
        with open(a.json + ".tmp", "w") as f:
            json.dump(dict(study=a.study, total_cpu_seconds=total, rows=rows, calibration=cal), f, indent=1)
        os.replace(a.json + ".tmp", a.json)


if __name__ == "__main__":
    main()
