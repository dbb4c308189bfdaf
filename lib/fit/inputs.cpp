#include "fit/inputs.hpp"

#include <cmath>
#include <sstream>

#include "core/error.hpp"
#include "percolation/measurement.hpp"
#include "io/hdf5_file.hpp"
#include "io/provenance.hpp"

namespace percola::fit {
namespace {

double finite_attr(const h5::File& file, const std::string& object, const std::string& name) {
  const double value = file.attr_double(object, name);
  if (!std::isfinite(value))
    throw Error(file.path() + ": " + object + ":" + name + " is " +
                (std::isnan(value) ? "NaN" : "infinite") + "; percola-fit needs a finite value");
  return value;
}

double positive_attr(const h5::File& file, const std::string& object, const std::string& name) {
  const double value = finite_attr(file, object, name);
  if (!(value > 0)) throw Error(file.path() + ": " + object + ":" + name + " must be positive");
  return value;
}

// Agreement of a stored scaled quantity with the one its SI attributes define.
void check_consistent(const h5::File& file, const std::string& scaled_name, double stored,
                      double expected) {
  const double tolerance = 1e-6 * std::max(std::abs(expected), std::abs(stored)) + 1e-12;
  if (std::abs(stored - expected) > tolerance) {
    std::ostringstream msg;
    msg.precision(10);
    msg << file.path() << ": /summary:" << scaled_name << " = " << stored
        << " disagrees with its SI attributes, which give " << expected;
    throw Error(msg.str());
  }
}

// The rule of docs/model.md, "Measurements" (and scripts/report.py, uses_depth_slope): a
// sheared run whose passes outlast it, with a finite mean-depth slope and error in /summary.
bool uses_depth_slope(const h5::File& file) {
  const std::string s = "/summary";
  for (const char* name : {"gamma_dot", "n_passes", "n_inserted", "v_depth_star", "v_depth_star_stderr"})
    if (!file.has_attr(s, name)) return false;
  const std::int64_t passes = file.attr_int(s, "n_passes");
  const double inserted = static_cast<double>(file.attr_int(s, "n_inserted"));
  const double slope = file.attr_double(s, "v_depth_star");
  const double error = file.attr_double(s, "v_depth_star_stderr");
  return file.attr_double(s, "gamma_dot") > 0 && passes >= 0 &&
         passes < percolation::kPrecisionMinPasses && static_cast<double>(passes) < 0.5 * inserted &&
         std::isfinite(slope) && std::isfinite(error) && error > 0;
}

std::string file_stage(const h5::File& file) {
  io::check_format(file);
  return file.attr_string("/", "stage");
}

ShearPoint shear_point_from(const h5::File& file) {
  const std::string s = "/summary";
  if (!file.exists(s)) throw Error(file.path() + ": no /summary group");
  ShearPoint p;
  p.source = file.path();
  p.size_ratio = positive_attr(file, s, "R");
  p.d = positive_attr(file, s, "d");
  p.g = positive_attr(file, s, "g");
  p.restitution_bed_fine = finite_attr(file, s, "restitution_bed_fine");
  p.fine_density = positive_attr(file, s, "fine_density");
  p.coupling = file.attr_string(s, "coupling");
  p.gamma_dot = finite_attr(file, s, "gamma_dot");
  if (p.gamma_dot < 0) throw Error(file.path() + ": /summary:gamma_dot is negative");
  p.gamma_dot_star = finite_attr(file, s, "gamma_dot_star");
  p.drift_from_depth_slope = uses_depth_slope(file);
  const char* drift = p.drift_from_depth_slope ? "v_depth_star" : "v_p_star";
  p.v_p_star = finite_attr(file, s, drift);
  p.v_p_star_stderr = finite_attr(file, s, std::string(drift) + "_stderr");
  p.v_rms_star = finite_attr(file, s, "v_rms_star");
  p.v_rms_star_stderr = finite_attr(file, s, "v_rms_star_stderr");
  p.n_passes = file.attr_int(s, "n_passes");
  p.phi = finite_attr(file, s, "phi");
  p.P0 = finite_attr(file, s, "P0");
  if (p.v_p_star_stderr < 0 || p.v_rms_star_stderr < 0)
    throw Error(file.path() + ": a standard error in /summary is negative");

  const double velocity_scale = std::sqrt(p.g * p.d);
  check_consistent(file, "gamma_dot_star", p.gamma_dot_star, p.gamma_dot * std::sqrt(p.d / p.g));
  if (p.drift_from_depth_slope)
    check_consistent(file, "v_depth_star", p.v_p_star, -finite_attr(file, s, "v_depth") / velocity_scale);
  else
    check_consistent(file, "v_p_star", p.v_p_star, -finite_attr(file, s, "v_p") / velocity_scale);
  check_consistent(file, "v_rms_star", p.v_rms_star,
                   finite_attr(file, s, "v_rms") / velocity_scale);
  return p;
}

PassingProbabilityTable passing_probability_from(const h5::File& file) {
  PassingProbabilityTable t;
  t.source = file.path();
  t.d = positive_attr(file, "/summary", "d");
  t.free_sifting_threshold = finite_attr(file, "/summary", "R_t");
  t.n_facets = file.attr_int("/summary", "n_facets");
  t.size_ratio = file.read_doubles("/P_p/R");
  t.passing_probability = file.read_doubles("/P_p/value");
  if (t.size_ratio.empty()) throw Error(file.path() + ": /P_p/R is empty");
  if (t.size_ratio.size() != t.passing_probability.size())
    throw Error(file.path() + ": /P_p/R and /P_p/value differ in length");
  for (std::size_t i = 0; i < t.size_ratio.size(); ++i) {
    const double R = t.size_ratio[i], pp = t.passing_probability[i];
    if (!std::isfinite(R) || !std::isfinite(pp))
      throw Error(file.path() + ": /P_p holds a NaN or infinite value (entry " + std::to_string(i) +
                  ")");
    if (pp < 0 || pp > 1)
      throw Error(file.path() + ": /P_p/value entry " + std::to_string(i) + " is outside [0, 1]");
    if (i > 0 && !(R > t.size_ratio[i - 1]))
      throw Error(file.path() + ": /P_p/R is not strictly increasing");
  }
  return t;
}

}  // namespace

double PassingProbabilityTable::at(double R) const {
  const auto& x = size_ratio;
  // A relative slack of 1e-9 so that an R written as 6.5 in two files still matches.
  const double slack = 1e-9 * std::abs(R);
  if (x.empty() || R < x.front() - slack || R > x.back() + slack) {
    std::ostringstream msg;
    msg << source << ": R = " << R << " is outside the R range of its P_p table";
    if (!x.empty()) msg << " [" << x.front() << ", " << x.back() << "]";
    msg << "; rerun percola-throats with this R";
    throw Error(msg.str());
  }
  if (R <= x.front()) return passing_probability.front();
  if (R >= x.back()) return passing_probability.back();
  std::size_t hi = 1;
  while (x[hi] < R) ++hi;
  const double w = (R - x[hi - 1]) / (x[hi] - x[hi - 1]);
  return (1 - w) * passing_probability[hi - 1] + w * passing_probability[hi];
}

ShearPoint read_shear_point(const std::string& path) {
  const auto file = h5::File::open(path);
  if (file_stage(file) != "shear") throw Error(path + " is not a shear-stage output");
  return shear_point_from(file);
}

PassingProbabilityTable read_passing_probability(const std::string& path) {
  const auto file = h5::File::open(path);
  if (file_stage(file) != "throats") throw Error(path + " is not a throats-stage output");
  return passing_probability_from(file);
}

FitInputs read_fit_inputs(const std::vector<std::string>& paths) {
  FitInputs inputs;
  for (const auto& path : paths) {
    const auto file = h5::File::open(path);
    const std::string stage = file_stage(file);
    if (stage == "shear" && file.exists("/summary") && file.has_attr("/summary", "n_passes") &&
        file.attr_int("/summary", "n_passes") == 0 && !uses_depth_slope(file))
      inputs.runs_without_passes.push_back(path);
    else if (stage == "shear")
      inputs.shear_points.push_back(shear_point_from(file));
    else if (stage == "throats")
      inputs.throats_tables.push_back(passing_probability_from(file));
    else
      throw Error(path + " is a '" + stage +
                  "' stage output; percola-fit reads shear and throats outputs");
    inputs.files.push_back(path);
  }
  return inputs;
}

}  // namespace percola::fit
