// Static beds (gamma_dot = 0), docs/model.md, "Measurements" and "Published results":
// - above the free-sifting threshold (R = 8) every fine crosses the band, at the static
//   percolation velocity v_ps* = c1 = 0.09 sqrt(R) of the published study;
// - below it (R = 3) fines are trapped within a few bed diameters of the top: the mean
//   depth below insertion saturates, no fine passes the band and few reach it.
// A static bed barely moves, so the tracer coupling (cheap) is exact up to the fine's push
// on the bed; the two-way coupling is compared with it in test_coupling.cpp.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "shear_test_util.hpp"

namespace percola::percolation {
namespace {

// A tracer run in a static bed: R, fines at once, simulated time, seed.
ShearOptions static_run(double R, std::int64_t fines, double max_time, std::uint64_t seed) {
  ShearOptions o;
  o.size_ratio = R;
  o.coupling = Coupling::Tracer;
  o.gamma_dot = 0.0;
  o.passes = 0;
  o.active_fines = fines;
  o.max_time = max_time;
  o.seed = seed;
  return o;
}

TEST(StaticBed, FreeSiftingAtR8MatchesC1) {
  System bed = testing::prepared_bed(1);
  const double d = bed.box.d, g = bed.params.gravity;
  ShearOptions o = static_run(8, 4, 20, 3);
  o.passes = 26;
  ShearRun run(std::move(bed), o);
  run.run();
  const ShearSummary m = run.summary(0);
  const Results r = run.results();
  const double c1 = 0.09 * std::sqrt(o.size_ratio);
  std::printf("static bed, R = 8: v_p* = %.4f +- %.4f (c1 = 0.09 sqrt(R) = %.4f), v_rms* = %.3f, "
              "phi = %.4f, %lld passes in %.2f s, mean trap time %.4f s over %lld events\n",
              m.v_p_star, m.v_p_star_stderr, c1, m.v_rms_star, m.phi, (long long)m.n_passes,
              m.simulated_time, m.mean_trap_time, (long long)m.n_trap_events);

  // Every fine crosses: all finished passes completed; those still in flight at the end are
  // younger than a few crossing times.
  EXPECT_EQ(m.n_passes, o.passes);
  EXPECT_EQ(m.n_escaped, 0);
  std::vector<double> crossing;
  for (const auto& p : r.passes)
    if (p.status == PassStatus::Completed) crossing.push_back(p.end_time - p.insert_time);
  std::sort(crossing.begin(), crossing.end());
  ASSERT_FALSE(crossing.empty());
  const double median = crossing[crossing.size() / 2];
  for (const auto& p : r.passes)
    if (p.status != PassStatus::Completed) EXPECT_LT(p.end_time - p.insert_time, 3 * median) << "a fine is stuck";
  // One record in flight per slot, unless its fine has just completed a pass and is still
  // followed for the drift's lags.
  EXPECT_GE(int(r.passes.size()), o.passes);
  EXPECT_LE(int(r.passes.size()), o.passes + o.active_fines);

  // c1 = 0.09 sqrt(R) is the published fit over static beds at phi ~ 0.58 and e = 0.8; here
  // a 6 x 5 d box only ~10 d high, with the band 2 d from each rough wall. Allow 25 %: ~10 %
  // scatter of the published fit, ~10 % for the small bed, and twice the standard error.
  EXPECT_NEAR(m.v_p_star, c1, 0.25 * c1);
  EXPECT_LT(m.v_p_star_stderr, 0.1 * m.v_p_star);
  EXPECT_NEAR(m.v_p_star, -m.v_p / std::sqrt(g * d), 1e-12);
}

TEST(StaticBed, TrappingAtR3SaturatesWithinAFewDiameters) {
  // A taller bed (h about 19 d), so that the band starts about 4 d below the top plane.
  System bed = testing::prepared_bed(1, 16);
  const double d = bed.box.d;
  ShearOptions o = static_run(3, 24, 0.6, 5);
  ShearRun run(std::move(bed), o);
  run.run();
  const ShearSummary m = run.summary(0);
  const Results r = run.results();
  ASSERT_GT(r.depth_time.size(), 10u);
  auto depth_at = [&](double age) {
    std::size_t b = 0;
    while (b + 1 < r.depth_time.size() && r.depth_time[b] < age) ++b;
    return r.depth_mean[b] / d;
  };
  const double late = depth_at(0.58), middle = depth_at(0.3), early = depth_at(0.05);
  std::printf("static bed, R = 3: mean depth below insertion %.3f d at 0.05 s, %.3f d at 0.3 s, "
              "%.3f d at 0.58 s; %lld of %lld fines never reached the band; %zu trap events\n",
              early, middle, late, (long long)m.n_never_reached_band, (long long)m.n_inserted, r.traps.size());
  // Counts: nobody passes the band (0.8 h, about 4 d below the top plane), and few reach it.
  // Which fines reach it depends on the bed's trajectory down to rounding (a tracer fine
  // pressed into a throat between two bed spheres can be squeezed through it): 0 of 8, 2 of
  // 8 and 1 of 8 with three builds of the engine that differ only in rounding, 2 of 24 at
  // two seeds; so 24 fines, and at most a sixth of them.
  EXPECT_EQ(m.n_passes, 0);
  EXPECT_GE(6 * m.n_never_reached_band, 5 * m.n_inserted);
  EXPECT_EQ(m.n_inserted, o.active_fines);
  // Saturation within a few bed diameters: after the first 0.3 s the mean depth grows by
  // less than 15 % of what it reached in them (measured 0.2 %, 5 %, 2 % and 7 % with builds
  // of the engine that differ in rounding), and every fine is held (a censored trapping
  // event open at the end).
  EXPECT_LT(late, 3.0);
  EXPECT_LT(late - middle, 0.15 * middle);
  int open_traps = 0;
  for (const auto& e : r.traps) open_traps += !e.released;
  EXPECT_EQ(open_traps, o.active_fines);
  // The sampled overlaps of fines at rest in the bed: no sample exceeds the largest overlap
  // of any sub-step, and a resting fine's overlap is set by its weight.
  std::printf("sampled fine overlaps: %lld touching samples (%.2f of all), 99.9 %% quantile %.4f, largest %.4f r_f\n",
              (long long)m.fine_overlap_samples, m.fine_overlap_touching, m.fine_overlap_q999, m.max_fine_overlap_ratio);
  EXPECT_GT(m.fine_overlap_touching, 0.5);
  EXPECT_LE(m.fine_overlap_q999, m.max_fine_overlap_ratio * 1.0231);  // within a bin of the largest
  EXPECT_GT(m.fine_overlap_q999, 0.0);
  const System& s = run.system();
  const auto& fine = s.material.kind[int(Kind::Fine)];
  const double rf = run.fine_radius(), rb = 0.5 * s.box.d, pi = std::acos(-1.0);
  const double weight = fine.density * 4.0 / 3.0 * pi * rf * rf * rf * s.params.gravity;
  const double ystar = s.material.law(Kind::Fine, Kind::Bed).youngs_star, rstar = rf * rb / (rf + rb);
  const double one_contact = std::pow(3 * weight / (4 * ystar * std::sqrt(rstar)), 2.0 / 3.0) / rf;
  const double median = run.fine_overlaps().quantile(0.5);
  std::printf("median sampled overlap %.3g r_f; the static Hertz overlap of the fine's weight on one bed sphere %.3g r_f\n",
              median, one_contact);
  // Most touching samples are of fines at rest, whose weight rests on one to three contacts:
  // the largest carries from a third of it to all of it, an overlap from (1/3)^(2/3) = 0.48
  // of the one-contact value to that value (measured: 0.97 of it).
  EXPECT_GT(median, 0.4 * one_contact);
  EXPECT_LT(median, 1.5 * one_contact);
}

TEST(StaticBed, HeldFinesAtR3AreReplaced) {
  // The same bed with --hold-after 0.15 s (docs/model.md, "Held fines"): a fine trapped that
  // long is held, its pass ended, and another inserted in its slot, so that the insertions
  // are the slots plus the held passes plus any escaped, and none completes the band.
  System bed = testing::prepared_bed(1, 16);
  ShearOptions o = static_run(3, 24, 0.6, 5);
  o.hold_after = 0.15;
  ShearRun run(std::move(bed), o);
  run.run();
  const ShearSummary m = run.summary(0);
  const Results r = run.results();
  std::printf("static bed, R = 3, hold after 0.15 s: %lld held of %lld inserted in 0.6 s\n", (long long)m.n_held,
              (long long)m.n_inserted);
  EXPECT_EQ(m.n_passes, 0);
  EXPECT_EQ(m.hold_after, 0.15);
  // Every fine rests within about 0.3 s (the test above), so most slots hold at least once.
  EXPECT_GE(m.n_held, o.active_fines / 2);
  EXPECT_EQ(m.n_inserted, o.active_fines + m.n_held + m.n_escaped);
  int held_records = 0;
  for (const auto& p : r.passes)
    if (p.status == PassStatus::Held) {
      ++held_records;
      EXPECT_GE(p.end_time - p.insert_time, o.hold_after);
    }
  EXPECT_EQ(held_records, m.n_held);
}

}  // namespace
}  // namespace percola::percolation
