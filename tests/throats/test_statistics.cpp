// P_p(R), its quantiles in R, the histogram and R_t on diameter lists with known answers.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/error.hpp"
#include "throats/statistics.hpp"

namespace percola::throats {
namespace {

TEST(ThroatsStatistics, PassingFractionCountsThroatsWiderThanTheFine) {
  const double d = 2.0;
  // Diameters 0, 0.2, 0.4, 0.6, 0.8 (in units of d: 0 .. 0.4).
  const std::vector<double> D = {0.0, 0.2, 0.4, 0.6, 0.8};
  EXPECT_DOUBLE_EQ(passing_fraction(D, d, 1.0), 0.0);   // d_f = 2
  EXPECT_DOUBLE_EQ(passing_fraction(D, d, 2.5), 0.0);   // d_f = 0.8: a throat of 0.8 does not pass
  EXPECT_DOUBLE_EQ(passing_fraction(D, d, 2 / 0.7), 0.2);  // d_f = 0.7: 0.8 passes
  EXPECT_DOUBLE_EQ(passing_fraction(D, d, 4.0), 0.4);   // d_f = 0.5: 0.6, 0.8 pass
  EXPECT_DOUBLE_EQ(passing_fraction(D, d, 5.0), 0.4);   // d_f = 0.4: 0.4 itself does not pass
  EXPECT_DOUBLE_EQ(passing_fraction(D, d, 1e9), 0.8);   // the closed facet never passes
}

TEST(ThroatsStatistics, QuantilesInRAndTrappingThreshold) {
  const double d = 1.0;
  // 101 diameters 0.00, 0.01, ..., 1.00 d: the (1 - q) quantile is exactly 1 - q.
  std::vector<double> D;
  for (int i = 0; i <= 100; ++i) D.push_back(0.01 * i);
  const auto s = throat_statistics(D, d, {2, 4}, 10);
  EXPECT_NEAR(s.R_at_P_p_50, 1 / 0.5, 1e-12);
  EXPECT_NEAR(s.R_at_P_p_90, 1 / 0.1, 1e-9);
  EXPECT_NEAR(s.R_at_P_p_99, 1 / 0.01, 1e-9);
  // P_p(R) >= q from R = R_q on (up to the one-facet granularity of P_p).
  EXPECT_GE(passing_fraction(s.diameter, d, s.R_at_P_p_90 * (1 + 1e-9)), 0.9 - 1.0 / 101);
  EXPECT_NEAR(s.R_t, 1 / 0.01, 1e-9);  // smallest open throat 0.01 d; the closed one is ignored
  EXPECT_DOUBLE_EQ(s.P_p[0], 50.0 / 101);  // > 0.5 d: 0.51 .. 1.00
  EXPECT_DOUBLE_EQ(s.P_p[1], 75.0 / 101);  // > 0.25 d: 0.26 .. 1.00
  // Histogram: 10 bins over [0, 1] d (the largest diameter), every facet counted.
  ASSERT_EQ(s.histogram_edges_over_d.size(), 11u);
  EXPECT_DOUBLE_EQ(s.histogram_edges_over_d.back(), 1.0);
  std::int64_t total = 0;
  for (auto c : s.histogram_counts) total += c;
  EXPECT_EQ(total, 101);
}

TEST(ThroatsStatistics, ClosedBedsGiveInfiniteRatios) {
  const auto s = throat_statistics({0, 0, 0, 0.1}, 1.0, {2}, 5);
  EXPECT_EQ(s.R_at_P_p_50, std::numeric_limits<double>::infinity());
  EXPECT_NEAR(s.R_t, 10, 1e-12);
  const auto closed = throat_statistics({0, 0}, 1.0, {2}, 5);
  EXPECT_EQ(closed.R_t, std::numeric_limits<double>::infinity());
  EXPECT_EQ(closed.histogram_counts[0], 2);
}

TEST(ThroatsStatistics, BadArgumentsAreAClearError) {
  EXPECT_THROW(throat_statistics({}, 1.0, {2}, 5), Error);
  EXPECT_THROW(throat_statistics({0.1}, 0.0, {2}, 5), Error);
  EXPECT_THROW(throat_statistics({0.1}, 1.0, {-2}, 5), Error);
  EXPECT_THROW(throat_statistics({0.1}, 1.0, {2}, 0), Error);
}

}  // namespace
}  // namespace percola::throats
