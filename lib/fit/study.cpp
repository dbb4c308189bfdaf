#include "fit/study.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/error.hpp"
#include "fit/models.hpp"

namespace percola::fit {
namespace {

// Parameters written by different runs from the same configuration value compare equal
// to far better than this.
bool same_value(double a, double b) {
  return std::abs(a - b) <= 1e-6 * std::max(std::abs(a), std::abs(b));
}

bool same_group(const GroupKey& a, const GroupKey& b) {
  return same_value(a.size_ratio, b.size_ratio) && same_value(a.d, b.d) && same_value(a.g, b.g) &&
         same_value(a.restitution_bed_fine, b.restitution_bed_fine) && same_value(a.fine_density, b.fine_density);
}

bool key_less(const GroupKey& a, const GroupKey& b) {
  if (!same_value(a.size_ratio, b.size_ratio)) return a.size_ratio < b.size_ratio;
  if (!same_value(a.d, b.d)) return a.d < b.d;
  if (!same_value(a.g, b.g)) return a.g < b.g;
  if (!same_value(a.restitution_bed_fine, b.restitution_bed_fine))
    return a.restitution_bed_fine < b.restitution_bed_fine;
  if (!same_value(a.fine_density, b.fine_density)) return a.fine_density < b.fine_density;
  return false;
}

GroupKey key_of(const ShearPoint& p) {
  return GroupKey{p.size_ratio, p.d, p.g, p.restitution_bed_fine, p.fine_density};
}

std::string number(double v) {
  std::ostringstream s;
  s << v;  // %g-like, 6 significant digits: "2", "6.5", "0.005"
  return s.str();
}

std::vector<GroupFit> group_points(const std::vector<ShearPoint>& points) {
  std::vector<GroupFit> groups;
  for (const auto& p : points) {
    auto it = std::find_if(groups.begin(), groups.end(),
                           [&](const GroupFit& g) { return same_group(g.key, key_of(p)); });
    if (it == groups.end()) {
      groups.emplace_back();
      groups.back().key = key_of(p);
      it = groups.end() - 1;
    }
    it->points.push_back(p);
  }
  std::sort(groups.begin(), groups.end(),
            [](const GroupFit& a, const GroupFit& b) { return key_less(a.key, b.key); });
  for (auto& g : groups)
    std::stable_sort(g.points.begin(), g.points.end(),
                     [](const ShearPoint& a, const ShearPoint& b) {
                       return a.gamma_dot_star < b.gamma_dot_star;
                     });

  // Labels name d, g, e and the fine density only where the study varies them.
  auto varies = [&](auto member) {
    for (const auto& g : groups)
      if (!same_value(g.key.*member, groups.front().key.*member)) return true;
    return false;
  };
  const bool d_varies = varies(&GroupKey::d), g_varies = varies(&GroupKey::g),
             e_varies = varies(&GroupKey::restitution_bed_fine), rho_varies = varies(&GroupKey::fine_density);
  for (auto& g : groups) {
    g.label = number(g.key.size_ratio);
    if (d_varies) g.label += ",d=" + number(g.key.d);
    if (g_varies) g.label += ",g=" + number(g.key.g);
    if (e_varies) g.label += ",e=" + number(g.key.restitution_bed_fine);
    if (rho_varies) g.label += ",rho=" + number(g.key.fine_density);
  }
  return groups;
}

// c1 from the static-bed runs of the group: the inverse-variance weighted mean of vp*.
void set_c1_from_static(GroupFit& group) {
  double sum_w = 0, sum_wv = 0;
  int n = 0;
  for (const auto& p : group.points) {
    if (!p.is_static() || p.n_passes <= 0) continue;
    if (!(p.v_p_star_stderr > 0))
      throw Error(p.source +
                  ": static run with v_p_star_stderr = 0 cannot weight c1 "
                  "(--c1-from-static)");
    const double w = 1.0 / (p.v_p_star_stderr * p.v_p_star_stderr);
    sum_w += w, sum_wv += w * p.v_p_star, ++n;
  }
  if (n == 0)
    throw Error("--c1-from-static: no static run (gamma_dot = 0) with passes for R = " +
                group.label);
  group.c1 = sum_wv / sum_w;
  group.c1_standard_error = 1.0 / std::sqrt(sum_w);
  group.c1_source = "static runs (" + std::to_string(n) + ")";
  if (!(group.c1 > 0))
    throw Error("--c1-from-static: the static runs for R = " + group.label +
                " give vp* = " + number(group.c1) + ", not a positive c1");
}

// P_p at the group's R: the mean over the throats tables measured with the group's d
// (P_p(R) is dimensionless, so tables from other d are used when none matches).
void set_passing_probability(GroupFit& group, const std::vector<PassingProbabilityTable>& tables,
                             std::vector<std::string>& warnings) {
  if (tables.empty()) return;
  std::vector<const PassingProbabilityTable*> chosen;
  for (const auto& t : tables)
    if (same_value(t.d, group.key.d)) chosen.push_back(&t);
  std::string note;
  if (chosen.empty()) {
    for (const auto& t : tables) chosen.push_back(&t);
    note = ", beds of another d";
    warnings.push_back("no throats file has d = " + number(group.key.d) + " (R = " + group.label +
                       "): using P_p(R) of the other beds");
  }
  double sum = 0;
  for (const auto* t : chosen) sum += t->at(group.key.size_ratio);
  group.passing_probability = sum / chosen.size();
  group.passing_probability_source =
      chosen.size() == 1 ? chosen.front()->source
                         : "mean of " + std::to_string(chosen.size()) + " throats files" + note;
  if (chosen.size() == 1 && !note.empty()) group.passing_probability_source += " (another d)";
}

// The used points of a group as (x, y, y's standard error), each a field of ShearPoint.
using Field = double ShearPoint::*;
std::vector<Measurement> measurements(const GroupFit& group, const std::vector<std::int32_t>& used,
                                      Field x, Field y, Field y_stderr) {
  std::vector<Measurement> out;
  for (std::size_t i = 0; i < group.points.size(); ++i) {
    if (!used[i]) continue;
    const auto& p = group.points[i];
    out.push_back(Measurement{p.*x, p.*y, p.*y_stderr, p.source});
  }
  return out;
}

}  // namespace

StudyFit fit_study(const FitInputs& inputs, const FitSettings& settings) {
  if (inputs.shear_points.empty()) throw Error("no shear-stage file among the inputs");
  StudyFit study;
  study.settings = settings;
  study.n_shear_files = inputs.shear_points.size();
  study.n_throats_files = inputs.throats_tables.size();
  study.groups = group_points(inputs.shear_points);
  if (inputs.throats_tables.empty())
    study.warnings.push_back(
        "no throats-stage file among the inputs: P_p unknown, no low-shear fit");

  for (auto& group : study.groups) {
    const std::size_t n = group.points.size();
    group.used_low_shear.assign(n, 0);
    group.used_high_shear_rate.assign(n, 0);
    group.used_high_shear_fluctuation.assign(n, 0);
    group.used_fluctuation_rate.assign(n, 0);

    if (settings.c1_from_static) {
      set_c1_from_static(group);
    } else {
      group.c1 = default_c1(group.key.size_ratio);
      group.c1_source = "0.09 sqrt(R)";
    }
    set_passing_probability(group, inputs.throats_tables, study.warnings);

    // Peak of the sheared points; it also sets the default end of the low-shear range.
    std::vector<Measurement> sheared;
    for (const auto& p : group.points)
      if (!p.is_static())
        sheared.push_back(Measurement{p.gamma_dot_star, p.v_p_star, p.v_p_star_stderr, p.source});
    group.peak = fit_peak(sheared);

    group.low_shear_max_gamma_dot_star =
        settings.low_shear_max_gamma_dot_star.value_or(group.peak.measured_gamma_dot_star);
    for (std::size_t i = 0; i < n; ++i) {
      const auto& p = group.points[i];
      // Static points carry no information on c2 (Eq. 2 gives vp* = 0 there for P_p < 1).
      group.used_low_shear[i] =
          !p.is_static() && p.gamma_dot_star <= group.low_shear_max_gamma_dot_star;
      group.used_high_shear_rate[i] =
          !p.is_static() && p.gamma_dot_star >= settings.high_shear_min_gamma_dot_star;
      group.used_high_shear_fluctuation[i] =
          !p.is_static() && p.v_rms_star >= settings.high_shear_min_v_rms_star;
      group.used_fluctuation_rate[i] = group.used_high_shear_rate[i];
    }

    const auto low_points = measurements(group, group.used_low_shear, &ShearPoint::gamma_dot_star, &ShearPoint::v_p_star,
                                         &ShearPoint::v_p_star_stderr);
    if (!group.passing_probability) {
      group.low_shear.c1 = group.c1;
      group.low_shear.quality.n_points = static_cast<int>(low_points.size());
      group.low_shear.quality.n_parameters = 1;
      group.low_shear.status = FitStatus{false, "no throats-stage input: P_p unknown"};
    } else {
      group.low_shear = fit_low_shear(low_points, group.c1, *group.passing_probability);
    }
  }

  std::vector<std::vector<Measurement>> rate_groups, fluctuation_groups, vrms_groups;
  for (const auto& group : study.groups) {
    rate_groups.push_back(measurements(group, group.used_high_shear_rate, &ShearPoint::gamma_dot_star,
                                       &ShearPoint::v_p_star, &ShearPoint::v_p_star_stderr));
    fluctuation_groups.push_back(measurements(group, group.used_high_shear_fluctuation, &ShearPoint::v_rms_star,
                                              &ShearPoint::v_p_star, &ShearPoint::v_p_star_stderr));
    // vrms* = D_R gd*^s
    vrms_groups.push_back(measurements(group, group.used_fluctuation_rate, &ShearPoint::gamma_dot_star,
                                       &ShearPoint::v_rms_star, &ShearPoint::v_rms_star_stderr));
  }
  study.high_shear_rate = fit_joint_power_law(rate_groups);
  study.high_shear_fluctuation = fit_joint_power_law(fluctuation_groups);
  study.fluctuation_rate = fit_joint_power_law(vrms_groups, "v_rms_star");
  study.fluctuation_rate.exponent.value = -study.fluctuation_rate.exponent.value;
  for (std::size_t k = 0; k < study.groups.size(); ++k) {
    auto& group = study.groups[k];
    group.high_shear_rate = study.high_shear_rate.groups[k];
    group.high_shear_fluctuation = study.high_shear_fluctuation.groups[k];
    group.fluctuation_rate = study.fluctuation_rate.groups[k];
    // The masks say which points entered a fit: none, where the group's fit was not made.
    if (!group.high_shear_rate.status.fitted)
      std::fill(group.used_high_shear_rate.begin(), group.used_high_shear_rate.end(), 0);
    if (!group.high_shear_fluctuation.status.fitted)
      std::fill(group.used_high_shear_fluctuation.begin(), group.used_high_shear_fluctuation.end(),
                0);
    if (!group.fluctuation_rate.status.fitted)
      std::fill(group.used_fluctuation_rate.begin(), group.used_fluctuation_rate.end(), 0);
    if (!group.low_shear.status.fitted)
      std::fill(group.used_low_shear.begin(), group.used_low_shear.end(), 0);
  }
  return study;
}

}  // namespace percola::fit
