#include "integrate/system.hpp"

#include <omp.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>

#include "core/error.hpp"
#include "neighbour/neighbour_search.hpp"
#include "core/simd.hpp"

namespace percola {

namespace {
// The control layer of a height y above the bottom plane, `per_metre` = layers / h(t) (the
// one expression that the force loop, the layer means and the reports share).
inline std::size_t layer_index(double y, double per_metre, std::size_t layers) {
  const double u = y * per_metre;
  if (!(u > 0)) return 0;  // NaN included
  return std::min(layers - 1, std::size_t(u));
}
}  // namespace

void PlaneContacts::resize(std::size_t n) {
  for (auto* v : {&bottom_x, &bottom_y, &bottom_z, &top_x, &top_y, &top_z, &top_fx, &top_fy, &top_fz})
    v->resize(n, 0.0);
  bottom_touching.resize(n, 0);
  top_touching.resize(n, 0);
}

void System::derive_laws() {
  laws_.assign(kNumKinds * kNumKinds, ContactLaw{});
  pair_laws_.assign(kNumKinds * kNumKinds, LawFactors{});
  for (int a = 0; a < kNumKinds; ++a)
    for (int b = 0; b < kNumKinds; ++b) {
      const ContactLaw L = material.law(Kind(a), Kind(b));
      laws_[a * kNumKinds + b] = L;
      pair_laws_[a * kNumKinds + b] = law_factors(L);
    }
}

void System::initialise(bool evaluate_forces) {
  derive_laws();
  planes_.resize(particles.size());
  if (params.dt <= 0) set_timestep_fraction(params.dt_fraction);
  if (params.skin <= 0) params.skin = 0.2 * box.d;
  if (box.Lx <= 0 || box.Lz <= 0) throw Error("box lengths must be positive");
  sync_top_particles();
  rebuild_neighbours();
  if (evaluate_forces) compute_forces();
}

double System::rayleigh_timestep(double fraction) const {
  double t = std::numeric_limits<double>::infinity();
  bool any = false;
  for (std::size_t k = 0; k < particles.size(); ++k) {
    if (!is_integrated(particles.kind_of(k))) continue;
    any = true;
    const double r = particles.radius[k];
    const double rho = particles.mass[k] / (4.0 / 3.0 * M_PI * r * r * r);
    const auto& m = material.kind[particles.kind[k]];
    t = std::min(t, rayleigh_time(r, rho, m.youngs_modulus, m.poisson));
  }
  if (!any) {
    const auto& m = material.kind[int(Kind::Bed)];
    t = rayleigh_time(0.5 * box.d, m.density, m.youngs_modulus, m.poisson);
  }
  return fraction * t;
}

void System::set_timestep_fraction(double fraction) {
  if (!(fraction > 0 && fraction <= 1))
    throw Error("timestep fraction must be in (0, 1] of the Rayleigh time, got " +
                std::to_string(fraction));
  params.dt_fraction = fraction;
  params.dt = rayleigh_timestep(fraction);
}

void System::sync_top_particles() {
  auto& p = particles;
  const bool listed = build_x_.size() == p.size();  // top_members_ is that of these particles
  const std::size_t count = listed ? top_members_.size() : p.size();
  for (std::size_t e = 0; e < count; ++e) {
    const std::size_t k = listed ? top_members_[e] : e;
    if (p.kind_of(k) != Kind::TopWall) continue;
    p.vx[k] = top.vx;
    p.vy[k] = top.vy;
    p.vz[k] = top.vz;
    p.wx[k] = p.wy[k] = p.wz[k] = 0;
  }
}

void System::wrap_positions() {
  auto& p = particles;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const double sx = std::floor(p.x[k] / box.Lx);
    if (sx != 0) {
      p.x[k] -= sx * box.Lx;
      p.image_x[k] += int(sx);
      if (p.x[k] >= box.Lx) p.x[k] -= box.Lx, ++p.image_x[k];  // rounding at the edge
    }
    const double sz = std::floor(p.z[k] / box.Lz);
    if (sz != 0) {
      p.z[k] -= sz * box.Lz;
      p.image_z[k] += int(sz);
      if (p.z[k] >= box.Lz) p.z[k] -= box.Lz, ++p.image_z[k];
    }
  }
}

void System::build_from(const std::vector<double>& xb, const std::vector<double>& yb,
                        const std::vector<double>& zb) {
  NeighbourGeometry g{box.Lx, box.Lz, params.skin,
                      top.mass > 0 ? top.mass : std::numeric_limits<double>::infinity()};
  build_pair_list(xb, yb, zb, particles, g, pairs_, search_, params.threads);
  ++list_version_;
  build_x_ = xb;
  build_y_ = yb;
  build_z_ = zb;
  built_ids_ = particles.id;
  // The shear field's reference heights: the lattices' mean heights at the build, or the
  // planes where there is no lattice.
  const auto& p = particles;
  double y0 = 0, y1 = 0, rmax = 0;
  std::size_t n0 = 0, n1 = 0;
  top_members_.clear();
  for (std::size_t k = 0; k < p.size(); ++k) {
    rmax = std::max(rmax, p.radius[k]);
    if (p.kind_of(k) == Kind::BottomWall) y0 += yb[k], ++n0;
    if (p.kind_of(k) == Kind::TopWall) y1 += yb[k], ++n1, top_members_.push_back(std::uint32_t(k));
  }
  affine_y0_ = n0 > 0 ? y0 / double(n0) : box.y_bottom;
  const double top_y = n1 > 0 ? y1 / double(n1) : top.y;
  affine_height_ = top_y - affine_y0_ > 0 ? top_y - affine_y0_ : 0.0;
  affine_strain_ = 0;
  reach_max_ = 2 * rmax;
  ++stats.neighbour_builds;
}

