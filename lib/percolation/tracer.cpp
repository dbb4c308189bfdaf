#include "percolation/tracer.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "core/error.hpp"
#include "core/simd.hpp"
#include "io/format.hpp"

namespace percola::percolation {

void BedStepStart::capture(const System& s) {
  const auto& p = s.particles;
  const std::size_t n = p.size();
  std::vector<double>* const to[9] = {&x, &y, &z, &vx, &vy, &vz, &wx, &wy, &wz};
  const std::vector<double>* const from[9] = {&p.x, &p.y, &p.z, &p.vx, &p.vy, &p.vz, &p.wx, &p.wy, &p.wz};
  for (auto* v : to) v->resize(n);
  image_x.resize(n), image_z.resize(n);
  // Each thread copies a range (with several, each mostly of the particles it steps).
#pragma omp parallel num_threads(s.params.threads) if (s.params.threads > 1)
  {
    const std::size_t T = std::size_t(omp_get_num_threads()), t = std::size_t(omp_get_thread_num());
    const std::size_t k0 = n * t / T, k1 = n * (t + 1) / T;
    for (int a = 0; a < 9; ++a) std::copy(from[a]->begin() + k0, from[a]->begin() + k1, to[a]->begin() + k0);
    std::copy(p.image_x.begin() + k0, p.image_x.begin() + k1, image_x.begin() + k0);
    std::copy(p.image_z.begin() + k0, p.image_z.begin() + k1, image_z.begin() + k0);
  }
  top_y = s.top.y;
  top_vx = s.top.vx, top_vy = s.top.vy, top_vz = s.top.vz;
  top_x_offset = s.top.x_offset, top_z_offset = s.top.z_offset;
  step = s.step_count;
}

namespace {

// Weights of the bed's state at a fraction of its step: displacement since the step start
// = pD D + p0 v0 + p1 v1, velocity = vD D + v0 v0 + v1 v1, spin = w0 w0 + w1 w1, where D
// is the unwrapped displacement over the step and v0, v1 (w0, w1) the start and end
// velocities (angular velocities).
struct Weights {
  double pD = 0, p0 = 0, p1 = 0;
  double vD = 0, v0 = 0, v1 = 0;
  double w0 = 0, w1 = 0;
};

void position_weights(BedInterpolation mode, double s, double dt, Weights& w) {
  switch (mode) {
    case BedInterpolation::Hermite:
      // h01 = s^2 (3 - 2 s), h10 = s (1 - s)^2, h11 = s^2 (s - 1).
      w.pD = s * s * (3 - 2 * s);
      w.p0 = dt * s * (1 - s) * (1 - s);
      w.p1 = dt * s * s * (s - 1);
      break;
    case BedInterpolation::Linear: w.pD = s, w.p0 = w.p1 = 0; break;
    case BedInterpolation::Hold: w.pD = 1, w.p0 = w.p1 = 0; break;
  }
}

void velocity_weights(BedInterpolation mode, double s, double dt, Weights& w) {
  switch (mode) {
    case BedInterpolation::Hermite:
      // Time derivatives of the position weights.
      w.vD = 6 * s * (1 - s) / dt;
      w.v0 = (1 - s) * (1 - 3 * s);
      w.v1 = s * (3 * s - 2);
      w.w0 = 1 - s, w.w1 = s;
      break;
    case BedInterpolation::Linear:
      w.vD = 1 / dt, w.v0 = w.v1 = 0;
      w.w0 = 1 - s, w.w1 = s;
      break;
    case BedInterpolation::Hold:
      w.vD = 0, w.v0 = 0, w.v1 = 1;
      w.w0 = 0, w.w1 = 1;
      break;
  }
}

inline double norm2(double a, double b, double c) { return a * a + b * b + c * c; }

// Wraps a coordinate into [0, L), counting the periods crossed (as System does).
inline void wrap(double& x, std::int32_t& image, double L) {
  const double k = std::floor(x / L);
  if (k != 0) {
    x -= k * L;
    image += std::int32_t(k);
    if (x >= L) x -= L, ++image;
  }
}

void carry_histories(const std::vector<FineNeighbour>& old_list, std::vector<FineNeighbour>& list) {
  // Both sorted by bed index: one merge.
  std::size_t a = 0;
  for (auto& e : list) {
    while (a < old_list.size() && old_list[a].bed < e.bed) ++a;
    if (a < old_list.size() && old_list[a].bed == e.bed && old_list[a].touching) {
      e.tangential_history = old_list[a].tangential_history;
      e.touching = true;
      e.reaction_force = old_list[a].reaction_force;
      e.reaction_torque = old_list[a].reaction_torque;
    }
  }
}

}  // namespace

void TracerFines::refresh_laws(const System& s) {
  laws_.assign(kNumKinds, LawFactors{});
  for (int k = 0; k < kNumKinds; ++k) laws_[k] = law_factors(s.material.law(Kind::Fine, Kind(k)));
}

void TracerFines::configure(const System& s, std::size_t count, double r, double m,
                            double max_fine_dt, double skin, BedInterpolation interpolation) {
  if (!(max_fine_dt > 0) || !(s.params.dt > 0)) throw Error("tracer: timesteps must be positive");
  interpolation_ = interpolation;
  skin_ = skin;
  // An integer number of sub-steps tiles each bed step exactly (docs/model.md, "Fines").
  substeps_ = std::max<std::int64_t>(1, std::int64_t(std::ceil(s.params.dt / max_fine_dt - 1e-9)));
  fine_dt_ = s.params.dt / double(substeps_);
  for (auto* v : {&x, &y, &z, &vx, &vy, &vz, &wx, &wy, &wz, &fx, &fy, &fz, &tx, &ty, &tz, &ref_x_,
                  &ref_y_, &ref_z_})
    v->assign(count, 0.0);
  image_x.assign(count, 0);
  image_z.assign(count, 0);
  radius.assign(count, r);
  mass.assign(count, m);
  neighbours.assign(count, {});
  bottom_plane.assign(count, {});
  top_plane.assign(count, {});
  refresh_laws(s);
  rebuild_pending_ = true;
  bound_cache_ = {};
}

void TracerFines::place(std::size_t k, double px, double py, double pz, double pvx, double pvy,
                        double pvz, double gravity) {
  x[k] = px, y[k] = py, z[k] = pz;
  image_x[k] = image_z[k] = 0;
  vx[k] = pvx, vy[k] = pvy, vz[k] = pvz;
  wx[k] = wy[k] = wz[k] = 0;
  // It overlaps nothing: its weight is the whole force, as a force evaluation would give.
  fx[k] = 0, fy[k] = -mass[k] * gravity, fz[k] = 0;
  tx[k] = ty[k] = tz[k] = 0;
  neighbours[k].clear();
  bottom_plane[k] = {};
  top_plane[k] = {};
  rebuild_pending_ = true;
}

double TracerFines::bed_path_bound(const System& s, const BedStepStart& start) const {
  // Inside the step a particle lies on its Hermite curve, within (4/27) dt (|v0| + |v1|) of
  // the chord from p0 to p1, so its distance from the reference is at most the larger
  // endpoint distance plus that bulge.
  const auto& p = s.particles;
  const double Lx = s.box.Lx, Lz = s.box.Lz;
  // The start of this step is the end of the last one: its maxima are cached when they were
  // measured from the same list build (the same values, so restarts stay bit-exact).
  BoundCache& c = bound_cache_;
  const bool cached = c.valid && c.step == start.step && c.builds == stats_.list_builds && c.particles == p.size();
  double end2 = 0, start2 = cached ? c.drift2 : 0, v0max2 = cached ? c.v2 : 0, v1max2 = 0;
  // Each thread a range of particles (the maxima do not depend on how they are split).
#pragma omp parallel num_threads(s.params.threads) reduction(max : end2, start2, v0max2, v1max2) \
    if (s.params.threads > 1)
  {
    const std::size_t T = std::size_t(omp_get_num_threads()), t = std::size_t(omp_get_thread_num());
    const std::size_t b0 = p.size() * t / T, b1 = p.size() * (t + 1) / T;
    // A particle's squared distance from its reference and squared speed, for the maxima; the
    // fines themselves and the frozen bottom wall are left out.
    auto scalar = [&](std::size_t b) {
      if (p.kind_of(b) == Kind::Fine || p.kind_of(b) == Kind::BottomWall) return;
      const double ex = (p.x[b] - bed_ref_x_[b]) + Lx * double(p.image_x[b] - bed_ref_image_x_[b]);
      const double ey = p.y[b] - bed_ref_y_[b];
      const double ez = (p.z[b] - bed_ref_z_[b]) + Lz * double(p.image_z[b] - bed_ref_image_z_[b]);
      end2 = std::max(end2, norm2(ex, ey, ez));
      v1max2 = std::max(v1max2, norm2(p.vx[b], p.vy[b], p.vz[b]));
      if (cached) return;
      const double sx = (start.x[b] - bed_ref_x_[b]) + Lx * double(start.image_x[b] - bed_ref_image_x_[b]);
      const double sy = start.y[b] - bed_ref_y_[b];
      const double sz = (start.z[b] - bed_ref_z_[b]) + Lz * double(start.image_z[b] - bed_ref_image_z_[b]);
      start2 = std::max(start2, norm2(sx, sy, sz));
      v0max2 = std::max(v0max2, norm2(start.vx[b], start.vy[b], start.vz[b]));
    };
    std::size_t b = b0;
    if (cached) {
      // The step's end only (the common case), kVec particles at a time: the same operations
      // as scalar(), whose maxima do not depend on the order.
      using namespace simd;
      typedef std::int32_t vint __attribute__((vector_size(kVec * sizeof(std::int32_t))));
      auto ints = [](const std::int32_t* a) {
        vint v;
        std::memcpy(&v, a, sizeof v);
        return v;
      };
      const vdouble vLx = vsplat(Lx), vLz = vsplat(Lz), zero = vsplat(0.0);
      const vint fine = vint{} + std::int32_t(Kind::Fine), bottom = vint{} + std::int32_t(Kind::BottomWall);
      vdouble e2max = zero, v2max = zero;
      for (; b + kVec <= b1; b += kVec) {
        const vint kind = ints(p.kind.data() + b);
        const vmask counted = __builtin_convertvector((kind != fine) & (kind != bottom), vmask);
        const vdouble ix = __builtin_convertvector(ints(p.image_x.data() + b) - ints(bed_ref_image_x_.data() + b), vdouble);
        const vdouble iz = __builtin_convertvector(ints(p.image_z.data() + b) - ints(bed_ref_image_z_.data() + b), vdouble);
        const vdouble ex = (vload(p.x.data() + b) - vload(bed_ref_x_.data() + b)) + vLx * ix;
        const vdouble ey = vload(p.y.data() + b) - vload(bed_ref_y_.data() + b);
        const vdouble ez = (vload(p.z.data() + b) - vload(bed_ref_z_.data() + b)) + vLz * iz;
        const vdouble vx = vload(p.vx.data() + b), vy = vload(p.vy.data() + b), vz = vload(p.vz.data() + b);
        const vdouble e2 = vselect(counted, ex * ex + ey * ey + ez * ez, zero);
        const vdouble v2 = vselect(counted, vx * vx + vy * vy + vz * vz, zero);
        e2max = vselect(e2 > e2max, e2, e2max);
        v2max = vselect(v2 > v2max, v2, v2max);
      }
      for (int l = 0; l < kVec; ++l) end2 = std::max(end2, e2max[l]), v1max2 = std::max(v1max2, v2max[l]);
    }
    for (; b < b1; ++b) scalar(b);
  }
  c = {true, s.step_count, stats_.list_builds, p.size(), end2, v1max2};
  const double drift2 = std::max(end2, start2);
  return std::sqrt(drift2) + 4.0 / 27.0 * s.params.dt * (std::sqrt(v0max2) + std::sqrt(v1max2));
}

void TracerFines::build_lists(const System& s) {
  const auto& p = s.particles;
  const double Lx = s.box.Lx, Lz = s.box.Lz;
  bed_ref_x_ = p.x, bed_ref_y_ = p.y, bed_ref_z_ = p.z;
  bed_ref_image_x_ = p.image_x, bed_ref_image_z_ = p.image_z;
  ++stats_.list_builds;
  if (size() == 0) return;

  // A cell grid of the bed and wall particles, cells at least one interaction range wide.
  // (Its buffers are kept between builds.)
  double rmax = 0, rfine = 0, ymin = std::numeric_limits<double>::infinity(), ymax = -ymin;
  auto& members = grid_.members;
  members.clear();
  for (std::size_t b = 0; b < p.size(); ++b) {
    if (p.kind_of(b) == Kind::Fine) continue;
    members.push_back(std::uint32_t(b));
    rmax = std::max(rmax, p.radius[b]);
    ymin = std::min(ymin, p.y[b]);
    ymax = std::max(ymax, p.y[b]);
  }
  for (double r : radius) rfine = std::max(rfine, r);
  const double cell = rfine + rmax + skin_;
  const int ncx = std::max(1, int(Lx / cell)), ncz = std::max(1, int(Lz / cell));
  const int ncy = members.empty() ? 1 : std::max(1, int((ymax - ymin) / cell) + 1);
  const double wx_ = Lx / ncx, wz_ = Lz / ncz;
  auto cell_x = [&](double px) {
    const double xw = px - Lx * std::floor(px / Lx);
    return std::clamp(int(xw / wx_), 0, ncx - 1);
  };
  auto cell_z = [&](double pz) {
    const double zw = pz - Lz * std::floor(pz / Lz);
    return std::clamp(int(zw / wz_), 0, ncz - 1);
  };
  auto cell_y = [&](double py) { return std::clamp(int((py - ymin) / cell), 0, ncy - 1); };
  const int ncells = ncx * ncy * ncz;
  auto &start = grid_.start, &sorted = grid_.sorted, &fill = grid_.fill;
  auto& cell_of = grid_.cell_of;
  start.assign(ncells + 1, 0);
  sorted.resize(members.size());
  cell_of.resize(members.size());
  for (std::size_t m = 0; m < members.size(); ++m) {
    const auto b = members[m];
    cell_of[m] = (cell_y(p.y[b]) * ncz + cell_z(p.z[b])) * ncx + cell_x(p.x[b]);
    ++start[cell_of[m] + 1];
  }
  for (int c = 0; c < ncells; ++c) start[c + 1] += start[c];
  fill.assign(start.begin(), start.end() - 1);
  for (std::size_t m = 0; m < members.size(); ++m) sorted[fill[cell_of[m]]++] = members[m];

  auto& cells = grid_.cells;
  auto& list = grid_.list;
  for (std::size_t k = 0; k < size(); ++k) {
    wrap(x[k], image_x[k], Lx);
    wrap(z[k], image_z[k], Lz);
    ref_x_[k] = x[k] + Lx * image_x[k];
    ref_y_[k] = y[k];
    ref_z_[k] = z[k] + Lz * image_z[k];
    if (members.empty()) {  // walls only: nothing but the planes to meet
      neighbours[k].clear();
      continue;
    }
    const int cx = cell_x(x[k]), cy = cell_y(y[k]), cz = cell_z(z[k]);
    cells.clear();
    for (int dy = -1; dy <= 1; ++dy) {
      const int yy = cy + dy;
      if (yy < 0 || yy >= ncy) continue;
      for (int dz = -1; dz <= 1; ++dz)
        for (int dx = -1; dx <= 1; ++dx)
          cells.push_back((yy * ncz + (cz + dz + ncz) % ncz) * ncx + (cx + dx + ncx) % ncx);
    }
    std::sort(cells.begin(), cells.end());
    cells.erase(std::unique(cells.begin(), cells.end()), cells.end());
    list.clear();
    for (int c : cells)
      for (std::uint32_t m = start[c]; m < start[c + 1]; ++m) {
        const std::uint32_t b = sorted[m];
        const double ux = (x[k] - p.x[b]) + Lx * double(image_x[k] - p.image_x[b]);
        const double uz = (z[k] - p.z[b]) + Lz * double(image_z[k] - p.image_z[b]);
        const double px = std::nearbyint(ux / Lx), pz = std::nearbyint(uz / Lz);
        const double rx = ux - px * Lx, ry = y[k] - p.y[b], rz = uz - pz * Lz;
        const double reach = radius[k] + p.radius[b] + skin_;
        if (norm2(rx, ry, rz) >= reach * reach) continue;
        FineNeighbour e;
        e.bed = b;
        e.period_x = std::int32_t(px);
        e.period_z = std::int32_t(pz);
        list.push_back(e);
      }
    // Bed-index order: the force sum does not depend on the grid.
    std::sort(list.begin(), list.end(),
              [](const FineNeighbour& a, const FineNeighbour& b) { return a.bed < b.bed; });
    carry_histories(neighbours[k], list);
    neighbours[k].swap(list);  // the old list's storage serves the next fine
  }
}

void TracerFines::emergency_build(std::size_t k, const System& s, const BedStepStart& start,
                                  const StepKinematics& kin, double frac, double extra_reach) {
  // The fine has used up its skin inside a bed step: rebuild its list alone against the bed
  // where it is now, with the reach enlarged by what any bed particle can still travel in
  // this step; a global rebuild follows at the next step.
  const auto& p = s.particles;
  Weights w;
  position_weights(interpolation_, frac, kin.dt, w);
  std::vector<FineNeighbour> list;
  for (std::size_t b = 0; b < p.size(); ++b) {
    if (p.kind_of(b) == Kind::Fine) continue;
    const double Dx = (p.x[b] - start.x[b]) + kin.Lx * double(p.image_x[b] - start.image_x[b]);
    const double Dz = (p.z[b] - start.z[b]) + kin.Lz * double(p.image_z[b] - start.image_z[b]);
    const double Dy = p.y[b] - start.y[b];
    const double bx = start.x[b] + w.pD * Dx + w.p0 * start.vx[b] + w.p1 * p.vx[b];
    const double by = start.y[b] + w.pD * Dy + w.p0 * start.vy[b] + w.p1 * p.vy[b];
    const double bz = start.z[b] + w.pD * Dz + w.p0 * start.vz[b] + w.p1 * p.vz[b];
    const double ux = (x[k] - bx) + kin.Lx * double(image_x[k] - start.image_x[b]);
    const double uz = (z[k] - bz) + kin.Lz * double(image_z[k] - start.image_z[b]);
    const double px = std::nearbyint(ux / kin.Lx), pz = std::nearbyint(uz / kin.Lz);
    const double rx = ux - px * kin.Lx, ry = y[k] - by, rz = uz - pz * kin.Lz;
    const double reach = radius[k] + p.radius[b] + skin_ + extra_reach;
    if (norm2(rx, ry, rz) >= reach * reach) continue;
    FineNeighbour e;
    e.bed = std::uint32_t(b);
    // Periods between unwrapped positions: start.image + the step's image change is folded
    // into the displacement D, so the period is relative to the unwrapped coordinates.
    e.period_x = std::int32_t(px);
    e.period_z = std::int32_t(pz);
    list.push_back(e);
  }
  carry_histories(neighbours[k], list);
  neighbours[k] = std::move(list);
  ref_x_[k] = x[k] + kin.Lx * image_x[k];
  ref_y_[k] = y[k];
  ref_z_[k] = z[k] + kin.Lz * image_z[k];
}

double TracerFines::compute_force(std::size_t k, const System& s, const BedStepStart& start,
                                  const StepKinematics& kin, double frac_end, double frac_mid) {
  const auto& p = s.particles;
  const double h = fine_dt_;
  const Integrator scheme = s.params.integrator;
  Weights w;
  position_weights(interpolation_, frac_end, kin.dt, w);
  velocity_weights(interpolation_, frac_mid, kin.dt, w);
  const double r = radius[k], m = mass[k];
  double Fx = 0, Fy = 0, Fz = 0, Tx = 0, Ty = 0, Tz = 0;
  double max_ratio = 0;

  auto apply = [&](ContactInput& c, const LawFactors& law, Vec3d& xi) {
    const ContactOutput out = hertz_mindlin(c, law, h, scheme, xi);
    Fx += out.force.x, Fy += out.force.y, Fz += out.force.z;
    Tx -= r * out.normal_x_tangential.x, Ty -= r * out.normal_x_tangential.y,
        Tz -= r * out.normal_x_tangential.z;
    max_ratio = std::max(max_ratio, c.overlap / r);
  };

  for (auto& nb : neighbours[k]) {
    const std::uint32_t b = nb.bed;
    // Displacement over the whole bed step, unwrapped through the image counters.
    const double Dx = (p.x[b] - start.x[b]) + kin.Lx * double(p.image_x[b] - start.image_x[b]);
    const double Dy = p.y[b] - start.y[b];
    const double Dz = (p.z[b] - start.z[b]) + kin.Lz * double(p.image_z[b] - start.image_z[b]);
    const double bx = w.pD * Dx + w.p0 * start.vx[b] + w.p1 * p.vx[b];
    const double by = w.pD * Dy + w.p0 * start.vy[b] + w.p1 * p.vy[b];
    const double bz = w.pD * Dz + w.p0 * start.vz[b] + w.p1 * p.vz[b];
    const double rx = (x[k] - start.x[b] - bx) +
                      kin.Lx * double(image_x[k] - start.image_x[b] - nb.period_x);
    const double ry = y[k] - start.y[b] - by;
    const double rz = (z[k] - start.z[b] - bz) +
                      kin.Lz * double(image_z[k] - start.image_z[b] - nb.period_z);
    const double reach = r + p.radius[b];
    const double r2 = norm2(rx, ry, rz);
    if (r2 >= reach * reach) {
      nb.touching = false;
      nb.tangential_history = {};
      continue;
    }
    const double dist = std::sqrt(r2);
    ContactInput c;
    c.normal = {rx / dist, ry / dist, rz / dist};
    c.overlap = reach - dist;
    // Bed velocity at the middle of the sub-step, where the fine's half-step velocity is.
    const double ubx = w.vD * Dx + w.v0 * start.vx[b] + w.v1 * p.vx[b];
    const double uby = w.vD * Dy + w.v0 * start.vy[b] + w.v1 * p.vy[b];
    const double ubz = w.vD * Dz + w.v0 * start.vz[b] + w.v1 * p.vz[b];
    c.velocity = {vx[k] - ubx, vy[k] - uby, vz[k] - ubz};
    const double rb = p.radius[b];
    c.spin = {r * wx[k] + rb * (w.w0 * start.wx[b] + w.w1 * p.wx[b]),
              r * wy[k] + rb * (w.w0 * start.wy[b] + w.w1 * p.wy[b]),
              r * wz[k] + rb * (w.w0 * start.wz[b] + w.w1 * p.wz[b])};
    if (scheme == Integrator::Improved) {
      const double hx = rx - 0.5 * h * c.velocity.x, hy = ry - 0.5 * h * c.velocity.y,
                   hz = rz - 0.5 * h * c.velocity.z;
      const double hl = std::sqrt(norm2(hx, hy, hz));
      c.half_normal = {hx / hl, hy / hl, hz / hl};
    } else {
      c.half_normal = c.normal;
    }
    c.radius_star = r * rb / (r + rb);
    c.mass_star = m;  // the bed particle counts as infinitely heavy
    nb.touching = true;
    apply(c, laws_[p.kind[b]], nb.tangential_history);
  }

  // Bottom plane, normal +y.
  const double ob = r - (y[k] - s.box.y_bottom);
  if (ob > 0) {
    ContactInput c;
    c.normal = c.half_normal = {0, 1, 0};
    c.overlap = ob;
    c.velocity = {vx[k], vy[k], vz[k]};
    c.spin = {r * wx[k], r * wy[k], r * wz[k]};
    c.radius_star = r;
    c.mass_star = m;
    bottom_plane[k].touching = true;
    apply(c, laws_[int(Kind::BottomWall)], bottom_plane[k].tangential_history);
  } else if (bottom_plane[k].touching) {
    bottom_plane[k] = {};
  }
  // Top plane, normal -y, where the rigid top wall is inside the step.
  const auto& t = s.top;
  const double y_top = start.top_y + w.pD * (t.y - start.top_y) + w.p0 * start.top_vy + w.p1 * t.vy;
  const double ot = r - (y_top - y[k]);
  if (ot > 0) {
    const double utx = w.vD * (t.x_offset - start.top_x_offset) + w.v0 * start.top_vx + w.v1 * t.vx;
    const double uty = w.vD * (t.y - start.top_y) + w.v0 * start.top_vy + w.v1 * t.vy;
    const double utz = w.vD * (t.z_offset - start.top_z_offset) + w.v0 * start.top_vz + w.v1 * t.vz;
    ContactInput c;
    c.normal = c.half_normal = {0, -1, 0};
    c.overlap = ot;
    c.velocity = {vx[k] - utx, vy[k] - uty, vz[k] - utz};
    c.spin = {r * wx[k], r * wy[k], r * wz[k]};
    c.radius_star = r;
    c.mass_star = m;
    top_plane[k].touching = true;
    apply(c, laws_[int(Kind::TopWall)], top_plane[k].tangential_history);
  } else if (top_plane[k].touching) {
    top_plane[k] = {};
  }

  fx[k] = Fx, fy[k] = Fy - m * s.params.gravity, fz[k] = Fz;
  tx[k] = Tx, ty[k] = Ty, tz[k] = Tz;
  return max_ratio;
}

void TracerFines::advance(const System& s, const BedStepStart& start) {
  if (size() == 0) return;
  if (start.x.size() != s.particles.size()) throw Error("tracer: bed step start does not match the System");
  if (s.step_count != start.step + 1) throw Error("tracer: advance() must follow exactly one bed step");
  StepKinematics kin;
  kin.dt = s.params.dt;
  kin.Lx = s.box.Lx;
  kin.Lz = s.box.Lz;
  if (std::abs(fine_dt_ * double(substeps_) - kin.dt) > 1e-12 * kin.dt)
    throw Error("tracer: the bed timestep changed since the fines were configured");

  // The lists must hold through the whole step: rebuild (bed at the step's end, fines where
  // they start) when a fine's drift plus the bed's path bound would use half the skin.
  bool rebuild = rebuild_pending_ || bed_ref_x_.size() != s.particles.size();
  double bound = 0;
  if (!rebuild) {
    bound = bed_path_bound(s, start);
    for (std::size_t k = 0; k < size() && !rebuild; ++k) {
      const double d = std::sqrt(norm2(x[k] + kin.Lx * image_x[k] - ref_x_[k], y[k] - ref_y_[k],
                                       z[k] + kin.Lz * image_z[k] - ref_z_[k]));
      rebuild = d + bound >= 0.5 * skin_;
    }
  }
  if (rebuild) {
    rebuild_pending_ = false;
    build_lists(s);
    bound = bed_path_bound(s, start);  // now relative to the step's end
  }
  if (bound >= 0.5 * skin_)
    throw Error("tracer: bed particles move " + io::number(bound) +
                " m in one bed step, more than half the fines' neighbour skin; raise --fine-skin");

  const double h = fine_dt_, half = 0.5 * h;
  const double n = double(substeps_);
  const auto& p = s.particles;
  // Bound on a bed particle's travel within this step, |p(s) - p(s')| <= 2 (max |D| +
  // Hermite bulge), for a fine that needs its list rebuilt inside the step (rare).
  auto step_bound = [&] {
    double d2 = 0, v0 = 0, v1 = 0;
    for (std::size_t b = 0; b < p.size(); ++b) {
      if (p.kind_of(b) == Kind::Fine) continue;
      const double Dx = (p.x[b] - start.x[b]) + kin.Lx * double(p.image_x[b] - start.image_x[b]);
      const double Dz = (p.z[b] - start.z[b]) + kin.Lz * double(p.image_z[b] - start.image_z[b]);
      d2 = std::max(d2, norm2(Dx, p.y[b] - start.y[b], Dz));
      v0 = std::max(v0, norm2(start.vx[b], start.vy[b], start.vz[b]));
      v1 = std::max(v1, norm2(p.vx[b], p.vy[b], p.vz[b]));
    }
    return std::sqrt(d2) + 4.0 / 27.0 * kin.dt * (std::sqrt(v0) + std::sqrt(v1));
  };
  // Fines never meet each other: each is advanced on its own, so the threads split them
  // and the result does not depend on their number.
  double max_ratio = 0;
  std::int64_t emergencies = 0, non_finite = 0;
  const std::int64_t count = std::int64_t(size());
#pragma omp parallel for num_threads(s.params.threads) schedule(static) \
    reduction(max : max_ratio) reduction(+ : emergencies, non_finite)
  for (std::int64_t kk = 0; kk < count; ++kk) {
    const std::size_t k = std::size_t(kk);
    const double m = mass[k], inertia = 0.4 * m * radius[k] * radius[k];
    double own_bound = bound, reach_extra = -1;
    for (std::int64_t j = 0; j < substeps_; ++j) {
      const double im = half / m, ii = half / inertia;
      vx[k] += fx[k] * im, vy[k] += fy[k] * im, vz[k] += fz[k] * im;
      wx[k] += tx[k] * ii, wy[k] += ty[k] * ii, wz[k] += tz[k] * ii;
      x[k] += vx[k] * h, y[k] += vy[k] * h, z[k] += vz[k] * h;
      const double frac_end = double(j + 1) / n, frac_mid = (double(j) + 0.5) / n;
      const double d = std::sqrt(norm2(x[k] + kin.Lx * image_x[k] - ref_x_[k], y[k] - ref_y_[k],
                                       z[k] + kin.Lz * image_z[k] - ref_z_[k]));
      if (d + own_bound >= skin_) {
        if (reach_extra < 0) reach_extra = 2 * step_bound();
        emergency_build(k, s, start, kin, frac_end, reach_extra);
        ++emergencies;
        own_bound = 0;  // the enlarged reach covers the bed's motion for the rest of the step
      }
      max_ratio = std::max(max_ratio, compute_force(k, s, start, kin, frac_end, frac_mid));
      vx[k] += fx[k] * im, vy[k] += fy[k] * im, vz[k] += fz[k] * im;
      wx[k] += tx[k] * ii, wy[k] += ty[k] * ii, wz[k] += tz[k] * ii;
    }
    if (!std::isfinite(x[k] + y[k] + z[k] + vx[k] + vy[k] + vz[k])) ++non_finite;
  }
  stats_.max_overlap_ratio = std::max(stats_.max_overlap_ratio, max_ratio);
  if (emergencies > 0) {
    stats_.emergency_builds += std::uint64_t(emergencies);
    rebuild_pending_ = true;  // a global rebuild restores the common reference
  }
  if (non_finite > 0) throw Error("tracer: a fine's state became non-finite (timestep too large?)");
}

void TracerFines::write(h5::File& f, const std::string& g, const System& s) const {
  auto triple = [&](const std::vector<double>& a, const std::vector<double>& b,
                    const std::vector<double>& c) {
    std::vector<double> out(3 * a.size());
    for (std::size_t k = 0; k < a.size(); ++k) out[3 * k] = a[k], out[3 * k + 1] = b[k], out[3 * k + 2] = c[k];
    return out;
  };
  const std::size_t n = size();
  const std::vector<std::size_t> n3{n, 3};
  f.write(g + "/position", triple(x, y, z), "m", n3);
  f.write(g + "/velocity", triple(vx, vy, vz), "m/s", n3);
  f.write(g + "/angular_velocity", triple(wx, wy, wz), "1/s", n3);
  f.write(g + "/force", triple(fx, fy, fz), "N", n3);
  f.write(g + "/torque", triple(tx, ty, tz), "N m", n3);
  std::vector<std::int32_t> images(2 * n);
  for (std::size_t k = 0; k < n; ++k) images[2 * k] = image_x[k], images[2 * k + 1] = image_z[k];
  f.write(g + "/image", images, "1 (periodic images crossed in x, z)", {n, 2});
  f.write(g + "/radius", radius, "m");
  f.write(g + "/mass", mass, "kg");
  f.write(g + "/reference_position", triple(ref_x_, ref_y_, ref_z_), "m (unwrapped, at the last list build)", n3);

  std::vector<double> plane_xi(6 * n);
  std::vector<std::int32_t> plane_touching(2 * n);
  for (std::size_t k = 0; k < n; ++k) {
    const Vec3d& a = bottom_plane[k].tangential_history;
    const Vec3d& b = top_plane[k].tangential_history;
    plane_xi[6 * k] = a.x, plane_xi[6 * k + 1] = a.y, plane_xi[6 * k + 2] = a.z;
    plane_xi[6 * k + 3] = b.x, plane_xi[6 * k + 4] = b.y, plane_xi[6 * k + 5] = b.z;
    plane_touching[2 * k] = bottom_plane[k].touching, plane_touching[2 * k + 1] = top_plane[k].touching;
  }
  f.write(g + "/plane_tangential_history", plane_xi, "m (bottom xyz, top xyz)", {n, 6});
  f.write(g + "/plane_touching", plane_touching, "1 (bottom, top)", {n, 2});

  // Neighbour lists, keyed by the bed particle's id.
  std::vector<std::int64_t> owner;
  std::vector<std::uint64_t> bed_id;
  std::vector<std::int32_t> period, touching;
  std::vector<double> xi;
  for (std::size_t k = 0; k < n; ++k)
    for (const auto& e : neighbours[k]) {
      owner.push_back(std::int64_t(k));
      bed_id.push_back(s.particles.id[e.bed]);
      period.push_back(e.period_x);
      period.push_back(e.period_z);
      touching.push_back(e.touching);
      xi.push_back(e.tangential_history.x);
      xi.push_back(e.tangential_history.y);
      xi.push_back(e.tangential_history.z);
    }
  const std::size_t m = owner.size();
  f.write(g + "/neighbours/fine", owner, "1 (fine index)");
  f.write(g + "/neighbours/bed_id", bed_id, "1");
  f.write(g + "/neighbours/period", period, "1 (periods between unwrapped positions, x z)", {m, 2});
  f.write(g + "/neighbours/touching", touching, "1");
  f.write(g + "/neighbours/tangential_history", xi, "m", {m, 3});
  if (coupled_) {
    std::vector<double> reaction, top_reaction;
    for (std::size_t k = 0; k < n; ++k) {
      for (const auto& e : neighbours[k])
        for (const Vec3d& v : {e.reaction_force, e.reaction_torque}) reaction.insert(reaction.end(), {v.x, v.y, v.z});
      const Vec3d& t = top_plane[k].reaction_force;
      top_reaction.insert(top_reaction.end(), {t.x, t.y, t.z});
    }
    f.write(g + "/neighbours/reaction", reaction, "N, N m (force, torque on the bed particle at the last sub-step)", {m, 6});
    f.write(g + "/top_plane_reaction", top_reaction, "N (on the top wall body at the last sub-step)", {n, 3});
  }
  f.set_attr(g, "coupled", std::int64_t(coupled_));

  const std::size_t nb = bed_ref_x_.size();
  f.write(g + "/bed_reference_position", triple(bed_ref_x_, bed_ref_y_, bed_ref_z_), "m", {nb, 3});
  std::vector<std::int32_t> bed_images(2 * nb);
  for (std::size_t b = 0; b < nb; ++b)
    bed_images[2 * b] = bed_ref_image_x_[b], bed_images[2 * b + 1] = bed_ref_image_z_[b];
  f.write(g + "/bed_reference_image", bed_images, "1", {nb, 2});

  f.set_attr(g, "substeps", substeps_);
  f.set_attr(g, "fine_dt", fine_dt_);
  f.set_attr(g, "skin", skin_);
  f.set_attr(g, "interpolation", interpolation_name(interpolation_));
  f.set_attr(g, "rebuild_pending", std::int64_t(rebuild_pending_));
  f.set_attr(g, "list_builds", std::int64_t(stats_.list_builds));
  f.set_attr(g, "emergency_builds", std::int64_t(stats_.emergency_builds));
  f.set_attr(g, "max_overlap_ratio", stats_.max_overlap_ratio);
  f.set_attr(g, "units", "fine_dt s, skin m");
}

void TracerFines::read(const h5::File& f, const std::string& g, const System& s) {
  auto split = [&](const std::string& name, std::vector<double>& a, std::vector<double>& b,
                   std::vector<double>& c) {
    const auto v = f.read_doubles(g + name);
    const std::size_t n = v.size() / 3;
    a.resize(n), b.resize(n), c.resize(n);
    for (std::size_t k = 0; k < n; ++k) a[k] = v[3 * k], b[k] = v[3 * k + 1], c[k] = v[3 * k + 2];
  };
  split("/position", x, y, z);
  const std::size_t n = x.size();
  split("/velocity", vx, vy, vz);
  split("/angular_velocity", wx, wy, wz);
  split("/force", fx, fy, fz);
  split("/torque", tx, ty, tz);
  split("/reference_position", ref_x_, ref_y_, ref_z_);
  radius = f.read_doubles(g + "/radius");
  mass = f.read_doubles(g + "/mass");
  const auto images = f.read_int32(g + "/image");
  if (vx.size() != n || radius.size() != n || mass.size() != n || images.size() != 2 * n ||
      ref_x_.size() != n)
    throw Error(f.path() + ": inconsistent tracer fine datasets");
  image_x.resize(n), image_z.resize(n);
  for (std::size_t k = 0; k < n; ++k) image_x[k] = images[2 * k], image_z[k] = images[2 * k + 1];

  const auto plane_xi = f.read_doubles(g + "/plane_tangential_history");
  const auto plane_touching = f.read_int32(g + "/plane_touching");
  if (plane_xi.size() != 6 * n || plane_touching.size() != 2 * n)
    throw Error(f.path() + ": inconsistent tracer plane histories");
  bottom_plane.assign(n, {});
  top_plane.assign(n, {});
  for (std::size_t k = 0; k < n; ++k) {
    bottom_plane[k].tangential_history = {plane_xi[6 * k], plane_xi[6 * k + 1], plane_xi[6 * k + 2]};
    top_plane[k].tangential_history = {plane_xi[6 * k + 3], plane_xi[6 * k + 4], plane_xi[6 * k + 5]};
    bottom_plane[k].touching = plane_touching[2 * k] != 0;
    top_plane[k].touching = plane_touching[2 * k + 1] != 0;
  }

  const auto owner = f.read_int64(g + "/neighbours/fine");
  const auto bed_id = f.read_uint64(g + "/neighbours/bed_id");
  const auto period = f.read_int32(g + "/neighbours/period");
  const auto touching = f.read_int32(g + "/neighbours/touching");
  const auto xi = f.read_doubles(g + "/neighbours/tangential_history");
  const std::size_t m = owner.size();
  if (bed_id.size() != m || period.size() != 2 * m || touching.size() != m || xi.size() != 3 * m)
    throw Error(f.path() + ": inconsistent tracer neighbour datasets");
  const auto index = s.particles.index_of_ids();
  neighbours.assign(n, {});
  for (std::size_t e = 0; e < m; ++e) {
    const auto it = index.find(bed_id[e]);
    if (owner[e] < 0 || std::size_t(owner[e]) >= n || it == index.end())
      throw Error(f.path() + ": tracer neighbour entry " + std::to_string(e) + " names an unknown particle");
    FineNeighbour nb;
    nb.bed = std::uint32_t(it->second);
    nb.period_x = period[2 * e];
    nb.period_z = period[2 * e + 1];
    nb.touching = touching[e] != 0;
    nb.tangential_history = {xi[3 * e], xi[3 * e + 1], xi[3 * e + 2]};
    neighbours[std::size_t(owner[e])].push_back(nb);
  }
  coupled_ = f.has_attr(g, "coupled") && f.attr_int(g, "coupled") != 0;
  if (coupled_) {
    const auto reaction = f.read_doubles(g + "/neighbours/reaction");
    const auto top_reaction = f.read_doubles(g + "/top_plane_reaction");
    if (reaction.size() != 6 * m || top_reaction.size() != 3 * n)
      throw Error(f.path() + ": inconsistent sub-cycled reactions");
    std::size_t e = 0;
    for (std::size_t k = 0; k < n; ++k) {
      for (auto& nb : neighbours[k]) {
        nb.reaction_force = {reaction[6 * e], reaction[6 * e + 1], reaction[6 * e + 2]};
        nb.reaction_torque = {reaction[6 * e + 3], reaction[6 * e + 4], reaction[6 * e + 5]};
        ++e;
      }
      top_plane[k].reaction_force = {top_reaction[3 * k], top_reaction[3 * k + 1], top_reaction[3 * k + 2]};
    }
  }

  split("/bed_reference_position", bed_ref_x_, bed_ref_y_, bed_ref_z_);
  const auto bed_images = f.read_int32(g + "/bed_reference_image");
  const std::size_t nb = bed_ref_x_.size();
  if (bed_images.size() != 2 * nb) throw Error(f.path() + ": inconsistent tracer bed reference");
  bed_ref_image_x_.resize(nb), bed_ref_image_z_.resize(nb);
  for (std::size_t b = 0; b < nb; ++b)
    bed_ref_image_x_[b] = bed_images[2 * b], bed_ref_image_z_[b] = bed_images[2 * b + 1];

  substeps_ = f.attr_int(g, "substeps");
  fine_dt_ = f.attr_double(g, "fine_dt");
  skin_ = f.attr_double(g, "skin");
  interpolation_ = parse_interpolation(f.attr_string(g, "interpolation"));
  rebuild_pending_ = f.attr_int(g, "rebuild_pending") != 0;
  bound_cache_ = {};
  stats_.list_builds = std::uint64_t(f.attr_int(g, "list_builds"));
  stats_.emergency_builds = std::uint64_t(f.attr_int(g, "emergency_builds"));
  stats_.max_overlap_ratio = f.attr_double(g, "max_overlap_ratio");
  refresh_laws(s);
}

}  // namespace percola::percolation
