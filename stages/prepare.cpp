// percola-prepare: builds and settles a bed between two rough walls (docs/model.md,
// "Scene and walls" and "Stages and files") and writes it as a checkpoint, or starts from a LIGGGHTS dump.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "analysis/invariants.hpp"
#include "analysis/measure.hpp"
#include "core/error.hpp"
#include "io/progress.hpp"
#include "scene/liggghts_dump.hpp"
#include "scene/scene.hpp"
#include "scene/settle.hpp"
#include "stage/driver.hpp"
#include "stage/integrating.hpp"
#include "stage/thread_governor.hpp"
#include "state/checkpoint.hpp"

using namespace percola;
using stage::between;
using stage::non_negative;
using stage::positive;

namespace {

// Settling as a fraction done: the kinetic energy falls about exponentially, so the
// logarithm of its fall towards the threshold (then the sustained checks).
double settled_fraction(double ke_first, double ke, double threshold, const SettleState& st, int checks) {
  if (!(ke_first > threshold) || !(ke > 0)) return 0.9 + 0.1 * double(st.consecutive) / checks;
  const double f = std::log(ke_first / ke) / std::log(ke_first / threshold);
  return std::min(0.9 * std::max(f, 0.0), 0.9) + 0.1 * double(st.consecutive) / checks;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"percola-prepare: build a bed of spheres between two rough walls and settle it under gravity"};
  stage::Stage st("prepare", app);
  SceneConfig c;
  SettleOptions so;
  std::string out, dump, type_kinds = "1=bed,2=bottom_wall,3=top_wall,4=fine", integrator = "improved";
  double youngs = 5e7, poisson = 0.3, restitution = 0.8, friction = 0.5, density = 2500;
  double checkpoint_every = 0, overlap_bound = 0;
  bool resume = false, quiet = false;
  app.add_option("--out", out, "output checkpoint (.h5)")->required();
  app.add_option("--lx", c.lx, "periodic length in x (streamwise), in d, from 3 to 1000")->capture_default_str()->check(between(3, 1000));
  app.add_option("--lz", c.lz, "periodic length in z (spanwise), in d, from 3 to 1000")->capture_default_str()->check(between(3, 1000));
  app.add_option("--height", c.height, "bed height, in d (sets the number of bed particles); lx lz height at most 1e6 d^3")
      ->capture_default_str()->check(positive(1000));
  app.add_option("--d", c.d, "mean bed diameter (m)")->capture_default_str()->check(positive(10));
  app.add_option("--gravity", c.gravity, "gravitational acceleration (m/s^2), acting in -y")->capture_default_str()->check(positive(1e4));
  app.add_option("--polydispersity", c.polydispersity, "diameters uniform on [d(1-p/2), d(1+p/2)], p in [0, 1)")->capture_default_str()->check(between(0, 0.999));
  app.add_option("--youngs-modulus", youngs, "Young's modulus of every kind (Pa)")->capture_default_str()->check(positive(1e13));
  app.add_option("--poisson", poisson, "Poisson's ratio of every kind, in (-1, 0.5)")->capture_default_str()->check(between(-0.999, 0.499));
  app.add_option("--restitution", restitution, "restitution of every pair of kinds, in (0, 1]")->capture_default_str()->check(positive(1));
  app.add_option("--friction", friction, "friction coefficient of every pair of kinds")->capture_default_str()->check(non_negative(100));
  app.add_option("--density", density, "particle density (kg/m^3)")->capture_default_str()->check(positive(1e6));
  app.add_option("--wall-coverage", c.wall_coverage, "fraction of each wall plane covered by its random monolayer, in [0, 0.54]")->capture_default_str()->check(between(0, 0.54));
  app.add_option("--overburden-pressure", c.overburden_pressure, "P0 during settling (Pa); 0: the top wall's weight alone")->capture_default_str()->check(non_negative(1e10));
  app.add_option("--top-wall-mass", c.top_wall_mass, "mass of the rigid top wall (kg); 0: the mass of its particles")->capture_default_str()->check(non_negative(1e9));
  app.add_option("--seed", c.seed, "random seed, a whole number >= 0 (the same seed gives the same bed, bit for bit)")->capture_default_str()->check(non_negative());
  app.add_option("--dt-fraction", c.dt_fraction, "timestep as a fraction of the Rayleigh time of the smallest particle, in (0, 1]")->capture_default_str()->check(positive(1));
  app.add_option("--integrator", integrator, "improved|classic")->check(CLI::IsMember(kIntegratorNames.names()))->capture_default_str();
  app.add_option("--skin", c.skin, "Verlet skin, in d")->capture_default_str()->check(positive(10));
  app.add_option("--settle-ke", so.kinetic_threshold, "settled below this kinetic energy per bed particle, in m g d")->capture_default_str()->check(positive(1e3));
  app.add_option("--max-time", so.max_time, "give up after this much simulated time (s)")->capture_default_str()->check(positive(1e6));
  app.add_option("--from-liggghts-dump", dump, "start from a LIGGGHTS text dump instead of building a bed")->check(CLI::ExistingFile);
  app.add_option("--type-kinds", type_kinds, "LIGGGHTS atom type to kind, for --from-liggghts-dump")->capture_default_str();
  bool no_settle = false;
  app.add_flag("--no-settle", no_settle, "with --from-liggghts-dump: write the dump's state as it is, without settling "
               "(e.g. a dump of percola-export read back)");
  app.add_option("--checkpoint-every", checkpoint_every, "write a checkpoint OUT.ckpt.h5 every this much simulated time (s); 0: never")
      ->capture_default_str()->check(non_negative(1e6));
  app.add_flag("--resume", resume, "continue from OUT.ckpt.h5 if it exists; a checkpoint made with other physics options is refused");
  app.add_option("--overlap-bound", overlap_bound, "stop if an overlap exceeds this fraction of the smaller radius; 0: "
                 "10x the static Hertz overlap under the scene's load, at least 0.1")->capture_default_str()->check(non_negative(1));
  app.add_option("--threads", c.threads, "OpenMP threads")->capture_default_str()->check(CLI::Range(1, 1024));
  app.add_flag("--quiet", quiet, "no progress on stderr");
  app.set_config("--config", "", "CLI11 config file (TOML/INI) with these options; the command line wins");
  st.stopping_options({"max-time"});
  st.output_options({"from-liggghts-dump"});
  if (const auto rc = st.parse(argc, argv)) return *rc;
  st.set_quiet(quiet);

