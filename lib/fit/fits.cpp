#include "fit/fits.hpp"

#include <ceres/ceres.h>
#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>

#include "core/error.hpp"
#include "fit/models.hpp"
#include "io/format.hpp"

namespace percola::fit {
namespace {

// A weighted fit divides by every standard error: a zero or non-finite one is a bad
// input (named), not something to paper over with an arbitrary floor.
void require_usable_errors(const std::vector<Measurement>& points, const std::string& quantity) {
  for (const auto& p : points) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.y_stderr))
      throw Error((p.source.empty() ? std::string("a point") : p.source) + ": " + quantity +
                  " is not finite");
    if (!(p.y_stderr > 0))
      throw Error((p.source.empty() ? std::string("a point") : p.source) + ": " + quantity +
                  " has a standard error of " + io::number(p.y_stderr) +
                  "; a weighted fit needs a positive one (run more passes)");
  }
}

ceres::Solver::Options solver_options() {
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 500;
  options.function_tolerance = 1e-15;
  options.gradient_tolerance = 1e-15;
  options.parameter_tolerance = 1e-14;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  return options;
}

// Solves the problem and returns chi^2 (Ceres minimises chi^2 / 2), or nothing when
// the solver did not converge to a usable solution.
std::optional<double> solve(ceres::Problem& problem) {
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options(), &problem, &summary);
  if (!summary.IsSolutionUsable() || !std::isfinite(summary.final_cost)) return std::nullopt;
  return 2.0 * summary.final_cost;
}

// Covariance of the given parameter blocks (each of size one), row-major, or nothing
// when J^T J is singular (a parameter the data do not constrain).
std::optional<std::vector<double>> covariance(ceres::Problem& problem,
                                              const std::vector<const double*>& blocks) {
  ceres::Covariance::Options options;
  options.algorithm_type = ceres::DENSE_SVD;  // small problems; detects rank deficiency
  ceres::Covariance cov(options);
  std::vector<std::pair<const double*, const double*>> pairs;
  for (auto* a : blocks)
    for (auto* b : blocks) pairs.emplace_back(a, b);
  // A singular J^T J is an expected outcome reported in the fit's status; keep Ceres's
  // own log line about it off the stage's stderr.
  const int log_level = FLAGS_minloglevel;
  FLAGS_minloglevel = google::GLOG_FATAL;
  const bool computed = cov.Compute(pairs, &problem);
  FLAGS_minloglevel = log_level;
  if (!computed) return std::nullopt;
  std::vector<double> matrix(blocks.size() * blocks.size());
  if (!cov.GetCovarianceMatrix(blocks, matrix.data())) return std::nullopt;
  for (double v : matrix)
    if (!std::isfinite(v)) return std::nullopt;
  for (std::size_t i = 0; i < blocks.size(); ++i)
    if (!(matrix[i * blocks.size() + i] > 0)) return std::nullopt;
  return matrix;
}

FitParameter parameter(double value, double variance, const FitQuality& quality) {
  FitParameter p;
  p.value = value;
  p.standard_error = std::sqrt(variance);
  p.standard_error_scaled = p.standard_error * std::sqrt(quality.chi2_reduced().value_or(1.0));
  return p;
}

FitStatus not_fitted(const std::string& reason) { return FitStatus{false, reason}; }

// ---- low shear (Letter Eq. 2) -------------------------------------------------------

// Residual of Eq. 2 in scaled form, vp* = c1 (1 - exp(-x)) / x with x = -c1 c2 ln P_p / gd*.
struct LowShearResidual {
  double gamma_dot_star, v_p_star, v_p_star_stderr, c1, minus_log_pp;

  template <class T>
  bool operator()(const T* c2, T* residual) const {
    using std::expm1;
    const T x = c1 * c2[0] * minus_log_pp / gamma_dot_star;
    const T trapping = x < 1e-8 ? T(1.0) - 0.5 * x : -expm1(-x) / x;
    residual[0] = (c1 * trapping - v_p_star) / v_p_star_stderr;
    return true;
  }
};

double low_shear_chi2(const std::vector<Measurement>& points, double c1, double c2,
                      double passing_probability) {
  double chi2 = 0;
  for (const auto& p : points) {
    const double r = (low_shear_v_p_star(p.x, c1, c2, passing_probability) - p.y) / p.y_stderr;
    chi2 += r * r;
  }
  return chi2;
}

// ---- peak ----------------------------------------------------------------------------

