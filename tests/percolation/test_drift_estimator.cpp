// The drift estimator (lib/percolation/drift.hpp, docs/model.md "Measurements") against
// synthetic vertical trajectories with a known drift (synthetic_passes.hpp). Cases:
// drift-diffusion with constant D at Pe = |v| L / D = 1, 3 and 10 (L = 0.6 h), and one with
// an Ornstein-Uhlenbeck velocity on top of a white-noise diffusivity that varies with height.
//
// The band-transit v_p, for comparison, reads high by 1 / (1 - (1 - exp(-Pe)) / Pe) in
// continuous time (1.111 at Pe = 10); there, steps within reach of a band edge are refined
// so that its discrete-sampling bias (about 0.58 sqrt(2 D dt) / L) stays below 0.2 %.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>

#include "percolation/measurement.hpp"
#include "synthetic_passes.hpp"

namespace percola::percolation {
namespace {

using synthetic::Case;

struct Outcome {
  Estimate v_d, v_p;
  double d_true = 0;
};

Outcome run_case(const Case& c, std::uint64_t seed) {
  const synthetic::Run run = synthetic::run(c, seed);
  const Results& r = run.results;
  const double v = synthetic::kTrueDrift;
  Outcome o;
  o.v_d = r.drift.v_d;
  o.v_p = r.v_p;
  o.d_true = run.d_true;
  std::printf("%-28s Pe %5.2f: v_d = %.5f +- %.5f (bias %+.2f %%), D_y = %.4f +- %.4f (white + OU: %.4f), "
              "transit v_p = %.4f +- %.4f (ratio %.3f), %lld passes\n",
              c.name, c.pe, o.v_d.value, o.v_d.standard_error, 100 * (o.v_d.value / v - 1), r.drift.D_y.value,
              r.drift.D_y.standard_error, o.d_true, o.v_p.value, o.v_p.standard_error, o.v_p.value / v,
              (long long)r.n_passes);
  return o;
}

// Transit bias of a band whose bottom absorbs and whose time above is left out.
double transit_bias(double pe) { return 1 / (1 - (1 - std::exp(-pe)) / pe); }

// Unbiased within 2 % and within 3 standard errors, with a standard error of at most
// 0.5 % (the drift's error falls as 1 / sqrt(passes); at Pe = 1 a pass carries little
// information, so that case needs the most passes).
void expect_unbiased(const Outcome& o) {
  const double v = -1.0;
  EXPECT_LT(o.v_d.standard_error, 0.005) << "the drift's own standard error";
  EXPECT_LT(std::fabs(o.v_d.value / v - 1), 0.02) << "bias above 2 %";
  EXPECT_LT(std::fabs(o.v_d.value - v), 3 * o.v_d.standard_error) << "more than 3 standard errors off";
}

}  // namespace

TEST(DriftEstimator, ConstantDiffusivityAtPe1) {
  expect_unbiased(run_case({"constant D", 1.0, 0, 0, false, 200000}, 11));
}

TEST(DriftEstimator, ConstantDiffusivityAtPe3) {
  expect_unbiased(run_case({"constant D", 3.0, 0, 0, false, 30000}, 12));
}

TEST(DriftEstimator, ConstantDiffusivityAtPe10AndTheTransitBias) {
  const Outcome o = run_case({"constant D", 10.0, 0, 0, false, 12000, true}, 13);
  expect_unbiased(o);
  // The band-transit estimator fails here, by the amount its boundaries predict.
  const double ratio = o.v_p.value / -1.0, se = o.v_p.standard_error;
  EXPECT_GT(ratio, 1.05) << "the transit estimator should read high at Pe = 10";
  EXPECT_NEAR(ratio, transit_bias(10.0), 3 * se + 0.005);
}

TEST(DriftEstimator, OrnsteinUhlenbeckVelocityAndHeightDependentDiffusivity) {
  // tau = 0.0004: the fit's smallest lag (0.002) is 5 tau. D_u equal to the white part's mean.
  expect_unbiased(run_case({"OU velocity + D(y)", 3.0, 0.0004, 0.1, true, 50000}, 14));
}

}  // namespace percola::percolation
