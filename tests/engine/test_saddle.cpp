// The saddle test (docs/model.md, "Integration"): a fine of diameter d/20 placed tangent to two touching
// frozen spheres of diameter d, slightly off the saddle point, under gravity. Physically
// it rolls off and falls; the conventional scheme's tangential history, built from a
// half-step velocity but a full-step normal, can glue it to the saddle.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "util.hpp"

namespace percola {
namespace {

// Returns the time (s) at which the fine's centre drops below the big spheres' centres
// minus one big radius, or a negative value if it is still held after `duration`.
double time_to_leave(Integrator scheme, double duration) {
  const double d = 0.005, r = d / 2, rf = d / 40;
  System s = test::empty_system(10 * d, 10 * d, 10 * d, 0.8, 0.5);
  s.params.gravity = 9.81;
  s.params.integrator = scheme;
  const double y0 = 5 * d, x0 = 5 * d, z0 = 5 * d;
  s.particles.add(0, Kind::BottomWall, r, test::sphere_mass(r), x0 - r, y0, z0);
  s.particles.add(1, Kind::BottomWall, r, test::sphere_mass(r), x0 + r, y0, z0);
  // Tangent to both: |c - c_k| = r + rf; offset along the groove by 1 % of rf.
  const double offset = 0.01 * rf;
  const double height = std::sqrt((r + rf) * (r + rf) - r * r - offset * offset);
  s.particles.add(2, Kind::Fine, rf, test::sphere_mass(rf), x0, y0 + height, z0 + offset);
  s.set_timestep_fraction(0.2);
  s.initialise();
  const auto steps = std::uint64_t(duration / s.params.dt);
  for (std::uint64_t k = 0; k < steps; ++k) {
    s.step();
    if (s.particles.y[2] < y0 - r) return s.time;
  }
  return -1;
}

TEST(Saddle, ImprovedSchemeLetsTheFineFall) {
  const double duration = 0.4;
  const double t_improved = time_to_leave(Integrator::Improved, duration);
  const double t_classic = time_to_leave(Integrator::Classic, duration);
  std::printf("saddle: improved scheme leaves after %.4f s; classic scheme %s%.4f s\n", t_improved,
              t_classic < 0 ? "still held after " : "leaves after ", t_classic < 0 ? duration : t_classic);
  EXPECT_GT(t_improved, 0) << "the fine stayed glued to the saddle with the improved scheme";
  // Free fall over one big radius alone takes sqrt(2 r / g); the roll-off before it is slower.
  EXPECT_GT(t_improved, std::sqrt(2 * 0.0025 / 9.81));
}

}  // namespace
}  // namespace percola
