// The drift estimator (lib/percolation/drift.hpp, docs/model.md "Measurements") against
// synthetic vertical trajectories with a known drift, driven through the shear stage's
// own measurement code (PercolationMeasurement: passes, the band, the follow-up of a
// completed pass for the drift's lags, samples), exactly as ShearRun drives it.
//
// The scene: a gap [0, h] reflecting at both ends, fines inserted at h - r_f at rest,
// band 0.2-0.8 h whose bottom ends a pass. Cases: drift-diffusion with constant D at
// Pe = |v| L / D = 1, 3 and 10 (L = 0.6 h), and one with an Ornstein-Uhlenbeck velocity
// (correlation time tau) on top of a white-noise diffusivity that varies with height.
// The true drift is v in every case: each step's increment is v dt plus noise of zero
// mean (Ito), and the OU velocity has zero mean whatever the fine's height.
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

namespace percola::percolation {
namespace {

struct Case {
  const char* name;
  double pe;        // |v| L / D of the white-noise part, L = 0.6 h
  double tau = 0;   // OU correlation time (0: none)
  double ou_d = 0;  // OU diffusivity D_u = sigma_u^2 tau
  bool varying = false;  // white-noise D(y) = D (0.5 + y / h)
  std::int64_t passes = 10000;
  bool refine_edges = false;  // only where the transit estimator is checked
};

struct Outcome {
  Estimate v_d, v_p;
  double d_true = 0;
};

Outcome run_case(const Case& c, std::uint64_t seed) {
  const double h = 1.0, v = -1.0, r_f = 0.01, lo = 0.2, hi = 0.8, L = hi - lo;
  const double d0 = std::fabs(v) * L / c.pe;
  auto diffusivity = [&](double y) { return c.varying ? d0 * (0.5 + y / h) : d0; };
  const double sample = 0.001;             // sample interval
  const int per_sample = c.tau > 0 ? 4 : 1;  // coarse steps per sample (OU: resolve tau)
  const double dt = sample / per_sample;   // coarse step
  const int refine = 32;                   // fine steps per coarse step near a band edge

  MeasurementSettings ms;
  ms.band_low = lo, ms.band_high = hi;
  ms.sample_interval = sample;
  ms.trap_window = 1.0, ms.trap_threshold = 0.0;
  ms.batches = 20;
  ms.drift.lags = 6, ms.drift.stride = 1, ms.drift.fit_from = 2;  // lags 0.001 .. 0.006, fit from 0.002
  PercolationMeasurement m(ms, 1, 0.0, 0.0);

  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  const double y_insert = h - r_f;
  double y = y_insert, u = 0;
  m.open(0, 0.0, y, lo, hi);
  std::int64_t step = 0;
  std::vector<std::uint8_t> in_band(1);
  const std::vector<double> vy(1, 0.0);
  auto reflect = [&](double& yy) {
    if (yy > h) yy = 2 * h - yy, u = -u;
    if (yy < 0) yy = -yy, u = -u;
  };
  const double reach = 5 * std::sqrt(2 * d0 * 1.5 * dt);
  while (m.completed_passes() < c.passes) {
    const double t_start = double(step) * dt;
    const bool near_edge = c.refine_edges && (std::fabs(y - lo) < reach || std::fabs(y - hi) < reach);
    const int n = near_edge ? refine : 1;
    const double ds = dt / n;
    for (int i = 0; i < n; ++i) {
      const double t0 = t_start + ds * i, t1 = (i + 1 == n) ? double(step + 1) * dt : t_start + ds * (i + 1);
      const double y0 = y;
      double drift = v;
      if (c.tau > 0) {
        // Exact OU update over ds, then the displacement with the mean velocity over ds.
        const double a = std::exp(-ds / c.tau);
        const double sigma = std::sqrt(c.ou_d / c.tau);
        const double u0 = u;
        u = u0 * a + sigma * std::sqrt(1 - a * a) * normal(rng);
        drift += 0.5 * (u0 + u);
      }
      y += drift * ds + std::sqrt(2 * diffusivity(y0) * ds) * normal(rng);
      reflect(y);
      if (!m.in_extension(0) && m.track(0, t0, y0, t1, y, lo, hi) == StepEvent::ReachedBandBottom)
        m.close(0, PassStatus::Completed, t1, y);
    }
    ++step;
    const double t = double(step) * dt;
    if (step % per_sample == 0) {
      if (!m.sample_due(t)) throw std::logic_error("the sample schedule is off the step grid");
      m.add_height(0, t, y, lo, hi, h);
      in_band[0] = std::uint8_t(y >= lo && y <= hi);
      m.add_sample(t, in_band, vy, 0, 0, 0, 0.58);
      if (step % (per_sample * 100000) == 0) m.clear_samples();  // bounded memory (v_rms is not tested here)
      if (m.in_extension(0) && m.ready_for_insertion(0)) {
        y = y_insert, u = 0;
        m.open(0, t, y, lo, hi);
      }
    }
  }
  const Results r = m.results(double(step) * dt);
  Outcome o;
  o.v_d = r.drift.v_d;
  o.v_p = r.v_p;
  o.d_true = d0 + c.ou_d;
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
