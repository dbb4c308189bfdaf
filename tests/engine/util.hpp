#pragma once
// Small scenes for the engine tests.
#include <cmath>

#include "integrate/system.hpp"

namespace percola::test {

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

}  // namespace percola::test
