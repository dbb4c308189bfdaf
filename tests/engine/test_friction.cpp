// The tangential law on a held contact (docs/model.md, "Contact law"): the spring k_t |xi| follows the
// imposed displacement exactly until it reaches mu |F_n|; then the force is capped at
// mu |F_n| with no damping while sliding; sticking resumes when the ramp reverses.
#include <gtest/gtest.h>

#include <cmath>

#include "contact/hertz_mindlin.hpp"
#include "law_lanes.hpp"

namespace percola {
namespace {

// Each test runs on both instantiations of the one law: on doubles (planes, tracer) and
// on whole vectors as the pair kernel evaluates it (law_lanes.hpp).
template <bool Vector>
ContactOutput evaluate(const ContactInput& c, const LawFactors& f, double dt, Integrator scheme, Vec3d& xi) {
  if constexpr (Vector)
    return test::hertz_mindlin_lanes(c, f, dt, scheme, xi);
  else
    return hertz_mindlin(c, f, dt, scheme, xi);
}

template <bool Vector>
void ramp_stick_slip_stick() {
  MaterialTable mat;
  mat.set_all_friction(0.5);
  mat.set_all_restitution(0.8);
  const ContactLaw law = mat.law(Kind::Bed, Kind::Bed);
  const LawFactors factors = law_factors(law);
  ContactInput c;
  c.normal = c.half_normal = {0, 1, 0};
  c.overlap = 1e-5;
  c.radius_star = 1.25e-3;
  c.mass_star = 8e-5;
  const double speed = 1e-3;  // m/s, slow tangential ramp in x
  const double dt = 1e-6;
  const double kt = 8 * law.shear_star * std::sqrt(c.radius_star * c.overlap);
  const double fn = (4.0 / 3.0) * law.youngs_star * std::sqrt(c.radius_star * c.overlap) * c.overlap;
  const double cap = law.friction * fn;
  Vec3d xi;
  double displacement = 0;
  bool slid = false;
  int slip_steps = 0;
  for (int k = 0; k < 20000; ++k) {
    c.velocity = {speed, 0, 0};
    const auto out = evaluate<Vector>(c, factors, dt, Integrator::Classic, xi);
    displacement += speed * dt;
    const double spring = kt * std::sqrt(dot(xi, xi));
    const double ft = std::hypot(out.force.x, out.force.z);
    EXPECT_NEAR(out.normal_force, fn, 1e-12 * fn);
    if (kt * displacement <= cap * (1 - 1e-9)) {
      ASSERT_FALSE(slid) << "sliding before the Coulomb limit at step " << k;
      EXPECT_NEAR(spring, kt * displacement, 1e-9 * kt * displacement) << "step " << k;
    } else if (kt * displacement > cap * (1 + 1e-9)) {
      slid = true;
      ++slip_steps;
      EXPECT_NEAR(ft, cap, 1e-12 * cap) << "sliding force must equal mu |F_n| exactly";
      EXPECT_NEAR(spring, cap, 1e-12 * cap);
    }
  }
  ASSERT_TRUE(slid);
  ASSERT_GT(slip_steps, 1000);
  // Reverse the ramp: the spring unloads from the cap, sticking again.
  const double xi_at_reversal = std::sqrt(dot(xi, xi));
  double back = 0;
  for (int k = 0; k < 100; ++k) {
    c.velocity = {-speed, 0, 0};
    const auto out = evaluate<Vector>(c, factors, dt, Integrator::Classic, xi);
    back += speed * dt;
    const double spring = kt * std::sqrt(dot(xi, xi));
    EXPECT_NEAR(spring, kt * (xi_at_reversal - back), 1e-9 * cap) << "step " << k;
    // Sticking: spring plus damping, below the cap.
    const double ft = std::hypot(out.force.x, out.force.z);
    EXPECT_LT(ft, cap);
  }
}
TEST(Friction, RampStickSlipStick) { ramp_stick_slip_stick<false>(); }
TEST(Friction, RampStickSlipStickPairKernel) { ramp_stick_slip_stick<true>(); }

// The rotation terms: a sphere rolling on a plane without slip (v = omega x r) has zero
// tangential relative velocity at the contact point, so its history does not grow.
template <bool Vector>
void rolling_without_slip() {
  MaterialTable mat;
  const LawFactors factors = law_factors(mat.law(Kind::Bed, Kind::BottomWall));
  ContactInput c;
  c.normal = c.half_normal = {0, 1, 0};
  c.overlap = 1e-6;
  c.radius_star = 2.5e-3;
  c.mass_star = 1e-4;
  const double r = 2.5e-3, v = 0.1;
  // Rolling in +x on a plane below: omega = (0, 0, -v / r).
  c.velocity = {v, 0, 0};
  c.spin = {0, 0, r * (-v / r)};
  Vec3d xi;
  for (int k = 0; k < 100; ++k) evaluate<Vector>(c, factors, 1e-6, Integrator::Improved, xi);
  EXPECT_LT(std::sqrt(dot(xi, xi)), 1e-18);
}
TEST(Friction, RollingWithoutSlipLoadsNoSpring) { rolling_without_slip<false>(); }
TEST(Friction, RollingWithoutSlipLoadsNoSpringPairKernel) { rolling_without_slip<true>(); }

}  // namespace
}  // namespace percola