namespace {
// Looks up the history of (a, b) among sorted entries; returns false if absent.
bool find_history(const std::vector<HistoryEntry>& sorted, std::uint64_t a, std::uint64_t b,
                  double xi[3]) {
  const bool flip = a > b;
  const std::uint64_t lo = flip ? b : a, hi = flip ? a : b;
  auto it = std::lower_bound(sorted.begin(), sorted.end(), HistoryEntry{lo, hi, {}},
                             [](const HistoryEntry& u, const HistoryEntry& v) {
                               return u.id_i != v.id_i ? u.id_i < v.id_i : u.id_j < v.id_j;
                             });
  if (it == sorted.end() || it->id_i != lo || it->id_j != hi) return false;
  const double s = flip ? -1.0 : 1.0;
  for (int c = 0; c < 3; ++c) xi[c] = s * it->xi[c];
  return true;
}

std::vector<HistoryEntry> canonical(std::vector<HistoryEntry> h) {
  for (auto& e : h)
    if (e.id_i > e.id_j) {
      std::swap(e.id_i, e.id_j);
      for (double& c : e.xi) c = -c;
    }
  std::sort(h.begin(), h.end(), [](const HistoryEntry& u, const HistoryEntry& v) {
    return u.id_i != v.id_i ? u.id_i < v.id_i : u.id_j < v.id_j;
  });
  return h;
}

void attach_histories(const Particles& p, PairTable& pairs, const std::vector<HistoryEntry>& sorted) {
  for (std::size_t q = 0; q < pairs.size(); ++q) {
    double xi[3];
    if (find_history(sorted, p.id[pairs.i[q]], p.id[pairs.j[q]], xi)) {
      pairs.xi_x[q] = xi[0];
      pairs.xi_y[q] = xi[1];
      pairs.xi_z[q] = xi[2];
      pairs.touching[q] = 1;
    }
  }
}
}  // namespace

std::vector<HistoryEntry> System::contact_histories() const {
  std::vector<HistoryEntry> h;
  const auto& p = particles;
  for (std::size_t q = 0; q < pairs_.size(); ++q)
    if (pairs_.touching[q])
      h.push_back({p.id[pairs_.i[q]], p.id[pairs_.j[q]], {pairs_.xi_x[q], pairs_.xi_y[q], pairs_.xi_z[q]}});
  for (std::size_t k = 0; k < p.size() && k < planes_.bottom_touching.size(); ++k) {
    if (planes_.bottom_touching[k])
      h.push_back({p.id[k], kBottomPlaneId, {planes_.bottom_x[k], planes_.bottom_y[k], planes_.bottom_z[k]}});
    if (planes_.top_touching[k])
      h.push_back({p.id[k], kTopPlaneId, {planes_.top_x[k], planes_.top_y[k], planes_.top_z[k]}});
  }
  return h;
}

void System::rebuild_neighbours() {
  // Histories travel with the particles, so a rebuild never loses or mixes them up. While
  // the particles are those of the last build (the same ids at the same indices, perhaps
  // with more appended) a contact is found by its indices; otherwise by its ids.
  const auto& ids = particles.id;
  const bool same = built_ids_.size() <= ids.size() &&
                    std::equal(built_ids_.begin(), built_ids_.end(), ids.begin());
  std::vector<HistoryEntry> by_id;
  if (!same) {
    for (std::size_t q = 0; q < pairs_.size(); ++q)
      if (pairs_.touching[q] && pairs_.i[q] < built_ids_.size() && pairs_.j[q] < built_ids_.size())
        by_id.push_back({built_ids_[pairs_.i[q]], built_ids_[pairs_.j[q]],
                         {pairs_.xi_x[q], pairs_.xi_y[q], pairs_.xi_z[q]}});
  }
  std::swap(pairs_, old_pairs_);
  wrap_positions();
  build_from(particles.x, particles.y, particles.z);
  if (same) {
    transfer_histories();
  } else {
    attach_histories(particles, pairs_, canonical(std::move(by_id)));
  }
}

void System::transfer_histories() {
  // The previous list's contacts grouped by their first particle (counting sort), then
  // each new pair looks among the few contacts of its first particle. Both lists have
  // i < j, so a history is copied as it is.
  const PairTable& O = old_pairs_;
  const std::size_t n = particles.size();
  old_head_.assign(n + 1, 0);
  for (std::size_t q = 0; q < O.size(); ++q)
    if (O.touching[q]) ++old_head_[O.i[q] + 1];
  for (std::size_t k = 0; k < n; ++k) old_head_[k + 1] += old_head_[k];
  old_fill_.assign(old_head_.begin(), old_head_.end() - 1);
  old_index_.resize(old_head_[n]);
  for (std::size_t q = 0; q < O.size(); ++q)
    if (O.touching[q]) old_index_[old_fill_[O.i[q]]++] = std::uint32_t(q);
  if (old_head_[n] == 0) return;
  PairTable& P = pairs_;
  const std::size_t npairs = P.size();
#pragma omp parallel for num_threads(params.threads) schedule(static)
  for (std::size_t q = 0; q < npairs; ++q) {
    const std::uint32_t a = P.i[q], b = P.j[q];
    for (std::uint32_t e = old_head_[a]; e < old_head_[a + 1]; ++e) {
      const std::uint32_t qo = old_index_[e];
      if (O.j[qo] != b) continue;
      P.xi_x[q] = O.xi_x[qo], P.xi_y[q] = O.xi_y[qo], P.xi_z[q] = O.xi_z[qo];
      P.touching[q] = 1;
      break;
    }
  }
}

void System::restore_neighbour_state(std::vector<double> xb, std::vector<double> yb,
                                     std::vector<double> zb, const std::vector<HistoryEntry>& h,
                                     double affine_strain) {
  derive_laws();
  planes_.resize(particles.size());
  std::vector<HistoryEntry> pair_h;
  const auto index = particles.index_of_ids();
  for (const auto& e : h) {
    if (e.id_j == kBottomPlaneId || e.id_j == kTopPlaneId) {
      auto it = index.find(e.id_i);
      if (it == index.end()) throw Error("contact history names unknown particle id " + std::to_string(e.id_i));
      const std::size_t k = it->second;
      if (e.id_j == kBottomPlaneId) {
        planes_.bottom_x[k] = e.xi[0], planes_.bottom_y[k] = e.xi[1], planes_.bottom_z[k] = e.xi[2];
        planes_.bottom_touching[k] = 1;
      } else {
        planes_.top_x[k] = e.xi[0], planes_.top_y[k] = e.xi[1], planes_.top_z[k] = e.xi[2];
        planes_.top_touching[k] = 1;
      }
    } else {
      pair_h.push_back(e);
    }
  }
  build_from(xb, yb, zb);
  affine_strain_ = affine_strain;
  attach_histories(particles, pairs_, canonical(std::move(pair_h)));
}

