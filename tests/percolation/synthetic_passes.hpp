#pragma once
// Synthetic vertical trajectories with a known drift, driven through the shear stage's own
// measurement code (PercolationMeasurement: passes, the band, the follow-up of a completed
// pass for the drift's lags, samples), exactly as ShearRun drives it: the drift estimator's
// test (test_drift_estimator.cpp) and the precision stop's (test_precision_stop.cpp).
//
// The scene: a gap [0, h] reflecting at both ends, fines inserted at h - r_f at rest,
// band 0.2-0.8 h whose bottom ends a pass. Drift-diffusion with constant D at a given
// Pe = |v| L / D (L = 0.6 h), optionally with an Ornstein-Uhlenbeck velocity (correlation
// time tau) on top of a white-noise diffusivity that varies with height. The true drift is
// v = -1 in every case: each step's increment is v dt plus noise of zero mean (Ito), and the
// OU velocity has zero mean whatever the fine's height.
#include <cmath>
#include <cstdint>
#include <functional>
#include <random>
#include <stdexcept>
#include <vector>

#include "percolation/measurement.hpp"

namespace percola::percolation::synthetic {

inline constexpr double kTrueDrift = -1.0;

struct Case {
  const char* name;
  double pe;        // |v| L / D of the white-noise part, L = 0.6 h
  double tau = 0;   // OU correlation time (0: none)
  double ou_d = 0;  // OU diffusivity D_u = sigma_u^2 tau
  bool varying = false;  // white-noise D(y) = D (0.5 + y / h)
  std::int64_t passes = 10000;  // the run's length (the stop below may end it earlier)
  bool refine_edges = false;  // only where the transit estimator is checked
  // The sampled vertical velocity: v plus this much white noise (0: none; v_rms is then 0).
  double vy_noise = 0;
};

struct Run {
  Results results;
  double d_true = 0;
  std::int64_t steps = 0;
};

// Runs case c with seed `seed` until c.passes completed passes, or until stop(passes before,
// passes after, measurement, time) says so after a step.
using Stop = std::function<bool(std::int64_t, std::int64_t, const PercolationMeasurement&, double)>;

inline Run run(const Case& c, std::uint64_t seed, const Stop& stop = {}) {
  const double h = 1.0, v = kTrueDrift, r_f = 0.01, lo = 0.2, hi = 0.8, L = hi - lo;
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
  std::vector<double> vy(1, 0.0);
  auto reflect = [&](double& yy) {
    if (yy > h) yy = 2 * h - yy, u = -u;
    if (yy < 0) yy = -yy, u = -u;
  };
  const double reach = 5 * std::sqrt(2 * d0 * 1.5 * dt);
  while (m.completed_passes() < c.passes) {
    const std::int64_t passes_before = m.completed_passes();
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
      vy[0] = c.vy_noise > 0 ? v + c.vy_noise * normal(rng) : 0.0;
      m.add_sample(t, in_band, vy, 0, 0, 0, 0.58);
      if (c.vy_noise == 0 && step % (per_sample * 100000) == 0) m.clear_samples();  // bounded memory (v_rms unused)
      if (m.in_extension(0) && m.ready_for_insertion(0)) {
        y = y_insert, u = 0;
        m.open(0, t, y, lo, hi);
      }
    }
    if (stop && stop(passes_before, m.completed_passes(), m, t)) break;
  }
  return {m.results(double(step) * dt), d0 + c.ou_d, step};
}

}  // namespace percola::percolation::synthetic
