// Joint high-shear power laws (docs/model.md, "Fitted models"): one prefactor per R, one exponent for all R, on
// synthetic vp* = A_R / gd* and vp* = B_R / vrms* with noise (the published a = b = 1).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "fit/fits.hpp"
#include "fit/models.hpp"
#include "fixtures.hpp"

namespace percola::fit {
namespace {

const std::vector<double> kSizeRatios = {2, 3, 4, 5, 6};
double true_prefactor(double R) { return 0.01 * std::sqrt(R); }
double fluctuation_slope(double R) { return 0.5 + 0.1 * R; }  // vrms* = k_R gd* (docs/model.md, "Published results")
constexpr double kRelativeNoise = 0.05;

struct Synthetic {
  std::vector<std::vector<Measurement>> against_rate, against_fluctuation;
};

Synthetic synthetic(double exponent, testing::GaussianNoise& noise) {
  Synthetic s;
  for (double R : kSizeRatios) {
    std::vector<Measurement> rate, fluctuation;
    for (double gd : {0.4, 0.6, 0.9, 1.4, 2.0, 3.0}) {
      const double vrms = fluctuation_slope(R) * gd;
      const double truth = power_law(true_prefactor(R), exponent, gd);
      const double sigma = kRelativeNoise * truth;
      const double vp = truth + sigma * noise();
      rate.push_back(Measurement{gd, vp, sigma, "synthetic"});
      // The same points against vrms*: B_R = A_R k_R^a.
      if (vrms >= 0.4) fluctuation.push_back(Measurement{vrms, vp, sigma, "synthetic"});
    }
    s.against_rate.push_back(rate);
    s.against_fluctuation.push_back(fluctuation);
  }
  return s;
}

void expect_within_three_sigma(const JointPowerLawFit& fit, double exponent, bool fluctuation,
                               int seed) {
  ASSERT_TRUE(fit.status.fitted) << fit.status.reason;
  EXPECT_LE(std::abs(fit.exponent.value - exponent), 3 * fit.exponent.standard_error)
      << "seed " << seed << ": exponent " << fit.exponent.value << " +- "
      << fit.exponent.standard_error;
  for (std::size_t k = 0; k < kSizeRatios.size(); ++k) {
    const double R = kSizeRatios[k];
    const double truth =
        true_prefactor(R) * (fluctuation ? std::pow(fluctuation_slope(R), exponent) : 1.0);
    const auto& p = fit.groups[k].prefactor;
    ASSERT_TRUE(fit.groups[k].status.fitted);
    EXPECT_LE(std::abs(p.value - truth), 3 * p.standard_error)
        << "seed " << seed << " R=" << R << ": " << p.value << " +- " << p.standard_error << " vs "
        << truth;
  }
}

TEST(HighShearFit, RecoversInverseLawsWithinThreeSigma) {
  for (int seed = 1; seed <= 5; ++seed) {
    testing::GaussianNoise noise(1000 + seed);
    const auto data = synthetic(1.0, noise);
    const auto rate = fit_joint_power_law(data.against_rate);
    const auto fluctuation = fit_joint_power_law(data.against_fluctuation);
    expect_within_three_sigma(rate, 1.0, false, seed);
    expect_within_three_sigma(fluctuation, 1.0, true, seed);
    EXPECT_EQ(rate.quality.n_points, 30);
    EXPECT_EQ(rate.quality.n_parameters, 6);  // five prefactors, one exponent
    ASSERT_TRUE(rate.quality.chi2_reduced());
    EXPECT_LT(*rate.quality.chi2_reduced(), 2.5);
  }
}

TEST(HighShearFit, RecoversAnExponentOtherThanOne) {
  testing::GaussianNoise noise(77);
  const auto data = synthetic(0.7, noise);
  expect_within_three_sigma(fit_joint_power_law(data.against_rate), 0.7, false, 77);
}

TEST(HighShearFit, ExactDataAreReproduced) {
  testing::GaussianNoise noise(3);
  auto data = synthetic(1.0, noise);
  for (std::size_t k = 0; k < kSizeRatios.size(); ++k)
    for (auto& p : data.against_rate[k]) p.y = true_prefactor(kSizeRatios[k]) / p.x;
  const auto fit = fit_joint_power_law(data.against_rate);
  ASSERT_TRUE(fit.status.fitted);
  EXPECT_NEAR(fit.exponent.value, 1.0, 1e-8);
  for (std::size_t k = 0; k < kSizeRatios.size(); ++k)
    EXPECT_NEAR(fit.groups[k].prefactor.value, true_prefactor(kSizeRatios[k]), 1e-9);
}

TEST(HighShearFit, GroupWithTooFewPointsIsLeftOutWithAReason) {
  testing::GaussianNoise noise(5);
  auto data = synthetic(1.0, noise);
  data.against_rate[2].resize(1);
  data.against_rate[4].clear();
  const auto fit = fit_joint_power_law(data.against_rate);
  ASSERT_TRUE(fit.status.fitted);
  EXPECT_FALSE(fit.groups[2].status.fitted);
  EXPECT_NE(fit.groups[2].status.reason.find("too few points"), std::string::npos);
  EXPECT_FALSE(fit.groups[4].status.fitted);
  EXPECT_TRUE(fit.groups[0].status.fitted);
  EXPECT_EQ(fit.quality.n_points, 18);

  const auto none = fit_joint_power_law({{}, {data.against_rate[0][0]}});
  EXPECT_FALSE(none.status.fitted);
  EXPECT_FALSE(none.status.reason.empty());
}

TEST(HighShearFit, PointsAtOneShearRateDoNotDetermineTheExponent) {
  std::vector<std::vector<Measurement>> groups = {
      {{0.5, 0.02, 0.001, "a"}, {0.5, 0.021, 0.001, "b"}},
      {{0.8, 0.03, 0.001, "c"}, {0.8, 0.031, 0.001, "d"}}};
  const auto fit = fit_joint_power_law(groups);
  EXPECT_FALSE(fit.status.fitted);
  EXPECT_NE(fit.status.reason.find("not constrained"), std::string::npos) << fit.status.reason;
}

}  // namespace
}  // namespace percola::fit
