// percola-equilibrate: shears a bed at a given rate and finds the overburden pressure P0
// that holds the band's volume fraction in the target range (SPEC sections 2 and 6).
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
#include "io/json.hpp"
#include "io/progress.hpp"
#include "io/provenance.hpp"
#include "io/stage.hpp"
#include "state/checkpoint.hpp"

using namespace percola;

int main(int argc, char** argv) {
  CLI::App app{"percola-equilibrate: shear a bed and find the overburden pressure P0 that holds the band's "
               "volume fraction phi in a target range, in a verified steady state"};
  EquilibrateOptions o;
  std::string in, out, integrator;
  double dt_fraction = 0, checkpoint_every = 0, overlap_bound = 0;
  int threads = 1;
  bool resume = false, quiet = false;
  app.add_option("--in", in, "bed checkpoint (prepare or equilibrate output)")->required();
  app.add_option("--out", out, "output checkpoint (.h5)")->required();
  app.add_option("--gamma-dot", o.gamma_dot, "shear rate (1/s); the top wall moves at gamma_dot h(t)")->required();
  app.add_option("--phi-min", o.phi_min, "lower end of the target band volume fraction")->capture_default_str();
  app.add_option("--phi-max", o.phi_max, "upper end of the target band volume fraction")->capture_default_str();
  app.add_option("--kappa", o.kappa, "stabilising-force gain (dimensionless; F_x = kappa gamma_dot m (gamma_dot y - v_x))")->capture_default_str();
  app.add_option("--P0", o.P0_initial, "initial overburden pressure (Pa); 0: rho (gamma_dot d / 0.075)^2, at least the floor")->capture_default_str();
  app.add_option("--P0-floor", o.P0_floor, "lowest P0 tried (Pa); 0: the top wall's weight alone")->capture_default_str();
  app.add_option("--spinup-strain", o.spinup_strain, "strain sheared before any measurement")->capture_default_str();
  app.add_option("--window-strain", o.window_strain, "strain of one measurement window")->capture_default_str();
  app.add_option("--verify-strain", o.verify_strain, "strain of the verification at fixed P0 (at least 3 for the published protocol)")->capture_default_str();
  app.add_option("--max-windows", o.max_windows, "give up after this many windows and report the closest state")->capture_default_str();
  app.add_option("--band-low", o.band_low, "lower edge of the measurement band, fraction of h")->capture_default_str();
  app.add_option("--band-high", o.band_high, "upper edge of the measurement band, fraction of h")->capture_default_str();
  app.add_option("--dt-fraction", dt_fraction, "timestep as a fraction of the Rayleigh time; 0: keep the input's")->capture_default_str();
  app.add_option("--integrator", integrator, "improved|classic (default: the input's)")->check(CLI::IsMember({"improved", "classic"}));
  app.add_option("--checkpoint-every", checkpoint_every, "write OUT.ckpt.h5 every this much simulated time (s); 0: never")->capture_default_str();
  app.add_flag("--resume", resume, "continue from OUT.ckpt.h5 if it exists");
  app.add_option("--overlap-bound", overlap_bound, "stop if an overlap exceeds this fraction of the smaller radius; 0: "
                 "10x the static Hertz overlap under the largest P0 reached, at least 0.1")->capture_default_str();
  app.add_option("--threads", threads, "OpenMP threads")->capture_default_str()->check(CLI::Range(1, 1024));
  app.add_flag("--quiet", quiet, "no progress on stderr");
  app.set_config("--config");
  io::last_value_wins(app);
  CLI11_PARSE(app, argc, argv);

  return io::run_stage("equilibrate", [&]() -> int {
    if (std::filesystem::path(out).extension() != ".h5") throw Error("--out must end in .h5");
    for (double v : {o.gamma_dot, o.phi_min, o.phi_max, o.kappa, o.P0_initial, o.P0_floor, o.window_strain, o.verify_strain})
      if (!std::isfinite(v)) throw Error("options must be finite numbers");
    if (!(o.phi_min > 0 && o.phi_max < 0.74 && o.phi_min < o.phi_max))
      throw Error("the phi range must lie in (0, 0.74) with --phi-min < --phi-max");
    if (!(o.band_low >= 0 && o.band_high <= 1 && o.band_low < o.band_high)) throw Error("bad measurement band");
    if (!(o.window_strain > 0 && o.verify_strain > 0)) throw Error("strains must be positive");
    const std::string config = io::resolved_config(app);
    const std::string ckpt = out + ".ckpt.h5";
    const auto t0 = std::chrono::steady_clock::now();

    System s;
    EquilibrateState st;
    if (resume && std::filesystem::exists(ckpt)) {
      const auto f = h5::File::open(ckpt);
      s = read_state(f, {"equilibrate-checkpoint"});
      st = read_equilibrate_state(f);
      std::fprintf(stderr, "percola-equilibrate: resuming from %s at strain %.2f\n", ckpt.c_str(), st.strain);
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
    io::Progress progress("percola-equilibrate", std::uint64_t(typical_strain / (o.gamma_dot * s.params.dt)), 5.0, !quiet);
    double next_checkpoint = checkpoint_every > 0 ? s.time + checkpoint_every : INFINITY;
    const char* phase_names[] = {"spin-up", "settle", "search", "verify", "done"};
    // The bound follows the load: it is re-derived whenever the search changes P0.
    InvariantGuard guard(s, {overlap_bound, false, 0, 50});
    double guard_p0 = s.overburden_pressure();
    auto watch = [&](const System& sys) {
      if (sys.overburden_pressure() > guard_p0) guard = InvariantGuard(sys, {overlap_bound, false, 0, 50}), guard_p0 = sys.overburden_pressure();
      try {
        guard.check(sys);
      } catch (const InvariantViolation& e) {
        const auto diag = write_diagnostic(out, sys, "equilibrate", config);
        throw Error(std::string(e.what()) + "; state written to " + diag);
      }
    };
    const auto r = run_equilibration(s, o, st, [&](const System& sys, const EquilibrateState& state) {
      char extra[160];
      std::snprintf(extra, sizeof extra, "strain %.2f  %s  P0 %.4g Pa  phi %.4f", state.strain,
                    phase_names[int(state.phase)], state.P0, state.phi.empty() ? 0.0 : state.phi.back());
      progress.update(std::uint64_t(state.strain / (o.gamma_dot * sys.params.dt)), extra);
      if (sys.time >= next_checkpoint) {
        auto f = h5::File::create(ckpt);
        io::write_provenance(f, "equilibrate-checkpoint", config);
        write_state(f, sys);
        write_equilibrate_state(f, state);
        f.commit();
        next_checkpoint = sys.time + checkpoint_every;
      }
    }, watch);
    if (!quiet) std::fprintf(stderr, "percola-equilibrate: %s\n", r.message.c_str());

    // Averages over the verification period.
    const double nv = st.verify_samples > 0 ? double(st.verify_samples) : 1.0;
    GapProfiles prof;
    prof.y.resize(kProfileBins), prof.phi.assign(kProfileBins, 0), prof.vx.assign(kProfileBins, 0), prof.count.assign(kProfileBins, 1);
    const double h = s.gap();
    for (int b = 0; b < kProfileBins; ++b) {
      prof.y[b] = (b + 0.5) * h / kProfileBins;
      if (b < int(st.sum_profile_phi.size())) prof.phi[b] = st.sum_profile_phi[b] / nv, prof.vx[b] = st.sum_profile_vx[b] / nv;
    }
    const double linearity = profile_linearity_error(prof, o.gamma_dot, h, o.band_low, o.band_high);
    const double v_rms_bed = st.sum_v_rms_bed / nv;
    const double force_ratio = st.sum_contact_rms > 0 ? st.sum_stabilising_rms / st.sum_contact_rms : 0;
    const double rho = s.material.kind[int(Kind::Bed)].density;
    const double inertial = o.gamma_dot * s.box.d / std::sqrt(r.P0 / rho);
    const double youngs = s.material.kind[int(Kind::Bed)].youngs_modulus;
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    io::JsonLine j;
    j.add("stage", "equilibrate").add("gamma_dot", o.gamma_dot).add("gamma_dot_star", gd_star)
        .add("P0", r.P0).add("phi", r.phi).add("phi_stderr", r.phi_stderr).add("phi_controlled", r.controlled)
        .add("converged", r.converged).add("h", h).add("inertial_number", inertial).add("P0_over_Y", r.P0 / youngs)
        .add("max_overlap_ratio", s.stats.max_overlap_ratio).add("overlap_bound", guard.overlap_bound()).add("profile_linearity_error", linearity)
        .add("kappa", o.kappa).add("stabilising_force_ratio", force_ratio).add("v_rms_bed", v_rms_bed)
        .add("v_rms_bed_star", v_rms_bed / std::sqrt(s.params.gravity * s.box.d)).add("strain", st.strain)
        .add("dt", s.params.dt).add("dt_fraction", s.params.dt_fraction).add("wall_seconds", wall)
        .add("message", r.message);

    auto f = h5::File::create(out);
    io::write_provenance(f, "equilibrate", config);
    write_state(f, s);
    f.write("/history/time", st.t, "s");
    f.write("/history/h", st.h, "m");
    f.write("/history/phi", st.phi, "1");
    f.write("/history/P0", st.p0, "Pa");
    f.write("/verification/window_phi", st.verify_window_phi, "1 (mean band phi of each window at fixed P0)");
    f.set_attr("/verification", "window_strain", o.window_strain);
    f.write("/profiles/y", prof.y, "m (above the bottom plane)");
    f.write("/profiles/phi", prof.phi, "1");
    f.write("/profiles/vx", prof.vx, "m/s");
    std::vector<double> affine(kProfileBins);
    for (int b = 0; b < kProfileBins; ++b) affine[b] = o.gamma_dot * prof.y[b];
    f.write("/profiles/vx_affine", affine, "m/s (gamma_dot y)");
    const std::string g = "/summary";
    f.set_attr(g, "gamma_dot", o.gamma_dot);
    f.set_attr(g, "gamma_dot_star", gd_star);
    f.set_attr(g, "P0", r.P0);
    f.set_attr(g, "phi", r.phi);
    f.set_attr(g, "phi_stderr", r.phi_stderr);
    f.set_attr(g, "phi_controlled", std::int64_t(r.controlled));
    f.set_attr(g, "converged", std::int64_t(r.converged));
    f.set_attr(g, "h", h);
    f.set_attr(g, "inertial_number", inertial);
    f.set_attr(g, "P0_over_Y", r.P0 / youngs);
    f.set_attr(g, "max_overlap_ratio", s.stats.max_overlap_ratio);
    f.set_attr(g, "overlap_bound", guard.overlap_bound());
    f.set_attr(g, "profile_linearity_error", linearity);
    f.set_attr(g, "kappa", o.kappa);
    f.set_attr(g, "stabilising_force_ratio", force_ratio);
    f.set_attr(g, "v_rms_bed", v_rms_bed);
    f.set_attr(g, "strain", st.strain);
    f.set_attr(g, "dt", s.params.dt);
    f.set_attr(g, "dt_fraction", s.params.dt_fraction);
    f.set_attr(g, "wall_seconds", wall);
    f.set_attr(g, "message", r.message);
    f.set_attr(g, "units", "gamma_dot 1/s, P0 Pa, h m, v_rms_bed m/s, dt s, wall_seconds s");
    f.commit();
    std::filesystem::remove(ckpt);
    std::cout << j.str() << std::endl;
    return 0;
  });
}
