// percola-bench: steps the default scene, a checkpoint or a LIGGGHTS dump and reports
// throughput. A benchmark, not a test: it prints one JSON line and asserts nothing.
#include <sys/resource.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>

#include "analysis/measure.hpp"
#include "core/error.hpp"
#include "io/json.hpp"
#include "io/stage.hpp"
#include "io/progress.hpp"
#include "scene/liggghts_dump.hpp"
#include "scene/scene.hpp"
#include "state/checkpoint.hpp"

using namespace percola;

int main(int argc, char** argv) {
  CLI::App app{"percola-bench: time the DEM engine on the default scene (docs/model.md, sections Units and Scene and walls), on a checkpoint or on a LIGGGHTS dump"};
  std::uint64_t steps = 2000, settle_steps = 20000, sample_every = 100;
  int threads = 1;
  double gamma_dot = 5.0, kappa = kDragKappa, youngs = 0, poisson = -2, skin = 0, skin_m = 0, dt_fraction = 0, dt = 0;
  double wall_speed = 0, applied_pressure = -1;
  bool fix_top_z = false, plain_skin = false;
  std::string in, dump, type_kinds = "1=bed,2=bottom_wall,3=top_wall,4=fine", integrator = "improved", samples;
  std::uint64_t seed = 1;
  app.add_option("--steps", steps, "timed steps")->capture_default_str();
  app.add_option("--threads", threads, "OpenMP threads")->capture_default_str()->check(CLI::Range(1, 1024));
  app.add_option("--gamma-dot", gamma_dot, "shear rate (1/s); with --in, replaces the checkpoint's and drives the top wall")->capture_default_str();
  app.add_option("--kappa", kappa, "per-particle drag's gain (dimensionless) on the default scene; with --in or --from-liggghts-dump, replaces the start state's (default there: the state's, 0 for a dump)")->capture_default_str();
  app.add_option("--settle-steps", settle_steps,
                 "untimed steps that let the default scene's loose lattice settle first")->capture_default_str();
  app.add_option("--seed", seed, "random seed of the default scene")->capture_default_str();
  auto* in_opt = app.add_option("--in", in, "step this checkpoint instead of the default scene")->check(CLI::ExistingFile);
  app.add_option("--from-liggghts-dump", dump,
                 "step the state of this LIGGGHTS text dump (id type radius mass x y z vx vy vz omegax omegay omegaz); "
                 "restitution 0.8, friction 0.5 and the material options below apply")
      ->check(CLI::ExistingFile)->excludes(in_opt);
  app.add_option("--type-kinds", type_kinds, "LIGGGHTS atom type to kind, for --from-liggghts-dump")->capture_default_str();
  app.add_option("--youngs-modulus", youngs, "override Young's modulus (Pa) of every kind");
  app.add_option("--poisson", poisson, "override Poisson's ratio of every kind");
  app.add_option("--skin", skin, "override the Verlet skin (in d)");
  app.add_option("--skin-m", skin_m, "override the Verlet skin (m); wins over --skin");
  app.add_flag("--plain-skin", plain_skin,
               "rebuild the neighbour list when a particle has moved half the skin, not by its displacement "
               "relative to the walls' shear field");
  app.add_option("--dt-fraction", dt_fraction, "timestep as a fraction of the Rayleigh time (default: the scene's, 0.2)");
  app.add_option("--dt", dt, "timestep (s); wins over --dt-fraction");
  app.add_option("--wall-speed", wall_speed,
                 "move the top wall in x at this constant speed (m/s) instead of gamma_dot h(t)");
  app.add_option("--applied-pressure", applied_pressure,
                 "extra load on the top wall (Pa), on top of its weight (LIGGGHTS fix aveforce's extra force / area)");
  app.add_flag("--fix-top-z", fix_top_z, "hold the top wall's z velocity at 0 (LIGGGHTS fix move linear V NULL 0)");
  app.add_option("--integrator", integrator, "improved|classic")->check(CLI::IsMember({"improved", "classic"}))->capture_default_str();
  app.add_option("--samples", samples,
                 "write a CSV time series (step, time, bed kinetic energy per particle, top-wall stresses, band phi, gap) to this file");
  app.add_option("--sample-every", sample_every, "steps between samples, with --samples")->capture_default_str()->check(CLI::Range(1, 1 << 30));
  app.set_config("--config");
  io::last_value_wins(app);
  CLI11_PARSE(app, argc, argv);

  try {
    System s;
    bool reinitialise = false;
    if (!dump.empty()) {
      s = read_liggghts_dump(dump, parse_type_kinds(type_kinds));
      s.params.gravity = 9.81;
      s.params.gamma_dot = gamma_dot;
      s.params.kappa = app.count("--kappa") ? kappa : 0.0;
      s.top.drive = WallDrive::Shear;
      if (dt <= 0 && dt_fraction <= 0) dt_fraction = 0.2;
      reinitialise = true;
    } else if (in.empty()) {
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
    if (plain_skin) s.params.flow_skin = false;
    if (app.count("--wall-speed")) {
      s.top.drive = WallDrive::ConstantSpeed;
      s.top.drive_speed = wall_speed;
    }
    if (applied_pressure >= 0) s.top.applied_force = applied_pressure * s.box.Lx * s.box.Lz;
    if (fix_top_z) s.top.free_z = false, s.top.vz = 0;
    if (youngs > 0) s.material.set_all_youngs(youngs);
    if (poisson > -1) s.material.set_all_poisson(poisson);
    if (skin > 0) s.params.skin = skin * s.box.d;
    if (skin_m > 0) s.params.skin = skin_m;
    if (dt > 0) {
      s.params.dt = dt;
      s.params.dt_fraction = dt / s.rayleigh_timestep(1.0);
    } else if (dt_fraction > 0) {
      s.set_timestep_fraction(dt_fraction);
    }
    if (reinitialise || youngs > 0 || poisson > -1 || skin > 0 || skin_m > 0 || dt_fraction > 0 || dt > 0)
      s.initialise();

    std::ofstream sample_file;
    auto sample = [&]() {
      const double area = s.box.Lx * s.box.Lz;
      char buf[256];
      std::snprintf(buf, sizeof buf, "%llu,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n",
                    static_cast<unsigned long long>(s.step_count), s.time,
                    bed_kinetic_energy_per_particle(s), -s.top.contact_fx / area,
                    s.top.contact_fy / area, band_volume_fraction(s), s.gap());
      sample_file << buf;
    };
    if (!samples.empty()) {
      sample_file.open(samples);
      if (!sample_file) throw Error("cannot write " + samples);
      sample_file << "step,time_s,bed_ke_per_particle_J,tau_top_Pa,sigma_top_Pa,phi_band,gap_m\n";
      sample();
    }

    const auto builds0 = s.stats.neighbour_builds;
    double wall = 0;
    if (samples.empty()) {
      const auto t0 = std::chrono::steady_clock::now();
      s.run(steps);
      wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    } else {
      // Sampling stays outside the timed stretches.
      for (std::uint64_t done = 0; done < steps;) {
        const std::uint64_t chunk = std::min(sample_every, steps - done);
        const auto t0 = std::chrono::steady_clock::now();
        s.run(chunk);
        wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        done += chunk;
        sample();
      }
      sample_file.close();
      if (!sample_file) throw Error("could not finish writing " + samples);
    }
    rusage ru{};
    getrusage(RUSAGE_SELF, &ru);
    std::size_t integrated = 0;
    for (std::size_t k = 0; k < s.particles.size(); ++k) integrated += is_integrated(s.particles.kind_of(k));
    // A hash of the final state, so that runs can be compared bit for bit (1 and 2 threads).
    std::uint64_t hash = 1469598103934665603ull;  // FNV-1a
    for (const auto* v : {&s.particles.x, &s.particles.y, &s.particles.z, &s.particles.vx, &s.particles.vy,
                          &s.particles.vz, &s.particles.wx, &s.particles.wy, &s.particles.wz})
      for (double x : *v) {
        unsigned char b[sizeof x];
        std::memcpy(b, &x, sizeof x);
        for (unsigned char c : b) hash = (hash ^ c) * 1099511628211ull;
      }
    char hash_text[17];
    std::snprintf(hash_text, sizeof hash_text, "%016llx", static_cast<unsigned long long>(hash));
    io::JsonLine j;
    j.add("particles", std::uint64_t(s.particles.size()))
        .add("integrated_particles", std::uint64_t(integrated))
        .add("steps", steps)
        .add("threads", threads)
        .add("dt", s.params.dt)
        .add("dt_fraction", s.params.dt_fraction)
        .add("gamma_dot", s.params.gamma_dot)
        .add("skin_m", s.params.skin)
        .add("wall_seconds", wall)
        .add("particle_steps_per_second", double(s.particles.size()) * double(steps) / wall)
        .add("neighbour_builds", std::uint64_t(s.stats.neighbour_builds - builds0))
        .add("pairs_per_particle", double(s.pairs().size()) / double(s.particles.size()))
        .add("max_overlap_ratio", s.stats.max_overlap_ratio)
        .add("peak_rss_mib", double(ru.ru_maxrss) / 1024.0)
        .add("integrator", integrator_name(s.params.integrator))
        .add("state_hash", std::string(hash_text));
    std::cout << j.str() << std::endl;
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "percola-bench: error: %s\n", e.what());
    return 1;
  }
}
