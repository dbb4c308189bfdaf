#pragma once
// The Hertz-Mindlin contact law of docs/model.md, "Contact law" (LIGGGHTS `hertz` with
// `tangential history`): Hertz normal spring with viscous damping that returns the
// restitution e exactly in continuous time, a Mindlin tangential spring whose history is
// projected (never rescaled) onto the tangent plane, and the Coulomb test on the spring
// alone (no damping while sliding).
//
// The same function serves sphere-sphere and sphere-plane contacts: the caller provides
// the geometry (normal, overlap), the translational relative velocity and the summed
// r*omega terms (a plane contributes none).
#include <cmath>

#include "core/material.hpp"

namespace percola {

enum class Integrator { Improved, Classic };

struct Vec3d {
  double x = 0, y = 0, z = 0;
};
inline double dot(const Vec3d& a, const Vec3d& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3d cross(const Vec3d& a, const Vec3d& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

struct ContactInput {
  Vec3d normal;         // unit normal from j to i at the full step
  Vec3d half_normal;    // unit normal at the half step (improved scheme); = normal for planes
  double overlap = 0;   // r_i + r_j - |x_i - x_j| > 0
  Vec3d velocity;       // v_i - v_j (half-step velocities, as velocity Verlet has them)
  Vec3d spin;           // r_i omega_i + r_j omega_j
  double radius_star = 0;  // R*
  double mass_star = 0;    // m*
};

struct ContactOutput {
  Vec3d force;          // on i (j gets the opposite)
  Vec3d normal_x_tangential;  // n x F_t: torque on i is -r_i (n x F_t), on j -r_j (n x F_t)
  double normal_force = 0;    // signed F_n (positive = repulsive)
};

// Evaluates the force for one step of length dt and advances the tangential history
// `xi` (m) in place.
inline ContactOutput hertz_mindlin(const ContactInput& c, const ContactLaw& law, double dt,
                                   Integrator scheme, Vec3d& xi) {
  const Vec3d& n = c.normal;
  const double sqrt_rd = std::sqrt(c.radius_star * c.overlap);
  const double sn = 2.0 * law.youngs_star * sqrt_rd;
  const double st = 8.0 * law.shear_star * sqrt_rd;
  const double kn = (4.0 / 3.0) * law.youngs_star * sqrt_rd;
  const double kt = st;
  const double gamma_n = law.damping * std::sqrt(sn * c.mass_star);
  const double gamma_t = law.damping * std::sqrt(st * c.mass_star);

  // Normal: F_n = k_n delta - gamma_n (v_rel . n); the spin term is normal to n.
  const double vn = dot(c.velocity, n);
  const double fn = kn * c.overlap - gamma_n * vn;

  // Tangential relative velocity at the contact point: v_rel = v - (spin x n).
  Vec3d vt;
  if (scheme == Integrator::Improved) {
    // Vyas et al. (2025): kinematics in the half-step tangent plane, then the history is
    // carried to the full-step plane before the force is applied.
    const Vec3d& h = c.half_normal;
    const Vec3d sxh = cross(c.spin, h);
    Vec3d vr{c.velocity.x - sxh.x, c.velocity.y - sxh.y, c.velocity.z - sxh.z};
    const double vrh = dot(vr, h);
    Vec3d vth{vr.x - vrh * h.x, vr.y - vrh * h.y, vr.z - vrh * h.z};
    const double xh = dot(xi, h);
    xi = {xi.x - xh * h.x + vth.x * dt, xi.y - xh * h.y + vth.y * dt, xi.z - xh * h.z + vth.z * dt};
    const double xn = dot(xi, n);
    xi = {xi.x - xn * n.x, xi.y - xn * n.y, xi.z - xn * n.z};
    const double vtn = dot(vth, n);
    vt = {vth.x - vtn * n.x, vth.y - vtn * n.y, vth.z - vtn * n.z};
  } else {
    const Vec3d sxn = cross(c.spin, n);
    Vec3d vr{c.velocity.x - sxn.x, c.velocity.y - sxn.y, c.velocity.z - sxn.z};
    const double vrn = dot(vr, n);
    vt = {vr.x - vrn * n.x, vr.y - vrn * n.y, vr.z - vrn * n.z};
    xi = {xi.x + vt.x * dt, xi.y + vt.y * dt, xi.z + vt.z * dt};
    const double xn = dot(xi, n);
    xi = {xi.x - xn * n.x, xi.y - xn * n.y, xi.z - xn * n.z};
  }

  // Coulomb test on the spring alone.
  Vec3d ft{-kt * xi.x, -kt * xi.y, -kt * xi.z};
  const double spring2 = dot(ft, ft);
  const double limit = law.friction * std::fabs(fn);
  if (spring2 > limit * limit) {
    const double scale = limit / std::sqrt(spring2);
    xi = {xi.x * scale, xi.y * scale, xi.z * scale};
    ft = {-kt * xi.x, -kt * xi.y, -kt * xi.z};
  } else {
    ft = {ft.x - gamma_t * vt.x, ft.y - gamma_t * vt.y, ft.z - gamma_t * vt.z};
  }

  ContactOutput out;
  out.force = {fn * n.x + ft.x, fn * n.y + ft.y, fn * n.z + ft.z};
  out.normal_x_tangential = cross(n, ft);
  out.normal_force = fn;
  return out;
}

}  // namespace percola
