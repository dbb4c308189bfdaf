#pragma once
// The pair kernel of System's force evaluation (lib/integrate/forces.cpp): the contact law on
// whole vectors of pairs, with the pairs' loads, stores and running sums. Included by
// forces.cpp only.
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "contact/hertz_mindlin.hpp"
#include "core/simd.hpp"
#include "neighbour/pair_table.hpp"

namespace percola::kernel {

// The pair kernel. The contact law is evaluated on whole vectors of kVec pairs (GCC vector
// extensions: the operations of scalar code, kVec pairs at a time, no branches). Each
// vector's particles are loaded from the packed copies in cell order (one or two cache
// lines per particle) and transposed into lanes; a thread's last vector is padded with a
// pair that cannot touch, so every pair goes through the same vector code wherever a
// thread's range begins: 1 and 2 threads stay bit-identical. The law is
// hertz_mindlin_law() of lib/contact/hertz_mindlin.hpp, instantiated on whole vectors, the
// one that planes and the tracer use on doubles; this kernel adds the geometry (one
// reciprocal for the unit normals) and sets pairs out of contact to zero force and zero
// history.
using namespace simd;

// Four consecutive doubles of each lane's record (at `offset` doubles into a record of
// `stride` doubles), as four vectors.
inline void load_columns(const double* base, std::size_t stride, const std::uint32_t* slot,
                         vdouble& c0, vdouble& c1, vdouble& c2, vdouble& c3) {
#if defined(__AVX__)
  c0 = vload(base + stride * slot[0]), c1 = vload(base + stride * slot[1]);
  c2 = vload(base + stride * slot[2]), c3 = vload(base + stride * slot[3]);
  transpose(c0, c1, c2, c3);
#else
  for (int l = 0; l < kVec; ++l) {
    const double* r = base + stride * slot[l];
    c0[l] = r[0], c1[l] = r[1], c2[l] = r[2], c3[l] = r[3];
  }
#endif
}

struct PairIn {
  vdouble dx, dy, dz, vx, vy, vz, sx, sy, sz, reach, rmin, rstar, mstar;
  vdouble kn, sn, kt, damping, mu, gamma_ratio, xx, xy, xz;
};
struct PairOut {
  vdouble xx, xy, xz, fx, fy, fz, cx, cy, cz, overlap;
  vmask touch;
};

template <bool Improved>
[[gnu::always_inline]] inline PairOut contact_law(const PairIn& in, double dt) {
  const vdouble zero = vsplat(0.0);
  const vdouble dx = in.dx, dy = in.dy, dz = in.dz, vx = in.vx, vy = in.vy, vz = in.vz;
  const vdouble reach = in.reach;
  const vdouble r2 = dx * dx + dy * dy + dz * dz;
  const vmask touch = r2 < reach * reach;
  const vdouble dist = vsqrt(r2);
  const vdouble inv_dist = vsplat(1.0) / dist;
  LawInput<vdouble> c;
  c.n = {dx * inv_dist, dy * inv_dist, dz * inv_dist};
  const vdouble overlap = reach - dist;
  c.overlap = vselect(touch, overlap, zero);  // keeps the lanes out of contact finite
  if constexpr (Improved) {
    const vdouble hdt = vsplat(0.5 * dt);
    const vdouble hx0 = dx - hdt * vx, hy0 = dy - hdt * vy, hz0 = dz - hdt * vz;
    const vdouble inv_hl = vsplat(1.0) / vsqrt(hx0 * hx0 + hy0 * hy0 + hz0 * hz0);
    c.h = {hx0 * inv_hl, hy0 * inv_hl, hz0 * inv_hl};
  }
  c.v = {vx, vy, vz};
  c.spin = {in.sx, in.sy, in.sz};
  c.radius_star = in.rstar, c.mass_star = in.mstar;
  c.kn = in.kn, c.sn = in.sn, c.kt = in.kt, c.damping = in.damping, c.friction = in.mu;
  c.gamma_ratio = in.gamma_ratio;
  Vec3<vdouble> xi{in.xx, in.xy, in.xz};
  const LawOutput<vdouble> law = hertz_mindlin_law<Improved>(c, dt, xi);
  PairOut out;
  out.touch = touch;
  out.xx = vselect(touch, xi.x, zero), out.xy = vselect(touch, xi.y, zero), out.xz = vselect(touch, xi.z, zero);
  out.fx = vselect(touch, law.force.x, zero);
  out.fy = vselect(touch, law.force.y, zero);
  out.fz = vselect(touch, law.force.z, zero);
  out.cx = vselect(touch, law.n_x_ft.x, zero);
  out.cy = vselect(touch, law.n_x_ft.y, zero);
  out.cz = vselect(touch, law.n_x_ft.z, zero);
  out.overlap = vselect(touch, overlap, zero);
  return out;
}

// Lane l's contact flag (bit l of `touch`) as byte l of dst, for the kVec lanes.
inline void store_touching(std::uint8_t* dst, unsigned touch) {
  if constexpr (kVec == 4) {
    // Byte l of entry b is bit l of b.
    static constexpr std::uint32_t kBytes[16] = {
        0x00000000, 0x00000001, 0x00000100, 0x00000101, 0x00010000, 0x00010001, 0x00010100, 0x00010101,
        0x01000000, 0x01000001, 0x01000100, 0x01000101, 0x01010000, 0x01010001, 0x01010100, 0x01010101};
    std::uint32_t w = kBytes[touch & 15u];
    if constexpr (std::endian::native == std::endian::big) w = __builtin_bswap32(w);
    std::memcpy(dst, &w, 4);
  } else {
    for (int l = 0; l < kVec; ++l) dst[l] = (touch >> l) & 1u;
  }
}

// With `sums`, each pair in contact adds its force and torques at once to the sums of
// those of its two slots that this thread owns (bits 0 and 1 of `owned[pair]` for its i
// and j slots when `Shared`; every slot otherwise), in list order, and writes its
// PairForce for the gather where a slot is another thread's; without `sums`, every pair
// writes its PairForce. A slot's owner is the thread whose range holds the slot's first
// pair, and the gather adds the later threads' terms after the owner's, in list order: a
// particle's sum has the same terms in the same order, with the same operations
// (std::fma), for any number of threads, so the forces are bit-identical. Pairs out of
// contact, whose terms are zeros, are left out (a sum that starts at +0 is changed by no
// zero term).
// (Inlined: the threads' instantiation, called apart, ran 3 % slower.)
template <bool Improved, bool Shared, class Law, class Position, class Motion, class Sum>
[[gnu::always_inline]] inline void pair_forces(PairTable& P, const Position* pos, const Motion* mot,
                                               std::uint32_t dummy, const Law* laws, double dt,
                                               std::size_t q0, std::size_t q1, double& max_ratio,
                                               Sum* sums, const std::uint8_t* owned) {
  static_assert(sizeof(Position) == 4 * sizeof(double) && sizeof(Motion) == 8 * sizeof(double));
  const double* pos_base = &pos[0].x;
  const double* mot_base = &mot[0].vx;
  vdouble worst = vsplat(0.0);
  for (std::size_t q = q0; q < q1; q += kVec) {
    const int lanes = q1 - q < std::size_t(kVec) ? int(q1 - q) : kVec;
    const bool full = lanes == kVec;
    std::uint32_t sa[kVec], sb[kVec];
    PairIn in;
    if (full) {
      std::memcpy(sa, P.slot_i.data() + q, sizeof sa);
      std::memcpy(sb, P.slot_j.data() + q, sizeof sb);
      in.dx = vload(P.shift_x.data() + q), in.dz = vload(P.shift_z.data() + q);
    } else {
      // The padding lanes: two particles one metre apart, of radius 0.
      in.dx = in.dz = vsplat(0.0);
      for (int l = 0; l < kVec; ++l) {
        const bool real = l < lanes;
        sa[l] = real ? P.slot_i[q + l] : dummy;
        sb[l] = real ? P.slot_j[q + l] : dummy + 1;
        if (real) in.dx[l] = P.shift_x[q + l], in.dz[l] = P.shift_z[q + l];
      }
    }
    vdouble xa, ya, za, ra, xb, yb, zb, rb;
    load_columns(pos_base, 4, sa, xa, ya, za, ra);
    load_columns(pos_base, 4, sb, xb, yb, zb, rb);
    in.dx = xa - xb + in.dx;
    in.dy = ya - yb;
    in.dz = za - zb + in.dz;
    in.reach = ra + rb;
    // No lane in contact: the law's outputs are zero force and zero history, as
    // contact_law() gives them.
    if (bits(in.dx * in.dx + in.dy * in.dy + in.dz * in.dz < in.reach * in.reach) == 0) {
      // (The gather reads no record of a pair out of contact, so none is written.)
      if (full) {
        const vdouble zero = vsplat(0.0);
        vstore(P.xi_x.data() + q, zero), vstore(P.xi_y.data() + q, zero), vstore(P.xi_z.data() + q, zero);
        std::memset(P.touching.data() + q, 0, kVec);
      } else {
        for (int l = 0; l < lanes; ++l) {
          P.xi_x[q + l] = P.xi_y[q + l] = P.xi_z[q + l] = 0;
          P.touching[q + l] = 0;
        }
      }
      continue;
    }
    if (full) {
      in.rstar = vload(P.radius_star.data() + q), in.mstar = vload(P.mass_star.data() + q);
      in.xx = vload(P.xi_x.data() + q), in.xy = vload(P.xi_y.data() + q), in.xz = vload(P.xi_z.data() + q);
    } else {
      in.rstar = in.mstar = in.xx = in.xy = in.xz = vsplat(0.0);
      for (int l = 0; l < lanes; ++l) {
        in.rstar[l] = P.radius_star[q + l], in.mstar[l] = P.mass_star[q + l];
        in.xx[l] = P.xi_x[q + l], in.xy[l] = P.xi_y[q + l], in.xz[l] = P.xi_z[q + l];
      }
    }
    // Law constants: one law for the whole vector (the common case) or lane by lane.
    std::uint8_t lw[kVec];
    for (int l = 0; l < kVec; ++l) lw[l] = l < lanes ? P.law[q + l] : P.law[q];
    bool uniform = true;
    for (int l = 1; l < kVec; ++l) uniform = uniform && lw[l] == lw[0];
    if (uniform) {
      const Law& L = laws[lw[0]];
      in.kn = vsplat(L.kn), in.sn = vsplat(L.sn), in.kt = vsplat(L.kt);
      in.damping = vsplat(L.damping), in.mu = vsplat(L.friction), in.gamma_ratio = vsplat(L.gamma_ratio);
    } else {
      alignas(64) double kn[kVec], sn[kVec], kt[kVec], damping[kVec], mu[kVec], gr[kVec];
      for (int l = 0; l < kVec; ++l) {
        const Law& L = laws[lw[l]];
        kn[l] = L.kn, sn[l] = L.sn, kt[l] = L.kt, damping[l] = L.damping, mu[l] = L.friction;
        gr[l] = L.gamma_ratio;
      }
      in.kn = vload(kn), in.sn = vload(sn), in.kt = vload(kt), in.damping = vload(damping), in.mu = vload(mu);
      in.gamma_ratio = vload(gr);
    }
    vdouble vxa, vya, vza, unused, vxb, vyb, vzb;
    load_columns(mot_base, 8, sa, vxa, vya, vza, unused);
    load_columns(mot_base, 8, sb, vxb, vyb, vzb, unused);
    vdouble wxa, wya, wza, wxb, wyb, wzb;
    load_columns(mot_base + 4, 8, sa, wxa, wya, wza, unused);
    load_columns(mot_base + 4, 8, sb, wxb, wyb, wzb, unused);
    in.vx = vxa - vxb, in.vy = vya - vyb, in.vz = vza - vzb;
    in.sx = ra * wxa + rb * wxb, in.sy = ra * wya + rb * wyb, in.sz = ra * wza + rb * wzb;
    in.rmin = vselect(rb < ra, rb, ra);  // std::min(ra, rb)
    const PairOut out = contact_law<Improved>(in, dt);
    // The largest overlap ratio: a division only where a lane may beat the largest so
    // far (the margin covers the rounding of the product), so the result is that of
    // dividing every lane.
    if (bits(out.overlap > worst * in.rmin * vsplat(1.0 - 1e-12)) != 0) {
      const vdouble ratio = out.overlap / in.rmin;
      worst = vselect(ratio > worst, ratio, worst);
    }
    if (sums) {
      if (full) {
        vstore(P.xi_x.data() + q, out.xx), vstore(P.xi_y.data() + q, out.xy), vstore(P.xi_z.data() + q, out.xz);
      } else {
        for (int l = 0; l < lanes; ++l)
          P.xi_x[q + l] = out.xx[l], P.xi_y[q + l] = out.xy[l], P.xi_z[q + l] = out.xz[l];
      }
      for (int l = 0; l < lanes; ++l) {
        if (!out.touch[l]) continue;
        const double fx = out.fx[l], fy = out.fy[l], fz = out.fz[l];
        const double cx = out.cx[l], cy = out.cy[l], cz = out.cz[l];
        // (With one thread, `Shared` false, every slot is this thread's.)
        const unsigned own = Shared ? owned[q + l] : 3u;
        const bool mine_a = own & 1u, mine_b = own & 2u;
        if (mine_a) {
          Sum& a = sums[sa[l]];
          const double r_a = ra[l];
          a.fx = std::fma(1.0, fx, a.fx), a.fy = std::fma(1.0, fy, a.fy), a.fz = std::fma(1.0, fz, a.fz);
          a.tx = std::fma(-r_a, cx, a.tx), a.ty = std::fma(-r_a, cy, a.ty), a.tz = std::fma(-r_a, cz, a.tz);
        }
        if (mine_b) {
          Sum& b = sums[sb[l]];
          const double r_b = rb[l];
          b.fx = std::fma(-1.0, fx, b.fx), b.fy = std::fma(-1.0, fy, b.fy), b.fz = std::fma(-1.0, fz, b.fz);
          b.tx = std::fma(-r_b, cx, b.tx), b.ty = std::fma(-r_b, cy, b.ty), b.tz = std::fma(-r_b, cz, b.tz);
        }
        if (!(mine_a && mine_b)) P.force[q + l] = {fx, fy, fz, cx, cy, cz, 0, 0};
      }
    } else if (full) {
      vstore(P.xi_x.data() + q, out.xx), vstore(P.xi_y.data() + q, out.xy), vstore(P.xi_z.data() + q, out.xz);
#if defined(__AVX__)
      vdouble r0 = out.fx, r1 = out.fy, r2 = out.fz, r3 = out.cx;
      transpose(r0, r1, r2, r3);
      vdouble u0 = out.cy, u1 = out.cz, u2 = vsplat(0.0), u3 = vsplat(0.0);
      transpose(u0, u1, u2, u3);
      PairForce* F = P.force.data() + q;
      vstore(&F[0].fx, r0), vstore(&F[1].fx, r1), vstore(&F[2].fx, r2), vstore(&F[3].fx, r3);
      vstore(&F[0].cy, u0), vstore(&F[1].cy, u1), vstore(&F[2].cy, u2), vstore(&F[3].cy, u3);
#else
      for (int l = 0; l < kVec; ++l)
        P.force[q + l] = {out.fx[l], out.fy[l], out.fz[l], out.cx[l], out.cy[l], out.cz[l], 0, 0};
#endif
    } else {
      for (int l = 0; l < lanes; ++l) {
        P.xi_x[q + l] = out.xx[l], P.xi_y[q + l] = out.xy[l], P.xi_z[q + l] = out.xz[l];
        P.force[q + l] = {out.fx[l], out.fy[l], out.fz[l], out.cx[l], out.cy[l], out.cz[l], 0, 0};
      }
    }
    if (full)
      store_touching(P.touching.data() + q, bits(out.touch));
    else
      for (int l = 0; l < lanes; ++l) P.touching[q + l] = out.touch[l] != 0;
  }
  for (int l = 0; l < kVec; ++l) max_ratio = std::max(max_ratio, worst[l]);
}

constexpr double kPairSign[2] = {1.0, -1.0};

}  // namespace percola::kernel
