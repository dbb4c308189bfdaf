// percola-prepare: builds and settles a bed between two rough walls (SPEC sections 1-2)
// and writes it as a checkpoint, or starts from a LIGGGHTS dump.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "analysis/invariants.hpp"
#include "analysis/measure.hpp"
#include "core/error.hpp"
#include "io/json.hpp"
#include "io/progress.hpp"
#include "io/provenance.hpp"
#include "io/stage.hpp"
#include "scene/liggghts_dump.hpp"
#include "scene/scene.hpp"
#include "scene/settle.hpp"
#include "state/checkpoint.hpp"

using namespace percola;

int main(int argc, char** argv) {
  CLI::App app{"percola-prepare: build a bed of spheres between two rough walls and settle it under gravity"};
  SceneConfig c;
  SettleOptions so;
  std::string out, dump, type_kinds = "1=bed,2=bottom_wall,3=top_wall,4=fine", integrator = "improved";
  double youngs = 5e7, poisson = 0.3, restitution = 0.8, friction = 0.5, density = 2500;
  double checkpoint_every = 0, overlap_bound = 0;
  bool resume = false, quiet = false;
  app.add_option("--out", out, "output checkpoint (.h5)")->required();
  app.add_option("--lx", c.lx, "periodic length in x (streamwise), in d")->capture_default_str();
  app.add_option("--lz", c.lz, "periodic length in z (spanwise), in d")->capture_default_str();
  app.add_option("--height", c.height, "bed height, in d (sets the number of bed particles)")->capture_default_str();
  app.add_option("--d", c.d, "mean bed diameter (m)")->capture_default_str();
  app.add_option("--gravity", c.gravity, "gravitational acceleration (m/s^2), acting in -y")->capture_default_str();
  app.add_option("--polydispersity", c.polydispersity, "diameters uniform on [d(1-p/2), d(1+p/2)]")->capture_default_str();
  app.add_option("--youngs-modulus", youngs, "Young's modulus of every kind (Pa)")->capture_default_str();
  app.add_option("--poisson", poisson, "Poisson's ratio of every kind")->capture_default_str();
  app.add_option("--restitution", restitution, "restitution of every pair of kinds")->capture_default_str();
  app.add_option("--friction", friction, "friction coefficient of every pair of kinds")->capture_default_str();
  app.add_option("--density", density, "particle density (kg/m^3)")->capture_default_str();
  app.add_option("--wall-coverage", c.wall_coverage, "fraction of each wall plane covered by its random monolayer")->capture_default_str();
  app.add_option("--overburden-pressure", c.overburden_pressure, "P0 during settling (Pa); 0: the top wall's weight alone")->capture_default_str();
  app.add_option("--top-wall-mass", c.top_wall_mass, "mass of the rigid top wall (kg); 0: the mass of its particles")->capture_default_str();
  app.add_option("--seed", c.seed, "random seed (the same seed gives the same bed, bit for bit)")->capture_default_str();
  app.add_option("--dt-fraction", c.dt_fraction, "timestep as a fraction of the Rayleigh time of the smallest particle")->capture_default_str();
  app.add_option("--integrator", integrator, "improved|classic")->check(CLI::IsMember({"improved", "classic"}))->capture_default_str();
  app.add_option("--skin", c.skin, "Verlet skin, in d")->capture_default_str();
  app.add_option("--settle-ke", so.kinetic_threshold, "settled below this kinetic energy per bed particle, in m g d")->capture_default_str();
  app.add_option("--max-time", so.max_time, "give up after this much simulated time (s)")->capture_default_str();
  app.add_option("--from-liggghts-dump", dump, "start from a LIGGGHTS text dump instead of building a bed")->check(CLI::ExistingFile);
  app.add_option("--type-kinds", type_kinds, "LIGGGHTS atom type to kind, for --from-liggghts-dump")->capture_default_str();
  app.add_option("--checkpoint-every", checkpoint_every, "write a checkpoint OUT.ckpt.h5 every this much simulated time (s); 0: never")->capture_default_str();
  app.add_flag("--resume", resume, "continue from OUT.ckpt.h5 if it exists");
  app.add_option("--overlap-bound", overlap_bound, "stop if an overlap exceeds this fraction of the smaller radius; 0: "
                 "10x the static Hertz overlap under the scene's load, at least 0.1")->capture_default_str();
  app.add_option("--threads", c.threads, "OpenMP threads")->capture_default_str()->check(CLI::Range(1, 1024));
  app.add_flag("--quiet", quiet, "no progress on stderr");
  app.set_config("--config");
  io::last_value_wins(app);
  CLI11_PARSE(app, argc, argv);

  return io::run_stage("prepare", [&]() -> int {
    if (std::filesystem::path(out).extension() != ".h5") throw Error("--out must end in .h5");
    for (double v : {youngs, density}) if (!(v > 0) || !std::isfinite(v)) throw Error("material values must be positive");
    c.material.set_all_youngs(youngs);
    c.material.set_all_poisson(poisson);
    c.material.set_all_restitution(restitution);
    c.material.set_all_friction(friction);
    c.material.set_all_density(density);
    c.integrator = parse_integrator(integrator);
    if (!(so.max_time > 0)) throw Error("--max-time must be positive");
    const std::string config = io::resolved_config(app);
    const std::string ckpt = out + ".ckpt.h5";

    System s;
    SettleState state;
    if (resume && std::filesystem::exists(ckpt)) {
      const auto f = h5::File::open(ckpt);
      s = read_state(f, {"prepare-checkpoint"});
      state.consecutive = f.attr_int("/stage_state", "consecutive");
      s.params.threads = c.threads;
      std::fprintf(stderr, "percola-prepare: resuming from %s at t = %.4f s\n", ckpt.c_str(), s.time);
    } else if (!dump.empty()) {
      validate(c);
      s = read_liggghts_dump(dump, parse_type_kinds(type_kinds));
      s.material = c.material;
      s.params.threads = c.threads;
      s.params.integrator = c.integrator;
      s.params.skin = c.skin * s.box.d;
      s.params.gravity = c.gravity;
      s.top.drive = WallDrive::Fixed;
      if (c.overburden_pressure > 0) s.set_overburden_pressure(c.overburden_pressure);
      s.set_timestep_fraction(c.dt_fraction);
      s.initialise();
    } else {
      c.gamma_dot = 0;
      s = build_scene(c);
      s.top.drive = WallDrive::Fixed;
    }

    io::Progress progress("percola-prepare", std::uint64_t(so.max_time / s.params.dt), 5.0, !quiet);
    double next_checkpoint = checkpoint_every > 0 ? s.time + checkpoint_every : INFINITY;
    // Settling is undriven: the total energy (bed, top wall, its load) may only fall.
    InvariantGuard guard(s, {overlap_bound, true, 1e-4, 50});
    auto watch = [&](const System& sys) {
      try {
        guard.check(sys);
      } catch (const InvariantViolation& e) {
        const auto diag = write_diagnostic(out, sys, "prepare", config);
        throw Error(std::string(e.what()) + "; state written to " + diag);
      }
    };
    const bool ok = settle(s, so, state, [&](const System& sys, const SettleState& st) {
      char extra[128];
      std::snprintf(extra, sizeof extra, "t=%.3fs KE/(mgd)=%.2e load=%.2f", sys.time, st.kinetic_ratio, st.load_ratio);
      progress.update(sys.step_count, extra);
      if (sys.time >= next_checkpoint) {
        auto f = h5::File::create(ckpt);
        io::write_provenance(f, "prepare-checkpoint", config);
        write_state(f, sys);
        f.set_attr("/stage_state", "consecutive", st.consecutive);
        f.commit();
        next_checkpoint = sys.time + checkpoint_every;
      }
    }, watch);
    if (!ok)
      throw Error("the bed did not settle within --max-time " + std::to_string(so.max_time) +
                  " s (kinetic energy " + std::to_string(state.kinetic_ratio) + " m g d per particle, load ratio " +
                  std::to_string(state.load_ratio) + "); raise --max-time or --settle-ke");

    std::size_t n_bed = 0;
    for (std::size_t k = 0; k < s.particles.size(); ++k) n_bed += s.particles.kind_of(k) == Kind::Bed;
    const double phi = band_volume_fraction(s);
    io::JsonLine j;
    j.add("stage", "prepare").add("out", out).add("n_bed", std::uint64_t(n_bed))
        .add("n_particles", std::uint64_t(s.particles.size())).add("h", s.gap()).add("h_over_d", s.gap() / s.box.d)
        .add("phi", phi).add("P0", s.overburden_pressure()).add("settle_time", s.time)
        .add("kinetic_ratio", state.kinetic_ratio).add("max_overlap_ratio", s.stats.max_overlap_ratio)
        .add("overlap_bound", guard.overlap_bound()).add("dt", s.params.dt).add("dt_fraction", s.params.dt_fraction);
    auto f = h5::File::create(out);
    io::write_provenance(f, "prepare", config);
    write_state(f, s);
    f.set_attr("/summary", "n_bed", std::int64_t(n_bed));
    f.set_attr("/summary", "h", s.gap());
    f.set_attr("/summary", "phi", phi);
    f.set_attr("/summary", "P0", s.overburden_pressure());
    f.set_attr("/summary", "settle_time", s.time);
    f.set_attr("/summary", "kinetic_ratio", state.kinetic_ratio);
    f.set_attr("/summary", "max_overlap_ratio", s.stats.max_overlap_ratio);
    f.set_attr("/summary", "overlap_bound", guard.overlap_bound());
    f.set_attr("/summary", "dt", s.params.dt);
    f.set_attr("/summary", "dt_fraction", s.params.dt_fraction);
    f.set_attr("/summary", "units", "h m, P0 Pa, settle_time s, dt s, kinetic_ratio in m g d");
    f.commit();
    std::filesystem::remove(ckpt);
    std::cout << j.str() << std::endl;
    return 0;
  });
}