void System::teleport(std::size_t k, double x, double y, double z, double vx, double vy, double vz) {
  auto& p = particles;
  p.x[k] = x, p.y[k] = y, p.z[k] = z;
  p.vx[k] = vx, p.vy[k] = vy, p.vz[k] = vz;
  p.wx[k] = p.wy[k] = p.wz[k] = 0;
  p.fx[k] = p.fy[k] = p.fz[k] = 0;
  p.tx[k] = p.ty[k] = p.tz[k] = 0;
  for (std::size_t q = 0; q < pairs_.size(); ++q)
    if (pairs_.i[q] == k || pairs_.j[q] == k) {
      pairs_.touching[q] = 0;
      pairs_.xi_x[q] = pairs_.xi_y[q] = pairs_.xi_z[q] = 0;
    }
  if (k < planes_.bottom_touching.size()) {
    planes_.bottom_touching[k] = planes_.top_touching[k] = 0;
    planes_.bottom_x[k] = planes_.bottom_y[k] = planes_.bottom_z[k] = 0;
    planes_.top_x[k] = planes_.top_y[k] = planes_.top_z[k] = 0;
  }
  rebuild_neighbours();
}

namespace {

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


}  // namespace

void System::compute_forces() { evaluate_forces(false, true); }

void System::size_packed_storage() {
  const std::size_t nslots = pairs_.order.size();
  if (packed_position_.size() != nslots + 2) {
    packed_position_.resize(nslots + 2);
    packed_motion_.resize(nslots + 2);
    packed_position_[nslots] = {1.0, 0.0, 0.0, 0.0};  // the padding pair: 1 m apart
    packed_position_[nslots + 1] = {0.0, 0.0, 0.0, 0.0};
  }
}

void balance_ranges(std::vector<double>& f, const std::vector<double>& time) {
  const std::size_t T = time.size();
  double total = 0;
  bool measured = f.size() == T + 1;
  for (double t : time) measured = measured && t > 0, total += t;
  if (!measured) {
    f.resize(T + 1);
    for (std::size_t b = 0; b <= T; ++b) f[b] = double(b) / double(T);
    return;
  }
  std::vector<double> g(T + 1, 0.0);
  g[T] = 1;
  double before = 0;  // the time of the ranges before range u
  std::size_t u = 0;
  for (std::size_t b = 1; b < T; ++b) {
    const double target = total * double(b) / double(T);
    while (u + 1 < T && before + time[u] < target) before += time[u], ++u;
    g[b] = f[u] + (f[u + 1] - f[u]) * std::clamp((target - before) / time[u], 0.0, 1.0);
    g[b] = std::max(g[b], g[b - 1]);
  }
  f = g;
}

namespace {
void bounds_of(const std::vector<double>& f, std::size_t size, std::vector<std::size_t>& out) {
  out.resize(f.size());
  for (std::size_t b = 0; b < f.size(); ++b) out[b] = std::size_t(std::llround(f[b] * double(size)));
  out.front() = 0, out.back() = size;
  for (std::size_t b = 1; b < out.size(); ++b) out[b] = std::clamp(out[b], out[b - 1], size);
}
}  // namespace

void System::partition_for_threads(int threads) {
  const PairTable& P = pairs_;
  if (parts_threads_ == threads && parts_list_ == list_version_) return;
  const std::size_t npairs = P.size(), nslots = P.order.size(), T = std::size_t(threads);
  if (parts_threads_ != threads) {
    thread_times_.assign(T, ThreadTimes{});
    pair_fractions_.clear(), slot_fractions_.clear();
  }
  std::vector<double> time(T);
  for (std::size_t t = 0; t < T; ++t) time[t] = thread_times_[t].pairs;
  balance_ranges(pair_fractions_, time);
  for (std::size_t t = 0; t < T; ++t) time[t] = thread_times_[t].slots;
  balance_ranges(slot_fractions_, time);
  thread_times_.assign(T, ThreadTimes{});
  bounds_of(pair_fractions_, npairs, pair_bounds_);
  bounds_of(slot_fractions_, nslots, slot_bounds_);

  slot_owner_.assign(nslots + 2, 0);
  slot_tail_.assign(nslots + 2, 0);
  for (std::size_t s = 0; s < nslots; ++s) {
    const std::uint32_t k = P.order[s];
    const std::uint32_t e0 = P.offset[k], e1 = P.offset[k + 1];
    std::size_t t = 0;
    if (e0 < e1) {
      // The thread whose range holds the first pair.
      const std::size_t q = P.gather[e0] >> 1;
      while (t + 1 < T && pair_bounds_[t + 1] <= q) ++t;
    }
    const std::size_t end = pair_bounds_[t + 1];
    std::uint32_t e = e0;
    while (e < e1 && (P.gather[e] >> 1) < end) ++e;
    slot_owner_[s] = std::uint16_t(t);
    slot_tail_[s] = e;
  }
  pair_owned_.assign(npairs, 0);
  for (std::size_t t = 0; t < T; ++t)
    for (std::size_t q = pair_bounds_[t]; q < pair_bounds_[t + 1]; ++q)
      pair_owned_[q] =
          std::uint8_t((slot_owner_[P.slot_i[q]] == t ? 1u : 0u) | (slot_owner_[P.slot_j[q]] == t ? 2u : 0u));
  parts_threads_ = threads, parts_list_ = list_version_;
}

void System::prepare_forces() {
  const std::size_t n = particles.size(), nslots = pairs_.order.size();
  if (nslots != n)
    throw Error("the neighbour list is out of date: " + std::to_string(n) + " particles, " +
                std::to_string(nslots) + " in the list (call initialise() after adding particles)");
  size_packed_storage();
  // Each thread sums the pair forces of the slots it owns as it computes them; the other
  // slots' terms are written per pair and added by the gather (the same sums, bit for bit,
  // for any number of threads).
  if (slot_sums_.size() != nslots + 2) slot_sums_.assign(nslots + 2, SlotSum{});
  if (params.threads > 1) partition_for_threads(params.threads);
  top_plane_touched_.value.store(false, std::memory_order_relaxed);
}

