// Short forms of the hard cases (the `hard` study has the long ones).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <unistd.h>

#include "analysis/invariants.hpp"
#include "../engine/util.hpp"

namespace {

namespace fs = std::filesystem;
using namespace percola;

using test::run_command;
using test::slurp;

// Row 6: a timestep of 0.8 Rayleigh times is measurably unstable for a bed sheared at
// gd* = 1.5 under the P0 that holds phi near 0.575 (22.8 kPa on Y = 5e7 Pa; 0.5 runs with
// overlaps up to 0.32 of the radius). The run must stop through the invariants with a
// message naming the particles, the step and the cause, leave a diagnostic checkpoint and
// no output, not finish with quiet garbage.
TEST(HardCases, TimestepTooLargeStopsThroughTheInvariants) {
  const std::string bin = PERCOLA_BIN_DIR;
  const std::string stem = (fs::temp_directory_path() / ("percola_hard6_" + std::to_string(::getpid()))).string();
  ASSERT_EQ(run_command(bin + "/percola-prepare --quiet --lx 8 --lz 6 --height 10 --seed 8 --out " + stem + "_bed.h5 > /dev/null"), 0);
  const int rc = run_command(bin + "/percola-equilibrate --quiet --in " + stem + "_bed.h5 --out " + stem + "_eq.h5 --gamma-dot 66.44 "
                     "--dt-fraction 0.8 --verify-strain 1 > /dev/null 2> " + stem + ".log");
  const std::string log = slurp(stem + ".log");
  EXPECT_NE(rc, 0);
  EXPECT_FALSE(fs::exists(stem + "_eq.h5"));
  EXPECT_TRUE(fs::exists(stem + "_eq.diagnostic.h5"));
  EXPECT_TRUE(log.find("exceeds the bound") != std::string::npos || log.find("non-finite") != std::string::npos) << log;
  EXPECT_NE(log.find("timestep"), std::string::npos) << log;
  EXPECT_NE(log.find("at step"), std::string::npos) << log;
  std::printf("dt 0.8 t_R at gd* = 1.5: %s", log.c_str());
  for (const char* f : {"_bed.h5", "_eq.diagnostic.h5", ".log"}) fs::remove(stem + f);
}

// Row 7: particles exactly on the periodic boundaries (x = 0, x = Lx, z = 0, z = Lz) and
// exactly touching the wall planes at the start. Contacts across the boundaries are found
// from the first step, positions wrap into the box, momentum is conserved across the
// boundaries, and the invariants hold.
TEST(HardCases, ParticlesOnPeriodicBoundariesAndWallPlanes) {
  const double d = 0.005, r = d / 2;
  System s = test::empty_system(6 * d, 6 * d, 6 * d, 0.9, 0.0);
  const double Lx = s.box.Lx, Lz = s.box.Lz;
  const double m = test::sphere_mass(r);
  // A pair touching (1 % overlap) across x = 0 / Lx, and one across z = 0 / Lz.
  s.particles.add(0, Kind::Bed, r, m, 0.0, 3 * d, 2 * d);
  s.particles.add(1, Kind::Bed, r, m, Lx - 0.99 * d, 3 * d, 2 * d);
  s.particles.add(2, Kind::Bed, r, m, 4 * d, 3 * d, Lz);
  s.particles.add(3, Kind::Bed, r, m, 4 * d, 3 * d, 0.99 * d);
  // Touching the bottom plane and the top plane exactly.
  s.particles.add(4, Kind::Bed, r, m, 2 * d, r, 4 * d, 0, -0.1, 0);
  s.particles.add(5, Kind::Bed, r, m, 2 * d, 6 * d - r, 4 * d, 0, 0.1, 0);
  s.set_timestep_fraction(0.2);
  s.initialise();
  // The pairs across the boundaries repel from the first force evaluation.
  EXPECT_GT(s.particles.fx[0], 0);
  EXPECT_LT(s.particles.fx[1], 0);
  EXPECT_LT(s.particles.fz[2], 0);
  EXPECT_GT(s.particles.fz[3], 0);
  InvariantGuard guard(s, {0, true, 1e-4, 1});
  double px0 = 0, pz0 = 0;
  for (std::size_t k = 0; k < 4; ++k) px0 += m * s.particles.vx[k], pz0 += m * s.particles.vz[k];
  for (int n = 0; n < 2000; ++n) {
    s.step();
    ASSERT_NO_THROW(guard.check(s)) << "step " << n;
  }
  s.rebuild_now();
  double px = 0, pz = 0;
  for (std::size_t k = 0; k < 4; ++k) {
    px += m * s.particles.vx[k], pz += m * s.particles.vz[k];
    EXPECT_GE(s.particles.x[k], 0);
    EXPECT_LT(s.particles.x[k], Lx);
    EXPECT_GE(s.particles.z[k], 0);
    EXPECT_LT(s.particles.z[k], Lz);
  }
  // The boundary pairs pushed apart: their momenta cancel (frictionless, no gravity).
  EXPECT_GT(std::fabs(s.particles.vx[0]), 1e-4);
  EXPECT_NEAR(px - px0, 0, 1e-15);
  EXPECT_NEAR(pz - pz0, 0, 1e-15);
  // The plane-touching spheres bounced back into the gap.
  EXPECT_GT(s.particles.vy[4], 0);
  EXPECT_LT(s.particles.vy[5], 0);
}

// Row 4: a fine resting in a three-sphere throat 5 % narrower than itself while the throat
// slowly opens (its spheres move apart at 1 mm/s, as in a slowly sheared bed): it waits
// until the constriction reaches its own diameter, and never passes earlier than the
// Hertz deformation under its weight allows (nanometres, here under 1 % of the opening
// time).
TEST(HardCases, FineWaitsUntilTheThroatOpens) {
  const double d = 0.005, rb = d / 2, df = d / 10, rf = df / 2;
  System s = test::empty_system(8 * d, 8 * d, 8 * d, 0.8, 0.5);
  s.params.gravity = 9.81;
  const double cx = 4 * d, cz = 4 * d, y0 = 4 * d;
  const double constriction = 0.95 * df;            // 2 (s / sqrt(3) - rb)
  const double radial0 = rb + 0.5 * constriction;   // centroid-to-centre distance
  for (int k = 0; k < 3; ++k) {
    const double a = 2 * M_PI * k / 3;
    s.particles.add(k, Kind::BottomWall, rb, test::sphere_mass(rb), cx + radial0 * std::cos(a), y0,
                    cz + radial0 * std::sin(a));
  }
  const double h0 = std::sqrt((rb + rf) * (rb + rf) - radial0 * radial0);
  s.particles.add(3, Kind::Fine, rf, test::sphere_mass(rf), cx, y0 + h0, cz);
  s.set_timestep_fraction(0.2);
  s.initialise();
  const double speed = 1e-3;                          // m/s, radially outward
  const double t_open = (rb + rf - radial0) / speed;  // constriction = d_f
  InvariantGuard guard(s, {0, false, 0, 50});
  double t_pass = -1;
  const double t_settle = 0.002;  // the fine settles into the pocket first
  while (s.time < t_settle + 2 * t_open) {
    const bool opening = s.time >= t_settle;
    for (int k = 0; k < 3; ++k) {
      const double a = 2 * M_PI * k / 3;
      const double v = opening ? speed : 0;
      s.particles.vx[k] = v * std::cos(a), s.particles.vz[k] = v * std::sin(a);
      s.particles.x[k] += s.particles.vx[k] * s.params.dt, s.particles.z[k] += s.particles.vz[k] * s.params.dt;
    }
    s.step();
    guard.check(s);
    if (s.particles.y[3] < y0) {
      t_pass = s.time - t_settle;
      break;
    }
  }
  std::printf("throat 5 %% narrower than the fine: opens to d_f after %.4f s, the fine passes after %.4f s\n", t_open, t_pass);
  ASSERT_GT(t_pass, 0) << "the fine never passed";
  EXPECT_GT(t_pass, 0.99 * t_open) << "the fine passed a throat narrower than itself";
  EXPECT_LT(t_pass, 1.5 * t_open) << "the fine stayed after the throat had opened";
}

}  // namespace
