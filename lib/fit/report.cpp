#include "fit/report.hpp"

#include "io/json.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "fit/models.hpp"

namespace percola::fit {
namespace {

constexpr int kCurvePoints = 201;

std::vector<double> log_grid(double lo, double hi, int n) {
  std::vector<double> x(n);
  for (int i = 0; i < n; ++i)
    x[i] = std::exp(std::log(lo) + (std::log(hi) - std::log(lo)) * i / (n - 1));
  return x;
}

std::string fmt(double v, int digits = 6) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

std::string group_path(const GroupFit& g) { return "/groups/R=" + g.label; }

// ---- HDF5 ---------------------------------------------------------------------------------

void write_status(h5::File& f, const std::string& object, const FitStatus& status) {
  f.set_attr(object, "status", status.fitted ? "fitted" : "not fitted");
  f.set_attr(object, "reason", status.reason);
}

void write_parameter(h5::File& f, const std::string& object, const std::string& name,
                     const FitParameter& p) {
  f.set_attr(object, name, p.value);
  f.set_attr(object, name + "_stderr", p.standard_error);
  f.set_attr(object, name + "_stderr_scaled", p.standard_error_scaled);
}

void write_quality(h5::File& f, const std::string& object, const FitQuality& q) {
  f.set_attr(object, "n_points", static_cast<std::int64_t>(q.n_points));
  f.set_attr(object, "dof", static_cast<std::int64_t>(q.dof()));
  f.set_attr(object, "chi2", q.chi2);
  // chi2_red exists only with dof > 0; it is left out rather than written as NaN.
  if (q.chi2_reduced()) f.set_attr(object, "chi2_red", *q.chi2_reduced());
}

void write_joint(h5::File& f, const std::string& object, const JointPowerLawFit& fit,
                 const std::string& exponent_name, const std::string& law, double threshold) {
  f.create_group(object);
  f.set_attr(object, "law", law);
  f.set_attr(object, "range_min", threshold);
  write_status(f, object, fit.status);
  write_quality(f, object, fit.quality);
  if (fit.status.fitted) write_parameter(f, object, exponent_name, fit.exponent);
}

void write_group(h5::File& f, const GroupFit& g, const StudyFit& study,
                 const std::vector<std::string>& inputs) {
  const std::string root = group_path(g);
  f.create_group(root);
  f.set_attr(root, "label", g.label);
  f.set_attr(root, "R", g.key.size_ratio);
  f.set_attr(root, "d", g.key.d);
  f.set_attr(root, "g", g.key.g);
  f.set_attr(root, "restitution_bed_fine", g.key.restitution_bed_fine);
  f.set_attr(root, "fine_density", g.key.fine_density);
  f.set_attr(root, "c1", g.c1);
  f.set_attr(root, "c1_stderr", g.c1_standard_error);
  f.set_attr(root, "c1_source", g.c1_source);
  if (g.passing_probability) {
    f.set_attr(root, "P_p", *g.passing_probability);
    f.set_attr(root, "P_p_source", g.passing_probability_source);
  }
  f.set_attr(root, "n_points", static_cast<std::int64_t>(g.points.size()));

  // The data as read, with the masks of the points each fit used.
  std::vector<double> gd, gamma_dot, vp, vp_err, vrms, vrms_err, phi, P0;
  std::vector<std::int64_t> passes;
  std::vector<std::int32_t> source, depth_slope;
  for (const auto& p : g.points) {
    depth_slope.push_back(p.drift_from_depth_slope ? 1 : 0);
    gd.push_back(p.gamma_dot_star), gamma_dot.push_back(p.gamma_dot);
    vp.push_back(p.v_p_star), vp_err.push_back(p.v_p_star_stderr);
    vrms.push_back(p.v_rms_star), vrms_err.push_back(p.v_rms_star_stderr);
    phi.push_back(p.phi), P0.push_back(p.P0), passes.push_back(p.n_passes);
    source.push_back(static_cast<std::int32_t>(std::find(inputs.begin(), inputs.end(), p.source) -
                                               inputs.begin()));
  }
  const std::string data = root + "/data";
  f.write(data + "/gamma_dot_star", gd, "1");
  f.write(data + "/gamma_dot", gamma_dot, "1/s");
  f.write(data + "/v_p_star", vp, "1");
  f.write(data + "/v_p_star_stderr", vp_err, "1");
  f.write(data + "/v_rms_star", vrms, "1");
  f.write(data + "/v_rms_star_stderr", vrms_err, "1");
  f.write(data + "/phi", phi, "1");
  f.write(data + "/P0", P0, "Pa");
  f.write(data + "/n_passes", passes, "1");
  f.write(data + "/source_index", source, "1");
  f.write(data + "/drift_from_depth_slope", depth_slope,
          "1 (1: v_p_star is the run's mean-depth slope v_depth_star, its passes outlasting it)");
  f.write(data + "/used_low_shear", g.used_low_shear, "1");
  f.write(data + "/used_high_shear_rate", g.used_high_shear_rate, "1");
  f.write(data + "/used_high_shear_fluctuation", g.used_high_shear_fluctuation, "1");
  f.write(data + "/used_fluctuation_rate", g.used_fluctuation_rate, "1");

  double gd_min = 0, gd_max = 0, vrms_max = 0;
  for (const auto& p : g.points) {
    if (!p.is_static()) {
      gd_min = gd_min == 0 ? p.gamma_dot_star : std::min(gd_min, p.gamma_dot_star);
      gd_max = std::max(gd_max, p.gamma_dot_star);
    }
    vrms_max = std::max(vrms_max, p.v_rms_star);
  }

  // Low shear (Eq. 2) and its Eq. 3 scaling.
  const std::string low = root + "/low_shear";
  const auto& ls = g.low_shear;
  f.create_group(low);
  write_status(f, low, ls.status);
  write_quality(f, low, ls.quality);
  f.set_attr(low, "gamma_dot_star_max", g.low_shear_max_gamma_dot_star);
  const bool free_sifting = g.passing_probability && *g.passing_probability == 1.0;
  if (ls.status.fitted) {
    write_parameter(f, low, "c2", ls.c2);
    write_parameter(f, low, "C", ls.rate_constant);
  }
  if (gd_max > 0 && (ls.status.fitted || free_sifting)) {
    const double pp = *g.passing_probability;
    const auto grid = log_grid(0.5 * gd_min, 2 * gd_max, kCurvePoints);
    std::vector<double> curve, lower, upper;
    for (double x : grid) {
      curve.push_back(low_shear_v_p_star(x, g.c1, ls.c2.value, pp));
      if (ls.status.fitted) {
        // vp* falls as c2 grows: c2 + sigma gives the lower edge of the band.
        lower.push_back(low_shear_v_p_star(x, g.c1, ls.c2.value + ls.c2.standard_error, pp));
        upper.push_back(
            low_shear_v_p_star(x, g.c1, std::max(ls.c2.value - ls.c2.standard_error, 0.0), pp));
      }
    }
    f.write(low + "/curve_gamma_dot_star", grid, "1");
    f.write(low + "/curve_v_p_star", curve, "1");
    if (ls.status.fitted) {
      f.write(low + "/curve_v_p_star_lower", lower, "1");
      f.write(low + "/curve_v_p_star_upper", upper, "1");
    }
  }
  // Eq. 3 scaling of every sheared point: v_p / v_ps = vp* / c1 against gd' = -C gd*.
  if (ls.status.fitted || free_sifting) {
    std::vector<double> gd_prime, v_prime, v_prime_err;
    for (const auto& p : g.points) {
      if (p.is_static()) continue;
      if (ls.status.fitted) gd_prime.push_back(-ls.rate_constant.value * p.gamma_dot_star);
      v_prime.push_back(p.v_p_star / g.c1);
      v_prime_err.push_back(p.v_p_star_stderr / g.c1);
    }
    if (ls.status.fitted)
      f.write(low + "/gamma_dot_prime", gd_prime, "1");
    else
      f.set_attr(low, "gamma_dot_prime", "infinite (P_p = 1)");
    f.write(low + "/v_p_prime", v_prime, "1");
    f.write(low + "/v_p_prime_stderr", v_prime_err, "1");
  }

  const std::string peak = root + "/peak";
  f.create_group(peak);
  write_status(f, peak, g.peak.status);
  write_quality(f, peak, g.peak.quality);
  f.set_attr(peak, "measured_gamma_dot_star", g.peak.measured_gamma_dot_star);
  f.set_attr(peak, "measured_v_p_star", g.peak.measured_v_p_star);
  f.set_attr(peak, "measured_v_p_star_stderr", g.peak.measured_v_p_star_stderr);
  if (g.peak.status.fitted) {
    write_parameter(f, peak, "gamma_dot_star", g.peak.gamma_dot_star);
    write_parameter(f, peak, "v_p_star", g.peak.v_p_star);
  }

  auto write_power_law = [&](const std::string& object, const PowerLawGroupFit& fit,
                             const JointPowerLawFit& joint, const std::string& name,
                             const std::string& x_name, const std::string& y_name,
                             double exponent_sign, double x_min, double x_max) {
    f.create_group(object);
    write_status(f, object, fit.status);
    f.set_attr(object, "n_points", static_cast<std::int64_t>(fit.n_points));
    if (!fit.status.fitted) return;
    write_parameter(f, object, name, fit.prefactor);
    f.set_attr(object, "chi2", fit.chi2);
    if (!(x_max > x_min)) return;
    const auto grid = log_grid(x_min, x_max, kCurvePoints);
    std::vector<double> curve;
    for (double x : grid)
      curve.push_back(power_law(fit.prefactor.value, exponent_sign * joint.exponent.value, x));
    f.write(object + "/curve_" + x_name, grid, "1");
    f.write(object + "/curve_" + y_name, curve, "1");
  };
  write_power_law(root + "/high_shear_rate", g.high_shear_rate, study.high_shear_rate, "A",
                  "gamma_dot_star", "v_p_star", 1.0, study.settings.high_shear_min_gamma_dot_star,
                  2 * gd_max);
  write_power_law(root + "/high_shear_fluctuation", g.high_shear_fluctuation,
                  study.high_shear_fluctuation, "B", "v_rms_star", "v_p_star", 1.0,
                  study.settings.high_shear_min_v_rms_star, 2 * vrms_max);
  // vrms* = D_R gd*^s: the joint exponent holds s, so the curve's power is -(-s).
  write_power_law(root + "/fluctuation_rate", g.fluctuation_rate, study.fluctuation_rate, "D",
                  "gamma_dot_star", "v_rms_star", -1.0,
                  study.settings.high_shear_min_gamma_dot_star, 2 * gd_max);
}

// ---- JSON ---------------------------------------------------------------------------------

using io::json_string;

// JSON has no NaN: a non-finite number is written as null.
std::string json_number(double v) { return io::json_number(v, 10); }

std::string json_parameter(const FitParameter& p) {
  return "{\"value\":" + json_number(p.value) + ",\"stderr\":" + json_number(p.standard_error) +
         ",\"stderr_scaled\":" + json_number(p.standard_error_scaled) + "}";
}

std::string json_not_fitted(const FitStatus& s) {
  return "{\"fitted\":false,\"reason\":" + json_string(s.reason) + "}";
}

std::string json_chi2_red(const FitQuality& q) {
  return q.chi2_reduced() ? json_number(*q.chi2_reduced()) : "null";
}

// {"<label>": item(group), ...}
template <class Item>
std::string json_by_group(const StudyFit& study, Item item) {
  std::string out = "{";
  for (std::size_t k = 0; k < study.groups.size(); ++k) {
    if (k) out += ",";
    out += json_string(study.groups[k].label) + ":" + item(study.groups[k]);
  }
  return out + "}";
}

std::string json_joint(const JointPowerLawFit& fit) {
  if (!fit.status.fitted) return json_not_fitted(fit.status);
  return json_parameter(fit.exponent);
}

// ---- Markdown -------------------------------------------------------------------------------

std::string with_error(const FitParameter& p) {
  return fmt(p.value, 4) + " ± " + fmt(p.standard_error, 2);
}

}  // namespace

void write_fit_file(h5::File& file, const StudyFit& study, const std::vector<std::string>& inputs) {
  std::string joined;
  for (const auto& path : inputs) joined += path + "\n";
  file.set_attr("/", "inputs", joined);

  const std::string s = "/summary";
  file.create_group(s);
  file.set_attr(s, "n_groups", static_cast<std::int64_t>(study.groups.size()));
  file.set_attr(s, "n_shear_files", static_cast<std::int64_t>(study.n_shear_files));
  file.set_attr(s, "n_throats_files", static_cast<std::int64_t>(study.n_throats_files));
  file.set_attr(s, "error_convention",
                "*_stderr: 1 sigma from the unscaled covariance (data standard errors taken as "
                "known); *_stderr_scaled = *_stderr * sqrt(chi2_red)");
  file.set_attr(s, "low_shear_range",
                study.settings.low_shear_max_gamma_dot_star
                    ? "gd* <= " + fmt(*study.settings.low_shear_max_gamma_dot_star)
                    : std::string("gd* <= gd* of the measured maximum of vp*, per group"));
  file.set_attr(s, "c1_law",
                study.settings.c1_from_static ? "vp* of the static runs" : "0.09 sqrt(R)");
  file.set_attr(s, "high_shear_min_gamma_dot_star", study.settings.high_shear_min_gamma_dot_star);
  file.set_attr(s, "high_shear_min_v_rms_star", study.settings.high_shear_min_v_rms_star);
  file.set_attr(s, "json", summary_json(study));
  // name, name_stderr; per group with the suffix "_R=<label>" (c2_R=2, c2_stderr_R=2).
  auto flat_parameter = [&](const std::string& name, const std::string& tag,
                            const FitParameter& p) {
    file.set_attr(s, name + tag, p.value);
    file.set_attr(s, name + "_stderr" + tag, p.standard_error);
  };
  if (study.high_shear_rate.status.fitted) flat_parameter("a", "", study.high_shear_rate.exponent);
  if (study.high_shear_fluctuation.status.fitted)
    flat_parameter("b", "", study.high_shear_fluctuation.exponent);
  if (study.fluctuation_rate.status.fitted) flat_parameter("s", "", study.fluctuation_rate.exponent);
  for (const auto& g : study.groups) {
    const std::string tag = "_R=" + g.label;
    file.set_attr(s, "c1" + tag, g.c1);
    if (g.passing_probability) file.set_attr(s, "P_p" + tag, *g.passing_probability);
    if (g.low_shear.status.fitted) {
      flat_parameter("c2", tag, g.low_shear.c2);
      flat_parameter("C", tag, g.low_shear.rate_constant);
    }
    if (g.high_shear_rate.status.fitted) flat_parameter("A", tag, g.high_shear_rate.prefactor);
    if (g.high_shear_fluctuation.status.fitted)
      flat_parameter("B", tag, g.high_shear_fluctuation.prefactor);
    if (g.fluctuation_rate.status.fitted) flat_parameter("D", tag, g.fluctuation_rate.prefactor);
    if (g.peak.status.fitted) {
      flat_parameter("gamma_dot_star_peak", tag, g.peak.gamma_dot_star);
      flat_parameter("v_p_star_peak", tag, g.peak.v_p_star);
    }
  }

  // Eq. 3 on a log grid of gd', for the collapse plot.
  const auto gd_prime = log_grid(1e-3, 1e3, 301);
  std::vector<double> v_prime;
  for (double x : gd_prime) v_prime.push_back(universal_v_p_ratio(x));
  file.write("/universal/gamma_dot_prime", gd_prime, "1");
  file.write("/universal/v_p_prime", v_prime, "1");
  file.set_attr("/universal", "law", "v_p/v_ps = gd' (1 - exp(-1/gd')), gd' = -C gd* (Eq. 3)");

  write_joint(file, "/high_shear_rate", study.high_shear_rate, "a", "vp* = A_R gd*^-a",
              study.settings.high_shear_min_gamma_dot_star);
  write_joint(file, "/high_shear_fluctuation", study.high_shear_fluctuation, "b",
              "vp* = B_R vrms*^-b", study.settings.high_shear_min_v_rms_star);
  write_joint(file, "/fluctuation_rate", study.fluctuation_rate, "s", "vrms* = D_R gd*^s",
              study.settings.high_shear_min_gamma_dot_star);
  for (const auto& g : study.groups) write_group(file, g, study, inputs);
}

std::string summary_json(const StudyFit& study) {
  std::string j = "{\"stage\":\"fit\"";
  j += ",\"n_groups\":" + std::to_string(study.groups.size());
  j += ",\"P_p\":" + json_by_group(study, [](const GroupFit& g) {
         return g.passing_probability ? json_number(*g.passing_probability) : std::string("null");
       });
  j += ",\"c1\":" + json_by_group(study, [](const GroupFit& g) { return json_number(g.c1); });
  j += ",\"c2\":" + json_by_group(study, [](const GroupFit& g) {
         return g.low_shear.status.fitted ? json_parameter(g.low_shear.c2)
                                          : json_not_fitted(g.low_shear.status);
       });
  j += ",\"C\":" + json_by_group(study, [](const GroupFit& g) {
         return g.low_shear.status.fitted ? json_parameter(g.low_shear.rate_constant)
                                          : json_not_fitted(g.low_shear.status);
       });
  j += ",\"a\":" + json_joint(study.high_shear_rate);
  j += ",\"b\":" + json_joint(study.high_shear_fluctuation);
  j += ",\"s\":" + json_joint(study.fluctuation_rate);
  j += ",\"A\":" + json_by_group(study, [](const GroupFit& g) {
         return g.high_shear_rate.status.fitted ? json_parameter(g.high_shear_rate.prefactor)
                                                : json_not_fitted(g.high_shear_rate.status);
       });
  j += ",\"B\":" + json_by_group(study, [](const GroupFit& g) {
         return g.high_shear_fluctuation.status.fitted
                    ? json_parameter(g.high_shear_fluctuation.prefactor)
                    : json_not_fitted(g.high_shear_fluctuation.status);
       });
  j += ",\"D\":" + json_by_group(study, [](const GroupFit& g) {
         return g.fluctuation_rate.status.fitted ? json_parameter(g.fluctuation_rate.prefactor)
                                                 : json_not_fitted(g.fluctuation_rate.status);
       });
  j += ",\"peaks\":" + json_by_group(study, [](const GroupFit& g) {
         std::string measured =
             "\"measured_gd_star\":" + json_number(g.peak.measured_gamma_dot_star) +
             ",\"measured_v_p_star\":" + json_number(g.peak.measured_v_p_star);
         if (!g.peak.status.fitted)
           return "{\"fitted\":false,\"reason\":" + json_string(g.peak.status.reason) + "," +
                  measured + "}";
         return "{\"gd_star\":" + json_parameter(g.peak.gamma_dot_star) +
                ",\"v_p_star\":" + json_parameter(g.peak.v_p_star) + "," + measured +
                ",\"chi2_red\":" + json_chi2_red(g.peak.quality) + "}";
       });
  j +=
      ",\"chi2_red\":{\"low_shear\":" + json_by_group(study, [](const GroupFit& g) {
        return g.low_shear.status.fitted ? json_chi2_red(g.low_shear.quality) : std::string("null");
      });
  j += ",\"high_shear_rate\":" + (study.high_shear_rate.status.fitted
                                      ? json_chi2_red(study.high_shear_rate.quality)
                                      : std::string("null"));
  j += ",\"high_shear_fluctuation\":" +
       (study.high_shear_fluctuation.status.fitted
            ? json_chi2_red(study.high_shear_fluctuation.quality)
            : std::string("null"));
  j += ",\"fluctuation_rate\":" + (study.fluctuation_rate.status.fitted
                                       ? json_chi2_red(study.fluctuation_rate.quality)
                                       : std::string("null")) +
       "}";
  j += ",\"n_points\":{\"low_shear\":" + json_by_group(study, [](const GroupFit& g) {
         return std::to_string(g.low_shear.quality.n_points);
       });
  j += ",\"high_shear_rate\":" + std::to_string(study.high_shear_rate.quality.n_points);
  j += ",\"high_shear_fluctuation\":" +
       std::to_string(study.high_shear_fluctuation.quality.n_points);
  j += ",\"fluctuation_rate\":" + std::to_string(study.fluctuation_rate.quality.n_points) + "}";
  j +=
      ",\"error_convention\":\"stderr: unscaled covariance; stderr_scaled: times sqrt(chi2_red)\"}";
  return j;
}

std::string markdown_table(const StudyFit& study) {
  std::ostringstream md;
  std::vector<std::string> notes;
  auto cell = [&](const FitStatus& status, const std::string& what, const std::string& label,
                  const std::string& text) {
    if (status.fitted) return text;
    notes.push_back("R = " + label + ", " + what + ": " + status.reason);
    return "— [" + std::to_string(notes.size()) + "]";
  };

  md << "# percola-fit: fitted parameters\n\n";
  md << "Errors are 1 sigma from the unscaled covariance (the data's standard errors taken as "
        "known); chi2_red tells how far to trust them. Low shear: Eq. 2 of the Letter, "
        "c1 = "
     << (study.settings.c1_from_static ? "vp* of the static runs" : "0.09 sqrt(R)")
     << ", fitted on "
     << (study.settings.low_shear_max_gamma_dot_star
             ? "gd* <= " + fmt(*study.settings.low_shear_max_gamma_dot_star)
             : std::string("the points at and below the measured peak of vp*"))
     << ". Peak: parabola in ln gd* through the top 3 to 5 points around the measured maximum.\n\n";
  md << "| R | P_p | c1 | c2 | C | chi2_red | n | gd*_peak | vp*_peak | A_R | n | B_R | n | D_R | n "
        "|\n";
  md << "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& g : study.groups) {
    const auto& ls = g.low_shear;
    const std::string pp = g.passing_probability ? fmt(*g.passing_probability, 4) : "—";
    const std::string c2 = cell(ls.status, "low shear", g.label, with_error(ls.c2));
    const std::string C = ls.status.fitted ? with_error(ls.rate_constant) : "—";
    const std::string chi2 =
        ls.status.fitted && ls.quality.chi2_reduced() ? fmt(*ls.quality.chi2_reduced(), 3) : "—";
    const std::string peak_gd =
        cell(g.peak.status, "peak", g.label, with_error(g.peak.gamma_dot_star));
    const std::string peak_vp = g.peak.status.fitted ? with_error(g.peak.v_p_star) : "—";
    const std::string A = cell(g.high_shear_rate.status, "vp* = A_R gd*^-a", g.label,
                               with_error(g.high_shear_rate.prefactor));
    const std::string B = cell(g.high_shear_fluctuation.status, "vp* = B_R vrms*^-b", g.label,
                               with_error(g.high_shear_fluctuation.prefactor));
    const std::string D = cell(g.fluctuation_rate.status, "vrms* = D_R gd*^s", g.label,
                               with_error(g.fluctuation_rate.prefactor));
    md << "| " << g.label << " | " << pp << " | " << fmt(g.c1, 4) << " | " << c2 << " | " << C
       << " | " << chi2 << " | " << ls.quality.n_points << " | " << peak_gd << " | " << peak_vp
       << " | " << A << " | " << g.high_shear_rate.n_points << " | " << B << " | "
       << g.high_shear_fluctuation.n_points << " | " << D << " | " << g.fluctuation_rate.n_points
       << " |\n";
  }
  md << "\n";
  auto joint_line = [&](const JointPowerLawFit& fit, const std::string& law,
                        const std::string& name, const std::string& range) {
    md << "- " << law << " (" << range << "): ";
    if (!fit.status.fitted) {
      md << "not fitted: " << fit.status.reason << "\n";
      return;
    }
    md << name << " = " << with_error(fit.exponent) << ", chi2_red = "
       << (fit.quality.chi2_reduced() ? fmt(*fit.quality.chi2_reduced(), 3) : std::string("—"))
       << ", " << fit.quality.n_points << " points\n";
  };
  joint_line(study.high_shear_rate, "vp* = A_R gd*^-a", "a",
             "gd* >= " + fmt(study.settings.high_shear_min_gamma_dot_star));
  joint_line(study.high_shear_fluctuation, "vp* = B_R vrms*^-b", "b",
             "vrms* >= " + fmt(study.settings.high_shear_min_v_rms_star));
  joint_line(study.fluctuation_rate, "vrms* = D_R gd*^s", "s",
             "gd* >= " + fmt(study.settings.high_shear_min_gamma_dot_star));
  std::vector<std::string> from_depth;
  for (const auto& g : study.groups)
    for (const auto& p : g.points)
      if (p.drift_from_depth_slope) from_depth.push_back("R = " + g.label + ", gd* = " + fmt(p.gamma_dot_star));
  if (!from_depth.empty()) {
    md << "\nvp* from the mean-depth slope (fewer than 100 passes, most insertions still open): ";
    for (std::size_t i = 0; i < from_depth.size(); ++i) md << (i ? "; " : "") << from_depth[i];
    md << ".\n";
  }
  if (!notes.empty()) {
    md << "\nNot fitted:\n\n";
    for (std::size_t i = 0; i < notes.size(); ++i) md << "[" << i + 1 << "] " << notes[i] << "\n";
  }
  return md.str();
}

}  // namespace percola::fit