void System::forces_in_region(bool kick, bool pack, double& max_pair_ratio, double& max_ratio) {
  auto& p = particles;
  const double dt = params.dt;
  const Integrator scheme = params.integrator;
  const int threads = params.threads;
  const double half = 0.5 * dt;
  auto& P = pairs_;
  const std::size_t npairs = P.size();
  const std::size_t nslots = P.order.size();
  SlotSum* const sums = slot_sums_.data();
  const bool shared = threads > 1;  // slots owned by several threads (partition_for_threads())
  const std::uint32_t* const tail = slot_tail_.data();
  // Contiguous ranges: each thread packs, computes and gathers about the same region of the
  // bed (cell order), so its data stay in its own core's cache. No result depends on which
  // thread computes what.
  const std::size_t T = std::size_t(omp_get_num_threads()), t = std::size_t(omp_get_thread_num());
  // The planned ranges; should OpenMP give another number of threads, even ones, and
  // every slot's terms then go through the gather.
  const bool planned = T == std::size_t(threads);
  const bool owned = planned;  // the running sums follow the owners of these ranges
  const std::size_t q0 = planned && T > 1 ? pair_bounds_[t] : npairs * t / T;
  const std::size_t q1 = planned && T > 1 ? pair_bounds_[t + 1] : npairs * (t + 1) / T;
  const std::size_t s0 = planned && T > 1 ? slot_bounds_[t] : nslots * t / T;
  const std::size_t s1 = planned && T > 1 ? slot_bounds_[t + 1] : nslots * (t + 1) / T;
  const double t_start = T > 1 ? omp_get_wtime() : 0.0;
  if (pack) {
    for (std::size_t s = s0; s < s1; ++s) {
      const std::uint32_t k = P.order[s];
      packed_position_[s] = {p.x[k], p.y[k], p.z[k], p.radius[k]};
      packed_motion_[s] = {p.vx[k], p.vy[k], p.vz[k], 0.0, p.wx[k], p.wy[k], p.wz[k], 0.0};
    }
#pragma omp barrier
  }
  const double t_pairs = T > 1 ? omp_get_wtime() : 0.0;
  {
    // Pair forces: each thread a contiguous range of pairs (each pair is independent).
    const auto dummy = std::uint32_t(nslots);
    SlotSum* const own_sums = owned ? sums : nullptr;
    const auto* pos = packed_position_.data();
    const auto* mot = packed_motion_.data();
    const auto* laws = pair_laws_.data();
    const std::uint8_t* owned = pair_owned_.data();
    if (scheme == Integrator::Improved && shared)
      pair_forces<true, true>(P, pos, mot, dummy, laws, dt, q0, q1, max_pair_ratio, own_sums, owned);
    else if (scheme == Integrator::Improved)
      pair_forces<true, false>(P, pos, mot, dummy, laws, dt, q0, q1, max_pair_ratio, own_sums, owned);
    else if (shared)
      pair_forces<false, true>(P, pos, mot, dummy, laws, dt, q0, q1, max_pair_ratio, own_sums, owned);
    else
      pair_forces<false, false>(P, pos, mot, dummy, laws, dt, q0, q1, max_pair_ratio, own_sums, owned);
  }
  const double t_pairs_end = T > 1 ? omp_get_wtime() : 0.0;
#pragma omp barrier
  const double t_gather = T > 1 ? omp_get_wtime() : 0.0;

  // Each particle's sum of its pair terms, in list order: its owner's running sum, then
  // the later threads' terms. Then planes, gravity and the stabilising force.
  const double g = params.gravity;
  const double kgd = params.control == ProfileControl::Drag ? params.kappa * params.gamma_dot : 0.0;
  const double y_bottom = box.y_bottom;
  const double* layer_accel = layer_accel_.data();
  const std::size_t layers = params.control == ProfileControl::Layer ? layer_accel_.size() : 0;
  const double layers_per_metre = layers > 0 ? double(layers) / gap() : 0.0;
  const LawFactors* laws = pair_laws_.data();
  // Particles in cell order (neighbours' pair slots lie close together); a particle's
  // sum does not depend on the order in which particles are visited.
  for (std::size_t s = s0; s < s1; ++s) {
    const std::size_t k = P.order[s];
    const Kind kind = p.kind_of(k);
    double fx = 0, fy = 0, fz = 0, tx = 0, ty = 0, tz = 0;
    const double r = p.radius[k];
    std::uint32_t e0 = P.offset[k];
    if (owned) {
      SlotSum& S = sums[s];
      fx = S.fx, fy = S.fy, fz = S.fz, tx = S.tx, ty = S.ty, tz = S.tz;
      S = SlotSum{};  // ready for the next evaluation
      e0 = shared ? tail[s] : P.offset[k + 1];
    }
    for (std::uint32_t e = e0; e < P.offset[k + 1]; ++e) {
      const std::uint32_t code = P.gather[e];
      // Pairs out of contact add zeros, which change no sum: left out, as the running
      // sums leave them out.
      if (!P.touching[code >> 1]) continue;
      const PairForce& F = P.force[code >> 1];
      // j gets the opposite force: adding -F is subtracting F, exactly; the sign from a
      // table, since a branch on it would be mispredicted half the time.
      const double sign = kPairSign[code & 1u];
      fx = std::fma(sign, F.fx, fx), fy = std::fma(sign, F.fy, fy), fz = std::fma(sign, F.fz, fz);
      tx = std::fma(-r, F.cx, tx), ty = std::fma(-r, F.cy, ty), tz = std::fma(-r, F.cz, tz);
    }
    if (is_integrated(kind)) {
      const double m = p.mass[k];
      // Bottom plane, normal +y.
      const double ob = r - (p.y[k] - y_bottom);
      if (ob > 0) {
        ContactInput c;
        c.normal = c.half_normal = {0, 1, 0};
        c.overlap = ob;
        c.velocity = {p.vx[k], p.vy[k], p.vz[k]};
        c.spin = {r * p.wx[k], r * p.wy[k], r * p.wz[k]};
        c.radius_star = r;
        c.mass_star = m;
        Vec3d xi{planes_.bottom_x[k], planes_.bottom_y[k], planes_.bottom_z[k]};
        const auto out = hertz_mindlin(c, laws[int(kind) * kNumKinds + int(Kind::BottomWall)],
                                       dt, scheme, xi);
        planes_.bottom_x[k] = xi.x, planes_.bottom_y[k] = xi.y, planes_.bottom_z[k] = xi.z;
        planes_.bottom_touching[k] = 1;
        fx += out.force.x, fy += out.force.y, fz += out.force.z;
        tx -= r * out.normal_x_tangential.x, ty -= r * out.normal_x_tangential.y,
            tz -= r * out.normal_x_tangential.z;
        max_ratio = std::max(max_ratio, ob / r);
      } else if (planes_.bottom_touching[k]) {
        planes_.bottom_touching[k] = 0;
        planes_.bottom_x[k] = planes_.bottom_y[k] = planes_.bottom_z[k] = 0;
      }
      // Top plane, normal -y; it moves with the rigid body.
      const double ot = r - (top.y - p.y[k]);
      if (ot > 0) {
        ContactInput c;
        c.normal = c.half_normal = {0, -1, 0};
        c.overlap = ot;
        c.velocity = {p.vx[k] - top.vx, p.vy[k] - top.vy, p.vz[k] - top.vz};
        c.spin = {r * p.wx[k], r * p.wy[k], r * p.wz[k]};
        c.radius_star = r;
        c.mass_star = top.mass > 0 ? effective_mass(m, top.mass) : m;
        Vec3d xi{planes_.top_x[k], planes_.top_y[k], planes_.top_z[k]};
        const auto out =
            hertz_mindlin(c, laws[int(kind) * kNumKinds + int(Kind::TopWall)], dt, scheme, xi);
        planes_.top_x[k] = xi.x, planes_.top_y[k] = xi.y, planes_.top_z[k] = xi.z;
        planes_.top_touching[k] = 1;
        top_plane_touched_.value.store(true, std::memory_order_relaxed);
        fx += out.force.x, fy += out.force.y, fz += out.force.z;
        tx -= r * out.normal_x_tangential.x, ty -= r * out.normal_x_tangential.y,
            tz -= r * out.normal_x_tangential.z;
        planes_.top_fx[k] = -out.force.x, planes_.top_fy[k] = -out.force.y,
        planes_.top_fz[k] = -out.force.z;
        max_ratio = std::max(max_ratio, ot / r);
      } else {
        if (planes_.top_touching[k]) {
          planes_.top_touching[k] = 0;
          planes_.top_x[k] = planes_.top_y[k] = planes_.top_z[k] = 0;
        }
        planes_.top_fx[k] = planes_.top_fy[k] = planes_.top_fz[k] = 0;
      }
      fy -= m * g;
      // docs/model.md, "Scene and walls": F_x = kappa gamma_dot m (gamma_dot (y - y_bottom) - v_x), bed only.
      if (kind == Kind::Bed && kgd != 0)
        fx += kgd * m * (params.gamma_dot * (p.y[k] - y_bottom) - p.vx[k]);
      // docs/model.md, "Profile control": the layer's acceleration, the same for all its bed particles.
      if (kind == Kind::Bed && layers > 0)
        fx += m * layer_accel[layer_index(p.y[k] - y_bottom, layers_per_metre, layers)];
    }
    p.fx[k] = fx, p.fy[k] = fy, p.fz[k] = fz;
    p.tx[k] = tx, p.ty[k] = ty, p.tz[k] = tz;
    if (kick && is_integrated(kind)) {
      // The second half kick of the step, as in kick_drift().
      const double im = half / p.mass[k];
      const double ii = half / (0.4 * p.mass[k] * r * r);
      p.vx[k] = p.vx[k] + fx * im, p.vy[k] = p.vy[k] + fy * im, p.vz[k] = p.vz[k] + fz * im;
      p.wx[k] = p.wx[k] + tx * ii, p.wy[k] = p.wy[k] + ty * ii, p.wz[k] = p.wz[k] + tz * ii;
    }
  }
  if (planned && T > 1) {
    ThreadTimes& times = thread_times_[t];
    times.pairs += t_pairs_end - t_pairs;
    times.slots += (t_pairs - t_start) + (omp_get_wtime() - t_gather);
  }
}

