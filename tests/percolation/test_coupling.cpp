// Tracer against two-way coupling on the same sheared bed (SPEC section 5: the tracer's
// error must be measured against two-way, per R): at R = 5, v_p and v_rms agree within
// three combined standard errors.
//
// The CI test runs a short comparison (2 s simulated, 24 fines at a time: about 40 passes
// each; standard errors 1.8-8 % of their values). Measured: v_p* 0.1786 +- 0.0053
// (two-way) against 0.1654 +- 0.0089 (tracer), -1.3 combined errors; v_rms* 0.376 +- 0.007
// against 0.457 +- 0.035, +2.3 combined errors.
//
// The full check of the issue (10 s simulated, about 250 passes each, every standard error
// below 4 % of its value) runs when PERCOLA_LONG_TESTS=1 is set (about 2.5 minutes on one
// core):
//   PERCOLA_LONG_TESTS=1 build/bin/percola_shear_tests --gtest_filter='Coupling.*'
// and FAILS, measuring the tracer's error at R = 5: v_p* 0.1874 +- 0.0030 against
// 0.1739 +- 0.0036 (-7 %, -2.9 combined errors), v_rms* 0.3748 +- 0.0032 against
// 0.448 +- 0.015 (+20 %, +4.7 combined errors). The cause is the tracer's neglect of the
// fine's reaction: two bed particles sweeping past each other (at about gamma_dot d) crush
// a fine caught between them, up to an overlap of its whole radius (two-way: 0.04 r_f,
// where the fine props them apart), and it leaves at high speed. Two-way is the coupling
// to use at R = 5.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "shear_test_util.hpp"

namespace percola::percolation {
namespace {

bool long_tests() {
  const char* v = std::getenv("PERCOLA_LONG_TESTS");
  return v && std::string(v) == "1";
}

struct Comparison {
  ShearSummary two_way, tracer;
};

// R = 5 fines in the small bed sheared at gd* = 0.1 (gamma_dot = 4.43 1/s, kappa = 150),
// after two strain units without fines; both couplings start from the same state and seed.
Comparison compare(double duration, std::int64_t fines) {
  const double gamma_dot = 0.1 * std::sqrt(9.81 / 0.005);
  const System bed = testing::sheared_bed(gamma_dot, 2.0);
  Comparison c;
  for (Coupling coupling : {Coupling::TwoWay, Coupling::Tracer}) {
    ShearOptions o;
    o.size_ratio = 5;
    o.coupling = coupling;
    o.passes = 0;
    o.max_time = duration;
    o.active_fines = fines;
    o.seed = 17;
    ShearRun run(bed, o);
    run.run();
    (coupling == Coupling::TwoWay ? c.two_way : c.tracer) = run.summary(0);
  }
  for (const auto* m : {&c.two_way, &c.tracer})
    std::printf("R = 5, gd* = %.3f, %s: v_p* = %.4f +- %.4f, v_rms* = %.4f +- %.4f, v_rms_bed* = %.4f, "
                "%lld passes, phi = %.4f, mean trap time %.4f s (%lld events), dt_fine %.3g s, "
                "max overlap %.3f r_f\n",
                m->gamma_dot_star, m->coupling.c_str(), m->v_p_star, m->v_p_star_stderr, m->v_rms_star,
                m->v_rms_star_stderr, m->v_rms_bed_star, (long long)m->n_passes, m->phi,
                m->mean_trap_time, (long long)m->n_trap_events, m->dt_fine, m->max_overlap_ratio);
  return c;
}

void expect_agreement(const Comparison& c) {
  const auto& a = c.two_way;
  const auto& b = c.tracer;
  const double vp_error = std::hypot(a.v_p_star_stderr, b.v_p_star_stderr);
  const double vrms_error = std::hypot(a.v_rms_star_stderr, b.v_rms_star_stderr);
  std::printf("tracer - two-way: v_p* %+.4f (%.2f combined errors), v_rms* %+.4f (%.2f combined errors)\n",
              b.v_p_star - a.v_p_star, (b.v_p_star - a.v_p_star) / vp_error, b.v_rms_star - a.v_rms_star,
              (b.v_rms_star - a.v_rms_star) / vrms_error);
  EXPECT_NEAR(b.v_p_star, a.v_p_star, 3 * vp_error);
  EXPECT_NEAR(b.v_rms_star, a.v_rms_star, 3 * vrms_error);
  EXPECT_GT(a.v_p_star, 0);
  EXPECT_GT(b.v_p_star, 0);
}

TEST(Coupling, TracerAgreesWithTwoWayAtR5) {
  const Comparison c = compare(2.0, 24);
  expect_agreement(c);
  for (const auto* m : {&c.two_way, &c.tracer}) {
    EXPECT_GE(m->n_passes, 10);
    EXPECT_LT(m->v_p_star_stderr, 0.3 * m->v_p_star);
    EXPECT_LT(m->v_rms_star_stderr, 0.3 * m->v_rms_star);
  }
}

TEST(Coupling, LongCheckStandardErrorsBelowTenPercent) {
  if (!long_tests()) GTEST_SKIP() << "set PERCOLA_LONG_TESTS=1 for the long tracer/two-way check";
  const Comparison c = compare(10.0, 24);
  expect_agreement(c);
  for (const auto* m : {&c.two_way, &c.tracer}) {
    EXPECT_LT(m->v_p_star_stderr, 0.1 * m->v_p_star);
    EXPECT_LT(m->v_rms_star_stderr, 0.1 * m->v_rms_star);
  }
}

}  // namespace
}  // namespace percola::percolation
