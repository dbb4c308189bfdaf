// The model functions against the Letter's Eqs. 2 and 3 written out directly, and their
// limits (docs/model.md, "Fitted models"): P_p -> 1 gives v_p = v_ps, small gd* gives v_p ~ d gamma_dot.
#include <gtest/gtest.h>

#include <cmath>

#include "fit/models.hpp"

namespace percola::fit {
namespace {

// Eq. 2 as printed: v_p = d gamma_dot / (c2 ln P_p) (1 - P_p^(c1 c2 sqrt(g / (gamma_dot^2 d)))).
double eq2_as_printed(double gamma_dot, double d, double g, double c1, double c2, double pp) {
  return d * gamma_dot / (c2 * std::log(pp)) *
         (1 - std::pow(pp, c1 * c2 * std::sqrt(g / (gamma_dot * gamma_dot * d))));
}

TEST(LowShearModel, MatchesEquation2AsPrinted) {
  const double d = 0.005, g = 9.81;
  for (double R : {2.0, 3.0, 5.0}) {
    const double c1 = default_c1(R);
    for (double pp : {0.17, 0.5, 0.93})
      for (double c2 : {0.5, 3.0, 20.0})
        for (double gamma_dot : {0.1, 1.0, 10.0, 100.0}) {
          const double expected = eq2_as_printed(gamma_dot, d, g, c1, c2, pp);
          EXPECT_NEAR(low_shear_v_p(gamma_dot, d, g, c1, c2, pp), expected,
                      1e-12 * std::abs(expected) + 1e-300)
              << "R=" << R << " P_p=" << pp << " c2=" << c2 << " gamma_dot=" << gamma_dot;
        }
  }
}

TEST(LowShearModel, ScaledFormIsMinusVpOverSqrtGd) {
  const double d = 0.0025, g = 19.62, c1 = default_c1(4), c2 = 2.5, pp = 0.55, gamma_dot = 3.0;
  const double gd_star = gamma_dot * std::sqrt(d / g);
  EXPECT_NEAR(low_shear_v_p_star(gd_star, c1, c2, pp),
              -low_shear_v_p(gamma_dot, d, g, c1, c2, pp) / std::sqrt(g * d), 1e-15);
}

TEST(LowShearModel, UniversalFormEqualsEquation2) {
  // Eq. 3: v_p / v_ps = gd' (1 - exp(-1/gd')), v_ps* = c1, gd' = -C gd*, 1/C = c1 c2 ln P_p.
  const double c1 = default_c1(3), c2 = 4.0, pp = 0.35;
  const double C = universal_rate_constant(c1, c2, pp);
  EXPECT_LT(C, 0);
  for (double gd_star : {1e-3, 0.01, 0.05, 0.14, 1.0}) {
    const double gd_prime = rescaled_shear_rate(gd_star, c1, c2, pp);
    EXPECT_NEAR(gd_prime, -C * gd_star, 1e-15);
    EXPECT_NEAR(universal_v_p_ratio(gd_prime), low_shear_v_p_star(gd_star, c1, c2, pp) / c1, 1e-14);
    EXPECT_NEAR(universal_v_p_ratio(gd_prime), gd_prime * (1 - std::exp(-1 / gd_prime)), 1e-14);
  }
}

TEST(LowShearModel, FreeSiftingLimitIsStaticVelocity) {
  // P_p = 1 exactly: v_p = v_ps = -c1 sqrt(g d) at every shear rate, no division by ln 1.
  const double c1 = default_c1(7), d = 0.005, g = 9.81;
  for (double gd_star : {0.0, 1e-6, 0.03, 1.0, 100.0}) {
    EXPECT_EQ(low_shear_v_p_star(gd_star, c1, 3.0, 1.0), c1);
  }
  EXPECT_DOUBLE_EQ(low_shear_v_p(2.0, d, g, c1, 3.0, 1.0), -c1 * std::sqrt(g * d));
  // Close to 1 the model approaches the limit continuously: vp* = c1 (1 - x/2 + ...).
  for (double eps : {1e-15, 1e-12, 1e-9, 1e-6}) {
    const double pp = 1 - eps, c2 = 3.0, gd_star = 0.01;
    const double x = c1 * c2 * eps / gd_star;  // -ln(1 - eps) = eps to this order
    const double vp = low_shear_v_p_star(gd_star, c1, c2, pp);
    ASSERT_TRUE(std::isfinite(vp)) << eps;
    EXPECT_NEAR(vp, c1 * (1 - 0.5 * x), 1e-9 * c1) << eps;
    EXPECT_LE(vp, c1);
  }
  EXPECT_DOUBLE_EQ(universal_v_p_ratio(INFINITY), 1.0);
  EXPECT_NEAR(universal_v_p_ratio(1e12), 1.0, 1e-12);
}

TEST(LowShearModel, TrappingAndFastRearrangementLimits) {
  const double c1 = default_c1(2), c2 = 5.0, pp = 0.17;
  // gd* -> 0: vp* -> gd* / (c2 |ln P_p|), i.e. v_p ~ d gamma_dot independent of g.
  const double gd_small = 1e-5;
  EXPECT_NEAR(low_shear_v_p_star(gd_small, c1, c2, pp), gd_small / (c2 * -std::log(pp)), 1e-12);
  // gd* -> infinity: vp* -> c1 (t_b -> 0, every fine untrapped).
  EXPECT_NEAR(low_shear_v_p_star(1e8, c1, c2, pp), c1, 1e-8 * c1);
  // A static bed traps every fine for P_p < 1.
  EXPECT_EQ(low_shear_v_p_star(0.0, c1, c2, pp), 0.0);
  EXPECT_EQ(universal_v_p_ratio(0.0), 0.0);
  // Monotonic rise with gd* (the model has no peak; the data's peak is the fluctuations').
  double previous = 0;
  for (double gd = 1e-4; gd < 10; gd *= 1.3) {
    const double vp = low_shear_v_p_star(gd, c1, c2, pp);
    EXPECT_GT(vp, previous);
    previous = vp;
  }
}

TEST(PowerLaw, InverseLaw) {
  EXPECT_DOUBLE_EQ(power_law(0.02, 1.0, 0.5), 0.04);
  EXPECT_DOUBLE_EQ(power_law(0.02, 2.0, 0.5), 0.08);
  EXPECT_DOUBLE_EQ(default_c1(4), 0.18);
}

}  // namespace
}  // namespace percola::fit
