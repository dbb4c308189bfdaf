// The contact law is written once (lib/contact/hertz_mindlin.hpp) and used on doubles by
// the planes and the tracer and on whole vectors by the pair kernel: both instantiations
// must give the same forces, torques and histories on any contact, sticking or sliding,
// in either integration scheme (docs/model.md, "Contact law").
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "contact/hertz_mindlin.hpp"
#include "law_lanes.hpp"

namespace percola {
namespace {

Vec3d unit(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  Vec3d v{g(rng), g(rng), g(rng)};
  const double n = std::sqrt(dot(v, v));
  return {v.x / n, v.y / n, v.z / n};
}

// A random contact: sizes and masses of the study's particles (fines to bed spheres),
// overlaps up to 5 % of R*, velocities up to 1 m/s, a history of either sign and a half
// normal tilted a little from the normal.
ContactInput random_contact(std::mt19937_64& rng, Vec3d& xi) {
  std::uniform_real_distribution<double> u(0, 1);
  ContactInput c;
  c.normal = unit(rng);
  const Vec3d t = unit(rng);
  c.half_normal = {c.normal.x + 0.01 * t.x, c.normal.y + 0.01 * t.y, c.normal.z + 0.01 * t.z};
  const double hn = std::sqrt(dot(c.half_normal, c.half_normal));
  c.half_normal = {c.half_normal.x / hn, c.half_normal.y / hn, c.half_normal.z / hn};
  c.radius_star = 1e-4 + 2.4e-3 * u(rng);
  c.overlap = 0.05 * c.radius_star * u(rng);
  c.mass_star = 1e-7 + 1e-4 * u(rng);
  const Vec3d v = unit(rng), w = unit(rng);
  c.velocity = {v.x * u(rng), v.y * u(rng), v.z * u(rng)};
  c.spin = {w.x * u(rng), w.y * u(rng), w.z * u(rng)};
  const double x = c.overlap * (u(rng) - 0.5);  // large ones slide
  const Vec3d d = unit(rng);
  xi = {x * d.x, x * d.y, x * d.z};
  return c;
}

double rel(double a, double b, double scale) { return std::fabs(a - b) / scale; }

TEST(ContactLaw, VectorAndScalarInstantiationsAgree) {
  std::mt19937_64 rng(20261218);
  MaterialTable mat;
  mat.set_all_friction(0.5);
  mat.set_all_restitution(0.8);
  const LawFactors laws[2] = {law_factors(mat.law(Kind::Bed, Kind::Bed)), law_factors(mat.law(Kind::Bed, Kind::Fine))};
  const double dt = 2e-6;
  int sliding = 0, sticking = 0;
  double worst = 0;
  for (Integrator scheme : {Integrator::Improved, Integrator::Classic})
    for (int rep = 0; rep < 2000; ++rep) {
      std::array<ContactInput, simd::kVec> c;
      std::array<LawFactors, simd::kVec> f;
      std::array<Vec3d, simd::kVec> xi_vec;
      for (int l = 0; l < simd::kVec; ++l) c[l] = random_contact(rng, xi_vec[l]), f[l] = laws[(rep + l) % 2];
      std::array<Vec3d, simd::kVec> xi_scalar = xi_vec;
      const auto vec = test::hertz_mindlin_lanes(c, f, dt, scheme, xi_vec);
      for (int l = 0; l < simd::kVec; ++l) {
        const ContactOutput s = hertz_mindlin(c[l], f[l], dt, scheme, xi_scalar[l]);
        const double fs = std::sqrt(dot(s.force, s.force)), ts = std::sqrt(dot(s.normal_x_tangential, s.normal_x_tangential));
        const double ft = std::sqrt(std::max(0.0, fs * fs - s.normal_force * s.normal_force));
        (ft >= 0.5 * std::fabs(s.normal_force) * (1 - 1e-9) ? sliding : sticking) += 1;
        const double xs = std::sqrt(dot(xi_scalar[l], xi_scalar[l])) + 1e-300;
        const double e = std::max({rel(vec[l].force.x, s.force.x, fs), rel(vec[l].force.y, s.force.y, fs),
                                   rel(vec[l].force.z, s.force.z, fs),
                                   rel(vec[l].normal_x_tangential.x, s.normal_x_tangential.x, ts + 1e-300),
                                   rel(vec[l].normal_x_tangential.y, s.normal_x_tangential.y, ts + 1e-300),
                                   rel(vec[l].normal_x_tangential.z, s.normal_x_tangential.z, ts + 1e-300),
                                   rel(vec[l].normal_force, s.normal_force, fs),
                                   rel(xi_vec[l].x, xi_scalar[l].x, xs), rel(xi_vec[l].y, xi_scalar[l].y, xs),
                                   rel(xi_vec[l].z, xi_scalar[l].z, xs)});
        worst = std::max(worst, e);
      }
    }
  // Rounding only: a few units in the last place of the largest component.
  EXPECT_LT(worst, 1e-13);
  // Both branches of the Coulomb test were exercised.
  EXPECT_GT(sliding, 500);
  EXPECT_GT(sticking, 500);
}

// Counter-case: the comparison sees a change of the law. The vector form with gamma_t
// from sqrt(S_t m*) recomputed with a 1e-9 relative change of the ratio differs.
TEST(ContactLaw, AgreementCheckSeesAChangedFactor) {
  std::mt19937_64 rng(7);
  MaterialTable mat;
  const LawFactors f = law_factors(mat.law(Kind::Bed, Kind::Bed));
  LawFactors g = f;
  g.gamma_ratio *= 1 + 1e-9;
  double worst = 0;
  for (int rep = 0; rep < 200; ++rep) {
    Vec3d xi;
    ContactInput c = random_contact(rng, xi);
    xi = {0, 0, 0};  // sticking: the damping acts
    Vec3d xa = xi, xb = xi;
    const ContactOutput a = test::hertz_mindlin_lanes(c, g, 2e-6, Integrator::Improved, xa);
    const ContactOutput b = hertz_mindlin(c, f, 2e-6, Integrator::Improved, xb);
    const double fs = std::sqrt(dot(b.force, b.force));
    worst = std::max({worst, rel(a.force.x, b.force.x, fs), rel(a.force.y, b.force.y, fs), rel(a.force.z, b.force.z, fs)});
  }
  EXPECT_GT(worst, 1e-13);
}

}  // namespace
}  // namespace percola
