// The cell/Verlet neighbour list against brute force: for polydisperse bed spheres mixed
// with fines down to d/20, in boxes whose periodic boundaries are crossed many times,
// every touching pair is always in the list, and a fresh list holds exactly the pairs
// within r_i + r_j + skin.
#include <gtest/gtest.h>

#include <algorithm>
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
