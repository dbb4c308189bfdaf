// The c2 fit of Eq. 2 on synthetic data drawn from the model with known c2 and noise of
// known size: the estimates must scatter as the reported (unscaled-covariance) errors say.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <vector>

#include "fit/fits.hpp"
#include "fit/models.hpp"
#include "fixtures.hpp"

namespace percola::fit {
namespace {

struct SyntheticCase {
  double R;
  double passing_probability;  // docs/model.md, "Published results": 0.17 (R = 2) rising to 0.93 (R = 6)
  double c2;                   // decreasing with R, as in the Letter's Fig. 2 inset
  double peak_gamma_dot_star;  // docs/model.md, "Published results": the peak moves from 0.14 (R = 2) to 0.03 (R = 6.5)
};

const std::vector<SyntheticCase> kCases = {{2.0, 0.17, 6.0, 0.14},
                                           {3.0, 0.35, 4.0, 0.10},
                                           {4.0, 0.55, 3.0, 0.07},
                                           {5.0, 0.75, 2.0, 0.05},
                                           {6.0, 0.93, 1.5, 0.035}};

constexpr double kRelativeNoise = 0.05;  // stderr of each point: 5 % of the model value
constexpr int kPointsPerR = 8;

// gd* log-spaced over a decade and a half up to the peak (the default low-shear range).
std::vector<Measurement> synthetic_points(const SyntheticCase& c, testing::GaussianNoise& noise) {
  std::vector<Measurement> points;
  const double c1 = default_c1(c.R);
  for (int i = 0; i < kPointsPerR; ++i) {
    const double gd =
        c.peak_gamma_dot_star * std::pow(10.0, -1.5 * (kPointsPerR - 1 - i) / (kPointsPerR - 1));
    const double truth = low_shear_v_p_star(gd, c1, c.c2, c.passing_probability);
    const double sigma = kRelativeNoise * truth;
    points.push_back(Measurement{gd, truth + sigma * noise(), sigma, "synthetic"});
  }
  return points;
}

TEST(LowShearFit, ExactDataGiveTheTrueC2) {
  testing::GaussianNoise unused(1);
  for (const auto& c : kCases) {
    auto points = synthetic_points(c, unused);
    for (auto& p : points)
      p.y = low_shear_v_p_star(p.x, default_c1(c.R), c.c2, c.passing_probability);
    const auto fit = fit_low_shear(points, default_c1(c.R), c.passing_probability);
    ASSERT_TRUE(fit.status.fitted) << fit.status.reason;
    EXPECT_NEAR(fit.c2.value, c.c2, 1e-6 * c.c2) << "R=" << c.R;
    EXPECT_LT(fit.quality.chi2, 1e-12);
    EXPECT_EQ(fit.quality.n_points, kPointsPerR);
    EXPECT_EQ(fit.quality.dof(), kPointsPerR - 1);
    // 1/C = c1 c2 ln P_p.
    EXPECT_NEAR(1 / fit.rate_constant.value,
                default_c1(c.R) * fit.c2.value * std::log(c.passing_probability), 1e-12);
  }
}

TEST(LowShearFit, RecoversC2WithinReportedErrorsOverSeededRepetitions) {
  constexpr int kRepetitions = 100;
  for (std::size_t k = 0; k < kCases.size(); ++k) {
    const auto& c = kCases[k];
    testing::GaussianNoise noise(20240601 + k);
    int within_two_sigma = 0;
    double sum = 0, sum_sq = 0, sum_reported = 0, sum_chi2_red = 0;
    for (int rep = 0; rep < kRepetitions; ++rep) {
      const auto fit =
          fit_low_shear(synthetic_points(c, noise), default_c1(c.R), c.passing_probability);
      ASSERT_TRUE(fit.status.fitted) << "R=" << c.R << " rep " << rep << ": " << fit.status.reason;
      if (std::abs(fit.c2.value - c.c2) <= 2 * fit.c2.standard_error) ++within_two_sigma;
      sum += fit.c2.value, sum_sq += fit.c2.value * fit.c2.value;
      sum_reported += fit.c2.standard_error;
      sum_chi2_red += *fit.quality.chi2_reduced();
    }
    const double mean = sum / kRepetitions;
    const double scatter = std::sqrt((sum_sq - kRepetitions * mean * mean) / (kRepetitions - 1));
    const double reported = sum_reported / kRepetitions;
    std::cout << "[ c2 fit  ] R=" << c.R << " P_p=" << c.passing_probability << " c2=" << c.c2
              << ": within 2 sigma " << within_two_sigma << "/" << kRepetitions << ", mean c2 "
              << mean << ", scatter " << scatter << ", mean reported error " << reported
              << ", reported/scatter " << reported / scatter << ", mean chi2_red "
              << sum_chi2_red / kRepetitions << "\n";
    EXPECT_GE(within_two_sigma, 90) << "R=" << c.R;
    EXPECT_NEAR(reported / scatter, 1.0, 0.3) << "R=" << c.R;
    // With errors of the right size chi2_red averages 1 (sd of the mean ~ 0.05 here).
    EXPECT_NEAR(sum_chi2_red / kRepetitions, 1.0, 0.2) << "R=" << c.R;
  }
}

TEST(LowShearFit, ScaledErrorFollowsChiSquare) {
  // Errors twice too large in the data: chi2_red ~ 1/4, the scaled error about half.
  testing::GaussianNoise noise(7);
  const auto& c = kCases[1];
  auto points = synthetic_points(c, noise);
  for (auto& p : points) p.y_stderr *= 2;
  const auto fit = fit_low_shear(points, default_c1(c.R), c.passing_probability);
  ASSERT_TRUE(fit.status.fitted);
  EXPECT_NEAR(fit.c2.standard_error_scaled,
              fit.c2.standard_error * std::sqrt(*fit.quality.chi2_reduced()), 1e-15);
  EXPECT_LT(*fit.quality.chi2_reduced(), 1.0);
}

}  // namespace
}  // namespace percola::fit
