#pragma once
// Weighted least-squares fits of the docs/model.md, "Fitted models" models (solved with Ceres).
//
// Every fit minimises chi^2 = sum ((model - data) / stderr)^2. Parameter errors come from
// ceres::Covariance of that problem, i.e. the inverse of J^T J with the measurement
// errors taken as known (the "unscaled" covariance): this is the reported `standard_error`.
// `standard_error_scaled` multiplies it by sqrt(chi^2_red), the error one would quote if the
// stderr of the data were only known up to a common factor. A fit that cannot be made
// (too few points, a parameter the data do not constrain) is returned with
// status.fitted = false and a one-line reason, never with NaN values.
#include <optional>
#include <string>
#include <vector>

namespace percola::fit {

// One datum y(x) +- y_stderr; `source` names the file it came from for error messages.
struct Measurement {
  double x = 0;
  double y = 0;
  double y_stderr = 0;
  std::string source;
};

struct FitStatus {
  bool fitted = false;
  std::string reason;  // why not fitted (empty when fitted)
};

struct FitParameter {
  double value = 0;
  double standard_error = 0;         // from the unscaled covariance (errors taken as known)
  double standard_error_scaled = 0;  // standard_error * sqrt(chi2_red); equal when dof = 0
};

struct FitQuality {
  double chi2 = 0;
  int n_points = 0;
  int n_parameters = 0;
  int dof() const { return n_points - n_parameters; }
  // chi^2 / dof; empty when dof <= 0 (no check of the model is possible).
  std::optional<double> chi2_reduced() const {
    if (dof() <= 0) return std::nullopt;
    return chi2 / dof();
  }
};

// Low-shear model (Letter Eq. 2) with c1 and P_p given, c2 free.
struct LowShearFit {
  FitStatus status;
  double c1 = 0;
  double passing_probability = 0;
  FitParameter c2;
  FitParameter rate_constant;  // C of Eq. 3, 1/C = c1 c2 ln P_p (propagated from c2)
  FitQuality quality;
};

// Minimum number of points for each fit: one more than its free parameters, so that
// chi^2_red exists and the model is tested, not only solved.
inline constexpr int kMinLowShearPoints = 2;
inline constexpr int kMinPowerLawPointsPerGroup = 2;
inline constexpr int kMinPeakPoints = 3;
inline constexpr std::size_t kMaxPeakPoints = 5;

// points: x = gd* (> 0), y = vp*. Throws percola::Error naming the file when a point has
// a zero (or non-finite) standard error: a weighted fit cannot use it, and no floor is
// invented for it.
LowShearFit fit_low_shear(const std::vector<Measurement>& points, double c1,
                          double passing_probability);

// One prefactor per group, one exponent for all: y = prefactor_k x^-exponent.
struct PowerLawGroupFit {
  FitStatus status;
  FitParameter prefactor;
  int n_points = 0;
  double chi2 = 0;  // this group's share of the joint chi^2
};

struct JointPowerLawFit {
  FitStatus status;
  FitParameter exponent;
  std::vector<PowerLawGroupFit> groups;  // in the order of the input groups
  FitQuality quality;
};

// groups[k]: the points of group k (x > 0). Groups with fewer than
// kMinPowerLawPointsPerGroup points are left out (reported as not fitted). `quantity` names
// y in the error for a point without a usable standard error.
JointPowerLawFit fit_joint_power_law(const std::vector<std::vector<Measurement>>& groups,
                                     const std::string& quantity = "v_p_star");

// Peak of vp* against gd* (x = gd* > 0, y = vp*): a weighted parabola in ln gd* through
// the top 3 to 5 points around the measured maximum (the maximum, its neighbour on each
// side, then the higher of the window's two neighbours, twice); the vertex and its error
// (delta method on the parabola's covariance). The measured maximum is always reported;
// the fitted peak needs the maximum to have a neighbour on each side and the parabola to
// be concave with its vertex inside the points used.
struct PeakFit {
  FitStatus status;
  double measured_gamma_dot_star = 0;
  double measured_v_p_star = 0;
  double measured_v_p_star_stderr = 0;
  FitParameter gamma_dot_star;
  FitParameter v_p_star;
  FitQuality quality;
};

PeakFit fit_peak(std::vector<Measurement> points);

}  // namespace percola::fit
