// The batch-jackknife standard errors (docs/model.md, "Measurements": "all reported with standard
// errors"): for independent samples they reproduce the textbook error of a ratio and of an
// RMS; for correlated samples they grow with the correlation as the exact variance of the
// mean does, where a naive per-sample error would not.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "percolation/statistics.hpp"

namespace percola::percolation {
namespace {

// Box-Muller on a 64-bit Mersenne twister: the same numbers on every platform.
class Gaussian {
 public:
  explicit Gaussian(std::uint64_t seed) : engine_(seed) {}
  double operator()() {
    const double u1 = (double(engine_() >> 11) + 1.0) * 0x1.0p-53;
    const double u2 = double(engine_() >> 11) * 0x1.0p-53;
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2 * M_PI * u2);
  }

 private:
  std::mt19937_64 engine_;
};

TEST(ShearStatistics, RatioOfSumsOfIndependentPasses) {
  // Passes with residence times T_i around 1 s and displacements D_i = v T_i + noise:
  // compare with the linearised (delta-method) error sqrt(sum (D_i - v T_i)^2) / sum T_i.
  Gaussian g(7);
  const std::size_t n = 4000;
  std::vector<double> D(n), T(n);
  for (std::size_t i = 0; i < n; ++i) {
    T[i] = 1.0 + 0.3 * std::abs(g());
    D[i] = -0.05 * T[i] + 0.02 * g();
  }
  const Estimate e = ratio_of_sums(D, T, 20);
  double sD = 0, sT = 0;
  for (std::size_t i = 0; i < n; ++i) sD += D[i], sT += T[i];
  double ss = 0;
  for (std::size_t i = 0; i < n; ++i) ss += std::pow(D[i] - sD / sT * T[i], 2);
  const double delta_method = std::sqrt(ss) / sT;
  std::printf("ratio: %.5f +- %.2e (delta method %.2e), %zu batches\n", e.value, e.standard_error,
              delta_method, e.batches);
  EXPECT_DOUBLE_EQ(e.value, sD / sT);
  EXPECT_EQ(e.batches, 20u);
  // 20 batches estimate an error to about 1/sqrt(2 * 19) = 16 %.
  EXPECT_NEAR(e.standard_error / delta_method, 1.0, 0.4);
  EXPECT_NEAR(e.value, -0.05, 4 * e.standard_error);
}

TEST(ShearStatistics, CorrelatedSamplesWidenTheError) {
  // AR(1) velocities v_t = a v_{t-1} + noise: the variance of the mean exceeds the
  // independent-sample value by (1 + a) / (1 - a) = 19 at a = 0.9.
  Gaussian g(11);
  const std::size_t n = 40000;
  const double a = 0.9;
  std::vector<double> count(n, 1.0), sum(n), sum2(n);
  std::vector<double> ones(n, 1.0);
  double v = 0;
  for (std::size_t i = 0; i < n; ++i) {
    v = a * v + std::sqrt(1 - a * a) * g();
    sum[i] = v + 0.3;
    sum2[i] = sum[i] * sum[i];
  }
  // The mean as a ratio of sums with unit weights: its batch error against the exact one.
  const Estimate mean = ratio_of_sums(sum, ones, 20);
  const double exact = std::sqrt((1 + a) / (1 - a) / double(n));
  const double naive = 1 / std::sqrt(double(n));
  std::printf("AR(1) mean: %.4f +- %.4f (exact %.4f, independent-sample %.4f)\n", mean.value,
              mean.standard_error, exact, naive);
  EXPECT_NEAR(mean.standard_error / exact, 1.0, 0.4);
  EXPECT_GT(mean.standard_error, 2.5 * naive);

  const Estimate rms = rms_about_mean(count, sum, sum2, 20);
  std::printf("AR(1) rms about the mean: %.4f +- %.4f\n", rms.value, rms.standard_error);
  EXPECT_NEAR(rms.value, 1.0, 4 * rms.standard_error);
  // An independent-sample error of the RMS would be 1/sqrt(2 n) = 0.0035.
  EXPECT_GT(rms.standard_error, 2 * std::sqrt(0.5 / double(n)));
}

TEST(ShearStatistics, TooFewSamplesGiveNoError) {
  const Estimate one = ratio_of_sums({-1.0}, {2.0}, 20);
  EXPECT_DOUBLE_EQ(one.value, -0.5);
  EXPECT_TRUE(std::isnan(one.standard_error));
  const Estimate none = ratio_of_sums({0.0, 0.0}, {0.0, 0.0}, 20);
  EXPECT_TRUE(std::isnan(none.value));
  EXPECT_EQ(none.samples, 0u);
  const Estimate rms = rms_about_mean({0, 2, 0, 2}, {0, 2, 0, -2}, {0, 2, 0, 2}, 20);
  EXPECT_DOUBLE_EQ(rms.value, 1.0);  // values +-1 about a zero mean
  EXPECT_EQ(rms.samples, 2u);
}

}  // namespace
}  // namespace percola::percolation