// Parabola in u = ln gd* - u_ref: vp* = p0 + p1 u + p2 u^2.
struct ParabolaResidual {
  double u, v_p_star, v_p_star_stderr;
  template <class T>
  bool operator()(const T* p0, const T* p1, const T* p2, T* residual) const {
    residual[0] = (p0[0] + p1[0] * u + p2[0] * u * u - v_p_star) / v_p_star_stderr;
    return true;
  }
};

// ---- power law -------------------------------------------------------------------------

struct PowerLawResidual {
  double log_x, y, y_stderr;
  template <class T>
  bool operator()(const T* prefactor, const T* exponent, T* residual) const {
    using std::exp;
    residual[0] = (prefactor[0] * exp(-exponent[0] * log_x) - y) / y_stderr;
    return true;
  }
};

std::string format_number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

}  // namespace

LowShearFit fit_low_shear(const std::vector<Measurement>& points, double c1,
                          double passing_probability) {
  LowShearFit fit;
  fit.c1 = c1;
  fit.passing_probability = passing_probability;
  fit.quality.n_points = static_cast<int>(points.size());
  fit.quality.n_parameters = 1;

  if (!(passing_probability > 0) || passing_probability > 1 ||
      !std::isfinite(passing_probability)) {
    fit.status = not_fitted(passing_probability == 0
                                ? "P_p = 0: no throat passes the fine, Eq. 2 predicts no "
                                  "percolation at any shear rate and has no c2 to fit"
                                : "P_p = " + format_number(passing_probability) +
                                      " is not a probability in (0, 1]");
    return fit;
  }
  const double minus_log_pp = -log_passing_probability(passing_probability);
  if (minus_log_pp == 0) {
    fit.status = not_fitted(
        "P_p = 1: free sifting, v_p = v_ps = -c1 sqrt(g d) at every shear rate, which does "
        "not depend on c2");
    return fit;
  }
  if (!(c1 > 0) || !std::isfinite(c1)) {
    fit.status = not_fitted("c1 = " + format_number(c1) + " is not positive");
    return fit;
  }
  if (fit.quality.n_points < kMinLowShearPoints) {
    fit.status = not_fitted("too few points: " + std::to_string(fit.quality.n_points) +
                            " low-shear point(s), at least " + std::to_string(kMinLowShearPoints) +
                            " needed");
    return fit;
  }
  require_usable_errors(points, "v_p_star");
  for (const auto& p : points)
    if (!(p.x > 0)) throw Error(p.source + ": a low-shear point needs gd* > 0");

  // Start from the best c2 on a logarithmic grid: chi^2(c2) can be flat at both ends
  // (vp* -> c1 as c2 -> 0, vp* ~ gd*/(c2 |ln P_p|) as c2 -> infinity), so a fixed start
  // could sit on a plateau.
  constexpr double kLowerBound = 1e-6, kUpperBound = 1e6;
  double c2 = 1.0, best_chi2 = std::numeric_limits<double>::infinity();
  for (double log10_c2 = -4; log10_c2 <= 4.0001; log10_c2 += 0.05) {
    const double candidate = std::pow(10.0, log10_c2);
    const double chi2 = low_shear_chi2(points, c1, candidate, passing_probability);
    if (chi2 < best_chi2) best_chi2 = chi2, c2 = candidate;
  }

  ceres::Problem problem;
  for (const auto& p : points)
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<LowShearResidual, 1, 1>(
                                 new LowShearResidual{p.x, p.y, p.y_stderr, c1, minus_log_pp}),
                             nullptr, &c2);
  problem.SetParameterLowerBound(&c2, 0, kLowerBound);
  problem.SetParameterUpperBound(&c2, 0, kUpperBound);
  const auto chi2 = solve(problem);
  if (!chi2) {
    fit.status = not_fitted("the solver did not converge");
    return fit;
  }
  fit.quality.chi2 = *chi2;
  if (c2 < 10 * kLowerBound || c2 > kUpperBound / 10) {
    fit.status = not_fitted("c2 is not constrained by these points (estimate ran to " +
                            format_number(c2) + ")");
    return fit;
  }
  const auto cov = covariance(problem, {&c2});
  if (!cov) {
    fit.status = not_fitted("c2 is not constrained by these points (singular covariance)");
    return fit;
  }
  fit.c2 = parameter(c2, (*cov)[0], fit.quality);
  // C = 1 / (c1 c2 ln P_p): relative error of C equals that of c2 (c1, P_p held fixed).
  const double C = universal_rate_constant(c1, c2, passing_probability);
  fit.rate_constant.value = C;
  fit.rate_constant.standard_error = std::abs(C) * fit.c2.standard_error / c2;
  fit.rate_constant.standard_error_scaled = std::abs(C) * fit.c2.standard_error_scaled / c2;
  fit.status = FitStatus{true, ""};
  return fit;
}

