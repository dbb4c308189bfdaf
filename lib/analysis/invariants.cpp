#include "analysis/invariants.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace percola {

double default_overlap_bound(const System& s) {
  const auto& bed = s.material.kind[int(Kind::Bed)];
  const double d = s.box.d, r = 0.5 * d;
  const double weight = bed.density * 0.6 * s.params.gravity * s.gap();
  const double load = (std::max(0.0, s.overburden_pressure()) + weight) * d * d;  // N on one sphere
  const double ystar = bed.youngs_modulus / (2 * (1 - bed.poisson * bed.poisson));
  const double rstar = r / 2;
  // Hertz: F = (4/3) Y* sqrt(R*) delta^(3/2).
  const double delta = std::pow(3 * load / (4 * ystar * std::sqrt(rstar)), 2.0 / 3.0);
  return std::max(0.1, 10 * delta / r);
}

InvariantGuard::InvariantGuard(const System& s, const InvariantOptions& o) : o_(o) {
  bound_ = o.overlap_bound > 0 ? o.overlap_bound : default_overlap_bound(s);
  double m = 0;
  std::size_t n = 0;
  for (std::size_t k = 0; k < s.particles.size(); ++k)
    if (s.particles.kind_of(k) == Kind::Bed) m += s.particles.mass[k], ++n;
  energy_scale_ = m * s.params.gravity * s.box.d;
  last_check_ = s.step_count;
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
    // Find the worst pair to name it.
    const auto& P = s.pairs();
    double worst = 0;
    std::size_t a = 0, b = 0;
    for (std::size_t q = 0; q < P.size(); ++q) {
      const auto i = P.i[q], j = P.j[q];
      const double dx = p.x[i] - p.x[j] + P.shift_x[q], dy = p.y[i] - p.y[j], dz = p.z[i] - p.z[j] + P.shift_z[q];
      const double ov = (p.radius[i] + p.radius[j] - std::sqrt(dx * dx + dy * dy + dz * dz)) / std::min(p.radius[i], p.radius[j]);
      if (ov > worst) worst = ov, a = i, b = j;
    }
    char buf[96];
    std::snprintf(buf, sizeof buf, "overlap %.3g of the smaller radius exceeds the bound %.3g", s.stats.last_max_overlap_ratio, bound_);
    std::string who = worst > 0 ? " between " + where(s, a) + " and " + where(s, b) : " at a wall plane";
    throw InvariantViolation(std::string(buf) + who + at() +
                             "; likely causes: a timestep too large for the stiffness, or an overburden pressure too "
                             "large for the particles' Young's modulus (raise --overlap-bound only if the physics demands it)");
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
                               std::to_string(s.box.y_bottom) + ", top " + std::to_string(s.top.y) + " m)" + at() +
                               "; likely cause: it tunnelled through a wall plane (timestep too large for its speed)");
  }
  // Energy sanity in an undriven scene.
  if (o_.check_energy) {
    // The top wall's kinetic and potential energy, and the work potential of its applied load.
    const auto& t = s.top;
    const double e = s.total_energy() + t.mass * (0.5 * (t.vx * t.vx + t.vy * t.vy + t.vz * t.vz) + s.params.gravity * t.y) +
                     t.applied_force * t.y;
    if (!have_energy_ || e < lowest_energy_) lowest_energy_ = e, have_energy_ = true;
    if (e - lowest_energy_ > o_.energy_tolerance * energy_scale_)
      throw InvariantViolation("the total energy of an undriven scene grew by " + std::to_string((e - lowest_energy_) / energy_scale_) +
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
