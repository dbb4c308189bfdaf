// percola-bench: steps the default scene (or a checkpoint) and reports throughput.
// A benchmark, not a test: it prints one JSON line and asserts nothing.
#include <sys/resource.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <iostream>

#include "core/error.hpp"
#include "io/json.hpp"
#include "io/progress.hpp"
#include "scene/scene.hpp"
#include "state/checkpoint.hpp"

using namespace percola;

int main(int argc, char** argv) {
  CLI::App app{"percola-bench: time the DEM engine on the default scene (SPEC sections 1-2) or on a checkpoint"};
  std::uint64_t steps = 2000, settle_steps = 20000;
  int threads = 1;
  double gamma_dot = 5.0, kappa = 1.0, youngs = 0, poisson = -2, skin = 0, dt_fraction = 0;
  std::string in, integrator = "improved";
  std::uint64_t seed = 1;
  app.add_option("--steps", steps, "timed steps")->capture_default_str();
  app.add_option("--threads", threads, "OpenMP threads")->capture_default_str()->check(CLI::Range(1, 1024));
  app.add_option("--gamma-dot", gamma_dot, "shear rate (1/s); with --in, replaces the checkpoint's and drives the top wall")->capture_default_str();
  app.add_option("--kappa", kappa, "stabilising-force gain (dimensionless); with --in, replaces the checkpoint's")->capture_default_str();
  app.add_option("--settle-steps", settle_steps,
                 "untimed steps that let the default scene's loose lattice settle first")->capture_default_str();
  app.add_option("--seed", seed, "random seed of the default scene")->capture_default_str();
  app.add_option("--in", in, "step this checkpoint instead of the default scene")->check(CLI::ExistingFile);
  app.add_option("--youngs-modulus", youngs, "override Young's modulus (Pa) of every kind");
  app.add_option("--poisson", poisson, "override Poisson's ratio of every kind");
  app.add_option("--skin", skin, "override the Verlet skin (in d)");
  app.add_option("--dt-fraction", dt_fraction, "timestep as a fraction of the Rayleigh time (default: the scene's, 0.2)");
  app.add_option("--integrator", integrator, "improved|classic")->check(CLI::IsMember({"improved", "classic"}))->capture_default_str();
  app.set_config("--config");
  CLI11_PARSE(app, argc, argv);

  try {
    System s;
    if (in.empty()) {
      SceneConfig c;
      c.gamma_dot = gamma_dot;
      c.kappa = kappa;
      c.seed = seed;
      c.threads = threads;
      std::fprintf(stderr, "percola-bench: building the default scene and settling it for %llu steps (untimed)\n",
                   static_cast<unsigned long long>(settle_steps));
      s = build_scene(c);
      io::Progress settle("settling", settle_steps);
      for (std::uint64_t k = 0; k < settle_steps; ++k) {
        s.step();
        if (k % 500 == 0) settle.update(k);
      }
    } else {
      s = read_checkpoint(in);
      // A checkpoint keeps its own drive unless a shear rate is asked for.
      if (app.count("--gamma-dot")) {
        s.params.gamma_dot = gamma_dot;
        s.top.drive = WallDrive::Shear;
      }
      if (app.count("--kappa")) s.params.kappa = kappa;
    }
    s.params.threads = threads;
    s.params.integrator = parse_integrator(integrator);
    if (youngs > 0) s.material.set_all_youngs(youngs);
    if (poisson > -1) s.material.set_all_poisson(poisson);
    if (skin > 0) s.params.skin = skin * s.box.d;
    if (dt_fraction > 0) s.set_timestep_fraction(dt_fraction);
    if (youngs > 0 || poisson > -1 || skin > 0 || dt_fraction > 0) s.initialise();

    const auto builds0 = s.stats.neighbour_builds;
    const auto t0 = std::chrono::steady_clock::now();
    s.run(steps);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    rusage ru{};
    getrusage(RUSAGE_SELF, &ru);
    std::size_t integrated = 0;
    for (std::size_t k = 0; k < s.particles.size(); ++k) integrated += is_integrated(s.particles.kind_of(k));
    io::JsonLine j;
    j.add("particles", std::uint64_t(s.particles.size()))
        .add("integrated_particles", std::uint64_t(integrated))
        .add("steps", steps)
        .add("threads", threads)
        .add("dt", s.params.dt)
        .add("dt_fraction", s.params.dt_fraction)
        .add("gamma_dot", s.params.gamma_dot)
        .add("wall_seconds", wall)
        .add("particle_steps_per_second", double(s.particles.size()) * double(steps) / wall)
        .add("neighbour_builds", std::uint64_t(s.stats.neighbour_builds - builds0))
        .add("pairs_per_particle", double(s.pairs().size()) / double(s.particles.size()))
        .add("max_overlap_ratio", s.stats.max_overlap_ratio)
        .add("peak_rss_mib", double(ru.ru_maxrss) / 1024.0)
        .add("integrator", integrator_name(s.params.integrator));
    std::cout << j.str() << std::endl;
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "percola-bench: error: %s\n", e.what());
    return 1;
  }
}
