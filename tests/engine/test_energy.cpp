// Energy conservation of an elastic (e = 1), frictionless gas: velocity Verlet is second
// order, so the energy error must fall about 4x (at least 3x) when dt halves.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <set>
#include <utility>

#include "scene/scene.hpp"
#include "util.hpp"

namespace percola {
namespace {

struct GasResult {
  double max_relative_error = 0;
  std::size_t collisions = 0;
};

GasResult run_gas(double fraction, double duration) {
  System s = test::elastic_gas();
  s.set_timestep_fraction(fraction);
  s.initialise();
  const double e0 = s.total_energy();
  GasResult out;
  std::set<std::pair<std::uint64_t, std::uint64_t>> before;
  const auto steps = std::uint64_t(duration / s.params.dt);
  for (std::uint64_t n = 0; n < steps; ++n) {
    s.step();
    out.max_relative_error = std::max(out.max_relative_error, std::fabs(s.total_energy() - e0) / e0);
    std::set<std::pair<std::uint64_t, std::uint64_t>> now;
    const auto& P = s.pairs();
    for (std::size_t q = 0; q < P.size(); ++q)
      if (P.touching[q]) {
        const auto key = std::make_pair(s.particles.id[P.i[q]], s.particles.id[P.j[q]]);
        now.insert(key);
        if (!before.count(key)) ++out.collisions;
      }
    before.swap(now);
  }
  return out;
}

TEST(Energy, ElasticFrictionlessGasIsSecondOrder) {
  const double duration = 0.03;  // s: over a thousand collisions among 500 spheres
  const GasResult coarse = run_gas(0.2, duration);
  const GasResult fine = run_gas(0.1, duration);
  std::printf("elastic gas: %zu collisions; max relative energy error %.3e at 0.2 t_R, %.3e at 0.1 t_R (ratio %.2f)\n",
              coarse.collisions, coarse.max_relative_error, fine.max_relative_error,
              coarse.max_relative_error / fine.max_relative_error);
  EXPECT_GE(coarse.collisions, 1000u);
  EXPECT_LT(coarse.max_relative_error, 1e-3);
  EXPECT_GT(coarse.max_relative_error / fine.max_relative_error, 3.0);
}

}  // namespace
}  // namespace percola
