#pragma once
// Building the default scene of docs/model.md, "Units" and "Scene and walls": two wall planes with random
// monolayers of bed-sized spheres, and a loose bed inserted without overlap between them
// (a jittered lattice), ready to settle under gravity.
#include <cstdint>
#include <random>
#include <string>

#include "integrate/system.hpp"

namespace percola {

struct SceneConfig {
  double d = 0.005;              // mean bed diameter (m)
  double gravity = 9.81;         // m/s^2, acting in -y
  double polydispersity = 0.1;   // diameters uniform on [d (1 - p/2), d (1 + p/2)]
  double lx = 20, lz = 10;       // periodic lengths in d
  double height = 20;            // bed height in d (sets the number of bed particles)
  double fill_fraction = 0.58;   // bed particles = fill * Lx Lz H / mean volume
  double wall_coverage = 0.5;    // fraction of each plane covered by its random monolayer
  std::uint64_t seed = 1;
  MaterialTable material;        // defaults of docs/model.md, "Units"
  double dt_fraction = 0.2;
  double skin = 0.2;             // in d
  double gamma_dot = 0;          // 1/s
  double kappa = 0;
  double overburden_pressure = 0;  // P0 (Pa); the wall's weight alone if below it
  double top_wall_mass = 0;        // kg; 0 = the mass of its own particles
  Integrator integrator = Integrator::Improved;
  int threads = 1;
};

// Uniform double in [0, 1) from the top 53 bits: the same on every platform.
inline double uniform01(std::mt19937_64& rng) { return double(rng() >> 11) * 0x1.0p-53; }

// Builds the scene (not settled); the System is initialised and ready to step.
System build_scene(const SceneConfig& c);

// Checks a SceneConfig, throwing a one-line Error naming the bad value.
void validate(const SceneConfig& c);

}  // namespace percola