void System::finish_forces(double max_ratio) {
  auto& p = particles;
  const std::size_t n = p.size();
  // The rigid top wall: its particles' contact forces and the top plane's reactions,
  // summed in index order. Without a particle on the top plane its reactions are +0,
  // which change no sum here (one that starts at +0 and adds no -0 never is -0), so
  // then only the wall's particles are visited.
  double bx = 0, by = 0, bz = 0;
  const bool listed = build_x_.size() == n && !top_plane_touched_.value.load(std::memory_order_relaxed);
  const std::size_t count = listed ? top_members_.size() : n;
  for (std::size_t e = 0; e < count; ++e) {
    const std::size_t k = listed ? top_members_[e] : e;
    if (p.kind_of(k) == Kind::TopWall) {
      bx += p.fx[k], by += p.fy[k], bz += p.fz[k];
    } else if (is_integrated(p.kind_of(k))) {
      bx += planes_.top_fx[k], by += planes_.top_fy[k], bz += planes_.top_fz[k];
    }
  }
  top.contact_fx = bx, top.contact_fy = by, top.contact_fz = bz;
  stats.last_max_overlap_ratio = max_ratio;
  stats.max_overlap_ratio = std::max(stats.max_overlap_ratio, max_ratio);
}

void System::evaluate_forces(bool kick, bool pack) {
  prepare_forces();
  double max_ratio = 0, max_pair_ratio = 0;
#pragma omp parallel num_threads(params.threads) reduction(max : max_pair_ratio, max_ratio)
  forces_in_region(kick, pack, max_pair_ratio, max_ratio);
  finish_forces(std::max(max_ratio, max_pair_ratio));
}

