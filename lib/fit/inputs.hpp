#pragma once
// What percola-fit reads: one point per shear-stage output file and P_p(R) tables from
// throats-stage outputs (file contracts in docs/model.md, "Stages and files"), checked
// for NaN and for self-consistency so that a bad file is named rather than misfitted.
#include <cstdint>
#include <string>
#include <vector>

namespace percola::fit {

// One shear run: the /summary attributes of a shear-stage file that the fits use.
struct ShearPoint {
  std::string source;     // file it came from
  double size_ratio = 0;  // R = d / d_f
  double d = 0;           // mean bed diameter (m)
  double g = 0;           // gravity (m/s^2)
  double restitution_bed_fine = 0;
  double fine_density = 0;    // kg/m^3
  std::string coupling;       // "two-way" or "tracer"
  double gamma_dot = 0;       // 1/s; 0 = static bed
  double gamma_dot_star = 0;  // gamma_dot sqrt(d/g)
  double v_p_star = 0;        // -v_p / sqrt(g d)
  double v_p_star_stderr = 0;
  double v_rms_star = 0;  // v_rms / sqrt(g d)
  double v_rms_star_stderr = 0;
  std::int64_t n_passes = 0;
  // v_p_star and its error are the mean-depth slope v_depth_star (docs/model.md,
  // "Measurements"), not the band transit: a sheared run whose passes outlast it.
  bool drift_from_depth_slope = false;
  double phi = 0;  // band volume fraction
  double P0 = 0;   // overburden pressure (Pa)

  bool is_static() const { return gamma_dot == 0.0; }
};

// P_p(R) of one throats-stage file (docs/model.md, "Pore throats"): the fraction of constrictions wider than d/R.
struct PassingProbabilityTable {
  std::string source;
  double d = 0;                       // bed diameter the table was measured for (m)
  double free_sifting_threshold = 0;  // R_t
  std::int64_t n_facets = 0;
  std::vector<double> size_ratio;           // ascending
  std::vector<double> passing_probability;  // P_p at each size_ratio

  // P_p at R, linear in R between the listed values (exact at a listed R); an R outside
  // [first, last] is an Error, never an extrapolation.
  double at(double R) const;
};

// Reads a shear-stage output; throws percola::Error naming the file on a missing or NaN
// attribute or on gd*, vp* that disagree with gamma_dot, v_p, d, g. A sheared run with
// fewer than kPrecisionMinPasses passes, most of its insertions still open at its end and a
// finite mean-depth slope gives that slope as its vp* (uses_depth_slope; the report's rule).
ShearPoint read_shear_point(const std::string& path);
// Reads a throats-stage output (same checks; R must be strictly increasing, 0 <= P_p <= 1).
PassingProbabilityTable read_passing_probability(const std::string& path);

// Everything given with --in, classified by each file's root `stage` attribute.
struct FitInputs {
  std::vector<ShearPoint> shear_points;
  std::vector<PassingProbabilityTable> throats_tables;
  std::vector<std::string> files;  // all files read, in the order given
  // Shear runs left out because no fine passed through the band (vp* undefined: a static
  // bed below the free-sifting threshold); reported, not fitted.
  std::vector<std::string> runs_without_passes;
};

// Reads every file (any other stage is an Error naming the file and its stage).
FitInputs read_fit_inputs(const std::vector<std::string>& paths);

}  // namespace percola::fit
