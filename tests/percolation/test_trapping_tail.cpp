// The trapping time that the detector's window does not set (docs/model.md,
// "Trapping time"): a synthetic fine alternates between moving (far more than the
// threshold per window) and resting for exponentially distributed times of mean mu. The
// detector of window W sees only rests longer than W, so the mean of its events follows W
// (about W + mu); the tail time beyond a cutoff c >= W is mu for every W and c, since the
// exponential has no memory. A resting fine that wanders inside its trap (by more than the
// threshold over the longer windows, less than the exit distance) keeps that tail: the
// window starts an event, the exit distance ends it. A fine that never rests longer than
// the window has no tail.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "percolation/measurement.hpp"

namespace percola::percolation {
namespace {

struct TailOutcome {
  double mean_event = 0;
  Estimate tail;
  std::int64_t tail_events = 0;
};

// Rests of mean `mu` between moves of mean `move`, for a total time `span`.
// `wander`: while resting, the fine's height is a reflected random walk in [0, wander]
// above where the rest began, one step of 0.3 wander per check.
TailOutcome run(double window, double cutoff_windows, double mu, double move, double span, std::uint64_t seed,
                double wander = 0, double exit = 0.05) {
  MeasurementSettings ms;
  ms.band_low = 0.0, ms.band_high = 1.0;
  ms.sample_interval = 1.0;
  ms.trap_window = window;
  ms.trap_threshold = 0.01;
  ms.trap_exit = exit;
  ms.trap_cutoff = cutoff_windows * window;
  PercolationMeasurement m(ms, 1, 0.0, 0.0);
  m.open(0, 0.0, 0.5, 0.0, 1.0);
  std::mt19937_64 rng(seed);
  std::exponential_distribution<double> rest(mu > 0 ? 1 / mu : 1.0), moving(1 / move);
  // The schedule of phases: [start, end) resting, the rest moving at a speed that crosses
  // the exit distance in W / 200 (so that a window with any real move is not a rest, and a
  // move ends the rest before it).
  std::vector<std::pair<double, double>> rests;
  for (double t = moving(rng); t < span;) {
    const double r = mu > 0 ? rest(rng) : 0.0;
    rests.emplace_back(t, t + r);
    t += r + moving(rng);
  }
  std::size_t phase = 0;
  const double speed = 200 * ms.trap_exit / window;
  const double lo = -1e12, hi = 1e12;  // every event counts as inside the band
  double y = 0.5, t_last = 0, offset = 0;
  const double check = window / PercolationMeasurement::kWindowChecks;
  for (std::int64_t n = 1; double(n) * check < span; ++n) {
    const double t = double(n) * check;
    // Move for the moving part of (t_last, t].
    double moving_time = t - t_last;
    while (phase < rests.size() && rests[phase].second <= t_last) ++phase;
    for (std::size_t p = phase; p < rests.size() && rests[p].first < t; ++p)
      moving_time -= std::min(t, rests[p].second) - std::max(t_last, rests[p].first);
    y += speed * moving_time;
    t_last = t;
    const bool resting = phase < rests.size() && rests[phase].first < t && rests[phase].second >= t;
    if (resting && moving_time == 0) {
      offset += 0.3 * wander * (rng() % 2 == 0 ? 1.0 : -1.0);
      offset = offset < 0 ? -offset : offset > wander ? 2 * wander - offset : offset;
    } else {
      offset = 0;
    }
    if (m.trap_check_due(t)) {
      m.trap_check(0, t, y + offset, lo, hi);
      m.finish_trap_checks(t);
    }
  }
  const Results r = m.results(span);
  TailOutcome o;
  o.mean_event = r.mean_trap_time;
  o.tail = r.trap_tail;
  o.tail_events = r.n_trap_tail;
  return o;
}

}  // namespace

TEST(TrappingTail, TheTailTimeDoesNotFollowTheWindow) {
  const double mu = 4.0;
  std::uint64_t seed = 21;
  for (double window : {2.5, 5.0, 10.0})
    for (double cutoff : {1.0, 2.0}) {
      const TailOutcome o = run(window, cutoff, mu, 10.0, 4.0e5, seed++);
      std::printf("W = %4.1f, cutoff %.0f W: detector mean %.3f, tail time %.3f +- %.3f over %lld events (mu = %.1f)\n",
                  window, cutoff, o.mean_event, o.tail.value, o.tail.standard_error, (long long)o.tail_events, mu);
      EXPECT_NEAR(o.tail.value, mu, 3 * o.tail.standard_error);
      EXPECT_LT(o.tail.standard_error, 0.1 * mu);
      // The detector's own mean follows its window.
      EXPECT_GT(o.mean_event, window);
    }
}

TEST(TrappingTail, AFineWanderingInsideItsTrapKeepsTheTail) {
  // Wander up to 4 thresholds: a window-only detector would end most rests at its first
  // check; the exit distance (5 thresholds) keeps them whole.
  const double mu = 4.0;
  std::uint64_t seed = 41;
  for (double window : {2.5, 5.0, 10.0}) {
    const TailOutcome o = run(window, 2.0, mu, 10.0, 4.0e5, seed++, 0.04);
    std::printf("wandering, W = %4.1f: tail time %.3f +- %.3f over %lld events (mu = %.1f)\n", window,
                o.tail.value, o.tail.standard_error, (long long)o.tail_events, mu);
    EXPECT_NEAR(o.tail.value, mu, 3 * o.tail.standard_error);
    EXPECT_LT(o.tail.standard_error, 0.1 * mu);
  }
  // With the exit distance at the threshold (a window-only detector), the wander ends the
  // events: what it reports is the wander, not the rests.
  const TailOutcome cut = run(5.0, 2.0, mu, 10.0, 4.0e5, 45, 0.04, 0.01);
  std::printf("wandering, W = 5, exit at the threshold: tail time %.3f over %lld events\n", cut.tail.value,
              (long long)cut.tail_events);
  EXPECT_FALSE(std::isfinite(cut.tail.value) && std::abs(cut.tail.value - mu) < 0.5 * mu);
}

TEST(TrappingTail, NoRestsLongerThanTheWindowGiveNoTail) {
  // Rests of mean W / 20: hardly one in a thousand outlasts the window.
  const TailOutcome o = run(5.0, 2.0, 0.25, 10.0, 2.0e4, 5);
  EXPECT_LT(o.tail_events, PercolationMeasurement::kMinTailEvents);
  EXPECT_TRUE(std::isnan(o.tail.value)) << "no trapping beyond the window: no number";
}

}  // namespace percola::percolation
