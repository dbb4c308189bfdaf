// Peak of vp* against gd* (docs/model.md, "Fitted models"): a local parabola in ln gd* and its propagated error.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "fit/fits.hpp"
#include "fixtures.hpp"

namespace percola::fit {
namespace {

constexpr double kPeakRate = 0.1, kPeakVelocity = 0.06, kCurvature = 0.02;

// vp* = vp_peak - k (ln gd* - ln gd_peak)^2 on a log grid that brackets the peak.
std::vector<Measurement> parabola_points(double sigma, testing::GaussianNoise* noise) {
  std::vector<Measurement> points;
  for (double gd : {0.01, 0.02, 0.04, 0.07, 0.12, 0.2, 0.35, 0.6}) {
    const double u = std::log(gd / kPeakRate);
    const double y = kPeakVelocity - kCurvature * u * u;
    points.push_back(Measurement{gd, y + (noise ? sigma * (*noise)() : 0.0), sigma, "synthetic"});
  }
  return points;
}

TEST(PeakFit, ExactParabolaGivesItsVertex) {
  const auto fit = fit_peak(parabola_points(0.001, nullptr));
  ASSERT_TRUE(fit.status.fitted) << fit.status.reason;
  EXPECT_NEAR(fit.gamma_dot_star.value, kPeakRate, 1e-9);
  EXPECT_NEAR(fit.v_p_star.value, kPeakVelocity, 1e-12);
  EXPECT_EQ(fit.quality.n_points, 5);  // the maximum and its four highest neighbours
  EXPECT_DOUBLE_EQ(fit.measured_gamma_dot_star, 0.12);
  EXPECT_GT(fit.gamma_dot_star.standard_error, 0);
  EXPECT_GT(fit.v_p_star.standard_error, 0);
}

TEST(PeakFit, NoisyPeakWithinThreeReportedErrors) {
  for (int seed = 1; seed <= 10; ++seed) {
    testing::GaussianNoise noise(500 + seed);
    const auto fit = fit_peak(parabola_points(0.0015, &noise));
    ASSERT_TRUE(fit.status.fitted) << "seed " << seed << ": " << fit.status.reason;
    EXPECT_LE(std::abs(fit.gamma_dot_star.value - kPeakRate), 3 * fit.gamma_dot_star.standard_error)
        << "seed " << seed;
    EXPECT_LE(std::abs(fit.v_p_star.value - kPeakVelocity), 3 * fit.v_p_star.standard_error)
        << "seed " << seed;
  }
}

TEST(PeakFit, MaximumAtTheEdgeIsNotBracketed) {
  auto points = parabola_points(0.001, nullptr);
  points.resize(4);  // up to gd* = 0.07: still rising
  const auto fit = fit_peak(points);
  EXPECT_FALSE(fit.status.fitted);
  EXPECT_NE(fit.status.reason.find("not bracketed"), std::string::npos) << fit.status.reason;
  EXPECT_DOUBLE_EQ(fit.measured_gamma_dot_star, 0.07);  // the measured maximum is still given
}

TEST(PeakFit, TooFewOrFlatPointsAreNotFitted) {
  EXPECT_FALSE(fit_peak({}).status.fitted);
  const auto two = fit_peak({{0.1, 0.05, 0.001, "a"}, {0.2, 0.04, 0.001, "b"}});
  EXPECT_FALSE(two.status.fitted);
  EXPECT_NE(two.status.reason.find("too few points"), std::string::npos);
  // A W shape: the maximum's neighbours dip below the outer points, so the best parabola
  // curves upward and has no maximum.
  const auto v_shape = fit_peak({{0.05, 0.045, 0.001, "a"},
                                 {0.07, 0.03, 0.001, "b"},
                                 {0.1, 0.05, 0.001, "c"},
                                 {0.14, 0.03, 0.001, "d"},
                                 {0.2, 0.045, 0.001, "e"}});
  EXPECT_FALSE(v_shape.status.fitted);
  EXPECT_NE(v_shape.status.reason.find("curve downward"), std::string::npos)
      << v_shape.status.reason;
}

}  // namespace
}  // namespace percola::fit
