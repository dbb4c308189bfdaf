// Free fall through an empty box (walls only, no bed): every quantity the shear stage
// measures has a closed form. A fine released from rest at y0 crosses the band [lo, hi]
// with mean velocity -(v_in + v_out) / 2, v = sqrt(2 g (y0 - level)); its velocity grows
// linearly in time there, so samples at a fixed interval give an RMS about the mean of
// (v_out - v_in) / sqrt(12); and its depth below the insertion height is g t^2 / 2 until it
// reaches the bottom of the band, where it is re-inserted. Both couplings.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "shear_test_util.hpp"

namespace percola::percolation {
namespace {

void free_fall(Coupling coupling) {
  System box = testing::empty_box();
  const double d = box.box.d, g = box.params.gravity, h = box.gap();
  ShearOptions o;
  o.size_ratio = 5;
  o.coupling = coupling;
  o.passes = 6;
  o.active_fines = 2;
  o.max_time = 5;
  ShearRun run(std::move(box), o);
  run.run();
  const Results r = run.results();
  const ShearSummary m = run.summary(0);

  const double rf = 0.5 * d / o.size_ratio;
  const double y0 = h - 1.01 * rf, hi = 0.8 * h, lo = 0.2 * h;
  const double v_in = std::sqrt(2 * g * (y0 - hi)), v_out = std::sqrt(2 * g * (y0 - lo));
  const double v_mean = -(v_in + v_out) / 2, v_rms = (v_out - v_in) / std::sqrt(12.0);
  std::printf("%s free fall: v_p = %.9f m/s (analytic %.9f), v_rms = %.5f m/s (analytic %.5f), "
              "%lld passes, dt_fine %.3g s\n",
              coupling_name(coupling), m.v_p, v_mean, m.v_rms, v_rms, (long long)m.n_passes, m.dt_fine);

  EXPECT_EQ(m.n_passes, o.passes);
  EXPECT_EQ(m.n_escaped, 0);
  EXPECT_EQ(m.n_left_upward, 0);
  // Velocity Verlet is exact for a constant force; crossings are timed by linear
  // interpolation inside a step, an error of order g dt^2 / v.
  EXPECT_NEAR(m.v_p, v_mean, 1e-6 * std::abs(v_mean));
  for (const auto& p : r.passes) {
    if (p.status != PassStatus::Completed) continue;
    EXPECT_NEAR(p.entry_time - p.insert_time, std::sqrt(2 * (y0 - hi) / g), 1e-7);
    EXPECT_NEAR(p.exit_time - p.insert_time, std::sqrt(2 * (y0 - lo) / g), 1e-7);
    EXPECT_NEAR(p.band_displacement, lo - hi, 1e-12);
    EXPECT_NEAR(p.insert_height, y0, 1e-15);
  }
  // Sampling a linear ramp at a fixed interval: about 28 samples per pass.
  EXPECT_NEAR(m.v_rms, v_rms, 0.03 * v_rms);
  // Depth: g t^2 / 2 within its age bin, then frozen at the bottom of the band.
  const double dt_bin = r.depth_time.size() > 1 ? r.depth_time[1] - r.depth_time[0] : 1;
  const double t_exit = std::sqrt(2 * (y0 - lo) / g);
  int checked = 0;
  for (std::size_t b = 0; b < r.depth_time.size(); ++b) {
    const double a0 = r.depth_time[b] - 0.5 * dt_bin, a1 = r.depth_time[b] + 0.5 * dt_bin;
    if (a1 < t_exit) {
      EXPECT_GE(r.depth_mean[b], 0.5 * g * a0 * a0 - 1e-9) << "age " << r.depth_time[b];
      EXPECT_LE(r.depth_mean[b], 0.5 * g * a1 * a1 + 1e-9) << "age " << r.depth_time[b];
      ++checked;
    } else if (a0 > t_exit + m.dt_bed) {
      EXPECT_NEAR(r.depth_mean[b], y0 - lo, 2 * v_out * m.dt_bed) << "age " << r.depth_time[b];
      ++checked;
    }
  }
  EXPECT_GT(checked, 40);
}

TEST(FinesFreeFall, TwoWayMatchesBallisticMeanVelocity) { free_fall(Coupling::TwoWay); }
TEST(FinesFreeFall, TracerMatchesBallisticMeanVelocity) { free_fall(Coupling::Tracer); }

}  // namespace
}  // namespace percola::percolation