  return st.run([&] {
    st.claim_output(out, {dump});
    if (no_settle && dump.empty()) throw Error("--no-settle needs --from-liggghts-dump (a built bed must settle)");
    if (dump.empty() && c.lx * c.lz * c.height > 1e6)
      throw Error("--lx x --lz x --height is " + stage::number(c.lx * c.lz * c.height) +
                  " d^3, more than this stage builds (1e6 d^3, about a million spheres)");
    c.material.set_all_youngs(youngs);
    c.material.set_all_poisson(poisson);
    c.material.set_all_restitution(restitution);
    c.material.set_all_friction(friction);
    c.material.set_all_density(density);
    c.integrator = parse_integrator(integrator);
    if (!dump.empty()) st.record_input("from-liggghts-dump", dump);

    System s;
    SettleState state;
    if (const auto f = st.open_checkpoint(resume)) {
      s = read_state(*f, {"prepare-checkpoint"});
      state.consecutive = f->attr_int("/stage_state", "consecutive");
      state.kinetic_ratio = f->attr_double("/stage_state", "kinetic_ratio");
      state.load_ratio = f->attr_double("/stage_state", "load_ratio");
      s.params.threads = c.threads;
      st.note("resuming from " + st.checkpoint_path() + " at t = " + stage::number(s.time) + " s");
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
      validate_state(s, dump);
      s.initialise();
    } else {
      c.gamma_dot = 0;
      s = build_scene(c);
      s.top.drive = WallDrive::Fixed;
    }

    io::Progress progress("percola-prepare", 1, 5.0, !quiet);
    stage::Cadence cadence(checkpoint_every, s.time);
    double ke_first = 0;
    // Settling is undriven: the total energy (bed, top wall, its load) may only fall.
    InvariantGuard guard(s, {overlap_bound, true, 1e-4, 50});
    stage::ThreadGovernor governor(s.params.threads, "percola-prepare");
    const bool ok = no_settle || settle(s, so, state, [&](const System& sys, const SettleState& ss) {
      if (ke_first == 0) ke_first = ss.kinetic_ratio;
      char extra[128];
      std::snprintf(extra, sizeof extra, "t=%.3fs KE/(mgd)=%.2e load=%.2f", sys.time, ss.kinetic_ratio, ss.load_ratio);
      progress.update_fraction(settled_fraction(ke_first, ss.kinetic_ratio, so.kinetic_threshold, ss, so.sustained_checks), extra);
      if (cadence.due(sys.time)) {
        st.write_checkpoint([&](h5::File& f) {
          write_state(f, sys);
          f.set_attr("/stage_state", "consecutive", ss.consecutive);
          f.set_attr("/stage_state", "kinetic_ratio", ss.kinetic_ratio);
          f.set_attr("/stage_state", "load_ratio", ss.load_ratio);
        });
        cadence.written(sys.time);
      }
    }, [&](const System& sys) {
      stage::after_step(guard, sys, st);
      if (const auto t = governor.after_step()) s.params.threads = *t;  // sys is s
    });
    if (!ok)
      throw Error("the bed did not settle within --max-time " + stage::number(so.max_time) + " s (kinetic energy " +
                  stage::number(state.kinetic_ratio) + " m g d per particle, load ratio " +
                  stage::number(state.load_ratio) + "); raise --max-time or --settle-ke");

    std::size_t n_bed = 0;
    for (std::size_t k = 0; k < s.particles.size(); ++k) n_bed += s.particles.kind_of(k) == Kind::Bed;
    stage::Summary sum;
    sum.add("n_bed", std::uint64_t(n_bed)).add("n_particles", std::uint64_t(s.particles.size()))
        .add("h", s.gap(), "m").add("h_over_d", s.gap() / s.box.d).add("phi", band_volume_fraction(s))
        .add("P0", s.overburden_pressure(), "Pa").add("settle_time", s.time, "s")
        .add("kinetic_ratio", state.kinetic_ratio, "m g d").add("max_overlap_ratio", s.stats.max_overlap_ratio)
        .add("overlap_bound", guard.overlap_bound()).add("dt", s.params.dt, "s").add("dt_fraction", s.params.dt_fraction);
    st.write_output(sum, [&](h5::File& f) { write_state(f, s); }, {{"stage", "prepare"}, {"out", out}});
  });
}
