// The mean-depth slope (measurement.hpp, docs/model.md "Measurements"): the drift of fines
// whose passes outlast the run, from their mean depth against age. Synthetic fines drift
// down at v with diffusivity D and never reach the band; over 200 seeded repetitions the
// slope covers v within 2 of its standard errors at the nominal rate (at least 90 %), and
// its mean is v within 3 standard errors of that mean.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "percolation/measurement.hpp"

namespace percola::percolation {
namespace {

Estimate run(std::uint64_t seed, double v, double D, double span, double interval, std::size_t fines) {
  MeasurementSettings ms;
  ms.band_low = 0.0, ms.band_high = 0.1;
  ms.sample_interval = interval;
  ms.trap_window = 1.0;
  ms.trap_threshold = 1e-9;
  ms.trap_exit = 1e-9;
  ms.trap_cutoff = 1.0;
  const double y_bottom = -10, lo = -9.0, hi = -8.9, h = 10.5;  // the band far below the fines
  PercolationMeasurement m(ms, fines, 0.0, y_bottom);
  std::vector<double> y(fines, 0.0), vy(fines, v);
  for (std::size_t k = 0; k < fines; ++k) m.open(k, 0.0, y[k], lo, hi);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> step(0.0, std::sqrt(2 * D * interval));
  const std::vector<std::uint8_t> in_band(fines, 0);
  for (std::int64_t n = 1; double(n) * interval <= span + 1e-12; ++n) {
    const double t0 = double(n - 1) * interval, t1 = double(n) * interval;
    for (std::size_t k = 0; k < fines; ++k) {
      const double y0 = y[k];
      y[k] += v * interval + step(rng);
      m.track(k, t0, y0, t1, y[k], lo, hi);
    }
    if (m.sample_due(t1)) {
      for (std::size_t k = 0; k < fines; ++k) m.add_height(k, t1, y[k], lo, hi, h);
      m.add_sample(t1, in_band, vy, 0, 0, 0, 0.5);
    }
  }
  return m.results(span).v_depth;
}

TEST(DepthSlope, CoversTheDriftOfFinesThatNeverReachTheBand) {
  const double v = -1e-3, D = 1e-5;
  const int repetitions = 200;
  int covered = 0;
  double sum = 0, sum2 = 0, se_sum = 0;
  for (int i = 0; i < repetitions; ++i) {
    const Estimate e = run(100 + i, v, D, 40.0, 0.02, 64);
    ASSERT_TRUE(std::isfinite(e.value) && std::isfinite(e.standard_error) && e.standard_error > 0);
    covered += std::fabs(e.value - v) <= 2 * e.standard_error;
    sum += e.value, sum2 += e.value * e.value, se_sum += e.standard_error;
  }
  const double mean = sum / repetitions, sd = std::sqrt(sum2 / repetitions - mean * mean);
  std::printf("depth slope: mean %.5g (true %.3g), spread %.3g, mean standard error %.3g, %d of %d within 2 SE\n",
              mean, v, sd, se_sum / repetitions, covered, repetitions);
  EXPECT_GE(covered, 180);
  EXPECT_NEAR(mean, v, 3 * sd / std::sqrt(double(repetitions)));
  // The standard error is honest: it matches the spread of the repetitions within 20 %.
  EXPECT_NEAR(se_sum / repetitions, sd, 0.2 * sd);
}

TEST(DepthSlope, TooShortARunGivesNoSlope) {
  // Fewer than four age bins of the slope (each 64 sample intervals): no value.
  const Estimate e = run(1, -1e-3, 1e-5, 3 * 64 * 0.02, 0.02, 8);
  EXPECT_TRUE(std::isnan(e.value));
  EXPECT_TRUE(std::isnan(e.standard_error));
}

}  // namespace
}  // namespace percola::percolation
