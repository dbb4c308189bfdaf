#include "analysis/invariants.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "io/format.hpp"

namespace percola {

namespace {
// The largest load in the scene on one sphere (N): the overburden P0 plus the bed's own
// weight, on the area d^2 of one sphere.
double scene_load(const System& s) {
  const auto& bed = s.material.kind[int(Kind::Bed)];
  const double d = s.box.d;
  const double weight = bed.density * 0.6 * s.params.gravity * s.gap();
  return (std::max(0.0, s.overburden_pressure()) + weight) * d * d;
}

// Hertz: F = (4/3) Y* sqrt(R*) delta^(3/2), solved for delta.
double hertz_overlap(double load, double ystar, double rstar) {
  return std::pow(3 * load / (4 * ystar * std::sqrt(rstar)), 2.0 / 3.0);
}
}  // namespace

double default_overlap_bound(const System& s) {
  const auto& bed = s.material.kind[int(Kind::Bed)];
  const double r = 0.5 * s.box.d;
  const double ystar = bed.youngs_modulus / (2 * (1 - bed.poisson * bed.poisson));
  return std::max(0.1, 10 * hertz_overlap(scene_load(s), ystar, r / 2) / r);
}

double default_fine_overlap_bound(const System& s, double fine_radius) {
  const auto& bed = s.material.kind[int(Kind::Bed)];
  const auto& fine = s.material.kind[int(Kind::Fine)];
  const double r = 0.5 * s.box.d;
  const double ystar = 1.0 / ((1 - bed.poisson * bed.poisson) / bed.youngs_modulus +
                              (1 - fine.poisson * fine.poisson) / fine.youngs_modulus);
  const double rstar = r * fine_radius / (r + fine_radius);
  const double ratio = 10 * hertz_overlap(scene_load(s), ystar, rstar) / fine_radius;
  return std::max(default_overlap_bound(s), std::min(kFineOverlapCap, ratio));
}

InvariantGuard::InvariantGuard(const System& s, const InvariantOptions& o) : o_(o) {
  bound_ = o.overlap_bound > 0 ? o.overlap_bound : default_overlap_bound(s);
  explicit_bound_ = o.overlap_bound > 0;
  double m = 0;
  std::size_t n = 0;
  for (std::size_t k = 0; k < s.particles.size(); ++k)
    if (s.particles.kind_of(k) == Kind::Bed) m += s.particles.mass[k], ++n;
  energy_scale_ = m * s.params.gravity * s.box.d;
  last_check_ = s.step_count;
}

double InvariantGuard::fine_bound(const System& s, double fine_radius) {
  if (fine_radius != fine_radius_) fine_radius_ = fine_radius, fine_bound_ = default_fine_overlap_bound(s, fine_radius);
  return fine_bound_;
}

namespace {
std::string where(const System& s, std::size_t k) {
  const auto& p = s.particles;
  std::ostringstream o;
  o.precision(6);
  o << kind_name(p.kind_of(k)) << " particle id " << p.id[k] << " at (" << p.x[k] << ", " << p.y[k] << ", "
    << p.z[k] << ") m";
  return o.str();
}
}  // namespace

void InvariantGuard::check(const System& s, bool force) {
  const auto& p = s.particles;
  auto at = [&] { return " at step " + std::to_string(s.step_count) + " (t = " + std::to_string(s.time) + " s)"; };
  // The overlap bound every step: the force loop already keeps the largest ratio.
  if (s.stats.last_max_overlap_ratio > bound_ || !std::isfinite(s.stats.last_max_overlap_ratio)) {
    // Find the pair furthest beyond its own bound (a fine's contacts have theirs, see the
    // header) to name it; the scan runs only when some overlap exceeds the bed's bound.
    const auto& P = s.pairs();
    double worst = 0, worst_excess = 0, worst_bound = bound_;
    std::size_t a = 0, b = 0;
    for (std::size_t q = 0; q < P.size(); ++q) {
      const auto i = P.i[q], j = P.j[q];
      const double dx = p.x[i] - p.x[j] + P.shift_x[q], dy = p.y[i] - p.y[j], dz = p.z[i] - p.z[j] + P.shift_z[q];
      const double rmin = std::min(p.radius[i], p.radius[j]);
      const double ov = (p.radius[i] + p.radius[j] - std::sqrt(dx * dx + dy * dy + dz * dz)) / rmin;
      if (!(ov > bound_) && std::isfinite(ov)) continue;
      const bool fine = p.kind_of(i) == Kind::Fine || p.kind_of(j) == Kind::Fine;
      const double pair_bound = fine && !explicit_bound_ ? fine_bound(s, rmin) : bound_;
      const double excess = std::isfinite(ov) ? ov / pair_bound : INFINITY;
      if (excess > worst_excess) worst_excess = excess, worst = ov, worst_bound = pair_bound, a = i, b = j;
    }
    // Every pair within its own bound (a loaded fine in two-way coupling): go on. A plane
    // contact (no pair) beyond the bed's bound, or a non-finite ratio, stops the run.
    const bool plane = worst_excess == 0;
    if (plane || worst_excess > 1 || !std::isfinite(s.stats.last_max_overlap_ratio)) {
      char buf[96];
      std::snprintf(buf, sizeof buf, "overlap %.3g of the smaller radius exceeds the bound %.3g",
                    plane ? s.stats.last_max_overlap_ratio : worst, plane ? bound_ : worst_bound);
      std::string who = plane ? " at a wall plane" : " between " + where(s, a) + " and " + where(s, b);
      throw InvariantViolation(std::string(buf) + who + at() +
                               "; likely causes: a timestep too large for the stiffness, or an overburden pressure too "
                               "large for the particles' Young's modulus (raise --overlap-bound only if the physics demands it)");
    }
  }
  if (!force && s.step_count - last_check_ < o_.every) return;
  last_check_ = s.step_count;
  // Finite state.
  for (std::size_t k = 0; k < p.size(); ++k) {
    const double v[] = {p.x[k], p.y[k], p.z[k], p.vx[k], p.vy[k], p.vz[k], p.wx[k], p.wy[k], p.wz[k], p.fx[k], p.fy[k], p.fz[k]};
    for (double x : v)
      if (!std::isfinite(x))
        throw InvariantViolation("non-finite state of " + where(s, k) + at() +
                                 "; likely cause: the timestep is too large for the contact stiffness (lower --dt-fraction)");
  }
  if (!std::isfinite(s.top.y) || !std::isfinite(s.top.vy))
    throw InvariantViolation("non-finite top-wall state" + at() + "; likely cause: the timestep is too large");
  // No escape from the gap.
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (!is_integrated(p.kind_of(k))) continue;
    if (p.y[k] < s.box.y_bottom - p.radius[k] || p.y[k] > s.top.y + p.radius[k])
      throw InvariantViolation(where(s, k) + " has left the gap between the walls (y_bottom " +
                               io::number(s.box.y_bottom) + ", top " + io::number(s.top.y) + " m)" + at() +
                               "; likely cause: it tunnelled through a wall plane (timestep too large for its speed)");
  }
  // Energy sanity in an undriven scene.
  if (o_.check_energy) {
    // The top wall's kinetic and potential energy, and the work potential of its applied load.
    const auto& t = s.top;
    const double e = s.total_energy() + t.mass * (0.5 * (t.vx * t.vx + t.vy * t.vy + t.vz * t.vz) + s.params.gravity * t.y) +
                     t.applied_force * t.y;
    if (!have_energy_ || e < lowest_energy_) lowest_energy_ = e, have_energy_ = true;
    // Allowed: a small fraction of N m g d, plus the bounded oscillation of velocity
    // Verlet's energy about its shadow energy, a fraction of order (omega dt)^2 of the
    // energy stored in the springs (large under a load on soft particles). An instability
    // grows exponentially and passes both within a few steps.
    largest_elastic_ = std::max(largest_elastic_, s.elastic_energy());
    const double allowed = o_.energy_tolerance * energy_scale_ + kVerletEnergyFraction * largest_elastic_;
    if (e - lowest_energy_ > allowed)
      throw InvariantViolation("the total energy of an undriven scene grew by " + io::number((e - lowest_energy_) / energy_scale_) +
                               " N m g d" + at() + "; likely cause: the timestep is too large for the contact stiffness");
  }
}

}  // namespace percola

#include "state/checkpoint.hpp"

namespace percola {

std::string write_diagnostic(const std::string& out, const System& s, const std::string& stage,
                             const std::string& config) {
  std::string path = out;
  if (path.size() > 3 && path.substr(path.size() - 3) == ".h5") path.resize(path.size() - 3);
  path += ".diagnostic.h5";
  write_checkpoint(path, s, stage + "-diagnostic", config);
  return path;
}

}  // namespace percola
