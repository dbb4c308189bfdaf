#pragma once
// The Hertz-Mindlin contact law of docs/model.md, "Contact law" (LIGGGHTS `hertz` with
// `tangential history`): Hertz normal spring with viscous damping that returns the
// restitution e exactly in continuous time, a Mindlin tangential spring whose history is
// projected (never rescaled) onto the tangent plane, and the Coulomb test on the spring
// alone (no damping while sliding).
//
// It is written once, as hertz_mindlin_law<Improved, Real>, for a Real that is a double
// (plane contacts, the tracer's fines) or a whole vector of doubles (simd::vdouble, the
// pair kernel in lib/integrate/system.cpp, one contact per lane). Both instantiations do
// the same IEEE operations in the same order, lane by lane, with no branch: the Coulomb
// test computes both outcomes and chooses. The caller provides the geometry (normals,
// overlap), the translational relative velocity and the summed r*omega terms (a plane
// contributes none).
#include <cmath>
#include <type_traits>

#include "core/material.hpp"
#include "core/names.hpp"
#include "core/simd.hpp"

namespace percola {

enum class Integrator { Improved, Classic };
inline constexpr NameTable<Integrator, 2> kIntegratorNames{
    "integrator", {{{Integrator::Improved, "improved"}, {Integrator::Classic, "classic"}}}};
inline std::string integrator_name(Integrator i) { return kIntegratorNames.name(i); }
inline Integrator parse_integrator(const std::string& name) { return kIntegratorNames.parse(name); }

template <class Real>
struct Vec3 {
  Real x{}, y{}, z{};
};
using Vec3d = Vec3<double>;
inline double dot(const Vec3d& a, const Vec3d& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3d cross(const Vec3d& a, const Vec3d& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

// The constants of a pair law in the form the law uses them: k_n = kn sqrt(R* delta),
// S_n = sn sqrt(R* delta), k_t = S_t = kt sqrt(R* delta), gamma_n = damping sqrt(S_n m*),
// gamma_t = gamma_ratio gamma_n (= damping sqrt(S_t m*), since S_t / S_n = 4 G* / Y*).
struct LawFactors {
  double kn = 0, sn = 0, kt = 0;  // (4/3) Y*, 2 Y*, 8 G*
  double damping = 0, friction = 0;
  double gamma_ratio = 0;  // sqrt(4 G* / Y*)
};
inline LawFactors law_factors(const ContactLaw& L) {
  const double ratio = L.youngs_star > 0 ? std::sqrt(4.0 * L.shear_star / L.youngs_star) : 0.0;
  return {(4.0 / 3.0) * L.youngs_star, 2.0 * L.youngs_star, 8.0 * L.shear_star, L.damping, L.friction, ratio};
}

// The lane operations the law needs, for both instantiations.
namespace lane {
template <class Real>
inline Real splat(double x) {
  if constexpr (std::is_same_v<Real, double>)
    return x;
  else
    return simd::vsplat(x);
}
inline double root(double x) { return std::sqrt(x); }
inline double magnitude(double x) { return std::fabs(x); }
inline double choose(bool m, double a, double b) { return m ? a : b; }
inline simd::vdouble root(simd::vdouble x) { return simd::vsqrt(x); }
inline simd::vdouble magnitude(simd::vdouble x) { return simd::vabs(x); }
inline simd::vdouble choose(simd::vmask m, simd::vdouble a, simd::vdouble b) { return simd::vselect(m, a, b); }
}  // namespace lane

template <class Real>
struct LawInput {
  Vec3<Real> n;         // unit normal from j to i at the full step
  Vec3<Real> h;         // unit normal at the half step (improved scheme; unused by classic)
  Real overlap{};       // r_i + r_j - |x_i - x_j| >= 0
  Vec3<Real> v;         // v_i - v_j (half-step velocities, as velocity Verlet has them)
  Vec3<Real> spin;      // r_i omega_i + r_j omega_j
  Real radius_star{}, mass_star{};  // R*, m*
  Real kn{}, sn{}, kt{}, damping{}, friction{}, gamma_ratio{};  // LawFactors
};

template <class Real>
struct LawOutput {
  Vec3<Real> force;     // on i (j gets the opposite)
  Vec3<Real> n_x_ft;    // n x F_t: torque on i is -r_i (n x F_t), on j -r_j (n x F_t)
  Real fn{};            // signed F_n (positive = repulsive)
};

// Evaluates the force for one step of length dt and advances the tangential history
// `xi` (m) in place.
template <bool Improved, class Real>
[[gnu::always_inline]] inline LawOutput<Real> hertz_mindlin_law(const LawInput<Real>& c, double dt,
                                                                 Vec3<Real>& xi) {
  using lane::choose, lane::magnitude, lane::root, lane::splat;
  const Real nx = c.n.x, ny = c.n.y, nz = c.n.z;
  const Real sx = c.spin.x, sy = c.spin.y, sz = c.spin.z;
  const Real sqrt_rd = root(c.radius_star * c.overlap);
  const Real sn = c.sn * sqrt_rd;
  const Real kn = c.kn * sqrt_rd;
  const Real kt = c.kt * sqrt_rd;  // = S_t
  const Real gamma_n = c.damping * root(sn * c.mass_star);
  const Real gamma_t = gamma_n * c.gamma_ratio;  // damping sqrt(S_t m*)
  // Normal: F_n = k_n delta - gamma_n (v_rel . n); the spin term is normal to n.
  const Real vn = c.v.x * nx + c.v.y * ny + c.v.z * nz;
  const Real fn = kn * c.overlap - gamma_n * vn;
  // Tangential relative velocity at the contact point: v_rel = v - (spin x n).
  Real xx = xi.x, xy = xi.y, xz = xi.z;
  Real vtx, vty, vtz;
  const Real vdt = splat<Real>(dt);
  if constexpr (Improved) {
    // Vyas et al. (2025): kinematics in the half-step tangent plane, then the history is
    // carried to the full-step plane before the force is applied.
    const Real hx = c.h.x, hy = c.h.y, hz = c.h.z;
    const Real rx = c.v.x - (sy * hz - sz * hy), ry = c.v.y - (sz * hx - sx * hz),
               rz = c.v.z - (sx * hy - sy * hx);
    const Real vrh = rx * hx + ry * hy + rz * hz;
    const Real thx = rx - vrh * hx, thy = ry - vrh * hy, thz = rz - vrh * hz;
    const Real xh = xx * hx + xy * hy + xz * hz;
    xx = xx - xh * hx + thx * vdt, xy = xy - xh * hy + thy * vdt, xz = xz - xh * hz + thz * vdt;
    const Real xn = xx * nx + xy * ny + xz * nz;
    xx = xx - xn * nx, xy = xy - xn * ny, xz = xz - xn * nz;
    const Real vtn = thx * nx + thy * ny + thz * nz;
    vtx = thx - vtn * nx, vty = thy - vtn * ny, vtz = thz - vtn * nz;
  } else {
    const Real rx = c.v.x - (sy * nz - sz * ny), ry = c.v.y - (sz * nx - sx * nz),
               rz = c.v.z - (sx * ny - sy * nx);
    const Real vrn = rx * nx + ry * ny + rz * nz;
    vtx = rx - vrn * nx, vty = ry - vrn * ny, vtz = rz - vrn * nz;
    xx = xx + vtx * vdt, xy = xy + vty * vdt, xz = xz + vtz * vdt;
    const Real xn = xx * nx + xy * ny + xz * nz;
    xx = xx - xn * nx, xy = xy - xn * ny, xz = xz - xn * nz;
  }
  // Coulomb test on the spring alone; no damping while sliding. Both outcomes, then a
  // choice of values.
  const Real mkt = -kt;
  Real ftx = mkt * xx, fty = mkt * xy, ftz = mkt * xz;
  const Real spring2 = ftx * ftx + fty * fty + ftz * ftz;
  const Real limit = c.friction * magnitude(fn);
  const auto slide = spring2 > limit * limit;
  const Real scale = limit / root(choose(slide, spring2, splat<Real>(1.0)));
  const Real sxx = xx * scale, sxy = xy * scale, sxz = xz * scale;
  const Real slx = mkt * sxx, sly = mkt * sxy, slz = mkt * sxz;
  const Real stx = ftx - gamma_t * vtx, sty = fty - gamma_t * vty, stz = ftz - gamma_t * vtz;
  xi.x = choose(slide, sxx, xx), xi.y = choose(slide, sxy, xy), xi.z = choose(slide, sxz, xz);
  ftx = choose(slide, slx, stx), fty = choose(slide, sly, sty), ftz = choose(slide, slz, stz);
  LawOutput<Real> out;
  out.force = {fn * nx + ftx, fn * ny + fty, fn * nz + ftz};
  out.n_x_ft = {ny * ftz - nz * fty, nz * ftx - nx * ftz, nx * fty - ny * ftx};
  out.fn = fn;
  return out;
}

// The scalar form for one contact (planes, the tracer's fines, tests).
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

inline ContactOutput hertz_mindlin(const ContactInput& c, const LawFactors& law, double dt,
                                   Integrator scheme, Vec3d& xi) {
  LawInput<double> in;
  in.n = c.normal, in.h = c.half_normal, in.overlap = c.overlap, in.v = c.velocity, in.spin = c.spin;
  in.radius_star = c.radius_star, in.mass_star = c.mass_star;
  in.kn = law.kn, in.sn = law.sn, in.kt = law.kt, in.damping = law.damping, in.friction = law.friction;
  in.gamma_ratio = law.gamma_ratio;
  const LawOutput<double> out = scheme == Integrator::Improved ? hertz_mindlin_law<true>(in, dt, xi)
                                                               : hertz_mindlin_law<false>(in, dt, xi);
  return {out.force, out.n_x_ft, out.fn};
}

}  // namespace percola
