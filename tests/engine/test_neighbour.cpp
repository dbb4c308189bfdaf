// The cell/Verlet neighbour list against brute force: for polydisperse bed spheres mixed
// with fines down to d/20, in boxes whose periodic boundaries are crossed many times,
// every touching pair is always in the list, and a fresh list holds exactly the pairs
// within r_i + r_j + skin.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include "core/error.hpp"
#include "neighbour/neighbour_search.hpp"
#include "scene/scene.hpp"
#include "util.hpp"

namespace percola {
namespace {

std::vector<std::pair<std::uint64_t, std::uint64_t>> listed(const System& s) {
  std::vector<std::pair<std::uint64_t, std::uint64_t>> out;
  const auto& P = s.pairs();
  for (std::size_t q = 0; q < P.size(); ++q) {
    const auto a = s.particles.id[P.i[q]], b = s.particles.id[P.j[q]];
    out.emplace_back(std::min(a, b), std::max(a, b));
  }
  std::sort(out.begin(), out.end());
  return out;
}

void check_box(double lx_in_d, double lz_in_d) {
  const double d = 0.005;
  System s = test::empty_system(lx_in_d * d, lz_in_d * d, 6 * d, 0.9, 0.3);
  std::mt19937_64 rng(11);
  auto u = [&] { return uniform01(rng); };
  std::uint64_t id = 0;
  // Bed spheres, fines of d/10 and d/20, frozen and top-wall particles.
  for (int k = 0; k < 120; ++k) {
    const double r = 0.5 * d * (0.9 + 0.2 * u());
    s.particles.add(id++, Kind::Bed, r, test::sphere_mass(r), u() * s.box.Lx, d + 4 * d * u(),
                    u() * s.box.Lz, 3 * (2 * u() - 1), 0.2 * (2 * u() - 1), 3 * (2 * u() - 1));
  }
  for (int k = 0; k < 60; ++k) {
    const double r = (k % 2 ? 0.05 : 0.025) * d;
    s.particles.add(id++, Kind::Fine, r, test::sphere_mass(r), u() * s.box.Lx, d + 4 * d * u(),
                    u() * s.box.Lz, 3 * (2 * u() - 1), 0.2 * (2 * u() - 1), 3 * (2 * u() - 1));
  }
  for (int k = 0; k < 10; ++k)
    s.particles.add(id++, Kind::BottomWall, 0.5 * d, test::sphere_mass(0.5 * d), u() * s.box.Lx,
                    0.5 * d, u() * s.box.Lz);
  s.set_timestep_fraction(0.2);
  s.initialise();
  NeighbourGeometry touching{s.box.Lx, s.box.Lz, 0.0};
  NeighbourGeometry with_skin{s.box.Lx, s.box.Lz, s.params.skin};
  int wraps = 0;
  for (int n = 0; n < 6000; ++n) {
    s.step();
    if (n % 20 != 0) continue;
    const auto list = listed(s);
    for (const auto& pr : brute_force_pairs(s.particles, touching))
      ASSERT_TRUE(std::binary_search(list.begin(), list.end(), pr))
          << "touching pair " << pr.first << "-" << pr.second << " missing at step " << n;
    if (n % 200 == 0) {
      s.rebuild_now();
      ASSERT_EQ(listed(s), brute_force_pairs(s.particles, with_skin)) << "at step " << n;
    }
  }
  for (std::size_t k = 0; k < s.particles.size(); ++k)
    wraps += std::abs(s.particles.image_x[k]) + std::abs(s.particles.image_z[k]);
  EXPECT_GT(wraps, 30) << "the test must cross the periodic boundaries many times";
  EXPECT_GT(s.stats.neighbour_builds, 20u);
}

TEST(Neighbour, MatchesBruteForceAcrossPeriodicBoundaries) { check_box(8, 7); }
// Three cells or fewer along x and z: the same cell must not be visited twice.
TEST(Neighbour, MatchesBruteForceInASmallBox) { check_box(3.2, 3.0); }

// The shear field's allowance: at zero strain half the skin; at any strain, two particles
// that were c + skin apart at the build along the direction the shear shortens most, and
// then stray towards each other by the allowance each, just touch: a larger allowance would
// miss their contact.
TEST(Neighbour, ShearAllowanceIsExactAtTheWorstOrientation) {
  const double c = 0.005, skin = 0.001;
  EXPECT_EQ(affine_skin_allowance(0.0, c, skin), 0.5 * skin);
  for (double strain : {1e-4, 0.01, 0.05, -0.05, 0.1}) {
    // The shear's smallest singular vector: the direction that I + strain e_x e_y^T
    // shortens most, found by scanning the angle in the x-y plane.
    double best = 1e300, bx = 0, by = 0;
    for (int k = 0; k < 200000; ++k) {
      const double t = M_PI * k / 200000.0, ux = std::cos(t), uy = std::sin(t);
      const double len = std::hypot(ux + strain * uy, uy);
      if (len < best) best = len, bx = ux, by = uy;
    }
    const double a = affine_skin_allowance(strain, c, skin);
    ASSERT_GT(a, 0);
    // Build separation c + skin along (bx, by); the field maps it to m; both particles then
    // stray by a towards each other.
    const double L = c + skin;
    const double mx = L * (bx + strain * by), my = L * by;
    const double m = std::hypot(mx, my);
    const double gap_at_allowance = m - 2 * a;
    EXPECT_NEAR(gap_at_allowance, c, 1e-9 * c) << "strain " << strain;
  }
  // The strain alone can use up the skin.
  EXPECT_LT(affine_skin_allowance(0.5, c, skin), 0);
}

// A bed carried by a shear between a resting bottom lattice and a top lattice at 0.5 m/s:
// with the skin measured against the flow, every touching pair is in the list at every
// step, with far fewer rebuilds than when any particle's displacement counts (a weakened
// criterion, allowances 1.5 times too large, misses contacts here).
std::uint64_t sheared_box_builds(bool flow_skin) {
  const double d = 0.005, V = 0.5;
  System s = test::empty_system(8 * d, 7 * d, 6.5 * d, 0.5, 0.3);
  s.top.drive = WallDrive::ConstantSpeed;
  s.top.drive_speed = V;
  s.top.free_y = s.top.free_z = false;
  s.params.flow_skin = flow_skin;
  std::mt19937_64 rng(5);
  auto u = [&] { return 2 * uniform01(rng) - 1; };
  std::uint64_t id = 0;
  for (int i = 0; i < 8; ++i)
    for (int k = 0; k < 7; ++k) {
      s.particles.add(id++, Kind::BottomWall, 0.5 * d, test::sphere_mass(0.5 * d), (i + 0.5) * d, 0.5 * d, (k + 0.5) * d);
      s.particles.add(id++, Kind::TopWall, 0.5 * d, test::sphere_mass(0.5 * d), (i + 0.5) * d, 6 * d, (k + 0.5) * d);
    }
  const double y0 = 0.5 * d, H = 5.5 * d;
  for (int i = 0; i < 7; ++i)
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 6; ++k) {
        const double r = 0.5 * d * (0.9 + 0.1 * uniform01(rng));
        const double y = 1.6 * d + 1.15 * d * j;
        s.particles.add(id++, Kind::Bed, r, test::sphere_mass(r), (i + 0.5) * 8 * d / 7, y, (k + 0.5) * 7 * d / 6,
                        V * (y - y0) / H + 0.01 * V * u(), 0.01 * V * u(), 0.01 * V * u());
      }
  s.set_timestep_fraction(0.2);
  s.initialise();
  NeighbourGeometry touching{s.box.Lx, s.box.Lz, 0.0};
  const std::uint64_t builds0 = s.stats.neighbour_builds;
  for (int n = 0; n < 8000; ++n) {
    s.step();
    if (n % 4 != 0) continue;
    const auto list = listed(s);
    for (const auto& pr : brute_force_pairs(s.particles, touching)) {
      if (!std::binary_search(list.begin(), list.end(), pr)) {
        ADD_FAILURE() << "touching pair " << pr.first << "-" << pr.second << " missing at step " << n;
        return 0;
      }
    }
  }
  EXPECT_GT(s.top.x_offset, 2 * d) << "the top lattice must have moved several skins";
  return s.stats.neighbour_builds - builds0;
}

TEST(Neighbour, ShearedBedKeepsEveryContactListed) {
  const auto flow = sheared_box_builds(true), plain = sheared_box_builds(false);
  std::printf("sheared box, 8000 steps: %llu rebuilds against the flow, %llu by whole displacements\n",
              (unsigned long long)flow, (unsigned long long)plain);
  EXPECT_GT(plain, 10u);
  EXPECT_GE(flow, 1u);
  EXPECT_LE(5 * flow, 2 * plain);  // measured 43 against 142
}

TEST(Neighbour, NoWallWallOrFineFinePairs) {
  const double d = 0.005;
  System s = test::empty_system(4 * d, 4 * d, 4 * d);
  s.particles.add(0, Kind::Fine, 0.05 * d, 1e-9, d, d, d);
  s.particles.add(1, Kind::Fine, 0.05 * d, 1e-9, d + 0.05 * d, d, d);
  s.particles.add(2, Kind::BottomWall, 0.5 * d, 1e-4, 2 * d, 0.5 * d, 2 * d);
  s.particles.add(3, Kind::TopWall, 0.5 * d, 1e-4, 2.5 * d, 0.5 * d, 2 * d);
  s.set_timestep_fraction(0.2);
  s.initialise();
  EXPECT_EQ(s.pairs().size(), 0u);
}

TEST(Neighbour, TooSmallBoxIsAClearError) {
  const double d = 0.005;
  System s = test::empty_system(1.5 * d, 4 * d, 4 * d);
  s.particles.add(0, Kind::Bed, 0.5 * d, 1e-4, d, d, d);
  s.set_timestep_fraction(0.2);
  EXPECT_THROW(s.initialise(), Error);
}

}  // namespace
}  // namespace percola
