// percola-shear: fines of diameter d/R percolating through a sheared (or static) bed
// (docs/model.md, "Fines" and "Measurements"): passes through the measurement band, v_p,
// v_rms, trapping, depth, with checkpoints and bit-for-bit resume.
#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "analysis/invariants.hpp"
#include "core/error.hpp"
#include "io/progress.hpp"
#include "percolation/shear_run.hpp"
#include "stage/driver.hpp"
#include "stage/integrating.hpp"
#include "stage/thread_governor.hpp"
#include "state/checkpoint.hpp"

using namespace percola;
using namespace percola::percolation;
using stage::between;
using stage::non_negative;
using stage::positive;

int main(int argc, char** argv) {
  CLI::App app{"percola-shear: fines percolating through a sheared bed of large spheres"};
  stage::Stage stg("shear", app);
  ShearOptions o;
  std::string in, out, coupling = "two-way", integrator, trap_frame = "cage";
  double gamma_dot = 0, P0 = 0, kappa = 0, dt_fraction = 0, fine_density = 0, restitution = 0, friction = 0;
  std::uint64_t seed = 0;
  double checkpoint_every = 0, overlap_bound = 0;
  bool resume = false, quiet = false;
  app.add_option("--in", in, "equilibrated bed checkpoint (stage equilibrate, prepare or shear-checkpoint)")->required();
  app.add_option("--out", out, "output file (.h5)")->required();
  app.add_option("--R", o.size_ratio, "size ratio d/d_f, from 1.5 to 50")->capture_default_str()->check(between(1.5, 50));
  app.add_option("--coupling", coupling, "two-way (fines push back on the bed; the whole bed at the fine's timestep), tracer (fines sub-cycled "
                 "against the bed's motion, no reaction on it) or subcycled (fines and the bed particles they may touch "
                 "sub-cycled together, the fine-bed forces on both; the bed at its own timestep)")
      ->check(CLI::IsMember(percolation::kCouplingNames.names()))->capture_default_str();
  app.add_option("--passes", o.passes, "stop after this many fines reached the bottom of the band (0: by time only)")->capture_default_str()->check(between(0, 1e8));
  app.add_option("--max-time", o.max_time, "stop after this much simulated time (s)")->capture_default_str()->check(positive(1e6));
  app.add_option("--target-stderr", o.target_stderr, "stop once the bulk drift v_d, the band-transit v_p and v_rms each have a "
                 "standard error of at most this fraction of their value (checked every 5 % more passes, from 100 passes "
                 "and 20 batches on); 0: none. --passes and --max-time still cap the run")
      ->capture_default_str()->check(CLI::Range(0.0, 0.999));
  app.add_option("--active-fines", o.active_fines, "fines in the bed at once (they never interact), 1 to 100000")->capture_default_str()->check(between(1, 100000));
  app.add_option("--gamma-dot", gamma_dot, "shear rate (1/s); default the input's; 0: a static bed")->check(non_negative(1e6));
  app.add_option("--P0", P0, "overburden pressure (Pa); default the input's")->check(positive(1e10));
  app.add_option("--kappa", kappa, "drag profile control: its gain (dimensionless); default the input's (a layer-controlled input keeps its layer law)")->check(non_negative(1e6));
  app.add_option("--band-low", o.band_low, "bottom of the measurement band, fraction of h above the bottom plane")->capture_default_str()->check(between(0, 1));
  app.add_option("--band-high", o.band_high, "top of the measurement band, fraction of h above the bottom plane")->capture_default_str()->check(between(0, 1));
  app.add_option("--dt-fraction", dt_fraction, "timestep as a fraction of the Rayleigh time of the smallest particle integrated at that step, in (0, 1]; default the input's")->check(positive(1));
  app.add_option("--integrator", integrator, "improved|classic; default the input's")->check(CLI::IsMember(kIntegratorNames.names()));
  app.add_option("--fine-density", fine_density, "fine density (kg/m^3); default the bed's")->check(positive(1e6));
  app.add_option("--restitution-bed-fine", restitution, "bed-fine restitution, in (0, 1]; default the input's")->check(positive(1));
  app.add_option("--friction-bed-fine", friction, "bed-fine friction coefficient; default the input's")->check(non_negative(100));
  app.add_option("--seed", seed, "reseed the random generator (insertion places), a whole number >= 0; default: continue the input's")->check(non_negative());
  app.add_option("--sample-interval", o.sample_interval, "interval of the v_rms, phi and depth samples (s); 0: 0.1 sqrt(d/g); at most 1e7 samples over --max-time")->capture_default_str()->check(non_negative(1e6));
  app.add_option("--trap-window", o.trap_window, "trapping window, in units of the fine's collision time sqrt(d_f/g)")->capture_default_str()->check(positive(1e6));
  app.add_option("--trap-fraction", o.trap_fraction, "trapped while the vertical displacement over the window is below this, in d_f")->capture_default_str()->check(positive(1e6));
  app.add_option("--trap-exit", o.trap_exit, "a trapped fine is released when it is this far from where it was trapped, in d_f (>= --trap-fraction)")->capture_default_str()->check(positive(1e6));
  app.add_option("--trap-cutoff", o.trap_cutoff, "start of the trapping-time tail, in trap windows (>= 1): the reported "
                 "trapping time is the mean excess duration of the events beyond it")->capture_default_str()->check(between(1, 1e4));
  app.add_option("--hold-after", o.hold_after, "a fine that goes no lower by the trap exit distance for this long (s) is held: its pass ends (status held, "
                 "counted as n_held, left out of v_p) and a new fine is inserted; for static beds, whose closed pores never "
                 "release; 0: never")->capture_default_str()->check(non_negative(1e6));
  app.add_option("--trap-frame", trap_frame, "cage: the displacement is the fine's less that of the 4 bed particles nearest to it "
                 "(a trapped fine moves with its cage); box: the fine's own")->capture_default_str()->check(CLI::IsMember(percolation::kTrapFrameNames.names()));
  app.add_option("--drift-lag", o.drift_lag, "largest lag of the bulk-drift estimator v_d, in fine collision times sqrt(d_f/g); "
                 "a completed pass's fine is followed this long before re-insertion")->capture_default_str()->check(positive(1e4));
  app.add_option("--fine-skin", o.fine_skin, "tracer: fine-bed neighbour skin, in d (raised to cover the bed's fastest motion)")->capture_default_str()->check(positive(10));
  app.add_option("--batches", o.batches, "batches of the jackknife standard errors, 2 to 100000")->capture_default_str()->check(between(2, 100000));
  app.add_option("--overlap-bound", overlap_bound, "stop if an overlap in the bed (and two-way fines) exceeds this fraction of the smaller radius; 0: "
                 "10 times the static Hertz overlap under the scene's largest load, at least 0.1")->capture_default_str()->check(non_negative(1));
  app.add_option("--trajectory-every", o.trajectory.every,
                 "store a frame of the fines' positions every this much simulated time (s) in OUT's /trajectory, "
                 "played by OUT.trajectory.xdmf; 0: none. A frame is 8 + 32 K bytes (+ 24 N with --trajectory-bed, N "
                 "the bed and wall particles); at most 100000 frames and --trajectory-max-mb; frames go to "
                 "OUT.ckpt.trajectory as the run goes (at most 8 MB held in memory), and OUT, built in memory, holds "
                 "them once more at the end")->capture_default_str()->check(non_negative(1e6));
  app.add_option("--trajectory-fines", o.trajectory.fines, "fines in the trajectory, the first K slots; 0: every active fine")
      ->capture_default_str()->check(between(0, 100000));
  app.add_flag("--trajectory-bed", o.trajectory.bed, "also store every bed and wall particle's position in each frame");
  app.add_option("--trajectory-max-mb", o.trajectory.max_mb, "stop recording frames before they exceed this many MB "
                 "(10^6 bytes; the run goes on and /trajectory says it was cut)")->capture_default_str()->check(positive(1e6));
  app.add_option("--threads", o.threads, "OpenMP threads")->capture_default_str()->check(CLI::Range(1, 1024));
  app.add_option("--checkpoint-every", checkpoint_every, "write OUT.ckpt.h5 every this much simulated time (s); 0: never")->capture_default_str()->check(non_negative(1e6));
  app.add_flag("--resume", resume, "continue from OUT.ckpt.h5 if it exists; a checkpoint made with other physics options or input is refused, "
             "while --passes and --max-time may extend the run");
  app.add_flag("--quiet", quiet, "no progress on stderr");
  app.set_config("--config", "", "CLI11 config file (TOML/INI) with these options; the command line wins");
  stg.stopping_options({"passes", "max-time", "target-stderr"});
  if (const auto rc = stg.parse(argc, argv)) return *rc;
  stg.set_quiet(quiet);

  return stg.run([&] {
    const auto wall_start = std::chrono::steady_clock::now();
    auto wall = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count(); };
    stg.claim_output(out, {in});
    o.coupling = parse_coupling(coupling);
    o.trap_frame = parse_trap_frame(trap_frame);
    if (app.count("--gamma-dot")) o.gamma_dot = gamma_dot;
    if (app.count("--P0")) o.overburden_pressure = P0;
    if (app.count("--kappa")) o.kappa = kappa;
    if (app.count("--dt-fraction")) o.dt_fraction = dt_fraction;
    if (app.count("--integrator")) o.integrator = parse_integrator(integrator);
    if (app.count("--fine-density")) o.fine_density = fine_density;
    if (app.count("--restitution-bed-fine")) o.restitution_bed_fine = restitution;
    if (app.count("--friction-bed-fine")) o.friction_bed_fine = friction;
    if (app.count("--seed")) o.seed = seed;
    validate(o);
    stg.record_input("in", in);

    std::optional<ShearRun> run;
    bool resumed = false;
    if (const auto f = stg.open_checkpoint(resume)) {
      resumed = true;
      run.emplace(ShearRun::from_checkpoint(*f));
      run->set_run_length(o.passes, o.max_time, o.target_stderr);
      run->set_threads(o.threads);
      stg.note("resuming from " + stg.checkpoint_path() + " at " + stage::number(run->elapsed()) + " s (" +
               std::to_string(run->measurement().completed_passes()) + " passes)");
    } else {
      System bed = read_checkpoint(in, {"equilibrate", "prepare", "shear-checkpoint"});
      run.emplace(std::move(bed), o);
    }
    // The trajectory's append-only store, cut back to the checkpoint's frames on resume.
    const std::string store = out + ".ckpt.trajectory";
    run->trajectory().attach(store, !resumed);

    io::Progress progress("percola-shear", 1000, 5.0, !quiet);
    stage::Cadence cadence(checkpoint_every, run->elapsed());
    const double scale = std::sqrt(run->system().params.gravity * run->system().box.d);
    std::uint64_t steps = 0;
    // Invariants of every integrating stage (lib/analysis/invariants.hpp), on the System.
    InvariantGuard guard(run->system(), {overlap_bound, false, 0, 50});
    stage::ThreadGovernor governor(o.threads, "percola-shear");
    while (!run->finished()) {
      run->advance();
      stage::after_step(guard, run->system(), stg);
      if (const auto t = governor.after_step()) run->set_threads(*t);
      if (++steps % 256 == 0) {
        char extra[160];
        std::snprintf(extra, sizeof extra, "t=%.3fs passes=%lld v_p*=%.4f", run->elapsed(),
                      (long long)run->measurement().completed_passes(),
                      -run->measurement().running_v_p() / scale);
        progress.update(std::uint64_t(1000 * run->progress()), extra);
      }
      if (cadence.due(run->elapsed())) {
        run->trajectory().flush();
        stg.write_checkpoint([&](h5::File& f) { run->write_checkpoint(f, wall()); });
        cadence.written(run->elapsed());
      }
    }

    ShearSummary summary = run->summary(wall());
    summary.overlap_bound = guard.overlap_bound();
    run->trajectory().flush();
    auto f = h5::File::create(out);
    stg.write_provenance(f, "shear");
    run->write_output(f, summary);
    stg.finish_output(f);
    if (run->trajectory().enabled()) std::filesystem::remove(store);
    if (run->trajectory().cut())
      std::fprintf(stderr, "percola-shear: warning: the trajectory was cut at %llu frames (--trajectory-max-mb or "
                   "the 100000 frames' bound)\n", (unsigned long long)run->trajectory().frames());
    // Warnings once the output is written (an error path prints its one line only).
    if (!std::isfinite(summary.v_p))
      std::fprintf(stderr, "percola-shear: warning: no fine entered the band, v_p is undefined (NaN)\n");
    const double fine_bound =
        overlap_bound > 0 ? overlap_bound : default_fine_overlap_bound(run->system(), run->fine_radius());
    if (summary.coupling == "tracer" && summary.max_fine_overlap_ratio > fine_bound)
      std::fprintf(stderr,
                   "percola-shear: warning: tracer fines were pressed to an overlap of %.3g of their radius (a "
                   "fine contact's bound: %.3g) in closing throats: the tracer neglects their reaction on the bed; "
                   "compare with --coupling subcycled or two-way at this R\n",
                   summary.max_fine_overlap_ratio, fine_bound);
    std::cout << summary_json(summary) << std::endl;
  });
}
