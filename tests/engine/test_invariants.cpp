// The invariants every run watches: each one is triggered on purpose and must stop the
// run with a message naming the particle, the step and the likely cause.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <string>
#include <unistd.h>

#include "analysis/invariants.hpp"
#include "util.hpp"

namespace percola {
namespace {

System two_spheres(double separation_in_d) {
  const double d = 0.005, r = d / 2;
  System s = test::empty_system(10 * d, 10 * d, 10 * d);
  s.particles.add(7, Kind::Bed, r, test::sphere_mass(r), 5 * d, 5 * d, 5 * d);
  s.particles.add(9, Kind::Bed, r, test::sphere_mass(r), 5 * d + separation_in_d * d, 5 * d, 5 * d);
  s.set_timestep_fraction(0.2);
  s.initialise();
  return s;
}

std::string violation(const System& s, InvariantOptions o = {}) {
  try {
    InvariantGuard(s, o).check(s, true);
  } catch (const InvariantViolation& e) {
    return e.what();
  }
  return "";
}

TEST(Invariants, QuietStatePasses) { EXPECT_EQ(violation(two_spheres(1.5)), ""); }

TEST(Invariants, NonFiniteStateIsNamed) {
  System s = two_spheres(1.5);
  s.particles.vy[1] = std::numeric_limits<double>::quiet_NaN();
  const auto m = violation(s);
  EXPECT_NE(m.find("non-finite"), std::string::npos) << m;
  EXPECT_NE(m.find("id 9"), std::string::npos) << m;
  EXPECT_NE(m.find("timestep"), std::string::npos) << m;
}

TEST(Invariants, EscapeFromTheGapIsNamed) {
  System s = two_spheres(1.5);
  s.particles.y[0] = -0.01;  // below the bottom plane by more than its radius
  const auto m = violation(s);
  EXPECT_NE(m.find("left the gap"), std::string::npos) << m;
  EXPECT_NE(m.find("id 7"), std::string::npos) << m;
}

TEST(Invariants, OverlapBeyondTheBoundNamesBothParticles) {
  System s = two_spheres(0.8);  // overlap 0.2 d = 40 % of the radius
  EXPECT_NEAR(s.stats.last_max_overlap_ratio, 0.4, 1e-12);
  const auto m = violation(s);
  EXPECT_NE(m.find("exceeds the bound"), std::string::npos) << m;
  EXPECT_NE(m.find("id 7"), std::string::npos) << m;
  EXPECT_NE(m.find("id 9"), std::string::npos) << m;
  // A bound set for the row's physics lets it pass.
  EXPECT_EQ(violation(s, {0.5}), "");
}

TEST(Invariants, DefaultBoundFollowsTheLoad) {
  System s = two_spheres(1.5);
  EXPECT_DOUBLE_EQ(default_overlap_bound(s), 0.1);  // a light load: the floor
  // P0 = 1 MPa on d = 5 mm spheres of Y = 5e7 Pa: F = 25 N, static Hertz overlap
  // (3F / (4 Y* sqrt(R*)))^(2/3) with Y* = Y / (2 (1 - nu^2)), R* = d/4.
  s.set_overburden_pressure(1e6);
  const double weight = 2500 * 0.6 * s.params.gravity * s.gap();  // no gravity in this scene
  const double F = (1e6 + weight) * 0.005 * 0.005, ystar = 5e7 / (2 * (1 - 0.09));
  const double delta = std::pow(3 * F / (4 * ystar * std::sqrt(0.00125)), 2.0 / 3.0);
  EXPECT_NEAR(default_overlap_bound(s), 10 * delta / 0.0025, 1e-12);
}

TEST(Invariants, AFineContactHasItsOwnBound) {
  // A d/10 fine pressed into a bed sphere (two-way coupling). Under P0 = 1 kPa (no gravity
  // in this scene) the fine-bed bound is 10 static Hertz overlaps of that contact under the
  // scene's load, relative to r_f: 0.5 (the cap) here, against 0.1 for two bed spheres.
  const double d = 0.005, r = d / 2, rf = d / 20;
  auto scene = [&](double fine_overlap, double bed_overlap_in_d) {
    System s = test::empty_system(10 * d, 10 * d, 10 * d);
    s.particles.add(7, Kind::Bed, r, test::sphere_mass(r), 5 * d, 5 * d, 5 * d);
    s.particles.add(8, Kind::Fine, rf, test::sphere_mass(rf), 5 * d + r + rf - fine_overlap * rf, 5 * d, 5 * d);
    s.particles.add(9, Kind::Bed, r, test::sphere_mass(r), 5 * d - d + bed_overlap_in_d * d, 5 * d, 5 * d);
    s.set_overburden_pressure(1e3);
    s.set_timestep_fraction(0.2);
    s.initialise();
    return s;
  };
  System s = scene(0.3, 0.0);
  const double weight = 2500 * 0.6 * s.params.gravity * s.gap();
  const double F = (1e3 + weight) * d * d, ystar = 5e7 / (2 * (1 - 0.09)), rstar = r * rf / (r + rf);
  const double expected = 10 * std::pow(3 * F / (4 * ystar * std::sqrt(rstar)), 2.0 / 3.0) / rf;
  EXPECT_GT(expected, 0.5);
  EXPECT_DOUBLE_EQ(default_fine_overlap_bound(s, rf), 0.5);  // the cap
  EXPECT_DOUBLE_EQ(default_overlap_bound(s), 0.1);
  // A lighter load (P0 = 300 Pa): below the cap, the Hertz value itself.
  {
    System light = scene(0.3, 0.0);
    light.set_overburden_pressure(300);
    const double F0 = (300 + weight) * d * d;
    const double hertz = 10 * std::pow(3 * F0 / (4 * ystar * std::sqrt(rstar)), 2.0 / 3.0) / rf;
    EXPECT_GT(hertz, 0.1);
    EXPECT_LT(hertz, 0.5);
    EXPECT_NEAR(default_fine_overlap_bound(light, rf), hertz, 1e-12);
  }
  EXPECT_EQ(violation(s), "") << "a loaded fine at 0.3 r_f is within its bound";
  // Beyond the fine's bound: stopped, both named.
  const auto m = violation(scene(0.6, 0.0));
  EXPECT_NE(m.find("exceeds the bound 0.5"), std::string::npos) << m;
  EXPECT_NE(m.find("fine particle id 8"), std::string::npos) << m;
  // A bed pair beyond the bed's bound is stopped although a fine is loaded more.
  const auto b = violation(scene(0.3, 0.1));  // 0.1 d = 0.2 r
  EXPECT_NE(b.find("exceeds the bound 0.1"), std::string::npos) << b;
  EXPECT_NE(b.find("id 9"), std::string::npos) << b;
  // An explicit bound applies to every contact.
  EXPECT_NE(violation(scene(0.3, 0.0), {0.2}), "");
}

TEST(Invariants, EnergyGrowthInAnUndrivenSceneIsNamed) {
  // Two spheres apart under gravity (no contact, so no elastic allowance): the energy may
  // fall, and rise by less than its tolerance, 1e-4 N m g d; a rise beyond it is named.
  System s = two_spheres(1.5);
  s.params.gravity = 9.81;
  InvariantOptions o;
  o.check_energy = true;
  InvariantGuard guard(s, o);
  const double m = s.particles.mass[0], d = s.box.d;
  const double tolerance = o.energy_tolerance * 2 * m * s.params.gravity * d;  // 2 bed spheres
  guard.check(s, true);
  auto kick_to = [&](double kinetic) { s.particles.vx[0] = std::sqrt(2 * kinetic / m); };
  kick_to(0.5 * tolerance);
  EXPECT_NO_THROW(guard.check(s, true));
  s.particles.y[1] -= 0.1 * d;  // falls by 500 tolerances: the lowest energy follows
  guard.check(s, true);
  kick_to(0.5 * tolerance + 0.9 * tolerance);  // 0.9 tolerances above the new lowest
  EXPECT_NO_THROW(guard.check(s, true));
  kick_to(0.5 * tolerance + 1.1 * tolerance);
  std::string m_text;
  try {
    guard.check(s, true);
  } catch (const InvariantViolation& e) {
    m_text = e.what();
  }
  EXPECT_NE(m_text.find("grew by"), std::string::npos) << m_text;
  EXPECT_NE(m_text.find("timestep"), std::string::npos) << m_text;
}

TEST(Invariants, AnUnstableTimestepStopsTheStage) {
  // Settling under P0 = 500 Pa at the full Rayleigh time is unstable for this stiffness (at
  // 0.2 of it the same bed settles: phi 0.584): the stage must stop through an invariant
  // (here the overlap bound, early and deterministically: step 635), say why, and leave a
  // diagnostic checkpoint, not a bed.
  namespace fs = std::filesystem;
  const std::string out = (fs::temp_directory_path() / ("percola_inv_" + std::to_string(::getpid()) + ".h5")).string();
  const std::string diag = out.substr(0, out.size() - 3) + ".diagnostic.h5";
  const std::string log = out + ".log";
  const int status = std::system((std::string(PERCOLA_BIN_DIR) + "/percola-prepare --quiet --lx 8 --lz 6 --height 10 "
                                  "--overburden-pressure 500 --dt-fraction 1 --out " + out + " > /dev/null 2> " + log).c_str());
  EXPECT_NE(status, 0);
  EXPECT_FALSE(fs::exists(out));
  EXPECT_TRUE(fs::exists(diag));
  const std::string text = test::slurp(log);
  EXPECT_NE(text.find("timestep"), std::string::npos) << text;
  EXPECT_NE(text.find("step "), std::string::npos) << text;
  fs::remove(diag);
  fs::remove(log);
}

}  // namespace
}  // namespace percola
