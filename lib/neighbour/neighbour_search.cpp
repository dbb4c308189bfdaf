#include "neighbour/neighbour_search.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "core/material.hpp"
#include "core/simd.hpp"
#include "io/format.hpp"

namespace percola {

double contact_mass(Kind k, double m, double top_body_mass) {
  switch (k) {
    case Kind::BottomWall: return std::numeric_limits<double>::infinity();
    case Kind::TopWall: return top_body_mass;
    default: return m;
  }
}

namespace {
inline double min_image(double d, double L) { return d - L * std::nearbyint(d / L); }

// Periods to subtract from a coordinate difference |d| < L for its minimum image.
inline double periods(double d, double L) { return d > 0.5 * L ? 1.0 : (d < -0.5 * L ? -1.0 : 0.0); }

// Per cell, the neighbour cells from which it finds its pairs, as runs of consecutive cell
// indices (whose members are consecutive in the sorted particles): each pair of
// neighbouring cells is searched once, and the first run starts with the cell itself (its
// members after the particle at hand). With at least three cells along x and z this is
// the half shell of offsets (dy, dz, dx) > 0: runs of up to three cells along x. With
// fewer, where the same cell is reached through several offsets, it is every distinct
// neighbour cell not below the cell, one run each.
void build_stencils(NeighbourWorkspace& ws, int ncx, int ncy, int ncz) {
  if (ws.ncx == ncx && ws.ncy == ncy && ws.ncz == ncz && !ws.stencil_start.empty()) return;
  ws.ncx = ncx, ws.ncy = ncy, ws.ncz = ncz;
  const int ncells = ncx * ncy * ncz;
  ws.stencil_start.assign(ncells + 1, 0);
  ws.stencil.clear();
  auto cell = [&](int xx, int yy, int zz) { return std::uint32_t((yy * ncz + zz) * ncx + xx); };
  auto run = [&](std::uint32_t lo, std::uint32_t hi) {
    ws.stencil.push_back(lo);
    ws.stencil.push_back(hi);
  };
  std::uint32_t around[27];
  for (int c = 0; c < ncells; ++c) {
    const int cx = c % ncx, cz = (c / ncx) % ncz, cy = c / (ncx * ncz);
    if (ncx >= 3 && ncz >= 3) {
      // Own row: the cell itself and the next one along x.
      if (cx + 1 < ncx) {
        run(std::uint32_t(c), std::uint32_t(c + 1));
      } else {
        run(std::uint32_t(c), std::uint32_t(c));
        run(cell(0, cy, cz), cell(0, cy, cz));
      }
      // Rows (dy, dz) = (0, 1), (1, -1), (1, 0), (1, 1): three cells along x each.
      const int rows[4][2] = {{0, 1}, {1, -1}, {1, 0}, {1, 1}};
      for (const auto& r : rows) {
        const int yy = cy + r[0];
        if (yy >= ncy) continue;
        const int zz = (cz + r[1] + ncz) % ncz;
        if (cx == 0) {
          run(cell(0, yy, zz), cell(1, yy, zz));
          run(cell(ncx - 1, yy, zz), cell(ncx - 1, yy, zz));
        } else if (cx == ncx - 1) {
          run(cell(ncx - 2, yy, zz), cell(ncx - 1, yy, zz));
          run(cell(0, yy, zz), cell(0, yy, zz));
        } else {
          run(cell(cx - 1, yy, zz), cell(cx + 1, yy, zz));
        }
      }
    } else {
      int count = 0;
      for (int dy = -1; dy <= 1; ++dy) {
        const int yy = cy + dy;
        if (yy < 0 || yy >= ncy) continue;
        for (int dz = -1; dz <= 1; ++dz) {
          const int zz = (cz + dz + ncz) % ncz;
          for (int dx = -1; dx <= 1; ++dx) {
            const std::uint32_t nc = cell((cx + dx + ncx) % ncx, yy, zz);
            if (nc >= std::uint32_t(c)) around[count++] = nc;
          }
        }
      }
      std::sort(around, around + count);
      count = int(std::unique(around, around + count) - around);
      for (int k = 0; k < count; ++k) run(around[k], around[k]);  // around[0] == c
    }
    ws.stencil_start[c + 1] = std::uint32_t(ws.stencil.size() / 2);
  }
}

// The pairs found from the cells in [c0, c1), in cell order, appended to `out`.
void search_cells(const NeighbourWorkspace& ws, const NeighbourGeometry& g, int c0, int c1,
                  NeighbourWorkspace::Chunk& out) {
  using namespace simd;
  // Each row of cells (along x) lists its pairs in contact at the build first, then the
  // others, each in the order found: vectors of pairs out of contact then rarely hold a
  // contact, and the force evaluation skips them whole. Rows, not threads' ranges, so the
  // list does not depend on the number of threads. The row's pairs out of contact wait in
  // the `far_*` buffers until the row is done.
  std::size_t count = 0, far = 0;
  auto room = [](std::size_t need, std::vector<std::uint32_t>& a, std::vector<std::uint32_t>& b,
                 std::vector<std::int8_t>& periods) {
    if (need <= a.size()) return;
    const std::size_t grown = std::max<std::size_t>(4096, 2 * need);
    a.resize(grown), b.resize(grown), periods.resize(grown);
  };
  auto push = [&](std::uint32_t a, std::uint32_t b, std::int8_t code, bool in_contact) {
    if (in_contact) {
      room(count + 1, out.slot_a, out.slot_b, out.periods);
      out.slot_a[count] = a, out.slot_b[count] = b, out.periods[count] = code;
      ++count;
    } else {
      room(far + 1, out.far_a, out.far_b, out.far_periods);
      out.far_a[far] = a, out.far_b[far] = b, out.far_periods[far] = code;
      ++far;
    }
  };
  auto close_row = [&] {
    room(count + far, out.slot_a, out.slot_b, out.periods);
    std::copy(out.far_a.begin(), out.far_a.begin() + far, out.slot_a.begin() + count);
    std::copy(out.far_b.begin(), out.far_b.begin() + far, out.slot_b.begin() + count);
    std::copy(out.far_periods.begin(), out.far_periods.begin() + far, out.periods.begin() + count);
    count += far;
    far = 0;
  };
  const double Lx = g.Lx, Lz = g.Lz, skin = g.skin;
  const std::uint32_t* start = ws.cell_start.data();
  // Padded by kVec entries, so that a vector may read past the last particle.
  const double *xs = ws.xs.data(), *ys = ws.ys.data(), *zs = ws.zs.data(), *rs = ws.rs.data();
  const std::int32_t* ks = ws.ks.data();
  const vdouble vLx = vsplat(Lx), vLz = vsplat(Lz), hLx = vsplat(0.5 * Lx), hLz = vsplat(0.5 * Lz);
  const vdouble mLx = vsplat(-Lx), mLz = vsplat(-Lz), mhLx = vsplat(-0.5 * Lx), mhLz = vsplat(-0.5 * Lz);
  const vdouble zero = vsplat(0.0), vskin = vsplat(skin);
  vmask lane{};
  for (int l = 0; l < kVec; ++l) lane[l] = l;
  for (int c = c0; c < c1; ++c) {
    const std::uint32_t s0 = ws.stencil_start[c], s1 = ws.stencil_start[c + 1];
    for (std::uint32_t am = start[c]; am < start[c + 1]; ++am) {
      const Kind ka = Kind(ks[am]);
      const double xa = xs[am], ya = ys[am], za = zs[am], ra = rs[am];
      const vdouble vxa = vsplat(xa), vya = vsplat(ya), vza = vsplat(za), vra = vsplat(ra);
      for (std::uint32_t s = s0; s < s1; ++s) {
        const std::uint32_t lo = ws.stencil[2 * s], hi = ws.stencil[2 * s + 1];
        const std::uint32_t m0 = s == s0 ? am + 1 : start[lo];
        const std::uint32_t m1 = start[hi + 1];
        for (std::uint32_t mv = m0; mv < m1; mv += kVec) {
          // kVec candidates at a time: the minimum image and the distance test (the same
          // operations as periods() and the scalar test), then the hits one by one.
          const vdouble ddx = vxa - vload(xs + mv), ddz = vza - vload(zs + mv), ry = vya - vload(ys + mv);
          const vdouble rx = ddx - vselect(ddx > hLx, vLx, vselect(ddx < mhLx, mLx, zero));
          const vdouble rz = ddz - vselect(ddz > hLz, vLz, vselect(ddz < mhLz, mLz, zero));
          const vdouble contact = vra + vload(rs + mv);
          const vdouble reach = contact + vskin;
          const vdouble r2 = rx * rx + ry * ry + rz * rz;
          const vmask hit = (r2 < reach * reach) & (lane < std::int64_t(m1 - mv));
          const unsigned touching = bits(r2 < contact * contact);
          for (unsigned bset = bits(hit); bset != 0; bset &= bset - 1) {
            const unsigned l = unsigned(__builtin_ctz(bset));
            const std::uint32_t m = mv + l;
            if (pair_class(ka, Kind(ks[m])) < 0) continue;
            const double nx = periods(xa - xs[m], Lx), nz = periods(za - zs[m], Lz);
            push(am, m, std::int8_t(int(nx) + 1 + 3 * (int(nz) + 1)), (touching >> l) & 1u);
          }
        }
      }
    }
    if ((c + 1) % ws.ncx == 0 || c + 1 == c1) close_row();
  }
  out.count = count;
}

// The pair list's entries [at, at + c.count) from a piece: the particles in index order
// (i < j), the shift that turns x_i - x_j into its minimum image, R*, m*, the law, and no
// contact history yet.
void finish_pairs(const NeighbourWorkspace& ws, const NeighbourWorkspace::Chunk& c, std::size_t at,
                  const Particles& p, const NeighbourGeometry& g, PairTable& pairs) {
  const std::uint32_t* members = ws.members.data();
  for (std::size_t e = 0; e < c.count; ++e) {
    const std::size_t q = at + e;
    const std::uint32_t sa = c.slot_a[e], sb = c.slot_b[e];
    const std::uint32_t a = members[sa], b = members[sb];
    const double nx = double(c.periods[e] % 3 - 1), nz = double(c.periods[e] / 3 - 1);
    const bool a_first = a < b;
    const std::uint32_t i = a_first ? a : b, j = a_first ? b : a;
    const Kind ki = p.kind_of(i), kj = p.kind_of(j);
    pairs.i[q] = i, pairs.j[q] = j;
    pairs.slot_i[q] = a_first ? sa : sb, pairs.slot_j[q] = a_first ? sb : sa;
    pairs.shift_x[q] = a_first ? -nx * g.Lx : nx * g.Lx;
    pairs.shift_z[q] = a_first ? -nz * g.Lz : nz * g.Lz;
    pairs.radius_star[q] = p.radius[i] * p.radius[j] / (p.radius[i] + p.radius[j]);
    pairs.mass_star[q] = effective_mass(contact_mass(ki, p.mass[i], g.top_body_mass),
                                        contact_mass(kj, p.mass[j], g.top_body_mass));
    pairs.law[q] = std::uint8_t(int(ki) * kNumKinds + int(kj));
    pairs.xi_x[q] = pairs.xi_y[q] = pairs.xi_z[q] = 0;
    pairs.touching[q] = 0;
  }
}
}  // namespace

void build_pair_list(const std::vector<double>& x, const std::vector<double>& y,
                     const std::vector<double>& z, const Particles& p,
                     const NeighbourGeometry& g, PairTable& pairs) {
  NeighbourWorkspace ws;
  build_pair_list(x, y, z, p, g, pairs, ws, 1);
}

void build_pair_list(const std::vector<double>& x, const std::vector<double>& y,
                     const std::vector<double>& z, const Particles& p,
                     const NeighbourGeometry& g, PairTable& pairs, NeighbourWorkspace& ws,
                     int threads) {
  const std::size_t n = p.size();
  if (n == 0) {
    pairs.clear();
    pairs.resize_outputs();
    pairs.build_gather(0);
    return;
  }
  double rmax = 0, ymin = y[0], ymax = y[0];
  for (std::size_t k = 0; k < n; ++k) {
    rmax = std::max(rmax, p.radius[k]);
    ymin = std::min(ymin, y[k]);
    ymax = std::max(ymax, y[k]);
  }
  const double cut = 2 * rmax + g.skin;
  if (g.Lx < 2 * cut || g.Lz < 2 * cut)
    throw Error("periodic box too small: Lx and Lz must be at least " + io::number(2 * cut) +
                " m (twice the largest interaction range)");
  const int ncx = std::max(1, int(g.Lx / cut));
  const int ncz = std::max(1, int(g.Lz / cut));
  const int ncy = std::max(1, int((ymax - ymin) / cut) + 1);
  const double wx = g.Lx / ncx, wz = g.Lz / ncz, wy = cut;
  const int ncells = ncx * ncy * ncz;
  build_stencils(ws, ncx, ncy, ncz);

  // Counting sort of the particles by cell.
  ws.cell_start.assign(ncells + 1, 0);
  ws.cell.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const int cx = std::clamp(int(x[k] / wx), 0, ncx - 1);
    const int cz = std::clamp(int(z[k] / wz), 0, ncz - 1);
    const int cy = std::clamp(int((y[k] - ymin) / wy), 0, ncy - 1);
    ws.cell[k] = std::uint32_t((cy * ncz + cz) * ncx + cx);
    ++ws.cell_start[ws.cell[k] + 1];
  }
  for (int c = 0; c < ncells; ++c) ws.cell_start[c + 1] += ws.cell_start[c];
  ws.fill.assign(ws.cell_start.begin(), ws.cell_start.end() - 1);
  ws.members.resize(n);
  for (auto* v : {&ws.xs, &ws.ys, &ws.zs, &ws.rs}) v->assign(n + simd::kVec, 0.0);
  ws.ks.resize(n + simd::kVec, 0);
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint32_t m = ws.fill[ws.cell[k]]++;
    ws.members[m] = std::uint32_t(k);
    ws.xs[m] = x[k], ws.ys[m] = y[k], ws.zs[m] = z[k], ws.rs[m] = p.radius[k];
    ws.ks[m] = p.kind[k];
  }

  // Contiguous ranges of cells of about equal numbers of particles, one per thread, joined
  // in cell order: the list does not depend on the number of threads.
  const int threads_used = std::max(1, std::min(threads, ncells));
  const int T = threads_used;  // pieces
  if (int(ws.chunks.size()) < T) ws.chunks.resize(T);
  if (T > 1) {
    ws.bounds.resize(T + 1);
    int* bounds = ws.bounds.data();
    bounds[0] = 0, bounds[T] = ncells;
    for (int t = 1; t < T; ++t) {
      const std::uint32_t target = std::uint32_t(n * std::size_t(t) / std::size_t(T));
      bounds[t] = int(std::lower_bound(ws.cell_start.begin(), ws.cell_start.end() - 1, target) -
                      ws.cell_start.begin());
      bounds[t] -= bounds[t] % ncx;  // whole rows (search_cells orders each row)
      bounds[t] = std::max(bounds[t], bounds[t - 1]);
    }
#pragma omp parallel for num_threads(threads_used) schedule(static, 1)
    for (int t = 0; t < T; ++t) search_cells(ws, g, bounds[t], bounds[t + 1], ws.chunks[t]);
  } else {
    search_cells(ws, g, 0, ncells, ws.chunks[0]);
  }

  // The pieces, in order, become the list.
  ws.offsets.assign(T + 1, 0);
  std::size_t* at = ws.offsets.data();
  for (int t = 0; t < T; ++t) at[t + 1] = at[t] + ws.chunks[t].count;
  const std::size_t total = at[T];
  for (auto* v : {&pairs.i, &pairs.j, &pairs.slot_i, &pairs.slot_j}) v->resize(total);
  for (auto* v : {&pairs.shift_x, &pairs.shift_z, &pairs.radius_star, &pairs.mass_star, &pairs.xi_x,
                  &pairs.xi_y, &pairs.xi_z})
    v->resize(total);
  pairs.law.resize(total);
  pairs.touching.resize(total);
#pragma omp parallel for num_threads(threads_used) schedule(static, 1) if (T > 1)
  for (int t = 0; t < T; ++t) finish_pairs(ws, ws.chunks[t], at[t], p, g, pairs);
  pairs.order.assign(ws.members.begin(), ws.members.end());
  pairs.resize_outputs();
  pairs.build_gather(n);
}

std::vector<std::pair<std::uint64_t, std::uint64_t>> brute_force_pairs(
    const Particles& p, const NeighbourGeometry& g) {
  std::vector<std::pair<std::uint64_t, std::uint64_t>> out;
  for (std::size_t a = 0; a < p.size(); ++a)
    for (std::size_t b = a + 1; b < p.size(); ++b) {
      if (pair_class(p.kind_of(a), p.kind_of(b)) < 0) continue;
      const double rx = min_image(p.x[a] - p.x[b], g.Lx);
      const double ry = p.y[a] - p.y[b];
      const double rz = min_image(p.z[a] - p.z[b], g.Lz);
      const double reach = p.radius[a] + p.radius[b] + g.skin;
      if (rx * rx + ry * ry + rz * rz < reach * reach)
        out.emplace_back(std::min(p.id[a], p.id[b]), std::max(p.id[a], p.id[b]));
    }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace percola
