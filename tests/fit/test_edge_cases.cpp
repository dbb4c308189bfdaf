// Edge cases of the fit stage's library: P_p at and near 1, P_p = 0, one point, zero
// errors, NaN and inconsistent input files, the P_p(R) interpolation, grouping and c1.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/error.hpp"
#include "fit/fits.hpp"
#include "fit/inputs.hpp"
#include "fit/models.hpp"
#include "fit/report.hpp"
#include "fit/study.hpp"
#include "fixtures.hpp"

namespace percola::fit {
namespace {

using testing::ScratchDir;
using testing::ShearRun;

std::vector<Measurement> model_points(double R, double c2, double pp, double gd_lo, double gd_hi,
                                      int n = 8, double relative_error = 0.05) {
  std::vector<Measurement> points;
  for (int i = 0; i < n; ++i) {
    const double gd = gd_lo * std::pow(gd_hi / gd_lo, static_cast<double>(i) / (n - 1));
    const double vp = low_shear_v_p_star(gd, default_c1(R), c2, pp);
    points.push_back(Measurement{gd, vp, relative_error * vp, "model"});
  }
  return points;
}

bool finite(const FitParameter& p) {
  return std::isfinite(p.value) && std::isfinite(p.standard_error) &&
         std::isfinite(p.standard_error_scaled);
}

TEST(LowShearEdge, PassingProbabilityOneIsFreeSiftingNotAFit) {
  const auto points = model_points(7, 3.0, 1.0, 0.001, 0.03);
  for (const auto& p : points) EXPECT_EQ(p.y, default_c1(7));  // v_p = v_ps
  const auto fit = fit_low_shear(points, default_c1(7), 1.0);
  EXPECT_FALSE(fit.status.fitted);
  EXPECT_NE(fit.status.reason.find("P_p = 1"), std::string::npos) << fit.status.reason;
}

TEST(LowShearEdge, PassingProbabilityCloseToOne) {
  // P_p = 0.99 with gd* small enough that trapping shows: c2 is still measured.
  const auto informative =
      fit_low_shear(model_points(6.5, 3.0, 0.99, 2e-4, 0.03), default_c1(6.5), 0.99);
  ASSERT_TRUE(informative.status.fitted) << informative.status.reason;
  EXPECT_NEAR(informative.c2.value, 3.0, 1e-6);
  EXPECT_TRUE(finite(informative.c2));
  // P_p = 1 - 1e-9: vp* = c1 to 1e-7 at every gd* measured, c2 is not determined. The
  // result is either "not fitted" with a reason or a finite value with a finite error.
  const double pp = 1 - 1e-9;
  const auto degenerate =
      fit_low_shear(model_points(6.5, 3.0, pp, 0.001, 0.03), default_c1(6.5), pp);
  if (degenerate.status.fitted) {
    EXPECT_TRUE(finite(degenerate.c2));
    EXPECT_GT(degenerate.c2.standard_error, 0);
  } else {
    EXPECT_FALSE(degenerate.status.reason.empty());
  }
}

TEST(LowShearEdge, PassingProbabilityZeroIsNotAFit) {
  auto points = model_points(2, 3.0, 0.17, 0.01, 0.1);
  const auto fit = fit_low_shear(points, default_c1(2), 0.0);
  EXPECT_FALSE(fit.status.fitted);
  EXPECT_NE(fit.status.reason.find("P_p = 0"), std::string::npos);
}

TEST(LowShearEdge, OnePointIsTooFew) {
  const auto fit = fit_low_shear(model_points(3, 4.0, 0.35, 0.05, 0.05, 1), default_c1(3), 0.35);
  EXPECT_FALSE(fit.status.fitted);
  EXPECT_NE(fit.status.reason.find("too few points"), std::string::npos) << fit.status.reason;
  EXPECT_EQ(fit.quality.n_points, 1);
  EXPECT_FALSE(fit_low_shear({}, default_c1(3), 0.35).status.fitted);
}

TEST(LowShearEdge, ZeroStandardErrorIsAClearError) {
  auto points = model_points(3, 4.0, 0.35, 0.005, 0.1);
  points[3].y_stderr = 0;
  points[3].source = "run_gd0.02.h5";
  try {
    fit_low_shear(points, default_c1(3), 0.35);
    FAIL() << "no error for a zero standard error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("run_gd0.02.h5"), std::string::npos) << msg;
    EXPECT_NE(msg.find("standard error"), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos);
  }
  std::vector<std::vector<Measurement>> groups = {
      {{0.5, 0.02, 0.0, "zero.h5"}, {1.0, 0.01, 0.001, "x"}}};
  EXPECT_THROW(fit_joint_power_law(groups), Error);
}

TEST(Inputs, NaNInAShearFileNamesTheFile) {
  ScratchDir dir("nan_shear");
  ShearRun run;
  run.v_p_star_stderr = std::numeric_limits<double>::quiet_NaN();
  const auto path = dir.file("bad_shear.h5");
  testing::write_shear_file(path, run);
  try {
    read_fit_inputs({path});
    FAIL() << "no error for NaN";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_NE(msg.find("NaN"), std::string::npos) << msg;
  }
}

TEST(Inputs, NaNInAThroatsFileNamesTheFile) {
  ScratchDir dir("nan_throats");
  const auto path = dir.file("bad_throats.h5");
  testing::write_throats_file(path, {2, 3}, {0.17, std::nan("")});
  try {
    read_fit_inputs({path});
    FAIL() << "no error for NaN";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(Inputs, ShearPointIsReadAndCheckedForConsistency) {
  ScratchDir dir("read_shear");
  ShearRun run;
  run.R = 3;
  run.gamma_dot_star = 0.07;
  run.v_p_star = 0.04;
  const auto good = dir.file("good.h5");
  testing::write_shear_file(good, run);
  const auto inputs = read_fit_inputs({good});
  ASSERT_EQ(inputs.shear_points.size(), 1u);
  const auto& p = inputs.shear_points[0];
  EXPECT_EQ(p.size_ratio, 3);
  EXPECT_NEAR(p.gamma_dot_star, 0.07, 1e-15);
  EXPECT_NEAR(p.gamma_dot, 0.07 * std::sqrt(9.81 / 0.005), 1e-12);
  EXPECT_EQ(p.source, good);

  // gd* that disagrees with gamma_dot sqrt(d/g): the file is named.
  const auto bad = dir.file("inconsistent.h5");
  auto f = h5::File::create(bad);
  io::write_provenance(f, "shear", "fixture");
  const auto src = h5::File::open(good);
  for (const auto& name : src.attr_names("/summary")) {
    if (name == "coupling")
      f.set_attr("/summary", name, src.attr_string("/summary", name));
    else if (name == "n_passes")
      f.set_attr("/summary", name, src.attr_int("/summary", name));
    else
      f.set_attr("/summary", name, src.attr_double("/summary", name));
  }
  f.set_attr("/summary", "gamma_dot_star", 0.08);
  f.commit();
  try {
    read_fit_inputs({bad});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("inconsistent.h5"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("gamma_dot_star"), std::string::npos) << e.what();
  }
}

TEST(Inputs, DepthSlopeStandsInWhenThePassesOutlastTheRun) {
  // docs/model.md, "Measurements": a sheared run with fewer than 100 passes and most of its
  // insertions still open gives its mean-depth slope as vp*; with enough passes, or in a
  // static bed, the band transit stays.
  ScratchDir dir("depth_slope");
  ShearRun run;
  run.v_p_star = 0.004;
  run.v_p_star_stderr = 0.002;
  run.v_depth_star = 0.0021;
  run.v_depth_star_stderr = 0.0003;
  run.n_passes = 12;
  run.n_inserted = 76;
  const auto slow = dir.file("slow.h5");
  testing::write_shear_file(slow, run);
  auto p = read_shear_point(slow);
  EXPECT_TRUE(p.drift_from_depth_slope);
  EXPECT_DOUBLE_EQ(p.v_p_star, 0.0021);
  EXPECT_DOUBLE_EQ(p.v_p_star_stderr, 0.0003);

  // No pass at all: fitted from its slope, not set aside as a run without passes.
  run.n_passes = 0;
  run.v_p_star = run.v_p_star_stderr = std::numeric_limits<double>::quiet_NaN();
  const auto none = dir.file("none.h5");
  testing::write_shear_file(none, run);
  const auto inputs = read_fit_inputs({none});
  ASSERT_EQ(inputs.shear_points.size(), 1u);
  EXPECT_TRUE(inputs.runs_without_passes.empty());
  EXPECT_DOUBLE_EQ(inputs.shear_points[0].v_p_star, 0.0021);

  // 100 passes, or half the insertions passed: the transit.
  run.v_p_star = 0.004;
  run.v_p_star_stderr = 0.0002;
  run.n_passes = 100;
  run.n_inserted = 300;
  const auto many = dir.file("many.h5");
  testing::write_shear_file(many, run);
  p = read_shear_point(many);
  EXPECT_FALSE(p.drift_from_depth_slope);
  EXPECT_DOUBLE_EQ(p.v_p_star, 0.004);
  run.n_passes = 40;
  run.n_inserted = 70;
  const auto half = dir.file("half.h5");
  testing::write_shear_file(half, run);
  EXPECT_FALSE(read_shear_point(half).drift_from_depth_slope);

  // A static bed keeps its transit (and its zero passes set it aside).
  run.gamma_dot_star = 0;
  run.n_passes = 0;
  run.n_inserted = 64;
  const auto still = dir.file("static.h5");
  testing::write_shear_file(still, run);
  EXPECT_EQ(read_fit_inputs({still}).runs_without_passes.size(), 1u);
}

TEST(Inputs, OtherStagesAreRefused) {
  ScratchDir dir("other_stage");
  const auto path = dir.file("prepare.h5");
  {
    auto f = h5::File::create(path);
    io::write_provenance(f, "prepare", "");
    f.commit();
  }
  try {
    read_fit_inputs({path});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("prepare"), std::string::npos);
  }
  EXPECT_THROW(read_fit_inputs({dir.file("missing.h5")}), Error);
}

TEST(PassingProbability, LinearInRBetweenListedValuesAndNoExtrapolation) {
  PassingProbabilityTable t;
  t.source = "throats.h5";
  t.size_ratio = {2, 3, 4, 6};
  t.passing_probability = {0.17, 0.35, 0.55, 0.93};
  EXPECT_DOUBLE_EQ(t.at(2), 0.17);
  EXPECT_DOUBLE_EQ(t.at(6), 0.93);
  EXPECT_DOUBLE_EQ(t.at(4), 0.55);
  EXPECT_NEAR(t.at(2.5), 0.26, 1e-15);
  EXPECT_NEAR(t.at(5), 0.74, 1e-15);
  EXPECT_THROW(t.at(1.9), Error);
  try {
    t.at(6.5);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("outside"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("throats.h5"), std::string::npos);
  }
}

// A small study: R = 2 and 3 rising to a peak and falling as 1/gd*, R = 7 free sifting.
FitInputs small_study(bool with_static, bool with_throats) {
  FitInputs in;
  const std::vector<double> rates = {0.01, 0.02, 0.04, 0.07, 0.1, 0.14, 0.2, 0.4, 0.8, 1.6};
  for (double R : {2.0, 3.0, 7.0}) {
    const double pp = R < 6.5 ? (R == 2 ? 0.17 : 0.35) : 1.0, c2 = R == 2 ? 6.0 : 4.0;
    const double c1 = default_c1(R);
    const double peak = 0.14;
    const double at_peak = low_shear_v_p_star(peak, c1, c2, pp);
    for (double gd : rates) {
      ShearPoint p;
      p.source = "R" + std::to_string(int(R)) + "_" + std::to_string(gd) + ".h5";
      p.size_ratio = R, p.d = 0.005, p.g = 9.81, p.restitution_bed_fine = 0.8;
      p.gamma_dot_star = gd, p.gamma_dot = gd * std::sqrt(9.81 / 0.005);
      p.v_p_star = gd <= peak ? low_shear_v_p_star(gd, c1, c2, pp) : at_peak * peak / gd;
      p.v_p_star_stderr = 0.03 * p.v_p_star;
      p.v_rms_star = 0.8 * gd + 0.05;
      p.v_rms_star_stderr = 0.01;
      p.n_passes = 100;
      in.shear_points.push_back(p);
    }
    if (with_static) {
      ShearPoint s = in.shear_points.back();
      s.source = "static.h5";
      s.gamma_dot = s.gamma_dot_star = 0;
      s.v_p_star = pp == 1.0 ? 1.1 * c1 : 0.002;
      s.v_p_star_stderr = 0.001;
      s.n_passes = pp == 1.0 ? 50 : 0;
      in.shear_points.push_back(s);
    }
  }
  if (with_throats) {
    PassingProbabilityTable t;
    t.source = "throats.h5";
    t.d = 0.005;
    t.size_ratio = {2, 3, 7};
    t.passing_probability = {0.17, 0.35, 1.0};
    in.throats_tables.push_back(t);
  }
  return in;
}

TEST(Study, GroupsByRFitsBelowThePeakAndReportsFreeSifting) {
  const auto study = fit_study(small_study(false, true), FitSettings{});
  ASSERT_EQ(study.groups.size(), 3u);
  EXPECT_EQ(study.groups[0].label, "2");
  EXPECT_EQ(study.groups[2].label, "7");
  for (int k : {0, 1}) {
    const auto& g = study.groups[k];
    ASSERT_TRUE(g.low_shear.status.fitted) << g.low_shear.status.reason;
    EXPECT_NEAR(g.low_shear.c2.value, k == 0 ? 6.0 : 4.0, 1e-6);
    EXPECT_EQ(g.low_shear.quality.n_points, 6);  // gd* <= 0.14, the measured peak
    EXPECT_DOUBLE_EQ(g.low_shear_max_gamma_dot_star, 0.14);
    ASSERT_TRUE(g.high_shear_rate.status.fitted);
    EXPECT_EQ(g.high_shear_rate.n_points, 3);  // gd* >= 0.4
  }
  EXPECT_FALSE(study.groups[2].low_shear.status.fitted);
  EXPECT_NE(study.groups[2].low_shear.status.reason.find("P_p = 1"), std::string::npos);
  ASSERT_TRUE(study.high_shear_rate.status.fitted);
  EXPECT_NEAR(study.high_shear_rate.exponent.value, 1.0, 1e-8);  // vp* = A_R / gd* exactly

  // The explicit low-shear limit replaces the peak.
  FitSettings settings;
  settings.low_shear_max_gamma_dot_star = 0.05;
  const auto limited = fit_study(small_study(false, true), settings);
  EXPECT_EQ(limited.groups[0].low_shear.quality.n_points, 3);

  // Reports contain no NaN, and JSON has a key per group.
  const auto json = summary_json(study);
  EXPECT_EQ(json.find("nan"), std::string::npos);
  EXPECT_NE(json.find("\"c2\":{\"2\":{\"value\":"), std::string::npos) << json;
  const auto table = markdown_table(study);
  EXPECT_NE(table.find("| 2 |"), std::string::npos);
  EXPECT_NE(table.find("P_p = 1"), std::string::npos);
}

// The fines' fluctuation law vrms* = D_R gd*^s on the high-shear points: exact data give back
// s (rising, so the sign is the law's, not the power-law fit's) and each D_R; the masks say
// which points it used, and the summaries carry it.
TEST(Study, FluctuationRateLawIsFittedWithItsOwnSign) {
  for (double s_true : {1.0, 0.6}) {
    auto in = small_study(false, true);
    for (auto& p : in.shear_points) {
      const double D = 0.2 + 0.1 * p.size_ratio;
      p.v_rms_star = D * std::pow(p.gamma_dot_star, s_true);
      p.v_rms_star_stderr = 0.02 * p.v_rms_star;
    }
    const auto study = fit_study(in, FitSettings{});
    ASSERT_TRUE(study.fluctuation_rate.status.fitted) << study.fluctuation_rate.status.reason;
    EXPECT_NEAR(study.fluctuation_rate.exponent.value, s_true, 1e-7);
    EXPECT_GT(study.fluctuation_rate.exponent.standard_error, 0);
    EXPECT_EQ(study.fluctuation_rate.quality.n_points, 9);  // gd* = 0.4, 0.8, 1.6 for 3 R
    for (const auto& g : study.groups) {
      ASSERT_TRUE(g.fluctuation_rate.status.fitted);
      EXPECT_NEAR(g.fluctuation_rate.prefactor.value, 0.2 + 0.1 * g.key.size_ratio, 1e-7) << g.label;
      int used = 0;
      for (std::size_t i = 0; i < g.points.size(); ++i) {
        EXPECT_EQ(g.used_fluctuation_rate[i], g.points[i].gamma_dot_star >= 0.4 ? 1 : 0);
        used += g.used_fluctuation_rate[i];
      }
      EXPECT_EQ(used, 3);
    }
    const auto json = summary_json(study);
    EXPECT_NE(json.find("\"s\":{\"value\":"), std::string::npos) << json;
    EXPECT_NE(json.find("\"D\":{\"2\":{\"value\":"), std::string::npos) << json;
    EXPECT_NE(markdown_table(study).find("vrms* = D_R gd*^s (gd* >= 0.4): s = "), std::string::npos);
  }
  // A high-shear point without a usable vrms* error stops the fit with an error naming it.
  auto in = small_study(false, true);
  in.shear_points.back().v_rms_star_stderr = 0;
  try {
    fit_study(in, FitSettings{});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("v_rms_star"), std::string::npos) << e.what();
  }
}

TEST(Study, NoThroatsInputMeansNoLowShearFit) {
  const auto study = fit_study(small_study(false, false), FitSettings{});
  EXPECT_FALSE(study.groups[0].low_shear.status.fitted);
  EXPECT_NE(study.groups[0].low_shear.status.reason.find("P_p unknown"), std::string::npos);
  EXPECT_TRUE(study.high_shear_rate.status.fitted);
  EXPECT_FALSE(study.warnings.empty());
}

TEST(Study, C1FromStaticRunsNeedsAStaticRunWithPasses) {
  FitSettings settings;
  settings.c1_from_static = true;
  // R = 2 and 3 have static runs without passes: an error naming the R.
  try {
    fit_study(small_study(true, true), settings);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("R = 2"), std::string::npos) << e.what();
  }
  // Only R = 7: c1 is the static vp*.
  auto in = small_study(true, true);
  std::erase_if(in.shear_points, [](const ShearPoint& p) { return p.size_ratio != 7; });
  const auto study = fit_study(in, settings);
  ASSERT_EQ(study.groups.size(), 1u);
  EXPECT_NEAR(study.groups[0].c1, 1.1 * default_c1(7), 1e-15);
  EXPECT_NEAR(study.groups[0].c1_standard_error, 0.001, 1e-15);
  EXPECT_EQ(study.groups[0].used_low_shear.back(), 0);  // the static point itself
}

TEST(Study, DifferentDAndGAreSeparateGroupsWithLabels) {
  auto in = small_study(false, true);
  for (auto& p : in.shear_points)
    if (p.size_ratio == 3) p.d = 0.0025;
  const auto study = fit_study(in, FitSettings{});
  ASSERT_EQ(study.groups.size(), 3u);
  EXPECT_EQ(study.groups[0].label, "2,d=0.005");
  EXPECT_EQ(study.groups[1].label, "3,d=0.0025");
  // No throats file for d = 2.5 mm: the dimensionless P_p(R) of the other bed is used.
  EXPECT_TRUE(study.groups[1].passing_probability.has_value());
  EXPECT_FALSE(study.warnings.empty());
}

// Runs at another fine density (a variant of the default runs) are a group of their own, so
// that they do not enter the default runs' fits as extra points.
TEST(Study, DifferentFineDensitiesAreSeparateGroupsWithLabels) {
  auto in = small_study(false, true);
  for (auto& p : in.shear_points) p.fine_density = 2500;
  std::size_t n3 = 0;
  for (const auto& p : in.shear_points) n3 += p.size_ratio == 3;
  const auto originals = in.shear_points;
  for (auto p : originals)
    if (p.size_ratio == 3) {
      p.fine_density = 250;
      in.shear_points.push_back(p);
    }
  const auto before = fit_study(small_study(false, true), FitSettings{});
  const auto study = fit_study(in, FitSettings{});
  ASSERT_EQ(study.groups.size(), before.groups.size() + 1);
  std::size_t n_light = 0, n_default = 0;
  for (const auto& g : study.groups) {
    if (g.key.size_ratio != 3) continue;
    const bool light = g.label == "3,rho=250";
    EXPECT_TRUE(light || g.label == "3,rho=2500") << g.label;
    (light ? n_light : n_default) = g.points.size();
  }
  EXPECT_EQ(n_light, n3);
  EXPECT_EQ(n_default, n3);
}

}  // namespace
}  // namespace percola::fit
