// The log-binned histogram behind the fines' overlap quantile (statistics.hpp): a quantile
// of a known distribution is read to within its bin, a resumed histogram is the same one.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "percolation/statistics.hpp"

namespace percola::percolation {
namespace {

TEST(LogHistogram, QuantilesOfAnExponentialWithinABin) {
  // Exponential of mean 0.01: the q quantile is -0.01 ln(1 - q).
  std::mt19937_64 rng(3);
  std::exponential_distribution<double> e(100.0);
  LogHistogram h;
  const int n = 2000000;
  for (int i = 0; i < n; ++i) h.add(e(rng));
  h.add(0.0);   // not positive: not counted
  h.add(-1.0);
  EXPECT_EQ(h.total(), n);
  const double bin = std::pow(10.0, 1.0 / LogHistogram::kPerDecade);  // 1.0233
  for (const double q : {0.5, 0.9, 0.999}) {
    const double exact = -0.01 * std::log(1 - q);
    // Sampling error of the quantile: sqrt(q (1 - q) / n) / density, 1.4 % of it at q = 0.999.
    const double sampling = std::sqrt(q * (1 - q) / n) / (100 * std::exp(-100 * exact));
    EXPECT_NEAR(h.quantile(q), exact, exact * (bin - 1) + 3 * sampling) << q;
  }
  EXPECT_TRUE(std::isnan(LogHistogram().quantile(0.5)));
  LogHistogram copy;
  copy.set_counts(h.counts());
  EXPECT_EQ(copy.quantile(0.999), h.quantile(0.999));
  EXPECT_THROW(copy.set_counts({1, 2}), std::exception);
}

TEST(LogHistogram, ValuesBeyondTheRangeGoToTheEndBins) {
  LogHistogram h;
  h.add(1e-12);
  h.add(1e3);
  EXPECT_EQ(h.counts().front(), 1);
  EXPECT_EQ(h.counts().back(), 1);
  EXPECT_LE(h.quantile(0.9), LogHistogram::lower_edge(LogHistogram::kBins));
}

}  // namespace
}  // namespace percola::percolation
