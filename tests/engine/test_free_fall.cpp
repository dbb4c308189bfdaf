// Trajectories without contacts: a free-falling sphere and the rigid top wall under its
// weight and applied force alone follow the analytic parabolas (velocity Verlet is exact
// for a constant force, up to rounding).
#include <gtest/gtest.h>

#include <cmath>

#include "util.hpp"

namespace percola {
namespace {

TEST(FreeFall, SphereFollowsParabola) {
  System s = test::empty_system(0.05, 0.05, 10.0);
  s.params.gravity = 9.81;
  const double r = 0.0025, y0 = 5.0, v0 = 0.3;
  s.particles.add(0, Kind::Bed, r, test::sphere_mass(r), 0.01, y0, 0.02, 0.05, v0, -0.02);
  s.set_timestep_fraction(0.2);
  s.initialise();
  for (int k = 0; k < 20000; ++k) s.step();
  const double t = s.time;
  EXPECT_NEAR(s.particles.y[0], y0 + v0 * t - 0.5 * 9.81 * t * t, 1e-12 * y0);
  EXPECT_NEAR(s.particles.vy[0], v0 - 9.81 * t, 1e-11);
  // x, z advance uniformly (unwrapped with the image counters).
  const double x = s.particles.x[0] + s.particles.image_x[0] * s.box.Lx;
  const double z = s.particles.z[0] + s.particles.image_z[0] * s.box.Lz;
  EXPECT_NEAR(x, 0.01 + 0.05 * t, 1e-12);
  EXPECT_NEAR(z, 0.02 - 0.02 * t, 1e-12);
}

TEST(FreeFall, TopWallUnderAppliedForce) {
  System s = test::empty_system(0.05, 0.05, 1.0);
  s.params.gravity = 9.81;
  s.params.gamma_dot = 2.0;
  // A lone top-wall particle, far from anything, rides with the body.
  s.particles.add(0, Kind::TopWall, 0.0025, test::sphere_mass(0.0025), 0.02, 1.0 - 0.0025, 0.02);
  s.top.mass = 0.4;
  s.top.applied_force = 1.5;
  s.top.drive = WallDrive::Shear;
  s.top.vz = 0.01;
  s.params.dt = 1e-5;
  s.initialise();
  const double y0 = s.top.y, a = 9.81 + 1.5 / 0.4;
  double x_expected = 0;
  for (int k = 0; k < 5000; ++k) {
    // x velocity prescribed as gamma_dot h(t), h at the start of the step.
    const double h = s.gap();
    x_expected += 2.0 * h * s.params.dt;
    s.step();
    ASSERT_EQ(s.top.vx, 2.0 * h);
  }
  const double t = s.time;
  EXPECT_NEAR(s.top.y, y0 - 0.5 * a * t * t, 1e-12);
  EXPECT_NEAR(s.top.vy, -a * t, 1e-12);
  EXPECT_NEAR(s.top.z_offset, 0.01 * t, 1e-14);
  EXPECT_NEAR(s.top.x_offset, x_expected, 1e-13);
  // The wall particle moves with the body.
  EXPECT_NEAR(s.particles.y[0], 1.0 - 0.0025 - 0.5 * a * t * t, 1e-12);
  EXPECT_NEAR(s.overburden_pressure(), (1.5 + 0.4 * 9.81) / (0.05 * 0.05), 1e-9);
}

}  // namespace
}  // namespace percola
