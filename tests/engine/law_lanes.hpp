#pragma once
// The contact law as the pair kernel evaluates it: hertz_mindlin_law on whole vectors
// (simd::vdouble), for tests that compare it with the scalar instantiation.
#include <array>

#include "contact/hertz_mindlin.hpp"

namespace percola::test {

// Contacts c[l] in lane l of one vector evaluation; the histories xi[l] advance in place.
inline std::array<ContactOutput, simd::kVec> hertz_mindlin_lanes(const std::array<ContactInput, simd::kVec>& c,
                                                                   const std::array<LawFactors, simd::kVec>& f,
                                                                   double dt, Integrator scheme,
                                                                   std::array<Vec3d, simd::kVec>& xi) {
  using simd::vdouble;
  LawInput<vdouble> in;
  Vec3<vdouble> h;
  for (int l = 0; l < simd::kVec; ++l) {
    in.n.x[l] = c[l].normal.x, in.n.y[l] = c[l].normal.y, in.n.z[l] = c[l].normal.z;
    in.h.x[l] = c[l].half_normal.x, in.h.y[l] = c[l].half_normal.y, in.h.z[l] = c[l].half_normal.z;
    in.overlap[l] = c[l].overlap;
    in.v.x[l] = c[l].velocity.x, in.v.y[l] = c[l].velocity.y, in.v.z[l] = c[l].velocity.z;
    in.spin.x[l] = c[l].spin.x, in.spin.y[l] = c[l].spin.y, in.spin.z[l] = c[l].spin.z;
    in.radius_star[l] = c[l].radius_star, in.mass_star[l] = c[l].mass_star;
    in.kn[l] = f[l].kn, in.sn[l] = f[l].sn, in.kt[l] = f[l].kt, in.damping[l] = f[l].damping;
    in.friction[l] = f[l].friction, in.gamma_ratio[l] = f[l].gamma_ratio;
    h.x[l] = xi[l].x, h.y[l] = xi[l].y, h.z[l] = xi[l].z;
  }
  const LawOutput<vdouble> out = scheme == Integrator::Improved ? hertz_mindlin_law<true>(in, dt, h)
                                                                : hertz_mindlin_law<false>(in, dt, h);
  std::array<ContactOutput, simd::kVec> r;
  for (int l = 0; l < simd::kVec; ++l) {
    xi[l] = {h.x[l], h.y[l], h.z[l]};
    r[l].force = {out.force.x[l], out.force.y[l], out.force.z[l]};
    r[l].normal_x_tangential = {out.n_x_ft.x[l], out.n_x_ft.y[l], out.n_x_ft.z[l]};
    r[l].normal_force = out.fn[l];
  }
  return r;
}

// One contact in every lane; lane 0's result.
inline ContactOutput hertz_mindlin_lanes(const ContactInput& c, const LawFactors& f, double dt, Integrator scheme,
                                         Vec3d& xi) {
  std::array<ContactInput, simd::kVec> cs;
  std::array<LawFactors, simd::kVec> fs;
  std::array<Vec3d, simd::kVec> xs;
  cs.fill(c), fs.fill(f), xs.fill(xi);
  const auto r = hertz_mindlin_lanes(cs, fs, dt, scheme, xs);
  xi = xs[0];
  return r[0];
}

}  // namespace percola::test