namespace {
// The first half of a velocity-Verlet step for particles [k0, k1): integrated particles get
// half a kick from their forces and drift a whole step; top-wall particles move with the
// body (velocity `tv`, no spin); frozen ones stay. In vectors of kVec particles, the last
// one padded, so that every particle goes through the same instructions wherever a
// thread's range begins (a vectorised loop with a scalar remainder could round
// differently in the two, e.g. where a multiply and an add are fused). Returns the largest
// squared displacement since the neighbour build.
double kick_drift(Particles& p, const double* bx, const double* by, const double* bz,
                  std::size_t k0, std::size_t k1, double half, double dt, double tvx, double tvy,
                  double tvz) {
  double* const pos[3] = {p.x.data(), p.y.data(), p.z.data()};
  double* const vel[3] = {p.vx.data(), p.vy.data(), p.vz.data()};
  double* const spin[3] = {p.wx.data(), p.wy.data(), p.wz.data()};
  const double* const force[3] = {p.fx.data(), p.fy.data(), p.fz.data()};
  const double* const torque[3] = {p.tx.data(), p.ty.data(), p.tz.data()};
  const double* const build[3] = {bx, by, bz};
  const vdouble tv[3] = {vsplat(tvx), vsplat(tvy), vsplat(tvz)};
  const vdouble vdt = vsplat(dt), vhalf = vsplat(half), zero = vsplat(0.0);
  vdouble worst = zero;
  for (std::size_t k = k0; k < k1; k += kVec) {
    const int lanes = k1 - k < std::size_t(kVec) ? int(k1 - k) : kVec;
    // Lanes beyond the range: a frozen particle of unit mass and radius at rest.
    auto get = [&](const double* a, double pad) {
      if (lanes == kVec) return vload(a + k);
      vdouble v = vsplat(pad);
      for (int l = 0; l < lanes; ++l) v[l] = a[k + l];
      return v;
    };
    auto put = [&](double* a, vdouble v) {
      if (lanes == kVec) return vstore(a + k, v);
      for (int l = 0; l < lanes; ++l) a[k + l] = v[l];
    };
    vmask integrated = vmask{} , rigid = vmask{};
    for (int l = 0; l < lanes; ++l) {
      const Kind kind = p.kind_of(k + l);
      integrated[l] = is_integrated(kind) ? -1 : 0;
      rigid[l] = kind == Kind::TopWall ? -1 : 0;
    }
    const vdouble m = get(p.mass.data(), 1.0), r = get(p.radius.data(), 1.0);
    const vdouble im = vhalf / m;
    const vdouble ii = vhalf / (vsplat(0.4) * m * r * r);  // Particles::inertia
    vdouble d2 = zero;
    for (int c = 0; c < 3; ++c) {
      const vdouble x = get(pos[c], 0.0), v = get(vel[c], 0.0), w = get(spin[c], 0.0);
      const vdouble nv = v + get(force[c], 0.0) * im;
      const vdouble nw = w + get(torque[c], 0.0) * ii;
      const vdouble xi = x + nv * vdt, xr = x + tv[c] * vdt;
      const vdouble nx = vselect(integrated, xi, vselect(rigid, xr, x));
      put(pos[c], nx);
      put(vel[c], vselect(integrated, nv, vselect(rigid, tv[c], v)));
      put(spin[c], vselect(integrated, nw, vselect(rigid, zero, w)));
      const vdouble dx = nx - get(build[c], 0.0);
      d2 = d2 + dx * dx;
    }
    worst = vselect(d2 > worst, d2, worst);
  }
  double out = 0;
  for (int l = 0; l < kVec; ++l) out = std::max(out, worst[l]);
  return out;
}
}  // namespace

double System::kick_and_pack(std::size_t s0, std::size_t s1, double half, double dt, double lo[3],
                             double hi[3]) {
  auto& p = particles;
  const std::uint32_t* order = pairs_.order.data();
  const double tvx = top.vx, tvy = top.vy, tvz = top.vz;
  const double strain = affine_strain_, y0 = affine_y0_;
  double worst = 0;
  double lx = lo[0], ly = lo[1], lz = lo[2], hx = hi[0], hy = hi[1], hz = hi[2];
  for (std::size_t s = s0; s < s1; ++s) {
    const std::uint32_t k = order[s];
    const Kind kind = p.kind_of(k);
    if (is_integrated(kind)) {
      const double im = half / p.mass[k];
      const double ii = half / (0.4 * p.mass[k] * p.radius[k] * p.radius[k]);  // Particles::inertia
      p.vx[k] = p.vx[k] + p.fx[k] * im, p.vy[k] = p.vy[k] + p.fy[k] * im, p.vz[k] = p.vz[k] + p.fz[k] * im;
      p.wx[k] = p.wx[k] + p.tx[k] * ii, p.wy[k] = p.wy[k] + p.ty[k] * ii, p.wz[k] = p.wz[k] + p.tz[k] * ii;
      p.x[k] = p.x[k] + p.vx[k] * dt, p.y[k] = p.y[k] + p.vy[k] * dt, p.z[k] = p.z[k] + p.vz[k] * dt;
    } else if (kind == Kind::TopWall) {
      p.x[k] = p.x[k] + tvx * dt, p.y[k] = p.y[k] + tvy * dt, p.z[k] = p.z[k] + tvz * dt;
      p.vx[k] = tvx, p.vy[k] = tvy, p.vz[k] = tvz;
      p.wx[k] = p.wy[k] = p.wz[k] = 0;
    }
    packed_position_[s] = {p.x[k], p.y[k], p.z[k], p.radius[k]};
    packed_motion_[s] = {p.vx[k], p.vy[k], p.vz[k], 0.0, p.wx[k], p.wy[k], p.wz[k], 0.0};
    // The displacement since the build relative to the shear field.
    const double dx = (p.x[k] - build_x_[k]) - strain * (build_y_[k] - y0);
    const double dy = p.y[k] - build_y_[k], dz = p.z[k] - build_z_[k];
    worst = std::max(worst, dx * dx + dy * dy + dz * dz);
    lx = std::min(lx, dx), ly = std::min(ly, dy), lz = std::min(lz, dz);
    hx = std::max(hx, dx), hy = std::max(hy, dy), hz = std::max(hz, dz);
  }
  lo[0] = lx, lo[1] = ly, lo[2] = lz, hi[0] = hx, hi[1] = hy, hi[2] = hz;
  return worst;
}

