// The sub-cycled two-way coupling (percolation/subcycled.cpp; docs/model.md, "Fines"):
// - momentum: fines rattling among free bed spheres, no gravity, no walls in reach, conserve
//   the total momentum to rounding over many sub-cycled bed steps;
// - energy: the same layer elastic (e = 1) and frictionless conserves its energy to the
//   scheme's order: the error falls about 4x (at least 3x) when the bed step and the fine
//   step are halved together (the same number of sub-steps);
// - the crushing case: a fine between a fixed wall sphere and a free bed sphere that its
//   weight presses down takes the static Hertz overlap for that weight within 2 %, as a
//   two-way fine does, where a tracer fine, whose reaction the bed never feels, is pressed to
//   nearly its whole radius.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "percolation/tracer.hpp"
#include "scene/small_scenes.hpp"

namespace percola::percolation {
namespace {

const double d = 0.005;
const double R = 4, rf = 0.5 * d / R;

// Two fines rattling in the holes of a loose square layer of four bed spheres (spacing
// 1.3 d) that is periodic in x and z, no gravity, the planes 5 d away; every restitution e,
// every friction mu. Every centre and velocity lies in the plane y = 5 d, so the fines stay
// in the layer; the bed spheres drift slowly, the fines fast.
System layer(double e, double mu) {
  const double L = 2.6 * d;
  System s = scenes::empty_system(L, L, 10 * d, e, mu);
  std::mt19937_64 rng(3);
  auto u = [&](double a) { return a * (2 * uniform01(rng) - 1); };
  for (int k = 0; k < 4; ++k) {
    const double r = 0.5 * d * (1 + 0.02 * k);
    s.particles.add(std::uint64_t(k), Kind::Bed, r, scenes::sphere_mass(r), (0.25 + 0.5 * (k % 2)) * L, 5 * d,
                    (0.25 + 0.5 * (k / 2)) * L, u(0.1), 0.0, u(0.1));
  }
  return s;
}

struct CoupledRun {
  System s;
  TracerFines fines;
  BedStepStart start;
  void step() {
    start.capture(s);
    s.begin_step();
    fines.subcycle(s, start);
    s.end_step();
  }
};

// The layer with its fines, the bed step `fraction` of the Rayleigh time, `substeps` fine
// steps in each.
CoupledRun layer_run(double e, double mu, double fraction, int substeps) {
  CoupledRun r{layer(e, mu), {}, {}};
  r.s.set_timestep_fraction(fraction);
  r.s.initialise();
  r.fines.configure(r.s, 2, rf, scenes::sphere_mass(rf), r.s.params.dt / substeps * (1 + 1e-9), 0.2 * d);
  const double L = r.s.box.Lx;
  r.fines.place(0, 0.5 * L, 5 * d, 0.5 * L, 1.6, 0.0, -1.2, 0.0);
  r.fines.place(1, 0.02 * L, 5 * d, 0.01 * L, -1.0, 0.0, 1.8, 0.0);
  return r;
}

Vec3d momentum(const CoupledRun& r) {
  const auto& p = r.s.particles;
  Vec3d m{};
  for (std::size_t k = 0; k < p.size(); ++k) m.x += p.mass[k] * p.vx[k], m.y += p.mass[k] * p.vy[k], m.z += p.mass[k] * p.vz[k];
  const auto& f = r.fines;
  for (std::size_t k = 0; k < f.size(); ++k) m.x += f.mass[k] * f.vx[k], m.y += f.mass[k] * f.vy[k], m.z += f.mass[k] * f.vz[k];
  return m;
}

// Kinetic and elastic energy of the bed, the fines and their contacts (frictionless).
double energy(const CoupledRun& r) {
  const auto& p = r.s.particles;
  const auto& f = r.fines;
  const double L = r.s.box.Lx;
  double e = r.s.kinetic_energy(Kind::Bed) + r.s.elastic_energy();
  const double Ystar = r.s.material.law(Kind::Fine, Kind::Bed).youngs_star;
  for (std::size_t k = 0; k < f.size(); ++k) {
    const double mf = f.mass[k], If = 0.4 * mf * rf * rf;
    e += 0.5 * mf * (f.vx[k] * f.vx[k] + f.vy[k] * f.vy[k] + f.vz[k] * f.vz[k]) +
         0.5 * If * (f.wx[k] * f.wx[k] + f.wy[k] * f.wy[k] + f.wz[k] * f.wz[k]);
    for (std::size_t b = 0; b < p.size(); ++b) {
      double dx = f.x[k] - p.x[b], dz = f.z[k] - p.z[b];
      dx -= L * std::round(dx / L), dz -= L * std::round(dz / L);
      const double dy = f.y[k] - p.y[b];
      const double ov = rf + p.radius[b] - std::sqrt(dx * dx + dy * dy + dz * dz);
      const double rstar = rf * p.radius[b] / (rf + p.radius[b]);
      if (ov > 0) e += 8.0 / 15.0 * Ystar * std::sqrt(rstar) * std::pow(ov, 2.5);
    }
  }
  return e;
}

// Steps until `duration`, calling each() after every step; returns the number of fine-bed
// collisions (contacts that began).
template <class Each>
int run_for(CoupledRun& r, double duration, Each each) {
  int collisions = 0;
  std::vector<std::uint64_t> before;
  while (r.s.time < duration) {
    r.step();
    std::vector<std::uint64_t> now;
    for (std::size_t k = 0; k < r.fines.size(); ++k)
      for (const auto& nb : r.fines.neighbours[k])
        if (nb.touching) now.push_back(k * 1000 + r.s.particles.id[nb.bed]);
    for (auto c : now) collisions += std::find(before.begin(), before.end(), c) == before.end();
    before.swap(now);
    each();
  }
  return collisions;
}

}  // namespace

TEST(Subcycled, AnIsolatedLayerConservesMomentumToRounding) {
  CoupledRun r = layer_run(0.7, 0.5, 0.2, 8);
  const Vec3d p0 = momentum(r);
  double scale = 0;  // the sum of |m v| at the start: rounding is relative to it
  for (std::size_t k = 0; k < r.s.particles.size(); ++k)
    scale += r.s.particles.mass[k] * std::abs(r.s.particles.vx[k]) + r.s.particles.mass[k] * std::abs(r.s.particles.vy[k]);
  double worst = 0;
  const int collisions = run_for(r, 0.05, [&] {
    const Vec3d p = momentum(r);
    worst = std::max({worst, std::abs(p.x - p0.x), std::abs(p.y - p0.y), std::abs(p.z - p0.z)});
  });
  std::printf("sub-cycled layer: %d fine-bed collisions; largest momentum change %.2e of %.2e\n", collisions, worst, scale);
  EXPECT_GE(collisions, 15);
  EXPECT_LT(worst, 1e-13 * scale);
}

TEST(Subcycled, AnElasticLayerConservesEnergyAtSecondOrder) {
  // The RMS over the run of the relative energy error, and its largest value.
  auto error = [](double fraction, double& largest) {
    CoupledRun r = layer_run(1.0, 0.0, fraction, 8);
    const double e0 = energy(r);
    double sum2 = 0;
    long n = 0;
    largest = 0;
    const int collisions = run_for(r, 0.05, [&] {
      const double e = std::abs(energy(r) - e0) / e0;
      largest = std::max(largest, e), sum2 += e * e, ++n;
    });
    EXPECT_GE(collisions, 15);
    return std::sqrt(sum2 / double(n));
  };
  double l1 = 0, l2 = 0, l3 = 0;
  const double e1 = error(0.2, l1), e2 = error(0.1, l2), e3 = error(0.05, l3);
  std::printf("sub-cycled elastic layer, 8 sub-steps: RMS relative energy error %.3e, %.3e, %.3e at 0.2, 0.1, 0.05 t_R "
              "(ratios %.2f, %.2f); largest %.3e, %.3e, %.3e\n", e1, e2, e3, e1 / e2, e2 / e3, l1, l2, l3);
  EXPECT_LT(l1, 2e-3);
  EXPECT_GT(e1 / e2, 3.0);
  EXPECT_GT(e2 / e3, 3.0);
}

namespace {

// A fine on a bottom-wall sphere, a bed sphere resting on the fine, under gravity, all on one
// vertical line (no force ever leaves it); restitution 0.5 settles them.
System stack(double& y_fine) {
  System s = scenes::empty_system(4 * d, 4 * d, 8 * d, 0.5, 0.5);
  s.params.gravity = 9.81;
  const double c = 2 * d, r = 0.5 * d;
  s.particles.add(0, Kind::BottomWall, r, scenes::sphere_mass(r), c, r, c, 0, 0, 0);
  y_fine = 2 * r + rf;
  s.particles.add(1, Kind::Bed, r, scenes::sphere_mass(r), c, y_fine + rf + r, c, 0, 0, 0);
  return s;
}

// The static Hertz overlap under a normal force F between spheres of radii a and b.
double hertz_overlap(const System& s, double F, double a, double b) {
  const double Ystar = s.material.law(Kind::Fine, Kind::Bed).youngs_star, rstar = a * b / (a + b);
  return std::pow(3 * F / (4 * Ystar * std::sqrt(rstar)), 2.0 / 3.0);
}

double fine_bed_overlap(const System& s, double fy) { return rf + s.particles.radius[1] - (s.particles.y[1] - fy); }

}  // namespace

TEST(Subcycled, AFinePressedBetweenTwoSpheresTakesTheStaticHertzOverlap) {
  const double duration = 0.1;
  double y0 = 0;
  // Sub-cycled and tracer fines beside the same bed.
  auto with_fines = [&](bool coupled) {
    CoupledRun r{stack(y0), {}, {}};
    r.s.set_timestep_fraction(0.2);
    r.s.initialise();
    r.fines.configure(r.s, 1, rf, scenes::sphere_mass(rf), r.s.params.dt / 8 * (1 + 1e-9), 0.2 * d);
    r.fines.place(0, 2 * d, y0, 2 * d, 0, 0, 0, r.s.params.gravity);
    while (r.s.time < duration) {
      if (coupled) {
        r.step();
      } else {
        r.start.capture(r.s);
        r.s.step();
        r.fines.advance(r.s, r.start);
      }
    }
    return std::pair(fine_bed_overlap(r.s, r.fines.y[0]), r.s);
  };
  const auto [subcycled, bed] = with_fines(true);
  const auto [tracer, tracer_bed] = with_fines(false);
  // Two-way: the fine a particle of the System.
  System two = stack(y0);
  const std::size_t f = two.particles.add(2, Kind::Fine, rf, scenes::sphere_mass(rf), 2 * d, y0, 2 * d, 0, 0, 0);
  two.set_timestep_fraction(0.2);
  two.initialise();
  while (two.time < duration) two.step();
  const double two_way = fine_bed_overlap(two, two.particles.y[f]);

  const double weight = bed.particles.mass[1] * bed.params.gravity;
  const double expected = hertz_overlap(bed, weight, rf, bed.particles.radius[1]);
  std::printf("crushed fine: static Hertz overlap %.4e m (%.4f r_f); sub-cycled %.4e, two-way %.4e, tracer %.4e m "
              "(%.3f r_f)\n",
              expected, expected / rf, subcycled, two_way, tracer, tracer / rf);
  EXPECT_NEAR(subcycled / expected, 1.0, 0.02);
  EXPECT_NEAR(two_way / expected, 1.0, 0.02);
  EXPECT_GT(tracer / rf, 0.9);
}

}  // namespace percola::percolation
