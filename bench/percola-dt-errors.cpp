// percola-dt-errors: the errors that the timestep fixes deterministically (section 4
// of the benchmark), at one timestep fraction of the Rayleigh time:
//  (i)  a head-on binary Hertz collision of two bed spheres (d = 5 mm) at 1 m/s: restitution
//       error (measured - e) / e, which this damping law makes exactly zero in continuous
//       time (docs/model.md, "Contact law"), and contact-time error against the same collision at a
//       reference fraction (0.002), both averaged over impact phases within a step (as
//       tests/engine/test_collision.cpp does; the phase error changes sign);
//  (ii) the largest relative energy drift of an elastic, frictionless gas of 500 spheres
//       over 0.03 s (as tests/engine/test_energy.cpp).
// Material of the benchmark's reference scene by default (Y = 5e6 Pa, nu = 0.4, rho = 2500).
// Prints one JSON line.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "io/json.hpp"
#include "scene/scene.hpp"
#include "scene/small_scenes.hpp"

using namespace percola;

namespace {

struct Impact {
  double restitution = 0, contact_time = 0;
};

// A bed sphere hits another at rest head-on at relative speed v; the contact starts a
// fraction `phase` of a step after the first step begins (test_collision.cpp's set-up).
Impact collide(double e, double v, double fraction, double phase, double youngs, double poisson) {
  const double d = 0.005, r = d / 2;
  System s = scenes::empty_system(10 * d, 10 * d, 40 * d, e, 0.5);
  s.material.set_all_youngs(youngs);
  s.material.set_all_poisson(poisson);
  const double m = scenes::sphere_mass(r);
  const double y0 = 20 * d;
  s.particles.add(0, Kind::Bed, r, m, 5 * d, y0, 5 * d);
  const std::size_t mover = s.particles.add(1, Kind::Bed, r, m, 5 * d, y0 + 2 * r, 5 * d, 0, -v, 0);
  s.set_timestep_fraction(fraction);
  s.particles.y[mover] += phase * v * s.params.dt;
  s.initialise();
  const auto& p = s.particles;
  auto gap = [&]() { return (p.y[mover] - p.y[0]) - 2 * r; };
  auto rel_v = [&]() { return p.vy[mover] - p.vy[0]; };
  const double v_before = rel_v();
  double last_gap = gap(), t_end = -1;
  for (std::uint64_t k = 0; k < std::uint64_t(1e8); ++k) {
    s.step();
    const double g = gap();
    if (g > 0 && last_gap <= 0 && s.time > s.params.dt * (phase + 1)) {
      t_end = s.time - s.params.dt * g / (g - last_gap);  // overlap back to zero, interpolated
      break;
    }
    last_gap = g;
  }
  if (t_end < 0) throw std::runtime_error("the contact never ended");
  return {-rel_v() / v_before, t_end - phase * s.params.dt};
}

struct Phased {
  double restitution_error = 0, restitution_error_worst = 0, contact_time = 0;
};

Phased phase_average(double e, double v, double fraction, int phases, double youngs, double poisson) {
  Phased out;
  for (int k = 0; k < phases; ++k) {
    const Impact im = collide(e, v, fraction, (k + 0.5) / phases, youngs, poisson);
    const double err = (im.restitution - e) / e;
    out.restitution_error += err / phases;
    out.restitution_error_worst = std::max(out.restitution_error_worst, std::fabs(err));
    out.contact_time += im.contact_time / phases;
  }
  return out;
}

// test_energy.cpp's gas: 500 spheres, diameters uniform on [0.95 d, 1.05 d], velocity
// components uniform on [-1, 1] m/s, e = 1, mu = 0, no gravity, 11 d cube.
struct Gas {
  double max_relative_error = 0, dt = 0;
  std::uint64_t steps = 0;
};

Gas run_gas(double fraction, double duration, double youngs, double poisson) {
  System s = scenes::elastic_gas();
  s.material.set_all_youngs(youngs);
  s.material.set_all_poisson(poisson);
  s.set_timestep_fraction(fraction);
  s.initialise();
  const double e0 = s.total_energy();
  Gas out;
  out.dt = s.params.dt;
  out.steps = std::uint64_t(duration / s.params.dt);
  for (std::uint64_t n = 0; n < out.steps; ++n) {
    s.step();
    out.max_relative_error = std::max(out.max_relative_error, std::fabs(s.total_energy() - e0) / e0);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"percola-dt-errors: restitution, contact-time and energy errors of one timestep fraction"};
  double fraction = 0.2, youngs = 5e6, poisson = 0.4, v = 1.0, reference = 0.002, duration = 0.03;
  int phases = 32;
  std::vector<double> restitutions{0.5, 0.8};
  app.add_option("--dt-fraction", fraction, "timestep as a fraction of the Rayleigh time")->capture_default_str();
  app.add_option("--restitution", restitutions, "restitution coefficients of the binary collision")->capture_default_str();
  app.add_option("--speed", v, "relative impact speed (m/s)")->capture_default_str();
  app.add_option("--phases", phases, "impact phases within a step to average over")->capture_default_str();
  app.add_option("--reference-fraction", reference, "fraction of the reference contact time")->capture_default_str();
  app.add_option("--gas-time", duration, "simulated time of the elastic gas (s)")->capture_default_str();
  app.add_option("--youngs-modulus", youngs, "Young's modulus (Pa)")->capture_default_str();
  app.add_option("--poisson", poisson, "Poisson's ratio")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    const auto t0 = std::chrono::steady_clock::now();
    io::JsonLine j;
    j.add("program", "percola-dt-errors").add("dt_fraction", fraction).add("youngs_modulus", youngs)
        .add("poisson", poisson).add("speed", v).add("phases", std::int64_t(phases))
        .add("reference_fraction", reference);
    for (double e : restitutions) {
      const Phased at = phase_average(e, v, fraction, phases, youngs, poisson);
      const Phased ref = phase_average(e, v, reference, 4, youngs, poisson);
      char key[32];
      std::snprintf(key, sizeof key, "e%.2f", e);
      const std::string k(key);
      j.add(k + "_restitution_error", at.restitution_error)
          .add(k + "_restitution_error_worst_phase", at.restitution_error_worst)
          .add(k + "_contact_time", at.contact_time)
          .add(k + "_contact_time_reference", ref.contact_time)
          .add(k + "_contact_time_error", at.contact_time / ref.contact_time - 1);
    }
    const Gas g = run_gas(fraction, duration, youngs, poisson);
    j.add("gas_max_relative_energy_error", g.max_relative_error).add("gas_dt", g.dt)
        .add("gas_steps", std::uint64_t(g.steps)).add("gas_time", duration);
    j.add("wall_seconds", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    std::cout << j.str() << std::endl;
  } catch (const std::exception& ex) {
    std::cerr << "percola-dt-errors: error: " << ex.what() << "\n";
    return 1;
  }
  return 0;
}