JointPowerLawFit fit_joint_power_law(const std::vector<std::vector<Measurement>>& groups,
                                     const std::string& quantity) {
  JointPowerLawFit fit;
  fit.groups.resize(groups.size());
  fit.quality.n_parameters = 1;

  std::vector<std::size_t> included;
  for (std::size_t k = 0; k < groups.size(); ++k) {
    fit.groups[k].n_points = static_cast<int>(groups[k].size());
    if (fit.groups[k].n_points < kMinPowerLawPointsPerGroup) {
      fit.groups[k].status = not_fitted("too few points: " + std::to_string(groups[k].size()) +
                                        " in range, at least " +
                                        std::to_string(kMinPowerLawPointsPerGroup) + " needed");
      continue;
    }
    require_usable_errors(groups[k], quantity);
    for (const auto& p : groups[k])
      if (!(p.x > 0)) throw Error(p.source + ": a power-law point needs x > 0");
    included.push_back(k);
    fit.quality.n_points += fit.groups[k].n_points;
    fit.quality.n_parameters += 1;
  }
  if (included.empty()) {
    fit.status = not_fitted("no group has at least " + std::to_string(kMinPowerLawPointsPerGroup) +
                            " points in the high-shear range");
    return fit;
  }

  // Start from the pooled within-group slope of ln y against ln x (weights (y/stderr)^2,
  // the inverse variance of ln y), and each group's mean of ln(y x^a).
  double sxy = 0, sxx = 0;
  for (auto k : included) {
    double sw = 0, mx = 0, my = 0;
    for (const auto& p : groups[k])
      if (p.y > 0) {
        const double w = std::pow(p.y / p.y_stderr, 2);
        sw += w, mx += w * std::log(p.x), my += w * std::log(p.y);
      }
    if (sw == 0) continue;
    mx /= sw, my /= sw;
    for (const auto& p : groups[k])
      if (p.y > 0) {
        const double w = std::pow(p.y / p.y_stderr, 2);
        sxy += w * (std::log(p.x) - mx) * (std::log(p.y) - my);
        sxx += w * std::pow(std::log(p.x) - mx, 2);
      }
  }
  double exponent = sxx > 0 ? -sxy / sxx : 1.0;
  std::vector<double> prefactor(groups.size(), 0.0);
  for (auto k : included) {
    double sw = 0, s = 0, mean_y = 0;
    for (const auto& p : groups[k]) {
      mean_y += p.y / groups[k].size();
      if (p.y > 0) {
        const double w = std::pow(p.y / p.y_stderr, 2);
        sw += w, s += w * (std::log(p.y) + exponent * std::log(p.x));
      }
    }
    prefactor[k] = sw > 0 ? std::exp(s / sw) : std::max(std::abs(mean_y), 1e-12);
  }

  ceres::Problem problem;
  for (auto k : included)
    for (const auto& p : groups[k])
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PowerLawResidual, 1, 1, 1>(
                                   new PowerLawResidual{std::log(p.x), p.y, p.y_stderr}),
                               nullptr, &prefactor[k], &exponent);
  const auto chi2 = solve(problem);
  if (!chi2) {
    fit.status = not_fitted("the solver did not converge");
    for (auto k : included) fit.groups[k].status = fit.status;
    return fit;
  }
  fit.quality.chi2 = *chi2;

  std::vector<const double*> blocks{&exponent};
  for (auto k : included) blocks.push_back(&prefactor[k]);
  const auto cov = covariance(problem, blocks);
  if (!cov) {
    fit.status = not_fitted(
        "the exponent is not constrained (singular covariance: every group's points share "
        "one x?)");
    for (auto k : included) fit.groups[k].status = fit.status;
    return fit;
  }
  const std::size_t n = blocks.size();
  fit.exponent = parameter(exponent, (*cov)[0], fit.quality);
  fit.status = FitStatus{true, ""};
  for (std::size_t i = 1; i < n; ++i) {
    const auto k = included[i - 1];
    auto& group = fit.groups[k];
    group.prefactor = parameter(prefactor[k], (*cov)[i * n + i], fit.quality);
    group.status = FitStatus{true, ""};
    for (const auto& p : groups[k])
      group.chi2 += std::pow((power_law(prefactor[k], exponent, p.x) - p.y) / p.y_stderr, 2);
  }
  return fit;
}

