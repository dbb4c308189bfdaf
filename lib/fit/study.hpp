#pragma once
// The whole fit of a study (docs/model.md, "Fitted models"): shear points grouped by R (and by d, g and
// the bed-fine restitution where they differ), P_p(R) from throats tables, c1 from the
// default law or from static runs, then per group the low-shear c2 fit and the peak, and
// across groups the joint high-shear power laws.
#include <optional>
#include <string>
#include <vector>

#include "fit/fits.hpp"
#include "fit/inputs.hpp"

namespace percola::fit {

struct FitSettings {
  // c1 = vp* of the static-bed runs (gamma_dot = 0, n_passes > 0) of each group instead
  // of 0.09 sqrt(R); a group without such a run is an Error.
  bool c1_from_static = false;
  // Upper gd* of the low-shear points; default: the gd* of each group's measured maximum.
  std::optional<double> low_shear_max_gamma_dot_star;
  // Lower ends of the high-shear ranges (docs/model.md, "Fitted models": both 0.4).
  double high_shear_min_gamma_dot_star = 0.4;
  double high_shear_min_v_rms_star = 0.4;
};

// What makes points comparable: the same R, d, g, bed-fine restitution and fine density.
struct GroupKey {
  double size_ratio = 0;
  double d = 0;
  double g = 0;
  double restitution_bed_fine = 0;
  double fine_density = 0;
};

struct GroupFit {
  GroupKey key;
  // "2", or "2,d=0.0025,g=9.81,e=0.8,rho=250" when d, g, e or the fine density differ between
  // the groups of a study;
  // the key of this group in the JSON summary and (as "R=<label>") in the HDF5 output.
  std::string label;
  std::vector<ShearPoint> points;  // ascending gd*
  // Per point: 1 where the point entered the fit.
  std::vector<std::int32_t> used_low_shear, used_high_shear_rate, used_high_shear_fluctuation,
      used_fluctuation_rate;

  double c1 = 0;
  double c1_standard_error = 0;               // 0 for the default law
  std::string c1_source;                      // "0.09 sqrt(R)" or "static runs (n)"
  std::optional<double> passing_probability;  // empty: no throats input for this group
  std::string passing_probability_source;
  double low_shear_max_gamma_dot_star = 0;  // the upper gd* used for the low-shear points

  LowShearFit low_shear;
  PeakFit peak;
  PowerLawGroupFit high_shear_rate;         // vp* = A_R gd*^-a
  PowerLawGroupFit high_shear_fluctuation;  // vp* = B_R vrms*^-b
  PowerLawGroupFit fluctuation_rate;        // vrms* = D_R gd*^s
};

struct StudyFit {
  FitSettings settings;
  std::vector<GroupFit> groups;  // ascending R, then d, g, e, fine density
  JointPowerLawFit high_shear_rate;
  JointPowerLawFit high_shear_fluctuation;
  // vrms* = D_R gd*^s on the points of high_shear_rate; `exponent` holds s (the fitted
  // power law's exponent with its sign turned: it rises).
  JointPowerLawFit fluctuation_rate;
  std::vector<std::string> warnings;  // for stderr, one line each
  std::size_t n_shear_files = 0;
  std::size_t n_throats_files = 0;
};

// Throws percola::Error for inputs that cannot be fitted at all (no shear files, R outside
// a throats table, zero standard errors in a fitted point, --c1-from-static without a
// static run); a fit that merely lacks points is reported as not fitted in the result.
StudyFit fit_study(const FitInputs& inputs, const FitSettings& settings);

}  // namespace percola::fit
