#pragma once
// The small programmatic scenes of the hard-case catalogue (README, "Hard cases"). The CI forms of
// rows 4 and 7 live in tests/equilibrate/test_hard_cases.cpp and the saddle of row 5 in
// tests/engine/test_saddle.cpp; the builders here repeat their set-up (the tests are not
// edited), so that the catalogue and CI run the same scenes.
#include <cmath>
#include <cstdint>

#include "integrate/system.hpp"
#include "scene/small_scenes.hpp"

namespace percola::hard {

// The engine tests' small scenes (lib/scene/small_scenes.hpp): sphere_mass and empty_system,
// an empty periodic box with a fixed, massless top plane and no gravity.
using scenes::empty_system;
using scenes::sphere_mass;

// Row 4 (test FineWaitsUntilTheThroatOpens): three frozen bed spheres of diameter d whose
// constriction is `narrowing` times the fine's diameter d/R, the fine resting in the
// pocket under gravity. Particles 0-2 are the throat, 3 the fine.
struct ThroatScene {
  System s;
  double d = 0.005, rb = 0.0025, rf = 0, radial0 = 0, y0 = 0, cx = 0, cz = 0;
};
inline ThroatScene throat_scene(double R = 10, double narrowing = 0.95) {
  ThroatScene t;
  const double d = t.d, rb = t.rb, df = d / R, rf = df / 2;
  t.rf = rf;
  t.s = empty_system(8 * d, 8 * d, 8 * d, 0.8, 0.5);
  t.s.params.gravity = 9.81;
  t.cx = 4 * d, t.cz = 4 * d, t.y0 = 4 * d;
  const double constriction = narrowing * df;  // 2 (s / sqrt(3) - rb)
  t.radial0 = rb + 0.5 * constriction;         // centroid-to-centre distance
  for (int k = 0; k < 3; ++k) {
    const double a = 2 * M_PI * k / 3;
    t.s.particles.add(k, Kind::BottomWall, rb, sphere_mass(rb), t.cx + t.radial0 * std::cos(a), t.y0,
                      t.cz + t.radial0 * std::sin(a));
  }
  const double h0 = std::sqrt((rb + rf) * (rb + rf) - t.radial0 * t.radial0);
  t.s.particles.add(3, Kind::Fine, rf, sphere_mass(rf), t.cx, t.y0 + h0, t.cz);
  t.s.set_timestep_fraction(0.2);
  t.s.initialise();
  return t;
}

// Row 5 (test Saddle): a fine of diameter d/R tangent to two touching frozen spheres of
// diameter d, 1 % of its radius off the saddle point along the groove, under gravity.
inline System saddle_scene(double R, Integrator scheme) {
  const double d = 0.005, r = d / 2, rf = d / (2 * R);
  System s = empty_system(10 * d, 10 * d, 10 * d, 0.8, 0.5);
  s.params.gravity = 9.81;
  s.params.integrator = scheme;
  const double y0 = 5 * d, x0 = 5 * d, z0 = 5 * d;
  s.particles.add(0, Kind::BottomWall, r, sphere_mass(r), x0 - r, y0, z0);
  s.particles.add(1, Kind::BottomWall, r, sphere_mass(r), x0 + r, y0, z0);
  const double offset = 0.01 * rf;
  const double height = std::sqrt((r + rf) * (r + rf) - r * r - offset * offset);
  s.particles.add(2, Kind::Fine, rf, sphere_mass(rf), x0, y0 + height, z0 + offset);
  s.set_timestep_fraction(0.2);
  s.initialise();
  return s;
}

// Row 7 (test ParticlesOnPeriodicBoundariesAndWallPlanes, extended): bed spheres of
// diameter d exactly on x = 0, x = Lx, z = 0, z = Lz and on the corner x = z = 0, each
// touching (1 % overlap) a partner across the boundary, and spheres exactly touching the
// bottom and top planes, one of them also on x = Lx. Frictionless, e = 0.9, no gravity.
// The x and z momentum of all of them is conserved (the frictionless planes push only in y).
struct BoundaryScene {
  System s;
};
inline BoundaryScene boundary_scene() {
  const double d = 0.005, r = d / 2;
  BoundaryScene b;
  b.s = empty_system(6 * d, 6 * d, 6 * d, 0.9, 0.0);
  System& s = b.s;
  const double Lx = s.box.Lx, Lz = s.box.Lz, m = sphere_mass(r);
  s.particles.add(0, Kind::Bed, r, m, 0.0, 3 * d, 2 * d);            // on x = 0
  s.particles.add(1, Kind::Bed, r, m, Lx - 0.99 * d, 3 * d, 2 * d);  // its partner across x
  s.particles.add(2, Kind::Bed, r, m, 4 * d, 3 * d, Lz);             // on z = Lz
  s.particles.add(3, Kind::Bed, r, m, 4 * d, 3 * d, 0.99 * d);       // its partner across z
  s.particles.add(4, Kind::Bed, r, m, Lx, 1.2 * d, 4 * d);           // exactly on x = Lx (wraps to 0)
  s.particles.add(5, Kind::Bed, r, m, Lx - 0.99 * d, 1.2 * d, 4 * d);  // its partner inside x = Lx
  s.particles.add(6, Kind::Bed, r, m, 0.0, 4.5 * d, 0.0);            // on the corner x = z = 0
  s.particles.add(7, Kind::Bed, r, m, Lx - 0.7 * d, 4.5 * d, Lz - 0.7 * d);  // across the corner
  // Touching the bottom plane and the top plane exactly, moving into them.
  s.particles.add(8, Kind::Bed, r, m, 2 * d, r, 4 * d, 0, -0.1, 0);
  s.particles.add(9, Kind::Bed, r, m, 2 * d, 6 * d - r, 4 * d, 0, 0.1, 0);
  s.particles.add(10, Kind::Bed, r, m, Lx, r, 1 * d, 0, -0.05, 0);   // on x = Lx and the bottom plane
  s.set_timestep_fraction(0.2);
  s.initialise();
  return b;
}

}  // namespace percola::hard
