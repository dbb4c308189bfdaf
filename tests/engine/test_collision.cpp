// Binary collisions against the continuous-time Hertz law (docs/model.md, "Contact law"): the contact
// duration of an elastic impact and the restitution coefficient, which this damping law
// returns exactly in continuous time, so that what a run measures differs from e only by
// a first-order time-stepping error.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "util.hpp"

namespace percola {
namespace {

enum class Target { Sphere, FrozenSphere, Plane };

struct Impact {
  double restitution = 0;   // measured
  double contact_time = 0;  // s, with the end interpolated between steps
  double hertz_time = 0;    // the elastic Hertz value for this pair
};

// A bed sphere of diameter d hits the target head-on at relative speed v. The contact
// starts a fraction `phase` of a step after the first step begins.
Impact collide(Target target, double e, double v, double fraction, double phase = 0) {
  const double d = 0.005, r = d / 2;
  System s = test::empty_system(10 * d, 10 * d, 40 * d, e, 0.5);
  const double m = test::sphere_mass(r);
  const double y0 = 20 * d;
  std::size_t mover = 0;
  if (target == Target::Plane) {
    mover = s.particles.add(0, Kind::Bed, r, m, 5 * d, r, 5 * d, 0, -v, 0);
  } else {
    // The target at rest; only the relative speed matters.
    const Kind k = target == Target::Sphere ? Kind::Bed : Kind::BottomWall;
    s.particles.add(0, k, r, m, 5 * d, y0, 5 * d);
    mover = s.particles.add(1, Kind::Bed, r, m, 5 * d, y0 + 2 * r, 5 * d, 0, -v, 0);
  }
  s.set_timestep_fraction(fraction);
  s.particles.y[mover] += phase * v * s.params.dt;
  s.initialise();
  const auto& p = s.particles;
  auto gap = [&]() {
    return target == Target::Plane ? p.y[mover] - r : (p.y[mover] - p.y[0]) - 2 * r;
  };
  auto rel_v = [&]() { return target == Target::Plane ? p.vy[mover] : p.vy[mover] - p.vy[0]; };
  const double v_before = rel_v();
  double last_gap = gap();
  double t_end = -1;
  const std::uint64_t limit = std::uint64_t(1e7);
  for (std::uint64_t k = 0; k < limit; ++k) {
    s.step();
    const double g = gap();
    if (g > 0 && last_gap <= 0 && s.time > s.params.dt * (phase + 1)) {
      // Linear interpolation of the moment the overlap returns to zero.
      t_end = s.time - s.params.dt * g / (g - last_gap);
      break;
    }
    last_gap = g;
  }
  EXPECT_GT(t_end, 0) << "contact never ended";
  Impact out;
  out.restitution = -rel_v() / v_before;
  out.contact_time = t_end - phase * s.params.dt;
  const auto law = s.material.law(Kind::Bed, target == Target::Sphere ? Kind::Bed : Kind::BottomWall);
  const double rstar = target == Target::Plane ? r : r / 2;
  const double mstar = target == Target::Sphere ? m / 2 : m;
  out.hertz_time = hertz_contact_time(mstar, rstar, law.youngs_star, v);
  return out;
}

void check_target(Target target, const char* label) {
  // Elastic impact: the Hertz contact duration within 1 % at 0.02 of the Rayleigh time.
  for (double v : {0.1, 1.0, 2.0}) {
    const Impact im = collide(target, 1.0, v, 0.02);
    EXPECT_NEAR(im.contact_time / im.hertz_time, 1.0, 0.01) << label << " v=" << v;
    EXPECT_NEAR(im.restitution, 1.0, 1e-3) << label << " v=" << v;
  }
  // Restitution: converges to e at first order in dt. Where in a step the contact begins
  // and ends adds a small error that changes sign with the phase, so the convergence is
  // measured on the error averaged over 64 phases, and the tolerance on the worst phase.
  constexpr int kPhases = 64;
  for (double e : {0.2, 0.5, 0.8, 0.95}) {
    for (double v : {0.1, 1.0, 2.0}) {
      double mean_err[3] = {0, 0, 0}, worst_fine = 0;
      const double fractions[3] = {0.2, 0.04, 0.02};
      for (int f = 0; f < 3; ++f)
        for (int k = 0; k < kPhases; ++k) {
          const double err = (collide(target, e, v, fractions[f], (k + 0.5) / kPhases).restitution - e) / e;
          mean_err[f] += err / kPhases;
          if (f == 2) worst_fine = std::max(worst_fine, std::fabs(err));
        }
      std::printf("%s e=%.2f v=%.1f: mean relative error %+.3e at 0.2 t_R, %+.3e at 0.04, %+.3e at 0.02 (worst phase %.2e)\n",
                  label, e, v, mean_err[0], mean_err[1], mean_err[2], worst_fine);
      const double tol = e == 0.2 ? 0.01 : 0.005;
      EXPECT_LT(std::fabs(mean_err[2]), tol) << label << " e=" << e << " v=" << v;
      EXPECT_LT(worst_fine, 1.5 * tol) << label << " e=" << e << " v=" << v;
      // The phase-averaged error has a noise floor of about worst_phase / sqrt(64) ~ 1e-5;
      // below 2e-5 (250x under the tolerance) the convergence ratio is not resolvable.
      constexpr double kResolvable = 2e-5;
      if (std::fabs(mean_err[1]) > kResolvable) {
        EXPECT_GT(std::fabs(mean_err[1]) / std::fabs(mean_err[2]), 1.7)
            << label << " e=" << e << " v=" << v << " (first-order convergence)";
        EXPECT_GT(mean_err[1] * mean_err[2], 0) << "error changed sign: not in the asymptotic range";
      }
    }
  }
}

TEST(Collision, TwoBedSpheres) { check_target(Target::Sphere, "sphere-sphere"); }
TEST(Collision, FrozenWallParticle) { check_target(Target::FrozenSphere, "sphere-frozen"); }
TEST(Collision, WallPlane) { check_target(Target::Plane, "sphere-plane"); }

}  // namespace
}  // namespace percola
