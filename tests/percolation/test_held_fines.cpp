// Held fines (docs/model.md, "Held fines"): in a static bed a fine caught in a closed pore is
// never released, and its band time grows with the run, so v_p over every pass falls as the
// run goes on and its error bar does not shrink. With --hold-after H, a fine that has gone no
// lower by the trap exit distance for H ends its pass as held, left out of v_p, and a new fine
// is inserted.
//
// Two synthetic fines descend through the band [0, 1] at v = -0.1 (m/s, any units), from y =
// 1 to below 0 and again. Fine 1 stops for good at y = 0.5 in its first pass. Without the
// hold, v_p = 0.5 / (5 + its stuck time) over that pass and falls toward 0 as fine 0
// completes its passes; with the hold, v_p is fine 0's and fine 1's later passes, exactly v.
#include <gtest/gtest.h>

#include <cmath>

#include "percolation/measurement.hpp"

namespace percola::percolation {
namespace {

struct Outcome {
  Results r;
  double held_end_time = kNaN;
};

Outcome run(double hold_after, double span) {
  MeasurementSettings ms;
  ms.band_low = 0.0, ms.band_high = 1.0;
  ms.sample_interval = 1.0;
  ms.trap_window = 0.4;
  ms.trap_threshold = 0.01;
  ms.trap_exit = 0.05;
  ms.trap_cutoff = 0.8;
  ms.batches = 4;
  ms.hold_after = hold_after;
  PercolationMeasurement m(ms, 2, 0.0, -10.0);  // bottom plane far below the band
  const double v = -0.1, top = 1.0, lo = 0.0, hi = 1.0, dt = 0.01;
  double y[2] = {top, top};
  bool stuck_pass[2] = {false, true};
  for (int k = 0; k < 2; ++k) m.open(k, 0.0, y[k], lo, hi);
  Outcome o;
  for (std::int64_t n = 1; double(n) * dt <= span + 1e-12; ++n) {
    const double t0 = double(n - 1) * dt, t1 = double(n) * dt;
    for (int k = 0; k < 2; ++k) {
      const double y0 = y[k];
      double y1 = y0 + v * dt;
      if (stuck_pass[k] && y1 < 0.5) y1 = 0.5;
      y[k] = y1;
      if (m.track(k, t0, y0, t1, y1, lo, hi) == StepEvent::ReachedBandBottom) {
        m.close(k, PassStatus::Completed, t1, y1);
        y[k] = top, stuck_pass[k] = false;
        m.open(k, t1, y[k], lo, hi);
      }
    }
    if (m.trap_check_due(t1)) {
      for (int k = 0; k < 2; ++k) {
        m.trap_check(k, t1, y[k], lo, hi);
        if (m.hold_due(k, t1)) {
          m.close(k, PassStatus::Held, t1, y[k]);
          o.held_end_time = t1;
          y[k] = top, stuck_pass[k] = false;
          m.open(k, t1, y[k], lo, hi);
        }
      }
      m.finish_trap_checks(t1);
    }
  }
  o.r = m.results(span);
  return o;
}

TEST(HeldFines, AStuckFineIsTakenOutOfVpAfterTheHoldTime) {
  const double hold = 3.0, span = 60.0;
  const Outcome held = run(hold, span), kept = run(0.0, span);
  // v_p with the hold: every pass it counts descends at exactly v.
  EXPECT_NEAR(held.r.v_p.value, -0.1, 1e-9);
  EXPECT_EQ(held.r.n_held, 1);
  // The stuck fine stopped at t = 5 (0.5 below the top at 0.1 per unit time). Its last
  // progress, a descent by the exit distance 0.05, fell within 0.05 / 0.1 before that, and the
  // hold, looked at every trap check, ends the pass the hold time after it.
  const double check = 0.4 / PercolationMeasurement::kWindowChecks;
  EXPECT_GT(held.held_end_time, 5.0 - 0.05 / 0.1 + hold - 0.02);
  EXPECT_LT(held.held_end_time, 5.0 + hold + check + 0.02);
  // Without it the fine stays for the whole run, and v_p, the band displacement over the
  // band time of every pass, is far below v: fine 0's 6 passes at v and fine 1's 0.5 over
  // 60 s give 6.5 / (60 + 60) = 0.054.
  EXPECT_EQ(kept.r.n_held, 0);
  double disp = 0, time = 0;
  for (const auto& p : kept.r.passes) disp += p.band_displacement, time += p.band_time;
  EXPECT_NEAR(kept.r.v_p.value, disp / time, 1e-12);
  EXPECT_NEAR(std::fabs(kept.r.v_p.value), 6.5 / 120.0, 0.002);
  // The held pass is recorded, with its status, and counts in no completed pass.
  int n_held_records = 0;
  for (const auto& p : held.r.passes) n_held_records += p.status == PassStatus::Held;
  EXPECT_EQ(n_held_records, 1);
  EXPECT_GT(held.r.n_passes, kept.r.n_passes);  // fine 1 goes on passing after it was replaced
}

TEST(HeldFines, NoHoldTimeHoldsNothing) {
  // A fine still for longer than any window, with hold_after = 0, stays in its pass.
  const Outcome o = run(0.0, 30.0);
  EXPECT_EQ(o.r.n_held, 0);
  EXPECT_TRUE(std::isnan(o.held_end_time));
}

}  // namespace
}  // namespace percola::percolation
