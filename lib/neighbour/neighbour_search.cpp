#include "neighbour/neighbour_search.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "core/material.hpp"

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
}  // namespace

void build_pair_list(const std::vector<double>& x, const std::vector<double>& y,
                     const std::vector<double>& z, const Particles& p,
                     const NeighbourGeometry& g, PairTable& pairs) {
  pairs.clear();
  const std::size_t n = p.size();
  if (n == 0) {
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
    throw Error("periodic box too small: Lx and Lz must be at least " + std::to_string(2 * cut) +
                " m (twice the largest interaction range)");
  const int ncx = std::max(1, int(g.Lx / cut));
  const int ncz = std::max(1, int(g.Lz / cut));
  const int ncy = std::max(1, int((ymax - ymin) / cut) + 1);
  const double wx = g.Lx / ncx, wz = g.Lz / ncz, wy = cut;
  auto cell_of = [&](std::size_t k) {
    int cx = std::clamp(int(x[k] / wx), 0, ncx - 1);
    int cz = std::clamp(int(z[k] / wz), 0, ncz - 1);
    int cy = std::clamp(int((y[k] - ymin) / wy), 0, ncy - 1);
    return (cy * ncz + cz) * ncx + cx;
  };
  const int ncells = ncx * ncy * ncz;
  std::vector<std::uint32_t> start(ncells + 1, 0), members(n);
  std::vector<int> cell(n);
  for (std::size_t k = 0; k < n; ++k) {
    cell[k] = cell_of(k);
    ++start[cell[k] + 1];
  }
  for (int c = 0; c < ncells; ++c) start[c + 1] += start[c];
  {
    std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
    for (std::size_t k = 0; k < n; ++k) members[fill[cell[k]]++] = std::uint32_t(k);
  }

  std::vector<int> neighbours;
  neighbours.reserve(27);
  for (std::size_t a = 0; a < n; ++a) {
    const Kind ka = p.kind_of(a);
    const int c = cell[a];
    const int cx = c % ncx, cz = (c / ncx) % ncz, cy = c / (ncx * ncz);
    neighbours.clear();
    for (int dy = -1; dy <= 1; ++dy) {
      const int yy = cy + dy;
      if (yy < 0 || yy >= ncy) continue;
      for (int dz = -1; dz <= 1; ++dz) {
        const int zz = (cz + dz + ncz) % ncz;
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = (cx + dx + ncx) % ncx;
          neighbours.push_back((yy * ncz + zz) * ncx + xx);
        }
      }
    }
    // With fewer than three cells along a periodic direction the same cell appears twice.
    std::sort(neighbours.begin(), neighbours.end());
    neighbours.erase(std::unique(neighbours.begin(), neighbours.end()), neighbours.end());
    for (int nc : neighbours) {
      for (std::uint32_t m = start[nc]; m < start[nc + 1]; ++m) {
        const std::uint32_t b = members[m];
        if (b <= a) continue;
        const Kind kb = p.kind_of(b);
        if (pair_class(ka, kb) < 0) continue;
        const double ddx = x[a] - x[b], ddz = z[a] - z[b];
        const double sx = min_image(ddx, g.Lx) - ddx, sz = min_image(ddz, g.Lz) - ddz;
        const double rx = ddx + sx, ry = y[a] - y[b], rz = ddz + sz;
        const double reach = p.radius[a] + p.radius[b] + g.skin;
        if (rx * rx + ry * ry + rz * rz >= reach * reach) continue;
        const double rstar = p.radius[a] * p.radius[b] / (p.radius[a] + p.radius[b]);
        const double mstar = effective_mass(contact_mass(ka, p.mass[a], g.top_body_mass),
                                            contact_mass(kb, p.mass[b], g.top_body_mass));
        pairs.push(std::uint32_t(a), b, sx, sz, rstar, mstar,
                   std::uint8_t(int(ka) * kNumKinds + int(kb)));
      }
    }
  }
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
