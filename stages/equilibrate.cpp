// percola-equilibrate: shears a bed at a given rate and finds the overburden pressure P0
// that holds the band's volume fraction in the target range (docs/model.md, "Scene and
// walls" and "Equilibration").
#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "analysis/invariants.hpp"
#include "analysis/measure.hpp"
#include "core/error.hpp"
#include "equilibrate/equilibrate.hpp"
#include "io/progress.hpp"
#include "stage/driver.hpp"
#include "stage/integrating.hpp"
#include "stage/thread_governor.hpp"
#include "state/checkpoint.hpp"

using namespace percola;
using stage::between;
using stage::non_negative;
using stage::positive;

int main(int argc, char** argv) {
  CLI::App app{"percola-equilibrate: shear a bed and find the overburden pressure P0 that holds the band's "
               "volume fraction phi in a target range, in a verified steady state"};
  stage::Stage stg("equilibrate", app);
  EquilibrateOptions o;
  std::string in, out, integrator, control = "layer";
  double dt_fraction = 0, checkpoint_every = 0, overlap_bound = 0;
  int threads = 1;
  bool resume = false, quiet = false;
  app.add_option("--in", in, "bed checkpoint (prepare or equilibrate output)")->required();
  app.add_option("--out", out, "output checkpoint (.h5)")->required();
  app.add_option("--gamma-dot", o.gamma_dot, "shear rate (1/s); the top wall moves at gamma_dot h(t)")->required()->check(positive(1e6));
  app.add_option("--phi-min", o.phi_min, "lower end of the target band volume fraction")->capture_default_str()->check(positive(0.74));
  app.add_option("--phi-max", o.phi_max, "upper end of the target band volume fraction")->capture_default_str()->check(positive(0.74));
  app.add_option("--control", control, "velocity-profile control: layer (the same acceleration for the bed particles of each "
                 "layer about d thick, proportional-integral on its mean velocity) or drag (on each particle, "
                 "F_x = kappa gamma_dot m (gamma_dot y - v_x))")->capture_default_str()->check(CLI::IsMember(kProfileControlNames.names()));
  app.add_option("--control-gain", o.control_gain, "layer control: multiplier of its scheduled gain")->capture_default_str()->check(positive(1e3));
  app.add_option("--kappa", o.kappa, "drag control: its gain (dimensionless)")->capture_default_str()->check(non_negative(1e6));
  app.add_option("--P0", o.P0_initial, "initial overburden pressure (Pa); 0: rho (gamma_dot d / 0.075)^2, at least the floor")->capture_default_str()->check(non_negative(1e10));
  app.add_option("--P0-floor", o.P0_floor, "lowest P0 tried (Pa); 0: the top wall's weight alone")->capture_default_str()->check(non_negative(1e10));
  app.add_option("--spinup-strain", o.spinup_strain, "strain sheared before any measurement")->capture_default_str()->check(non_negative(1e6));
  app.add_option("--window-strain", o.window_strain, "strain of one measurement window")->capture_default_str()->check(positive(1e6));
  app.add_option("--verify-strain", o.verify_strain, "strain of the verification at fixed P0 (at least 3 for the published protocol)")->capture_default_str()->check(positive(1e6));
  app.add_option("--max-windows", o.max_windows, "give up after this many windows and report the closest state")->capture_default_str()->check(between(1, 1e6));
  app.add_option("--band-low", o.band_low, "lower edge of the measurement band, fraction of h")->capture_default_str()->check(between(0, 1));
  app.add_option("--band-high", o.band_high, "upper edge of the measurement band, fraction of h")->capture_default_str()->check(between(0, 1));
  app.add_option("--dt-fraction", dt_fraction, "timestep as a fraction of the Rayleigh time; 0: keep the input's")->capture_default_str()->check(non_negative(1));
  app.add_option("--integrator", integrator, "improved|classic (default: the input's)")->check(CLI::IsMember(kIntegratorNames.names()));
  app.add_option("--checkpoint-every", checkpoint_every, "write OUT.ckpt.h5 every this much simulated time (s); 0: never")->capture_default_str()->check(non_negative(1e6));
  app.add_flag("--resume", resume, "continue from OUT.ckpt.h5 if it exists; a checkpoint made with other physics options or input is refused");
  app.add_option("--overlap-bound", overlap_bound, "stop if an overlap exceeds this fraction of the smaller radius; 0: "
                 "10x the static Hertz overlap under the largest P0 reached, at least 0.1")->capture_default_str()->check(non_negative(1));
  app.add_option("--threads", threads, "OpenMP threads")->capture_default_str()->check(CLI::Range(1, 1024));
  app.add_flag("--quiet", quiet, "no progress on stderr");
  app.set_config("--config", "", "CLI11 config file (TOML/INI) with these options; the command line wins");
  stg.stopping_options({"max-windows"});
  if (const auto rc = stg.parse(argc, argv)) return *rc;
  stg.set_quiet(quiet);

  return stg.run([&] {
    stg.claim_output(out, {in});
    o.control = parse_profile_control(control);
    validate(o);
    stg.record_input("in", in);
    const auto t0 = std::chrono::steady_clock::now();

    System s;
    EquilibrateState st;
    if (const auto f = stg.open_checkpoint(resume)) {
      s = read_state(*f, {"equilibrate-checkpoint"});
      st = read_equilibrate_state(*f);
      stg.note("resuming from " + stg.checkpoint_path() + " at strain " + stage::number(st.strain));
    } else {
      s = read_checkpoint(in, {"prepare", "equilibrate"});
      if (dt_fraction > 0) s.set_timestep_fraction(dt_fraction);
      if (!integrator.empty()) s.params.integrator = parse_integrator(integrator);
      start_equilibration(s, o, st);
      s.initialise(dt_fraction > 0);
    }
    s.params.threads = threads;

    const double gd_star = o.gamma_dot * std::sqrt(s.box.d / s.params.gravity);
    const double typical_strain = o.spinup_strain + 4 * o.window_strain * 4 + o.verify_strain;
    // Completion by strain: the typical run's length until the verification starts, then
    // the verification's own length.
    io::Progress progress("percola-equilibrate", 1, 5.0, !quiet);
    double verify_start = -1;
    stage::Cadence cadence(checkpoint_every, s.time);
    const char* phase_names[] = {"spin-up", "settle", "search", "verify", "done"};
    // The bound follows the load: it is derived from the largest P0 set so far, and again
    // whenever the search raises P0 beyond it.
    // (A copy carries that P0, so that the state itself is not touched.)
    auto guard_for = [&](double p0) {
      if (!(p0 > s.overburden_pressure())) return InvariantGuard(s, {overlap_bound, false, 0, 50});
      System at_max = s;
      at_max.set_overburden_pressure(p0);
      return InvariantGuard(at_max, {overlap_bound, false, 0, 50});
    };
    InvariantGuard guard = guard_for(st.max_P0);
    double guard_p0 = std::max(st.max_P0, s.overburden_pressure());
    stage::ThreadGovernor governor(threads, "percola-equilibrate");
    auto watch = [&](const System& sys) {
      if (sys.overburden_pressure() > guard_p0) guard = InvariantGuard(sys, {overlap_bound, false, 0, 50}), guard_p0 = sys.overburden_pressure();
      stage::after_step(guard, sys, stg);
      if (const auto t = governor.after_step()) s.params.threads = *t;  // sys is s
    };
    const auto r = run_equilibration(s, o, st, [&](const System& sys, const EquilibrateState& state) {
      if (state.phase == EquilibratePhase::Verify && verify_start < 0) verify_start = state.strain;
      if (state.phase != EquilibratePhase::Verify) verify_start = -1;
      const double frac = verify_start >= 0 ? 0.5 + 0.5 * (state.strain - verify_start) / o.verify_strain
                                            : 0.5 * std::min(1.0, state.strain / typical_strain);
      char extra[160];
      std::snprintf(extra, sizeof extra, "strain %.2f  %s  P0 %.4g Pa  phi %.4f", state.strain,
                    phase_names[int(state.phase)], state.P0, state.phi.empty() ? 0.0 : state.phi.back());
      progress.update_fraction(state.phase == EquilibratePhase::Done ? 1.0 : std::min(frac, 0.99), extra);
      if (cadence.due(sys.time)) {
        stg.write_checkpoint([&](h5::File& f) {
          write_state(f, sys);
          write_equilibrate_state(f, state);
        });
        cadence.written(sys.time);
      }
    }, watch);
    if (!quiet) std::fprintf(stderr, "percola-equilibrate: %s\n", r.message.c_str());

    const EquilibrateAverages av = verification_averages(s, o, st, r.P0);
    const double h = s.gap();
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    stage::Summary sum;
    sum.add("gamma_dot", o.gamma_dot, "1/s").add("gamma_dot_star", gd_star).add("P0", r.P0, "Pa").add("phi", r.phi)
        .add("phi_stderr", r.phi_stderr).add("phi_controlled", r.controlled).add("converged", r.converged)
        .add("h", h, "m").add("inertial_number", av.inertial_number).add("P0_over_Y", av.P0_over_Y)
        .add("max_overlap_ratio", s.stats.max_overlap_ratio).add("overlap_bound", guard.overlap_bound())
        .add("profile_linearity_error", av.linearity_error).add("band_low", o.band_low).add("band_high", o.band_high).add("control", std::string(profile_control_name(o.control)))
        .add("control_gain", o.control == ProfileControl::Layer ? o.control_gain : 0.0).add("kappa", s.params.kappa)
        .add("control_proportional_gain", s.control_proportional_gain(), "1/s").add("control_force_ratio", av.control_force_ratio)
        .add("v_rms_bed", av.v_rms_bed, "m/s").add("v_rms_bed_star", av.v_rms_bed / std::sqrt(s.params.gravity * s.box.d))
        .add("strain", st.strain).add("dt", s.params.dt, "s").add("dt_fraction", s.params.dt_fraction)
        .add("wall_seconds", wall, "s").add("message", r.message);

    stg.write_output(sum, [&](h5::File& f) {
      write_state(f, s);
      f.write("/history/time", st.t, "s");
      f.write("/history/h", st.h, "m");
      f.write("/history/phi", st.phi, "1");
      f.write("/history/P0", st.p0, "Pa");
      f.write("/verification/window_phi", st.verify_window_phi, "1 (mean band phi of each window at fixed P0)");
      f.set_attr("/verification", "window_strain", o.window_strain);
      f.write("/profiles/y", av.profile.y, "m (above the bottom plane)");
      f.write("/profiles/phi", av.profile.phi, "1");
      f.write("/profiles/vx", av.profile.vx, "m/s");
      f.write("/profiles/vx_affine", av.vx_affine, "m/s (gamma_dot y)");
    }, {{"stage", "equilibrate"}});
  });
}
