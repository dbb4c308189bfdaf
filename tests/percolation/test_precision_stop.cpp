// The precision stop (lib/percolation/measurement.hpp, docs/model.md "Measurements"): runs
// that stop once their errors are small must still carry honest error bars. Stopping at the
// first look at which the standard error is small selects runs whose error happened to be
// underestimated, so such a rule covers the truth less often than its nominal rate (88.5 %
// here, pulls of sd 1.26); the stage's rule adds a confirming stretch of 25 % more passes.
// Here 200 seeded synthetic runs (synthetic_passes.hpp: drift-diffusion at Pe = 3, the true
// drift known) are stopped by that rule (PrecisionStop, as ShearRun uses it) at 5 %, and their
// bulk drift v_d must cover the true drift within 2 of its standard errors in at least 90 %
// of them (a 20-batch jackknife's t with 19 degrees of freedom covers 94 % at 2; runs of a
// fixed 290 passes covered 93 %, of 1000 passes 95.5 %).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "percolation/measurement.hpp"
#include "synthetic_passes.hpp"

namespace percola::percolation {
namespace {

TEST(PrecisionStop, CheckScheduleIsEveryFivePercentFromOneHundredPasses) {
  EXPECT_FALSE(precision_check_due(98, 99));
  EXPECT_TRUE(precision_check_due(99, 100));    // the first check
  EXPECT_FALSE(precision_check_due(100, 100));  // no new pass
  EXPECT_FALSE(precision_check_due(100, 101));  // 101 / 5 = 20 = 100 / 5
  EXPECT_TRUE(precision_check_due(104, 105));
  EXPECT_TRUE(precision_check_due(103, 107));   // several passes in one step cross 105
  // 100, 105, 110, 115, 120, 126, ...
  EXPECT_TRUE(precision_check_due(120, 126));
  EXPECT_FALSE(precision_check_due(121, 125));
  // Checks between 100 and 10000 passes: every 5 % (about 20 per doubling).
  int checks = 0;
  for (std::int64_t n = 1; n <= 10000; ++n) checks += precision_check_due(n - 1, n);
  EXPECT_GT(checks, 80);   // ln(100) / ln(1.05) = 94
  EXPECT_LT(checks, 110);
}

TEST(PrecisionStop, VerdictNeedsEveryQuantityAndEnoughPasses) {
  Results r;
  r.n_passes = 150;
  auto set = [](Estimate& e, double value, double se) { e.value = value, e.standard_error = se, e.batches = 20; };
  set(r.drift.v_d, -1.0, 0.04);
  set(r.v_p, -1.2, 0.05);
  set(r.v_rms, 2.0, 0.01);
  PrecisionVerdict v = precision_verdict(r, 0.05);
  EXPECT_TRUE(v.reached);
  EXPECT_NEAR(v.worst_relative_error, 0.05 / 1.2, 1e-12);
  EXPECT_STREQ(v.worst, "v_p");
  set(r.v_rms, 2.0, 0.2);  // v_rms at 10 %
  v = precision_verdict(r, 0.05);
  EXPECT_FALSE(v.reached);
  EXPECT_STREQ(v.worst, "v_rms");
  set(r.v_rms, 2.0, 0.01);
  r.n_passes = 99;  // too few passes
  EXPECT_FALSE(precision_verdict(r, 0.05).reached);
  r.n_passes = 150;
  r.drift.v_d.batches = 19;  // too few batches
  EXPECT_FALSE(precision_verdict(r, 0.05).reached);
  r.drift.v_d.batches = 20;
  r.v_p.standard_error = std::nan("");  // undefined
  EXPECT_FALSE(precision_verdict(r, 0.05).reached);
}

TEST(PrecisionStop, StoppedRunsCoverTheTrueDriftAtTheNominalRate) {
  const double target = 0.05;
  const synthetic::Case c{"constant D", 3.0, 0, 0, false, 100000, false, 1.0};
  const int reps = 200;
  int covered = 0, stopped = 0;
  std::vector<double> passes, pulls, worst;
  for (int i = 0; i < reps; ++i) {
    PrecisionStop rule{target};
    const auto run = synthetic::run(c, 1000 + std::uint64_t(i),
                                    [&](std::int64_t before, std::int64_t after, const PercolationMeasurement& m, double t) {
                                      rule.update(before, after, m, t);
                                      return rule.done(after);
                                    });
    const bool reached = rule.done(run.results.n_passes);
    const Estimate& e = run.results.drift.v_d;
    ASSERT_TRUE(std::isfinite(e.standard_error));
    const double pull = (e.value - synthetic::kTrueDrift) / e.standard_error;
    covered += std::fabs(pull) <= 2;
    stopped += reached;
    passes.push_back(double(run.results.n_passes));
    pulls.push_back(pull);
    worst.push_back(precision_verdict(run.results, 0).worst_relative_error);
  }
  std::sort(passes.begin(), passes.end());
  std::sort(worst.begin(), worst.end());
  double mean_pull = 0, var_pull = 0;
  for (double p : pulls) mean_pull += p / reps;
  for (double p : pulls) var_pull += (p - mean_pull) * (p - mean_pull) / (reps - 1);
  std::printf("precision stop at %.0f %%: %d of %d stopped by the rule, passes median %.0f (%.0f to %.0f); "
              "v_d within 2 SE of the truth in %d of %d (%.1f %%); pull mean %+.3f, sd %.3f; final worst relative "
              "error median %.4f, 90th percentile %.4f\n",
              100 * target, stopped, reps, passes[reps / 2], passes.front(), passes.back(), covered, reps,
              100.0 * covered / reps, mean_pull, std::sqrt(var_pull), worst[reps / 2], worst[9 * reps / 10]);
  EXPECT_EQ(stopped, reps) << "every run should reach 5 % long before the 100000-pass cap";
  EXPECT_GE(covered, int(std::ceil(0.9 * reps)));
  // The confirming stretch does not undo the precision asked for.
  EXPECT_LE(worst[reps / 2], target);
}

}  // namespace
}  // namespace percola::percolation