const char* profile_control_name(ProfileControl c) { return c == ProfileControl::Layer ? "layer" : "drag"; }

ProfileControl parse_profile_control(const std::string& name) {
  if (name == "layer") return ProfileControl::Layer;
  if (name == "drag") return ProfileControl::Drag;
  throw Error("unknown profile control '" + name + "' (use layer or drag)");
}

namespace {
// The layer law's gain schedule (docs/model.md, "Profile control"): at low shear the
// proportional part alone holds a frictional load mu g per unit mass to a velocity error of
// kLinearity gamma_dot h (K_p = mu g / (kLinearity gamma_dot h)); at high shear K_p is
// kHighShear gamma_dot, a correction within 1/10 of a strain time (20 gamma_dot, measured
// on a 12 d tall bed at gd* = 1, took the layers' own fluctuations down, v_rms of the bed by
// 10 %, and doubled the control force). K_p dt is kept at most
// kStable, well inside the explicit update's bound (K_p dt < 1 for the lagged law).
constexpr double kFrictionLoad = 0.5, kLinearity = 0.05, kHighShear = 10, kStable = 0.3;
}  // namespace

double System::control_proportional_gain() const {
  if (params.control != ProfileControl::Layer || !(params.gamma_dot > 0) || !(params.dt > 0)) return 0;
  const double h = gap();
  if (!(h > 0)) return 0;
  const double low = kFrictionLoad * params.gravity / (kLinearity * params.gamma_dot * h);
  const double high = kHighShear * params.gamma_dot;
  return std::min(kStable / params.dt, params.control_gain * std::max(low, high));
}

std::size_t System::control_layer(double y, std::size_t layers) const {
  return layer_index(y - box.y_bottom, double(layers) / gap(), layers);
}

void System::update_layer_control() {
  const double kp = control_proportional_gain();
  if (kp == 0) {
    std::fill(layer_accel_.begin(), layer_accel_.end(), 0.0);
    return;
  }
  if (layer_integral_.empty()) {
    const std::size_t layers = std::size_t(std::max(1L, std::lround(gap() / box.d)));
    layer_integral_.assign(layers, 0.0);
    layer_accel_.assign(layers, 0.0);
  }
  const std::size_t layers = layer_integral_.size();
  layer_mass_.assign(layers, 0.0);
  layer_error_.assign(layers, 0.0);
  const auto& p = particles;
  const double per_metre = double(layers) / gap();
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.kind_of(k) != Kind::Bed) continue;
    const std::size_t l = layer_index(p.y[k] - box.y_bottom, per_metre, layers);
    layer_mass_[l] += p.mass[k];
    layer_error_[l] += p.mass[k] * (params.gamma_dot * (p.y[k] - box.y_bottom) - p.vx[k]);
  }
  const double ki = params.control_integral * kp * kp;
  // The layers next to the walls are left to the walls: there the wall particles, at rest
  // or at the wall's speed gamma_dot h with their centres a radius inside the planes, hold
  // the bed off the target by about gamma_dot r, and a control would only fight them.
  for (std::size_t l = layers > 2 ? 1 : 0; l < (layers > 2 ? layers - 1 : layers); ++l) {
    const double e = layer_mass_[l] > 0 ? layer_error_[l] / layer_mass_[l] : 0.0;
    layer_integral_[l] += e * params.dt;
    layer_accel_[l] = kp * e + ki * layer_integral_[l];
  }
}

double System::control_force_x(std::size_t k) const {
  const auto& p = particles;
  if (p.kind_of(k) != Kind::Bed) return 0;
  if (params.control == ProfileControl::Drag)
    return params.kappa * params.gamma_dot * p.mass[k] * (params.gamma_dot * (p.y[k] - box.y_bottom) - p.vx[k]);
  if (layer_accel_.empty()) return 0;
  return p.mass[k] * layer_accel_[control_layer(p.y[k], layer_accel_.size())];
}

void System::restore_control_state(std::vector<double> integral, std::vector<double> acceleration) {
  if (integral.size() != acceleration.size()) throw Error("inconsistent profile-control state");
  layer_integral_ = std::move(integral);
  layer_accel_ = std::move(acceleration);
}

