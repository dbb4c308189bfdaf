#pragma once
// Small programmatic scenes shared by the engine tests, the hard-case catalogue
// (tools/percola-hardcases) and the timestep benchmark (bench/percola-dt-errors).
#include <cmath>
#include <random>

#include "integrate/system.hpp"
#include "scene/scene.hpp"

namespace percola::scenes {

// The mass of a sphere of radius r and density rho (kg).
inline double sphere_mass(double r, double rho = 2500) { return rho * 4.0 / 3.0 * M_PI * r * r * r; }

// An empty periodic box of Lx x Lz with the bottom plane at y = 0 and a fixed, massless
// top plane at y = height, no gravity, every pair with restitution e and friction mu.
inline System empty_system(double Lx, double Lz, double height, double e = 0.8, double mu = 0.5) {
  System s;
  s.box.Lx = Lx;
  s.box.Lz = Lz;
  s.box.y_bottom = 0;
  s.box.d = 0.005;
  s.top.y = height;
  s.top.mass = 0;
  s.top.drive = WallDrive::Fixed;
  s.params.gravity = 0;
  s.params.skin = 0.2 * 0.005;
  s.material.set_all_restitution(e);
  s.material.set_all_friction(mu);
  return s;
}

// The elastic frictionless gas of the energy test: 500 spheres of d (0.95-1.05) on an 8^3
// lattice in an 11 d box, random velocities in (-1, 1) m/s per component, seed 7; e = 1,
// mu = 0. Not initialised (the caller sets the material and the timestep first).
inline System elastic_gas() {
  const double d = 0.005;
  System s = empty_system(11 * d, 11 * d, 11 * d, 1.0, 0.0);
  std::mt19937_64 rng(7);
  int placed = 0;
  for (int i = 0; i < 8 && placed < 500; ++i)
    for (int j = 0; j < 8 && placed < 500; ++j)
      for (int k = 0; k < 8 && placed < 500; ++k, ++placed) {
        const double r = 0.5 * d * (0.95 + 0.1 * uniform01(rng));
        auto u = [&] { return 2 * uniform01(rng) - 1; };
        s.particles.add(placed, Kind::Bed, r, sphere_mass(r), (i + 0.5) * 11 * d / 8, (j + 0.5) * 11 * d / 8,
                        (k + 0.5) * 11 * d / 8, u(), u(), u());
      }
  return s;
}

}  // namespace percola::scenes