PeakFit fit_peak(std::vector<Measurement> points) {
  PeakFit fit;
  fit.quality.n_parameters = 3;
  if (points.empty()) {
    fit.status = not_fitted("no sheared points");
    return fit;
  }
  std::stable_sort(points.begin(), points.end(),
                   [](const Measurement& a, const Measurement& b) { return a.x < b.x; });
  const auto top = static_cast<std::size_t>(
      std::max_element(points.begin(), points.end(),
                       [](const Measurement& a, const Measurement& b) { return a.y < b.y; }) -
      points.begin());
  fit.measured_gamma_dot_star = points[top].x;
  fit.measured_v_p_star = points[top].y;
  fit.measured_v_p_star_stderr = points[top].y_stderr;

  if (static_cast<int>(points.size()) < kMinPeakPoints) {
    fit.status =
        not_fitted("too few points: " + std::to_string(points.size()) +
                   " sheared point(s), at least " + std::to_string(kMinPeakPoints) + " needed");
    return fit;
  }
  if (top == 0 || top + 1 == points.size()) {
    fit.status =
        not_fitted(std::string("the largest vp* is at the ") + (top == 0 ? "lowest" : "highest") +
                   " gd* measured: the peak is not bracketed");
    return fit;
  }
  // The top points around the peak: the maximum and its neighbour on each side, then up
  // to two more, each time the window's neighbour with the larger vp* (3 to 5 points).
  std::size_t first = top - 1, last = top + 1;
  while (last - first + 1 < kMaxPeakPoints) {
    const bool left = first > 0, right = last + 1 < points.size();
    if (!left && !right) break;
    if (left && (!right || points[first - 1].y >= points[last + 1].y))
      --first;
    else
      ++last;
  }
  std::vector<Measurement> local(points.begin() + first, points.begin() + last + 1);
  require_usable_errors(local, "v_p_star");
  for (const auto& p : local)
    if (!(p.x > 0)) throw Error(p.source + ": a peak point needs gd* > 0");
  fit.quality.n_points = static_cast<int>(local.size());

  // Centre ln gd* on the measured maximum so that p0, p1, p2 are well conditioned.
  const double u_ref = std::log(points[top].x);
  double p0 = points[top].y, p1 = 0, p2 = -points[top].y;
  ceres::Problem problem;
  for (const auto& p : local)
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<ParabolaResidual, 1, 1, 1, 1>(
                                 new ParabolaResidual{std::log(p.x) - u_ref, p.y, p.y_stderr}),
                             nullptr, &p0, &p1, &p2);
  const auto chi2 = solve(problem);
  if (!chi2) {
    fit.status = not_fitted("the solver did not converge");
    return fit;
  }
  fit.quality.chi2 = *chi2;
  if (!(p2 < 0)) {
    fit.status = not_fitted("the points around the maximum do not curve downward");
    return fit;
  }
  const double u_vertex = -p1 / (2 * p2);
  const double u_lo = std::log(local.front().x) - u_ref, u_hi = std::log(local.back().x) - u_ref;
  if (u_vertex < u_lo || u_vertex > u_hi) {
    fit.status = not_fitted("the fitted vertex lies outside the points used");
    return fit;
  }
  const auto cov = covariance(problem, {&p0, &p1, &p2});
  if (!cov) {
    fit.status = not_fitted("the parabola is not constrained (singular covariance)");
    return fit;
  }
  // Delta method: gradients of u* = -p1/(2 p2) and vp*_peak = p0 - p1^2/(4 p2).
  const double grad_u[3] = {0.0, -1.0 / (2 * p2), p1 / (2 * p2 * p2)};
  const double grad_v[3] = {1.0, -p1 / (2 * p2), p1 * p1 / (4 * p2 * p2)};
  double var_u = 0, var_v = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      var_u += grad_u[i] * (*cov)[i * 3 + j] * grad_u[j];
      var_v += grad_v[i] * (*cov)[i * 3 + j] * grad_v[j];
    }
  const double gamma_dot_star_peak = std::exp(u_ref + u_vertex);
  // gd*_peak = exp(u): its error is gd*_peak times the error of u.
  fit.gamma_dot_star =
      parameter(gamma_dot_star_peak, std::pow(gamma_dot_star_peak, 2) * var_u, fit.quality);
  fit.v_p_star = parameter(p0 - p1 * p1 / (4 * p2), var_v, fit.quality);
  fit.status = FitStatus{true, ""};
  return fit;
}

}  // namespace percola::fit