void System::step() {
  auto& p = particles;
  const std::size_t n = p.size();
  const double dt = params.dt, half = 0.5 * dt;
  if (params.control == ProfileControl::Layer) update_layer_control();

  // The top wall (free in y and z): half a kick from the forces of the last evaluation;
  // its x velocity is prescribed; then it moves a whole step.
  if (top.mass > 0) {
    const double g = params.gravity;
    if (top.free_y) top.vy += (top.contact_fy - top.mass * g - top.applied_force) / top.mass * half;
    if (top.free_z) top.vz += top.contact_fz / top.mass * half;
  }
  switch (top.drive) {
    case WallDrive::Shear: top.vx = params.gamma_dot * gap(); break;
    case WallDrive::ConstantSpeed: top.vx = top.drive_speed; break;
    case WallDrive::Fixed: top.vx = 0; break;
  }
  top.y += top.vy * dt;
  top.x_offset += top.vx * dt;
  top.z_offset += top.vz * dt;
  // The shear field moves the top lattice with the wall (its particles move vx dt).
  if (params.flow_skin && affine_height_ > 0) affine_strain_ += top.vx * dt / affine_height_;

  // The particles' half kick and drift (the top wall's particles move with it), the
  // largest displacement since the neighbour build and the packed copies for the pair
  // kernel, in one pass in the list's cell order (so that each thread keeps to its own
  // part of the bed for the whole step).
  const bool list_current = build_x_.size() == n && pairs_.order.size() == n;
  bool rebuild = !list_current, forces_done = false;
  const double inf = std::numeric_limits<double>::infinity();
  if (list_current) {
    size_packed_storage();
    const double allowance = affine_skin_allowance(affine_strain_, reach_max_, params.skin);
    const double a2 = allowance * allowance;
    // Whether the list still holds every pair that can touch: the largest displacement
    // since the build within the allowance, or, since a common translation u of all
    // particles changes no separation and the bound holds for d_i - u as well, half the
    // diagonal of the box that holds every d_i within it (u its centre).
    auto holds = [&](double worst, const double lo[3], const double hi[3]) {
      double box2 = 0;
      for (int c = 0; c < 3; ++c) box2 += 0.25 * (hi[c] - lo[c]) * (hi[c] - lo[c]);
      return allowance > 0 && (worst <= a2 || (params.flow_skin && box2 <= a2));
    };
    if (params.threads <= 1) {
      double lo[3] = {inf, inf, inf}, hi[3] = {-inf, -inf, -inf};
      const double worst = kick_and_pack(0, n, half, dt, lo, hi);
      rebuild = !holds(worst, lo, hi);
    } else {
      // One parallel region for the step while the list holds: each thread's half kicks and
      // drifts, then, once all are done and every thread has taken the same decision from
      // their displacements, the forces.
      prepare_forces();
      kick_parts_.resize(std::size_t(params.threads));
      double max_ratio = 0, max_pair_ratio = 0;
      bool held = false;
#pragma omp parallel num_threads(params.threads) reduction(max : max_pair_ratio, max_ratio)
      {
        const std::size_t T = std::size_t(omp_get_num_threads()), t = std::size_t(omp_get_thread_num());
        const bool planned = T == std::size_t(params.threads);
        const std::size_t s0 = planned ? slot_bounds_[t] : n * t / T;
        const std::size_t s1 = planned ? slot_bounds_[t + 1] : n * (t + 1) / T;
        KickPart& part = kick_parts_[t];
        part = KickPart{0.0, {inf, inf, inf}, {-inf, -inf, -inf}};
        const double t0 = omp_get_wtime();
        part.worst = kick_and_pack(s0, s1, half, dt, part.lo, part.hi);
        if (planned) thread_times_[t].slots += omp_get_wtime() - t0;
#pragma omp barrier
        double worst = 0, lo[3] = {inf, inf, inf}, hi[3] = {-inf, -inf, -inf};
        for (std::size_t u = 0; u < T; ++u) {
          const KickPart& q = kick_parts_[u];
          worst = std::max(worst, q.worst);
          for (int c = 0; c < 3; ++c) lo[c] = std::min(lo[c], q.lo[c]), hi[c] = std::max(hi[c], q.hi[c]);
        }
        const bool ok = holds(worst, lo, hi);
        if (ok) forces_in_region(true, false, max_pair_ratio, max_ratio);
        if (t == 0) held = ok;
      }
      rebuild = !held;
      if (held) finish_forces(std::max(max_ratio, max_pair_ratio)), forces_done = true;
    }
  } else {
    // The list is out of date (particles were added): index order, no packing.
    std::vector<double> none(n, 0.0);
    kick_drift(p, none.data(), none.data(), none.data(), 0, n, half, dt, top.vx, top.vy, top.vz);
  }
  // A rebuild when the displacements relative to the flow may have used up the skin.
  if (rebuild) rebuild_neighbours();

  // Forces, then the second half kick of the particles (inside the same pass) and of the
  // top wall, whose particles follow it.
  if (!forces_done) evaluate_forces(true, rebuild);
  if (top.mass > 0) {
    const double g = params.gravity;
    if (top.free_y) top.vy += (top.contact_fy - top.mass * g - top.applied_force) / top.mass * half;
    if (top.free_z) top.vz += top.contact_fz / top.mass * half;
  }
  sync_top_particles();
  time += dt;
  ++step_count;
}

double System::kinetic_energy(Kind kind) const {
  const auto& p = particles;
  double e = 0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.kind_of(k) != kind) continue;
    e += 0.5 * p.mass[k] * (p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k] + p.vz[k] * p.vz[k]) +
         0.5 * p.inertia(k) * (p.wx[k] * p.wx[k] + p.wy[k] * p.wy[k] + p.wz[k] * p.wz[k]);
  }
  return e;
}

double System::total_energy() const {
  const auto& p = particles;
  double e = 0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (!is_integrated(p.kind_of(k))) continue;
    e += 0.5 * p.mass[k] * (p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k] + p.vz[k] * p.vz[k]) +
         0.5 * p.inertia(k) * (p.wx[k] * p.wx[k] + p.wy[k] * p.wy[k] + p.wz[k] * p.wz[k]) +
         p.mass[k] * params.gravity * p.y[k];
  }
  return e + elastic_energy();
}

double System::elastic_energy() const {
  const auto& p = particles;
  double e = 0;
  // Elastic energy of the Hertz springs, (8/15) Y* sqrt(R*) delta^(5/2), and of the
  // tangential springs, k_t |xi|^2 / 2.
  auto spring = [](const ContactLaw& L, double rstar, double ov, double xi2) {
    const double s = std::sqrt(rstar * ov);
    return (8.0 / 15.0) * L.youngs_star * s * ov * ov + 0.5 * 8.0 * L.shear_star * s * xi2;
  };
  for (std::size_t q = 0; q < pairs_.size(); ++q) {
    const auto a = pairs_.i[q], b = pairs_.j[q];
    const double dx = p.x[a] - p.x[b] + pairs_.shift_x[q], dy = p.y[a] - p.y[b],
                 dz = p.z[a] - p.z[b] + pairs_.shift_z[q];
    const double ov = p.radius[a] + p.radius[b] - std::sqrt(dx * dx + dy * dy + dz * dz);
    if (ov > 0) {
      const double xi2 = pairs_.xi_x[q] * pairs_.xi_x[q] + pairs_.xi_y[q] * pairs_.xi_y[q] +
                         pairs_.xi_z[q] * pairs_.xi_z[q];
      e += spring(laws_[pairs_.law[q]], pairs_.radius_star[q], ov, xi2);
    }
  }
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (!is_integrated(p.kind_of(k))) continue;
    const double ob = p.radius[k] - (p.y[k] - box.y_bottom);
    if (ob > 0) e += spring(laws_[p.kind[k] * kNumKinds + int(Kind::BottomWall)], p.radius[k], ob, 0);
    const double ot = p.radius[k] - (top.y - p.y[k]);
    if (ot > 0) e += spring(laws_[p.kind[k] * kNumKinds + int(Kind::TopWall)], p.radius[k], ot, 0);
  }
  return e;
}

}  // namespace percola
