// The only translation unit that includes CGAL.
#include "throats/triangulation.hpp"

#include <CGAL/Delaunay_triangulation_3.h>
#include <CGAL/Delaunay_triangulation_cell_base_3.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Regular_triangulation_3.h>
#include <CGAL/Regular_triangulation_cell_base_3.h>
#include <CGAL/Regular_triangulation_vertex_base_3.h>
#include <CGAL/Triangulation_data_structure_3.h>
#include <CGAL/Triangulation_vertex_base_with_info_3.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <tuple>
#include <utility>

#include "core/error.hpp"
#include "io/format.hpp"

namespace percola::throats {

std::string to_string(TriangulationKind kind) {
  return kind == TriangulationKind::regular ? "regular" : "delaunay";
}

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using ImageIndex = std::uint32_t;

using DelaunayVb = CGAL::Triangulation_vertex_base_with_info_3<ImageIndex, K>;
using DelaunayCb = CGAL::Delaunay_triangulation_cell_base_3<K>;
using DelaunayTds = CGAL::Triangulation_data_structure_3<DelaunayVb, DelaunayCb>;
using Delaunay = CGAL::Delaunay_triangulation_3<K, DelaunayTds>;

using RegularVb = CGAL::Triangulation_vertex_base_with_info_3<
    ImageIndex, K, CGAL::Regular_triangulation_vertex_base_3<K>>;
using RegularCb = CGAL::Regular_triangulation_cell_base_3<K>;
using RegularTds = CGAL::Triangulation_data_structure_3<RegularVb, RegularCb>;
using Regular = CGAL::Regular_triangulation_3<K, RegularTds>;

std::int64_t floor_div(std::int64_t a, std::int64_t b) {
  std::int64_t q = a / b;
  if ((a % b != 0) && ((a < 0) != (b < 0))) --q;
  return q;
}

// One vertex particle in the primary cell. Coordinates are snapped to a grid of
// spacing q (a power of two, ~1e-12 of the box) so that image copies are exact
// translates: the exact predicates then decide every copy of a degenerate
// (cospherical) configuration the same way, and periodic copies of a facet agree.
struct Primary {
  std::size_t particle;
  std::int64_t gx, gy, gz;  // snapped, wrapped coordinates in units of q
  int wrap_x, wrap_z;       // periods subtracted to wrap the raw position
};

struct Image {
  std::uint32_t primary;  // index into the Primary list
  int sx, sz;             // image shift in periods
};

class PeriodicBed {
 public:
  PeriodicBed(const Bed& bed, const ThroatOptions& options) : bed_(bed), options_(options) {
    double scale = std::max(bed.Lx, bed.Lz);
    scale = std::max({scale, std::abs(bed.y_bottom), std::abs(bed.y_top)});
    for (std::size_t i = 0; i < bed.size(); ++i)
      for (double c : bed.position[i]) scale = std::max(scale, std::abs(c));
    q_ = std::ldexp(1.0, std::ilogb(scale) - 40);
    nx_ = std::llround(bed.Lx / q_);
    nz_ = std::llround(bed.Lz / q_);
    for (std::size_t i = 0; i < bed.size(); ++i) {
      if (bed.kind[i] == kFine) continue;
      const auto& p = bed.position[i];
      const std::int64_t rx = std::llround(p[0] / q_), rz = std::llround(p[2] / q_);
      Primary v;
      v.particle = i;
      const std::int64_t wx = floor_div(rx, nx_), wz = floor_div(rz, nz_);
      v.gx = rx - wx * nx_;
      v.gy = std::llround(p[1] / q_);
      v.gz = rz - wz * nz_;
      v.wrap_x = static_cast<int>(wx);
      v.wrap_z = static_cast<int>(wz);
      primary_.push_back(v);
      if (bed.kind[i] == kBed) ++n_bed_;
      else ++n_wall_;
    }
    if (n_bed_ < 4)
      throw Error("the bed has " + std::to_string(n_bed_) +
                  " bed particles (kind 0); a triangulation needs at least 4");
    reject_duplicates();
    max_weight_ = 0;
    for (const auto& v : primary_) max_weight_ = std::max(max_weight_, weight(v.particle));
  }

  std::size_t n_bed() const { return n_bed_; }
  std::size_t n_wall() const { return n_wall_; }

  // All image copies with x and z inside [-margin, L + margin).
  void make_images(double margin) {
    margin_q_ = static_cast<std::int64_t>(std::ceil(margin / q_));
    const int kx = static_cast<int>((margin_q_ + nx_ - 1) / nx_);
    const int kz = static_cast<int>((margin_q_ + nz_ - 1) / nz_);
    images_.clear();
    for (int sx = -kx; sx <= kx; ++sx)
      for (int sz = -kz; sz <= kz; ++sz)
        for (std::uint32_t i = 0; i < primary_.size(); ++i) {
          const std::int64_t x = primary_[i].gx + sx * nx_, z = primary_[i].gz + sz * nz_;
          if (x >= -margin_q_ && x < nx_ + margin_q_ && z >= -margin_q_ && z < nz_ + margin_q_)
            images_.push_back({i, sx, sz});
        }
    if (images_.size() > std::numeric_limits<ImageIndex>::max())
      throw Error("too many particle images for the triangulation");
  }

  std::size_t n_images() const { return images_.size(); }
  double margin() const { return static_cast<double>(margin_q_) * q_; }

  // Snapped position of an image (exact in double).
  std::array<double, 3> grid_position(ImageIndex k) const {
    const auto& im = images_[k];
    const auto& v = primary_[im.primary];
    return {static_cast<double>(v.gx + im.sx * nx_) * q_, static_cast<double>(v.gy) * q_,
            static_cast<double>(v.gz + im.sz * nz_) * q_};
  }

  // Physical (unsnapped) position of an image, used for the constriction geometry.
  Vec3 position(ImageIndex k) const {
    const auto& im = images_[k];
    const auto& v = primary_[im.primary];
    const auto& p = bed_.position[v.particle];
    return {p[0] + (im.sx - v.wrap_x) * bed_.Lx, p[1], p[2] + (im.sz - v.wrap_z) * bed_.Lz};
  }

  std::size_t particle(ImageIndex k) const { return primary_[images_[k].primary].particle; }
  const Image& image(ImageIndex k) const { return images_[k]; }
  bool is_bed(ImageIndex k) const { return bed_.kind[particle(k)] == kBed; }
  double radius(ImageIndex k) const { return bed_.radius[particle(k)]; }
  double weight(std::size_t particle) const {
    return options_.triangulation == TriangulationKind::regular
               ? bed_.radius[particle] * bed_.radius[particle]
               : 0.0;
  }

  // True when the cell's circumscribed (orthogonal) sphere, grown by the largest
  // weight, lies inside the replicated region in x and z, so no particle left out of
  // the image set can be in conflict with it: the cell is a cell of the periodic
  // triangulation. Numerically flat cells (circumradius beyond 1e3 d) are not judged.
  bool cell_is_periodic_cell(const std::array<ImageIndex, 4>& cell) const {
    std::array<std::array<double, 3>, 4> p;
    std::array<double, 4> w;
    for (int k = 0; k < 4; ++k) {
      p[k] = grid_position(cell[k]);
      w[k] = weight(particle(cell[k]));
    }
    // 2 (p_i - p_0) . c = |p_i - p_0|^2 - (w_i - w_0), c relative to p_0 (Cramer).
    double m[3][3], rhs[3];
    for (int i = 0; i < 3; ++i) {
      double s = 0;
      for (int j = 0; j < 3; ++j) {
        m[i][j] = 2 * (p[i + 1][j] - p[0][j]);
        s += (p[i + 1][j] - p[0][j]) * (p[i + 1][j] - p[0][j]);
      }
      rhs[i] = s - (w[i + 1] - w[0]);
    }
    auto det3 = [](const double a[3][3]) {
      return a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
             a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
             a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
    };
    const double det = det3(m);
    double c[3];
    for (int col = 0; col < 3; ++col) {
      double mc[3][3];
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) mc[i][j] = (j == col) ? rhs[i] : m[i][j];
      c[col] = det3(mc) / det;
    }
    const double rho2 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2] - w[0];
    const double reach = std::sqrt(std::max(rho2, 0.0) + max_weight_);
    if (!std::isfinite(reach) || reach > 1e3 * bed_.d) return true;
    const double cx = p[0][0] + c[0], cz = p[0][2] + c[2];
    const double lo = -margin(), hi_x = nx_ * q_ + margin(), hi_z = nz_ * q_ + margin();
    return cx - reach >= lo && cx + reach <= hi_x && cz - reach >= lo && cz + reach <= hi_z;
  }

  ConstrictionDefinition constriction() const { return options_.constriction; }

  double band_low_y() const {
    return bed_.y_bottom + options_.band_low * (bed_.y_top - bed_.y_bottom);
  }
  double band_high_y() const {
    return bed_.y_bottom + options_.band_high * (bed_.y_top - bed_.y_bottom);
  }

 private:
  void reject_duplicates() const {
    std::vector<std::size_t> order(primary_.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    auto key = [&](std::size_t i) {
      return std::tie(primary_[i].gx, primary_[i].gy, primary_[i].gz);
    };
    std::sort(order.begin(), order.end(), [&](auto a, auto b) { return key(a) < key(b); });
    for (std::size_t k = 1; k < order.size(); ++k)
      if (key(order[k - 1]) == key(order[k])) {
        auto name = [&](std::size_t i) {
          const std::size_t p = primary_[i].particle;
          return std::to_string(bed_.id.empty() ? p : bed_.id[p]);
        };
        throw Error("particles " + name(order[k - 1]) + " and " + name(order[k]) +
                    " have the same centre; cannot triangulate duplicate points");
      }
  }

  const Bed& bed_;
  const ThroatOptions& options_;
  double q_ = 0;
  std::int64_t nx_ = 0, nz_ = 0, margin_q_ = 0;
  std::vector<Primary> primary_;
  std::vector<Image> images_;
  std::size_t n_bed_ = 0, n_wall_ = 0;
  double max_weight_ = 0;
};

template <class Tr>
Tr triangulate(const PeriodicBed& bed);

template <>
Delaunay triangulate<Delaunay>(const PeriodicBed& bed) {
  std::vector<std::pair<K::Point_3, ImageIndex>> points;
  points.reserve(bed.n_images());
  for (ImageIndex k = 0; k < bed.n_images(); ++k) {
    const auto p = bed.grid_position(k);
    points.emplace_back(K::Point_3(p[0], p[1], p[2]), k);
  }
  return Delaunay(points.begin(), points.end());
}

template <>
Regular triangulate<Regular>(const PeriodicBed& bed) {
  std::vector<std::pair<K::Weighted_point_3, ImageIndex>> points;
  points.reserve(bed.n_images());
  for (ImageIndex k = 0; k < bed.n_images(); ++k) {
    const auto p = bed.grid_position(k);
    points.emplace_back(K::Weighted_point_3(K::Point_3(p[0], p[1], p[2]), bed.weight(bed.particle(k))), k);
  }
  return Regular(points.begin(), points.end());
}

// Scans the facets of one triangulation; false when a counted facet's cells could not
// be shown to be periodic cells (the margin must grow).
template <class Tr>
bool census_of(const PeriodicBed& bed, FacetCensus& out) {
  const Tr tr = triangulate<Tr>(bed);
  if (tr.dimension() < 3)
    throw Error("the bed and wall particles are coplanar; cannot build a 3-D triangulation");
  out.facets.clear();
  out.n_rejected_wall = out.n_rejected_hull = 0;
  out.n_vertices = tr.number_of_vertices();
  const double y_low = bed.band_low_y(), y_high = bed.band_high_y();

  auto cell_vertices = [&](typename Tr::Cell_handle c) {
    return std::array<ImageIndex, 4>{c->vertex(0)->info(), c->vertex(1)->info(),
                                     c->vertex(2)->info(), c->vertex(3)->info()};
  };
  auto touches_wall = [&](const std::array<ImageIndex, 4>& c) {
    return std::any_of(c.begin(), c.end(), [&](ImageIndex k) { return !bed.is_bed(k); });
  };

  for (auto f = tr.finite_facets_begin(); f != tr.finite_facets_end(); ++f) {
    const auto cell = f->first;
    const int i = f->second;
    std::array<ImageIndex, 3> v = {cell->vertex((i + 1) & 3)->info(),
                                   cell->vertex((i + 2) & 3)->info(),
                                   cell->vertex((i + 3) & 3)->info()};
    // Vertices in (particle, shift) order, so that the geometry below is computed with
    // the same operands, to the last bit, whatever CGAL's traversal order.
    auto order_key = [&](ImageIndex k) {
      return std::make_tuple(bed.particle(k), bed.image(k).sx, bed.image(k).sz);
    };
    std::sort(v.begin(), v.end(),
              [&](ImageIndex a, ImageIndex b) { return order_key(a) < order_key(b); });
    // Canonical copy: the smallest vertex by (particle, shift) must be a primary copy.
    if (bed.image(v[0]).sx != 0 || bed.image(v[0]).sz != 0) continue;

    Vec3 centroid = {0, 0, 0};
    std::array<Sphere, 3> spheres;
    for (int k = 0; k < 3; ++k) {
      spheres[k] = {bed.position(v[k]), bed.radius(v[k])};
      for (int c = 0; c < 3; ++c) centroid[c] += spheres[k].centre[c] / 3;
    }
    if (!(centroid[1] >= y_low && centroid[1] < y_high)) continue;
    if (!bed.is_bed(v[0]) || !bed.is_bed(v[1]) || !bed.is_bed(v[2])) {
      ++out.n_rejected_wall;
      continue;
    }
    const auto other = cell->neighbor(i);
    if (tr.is_infinite(cell) || tr.is_infinite(other)) {
      ++out.n_rejected_hull;
      continue;
    }
    const auto a = cell_vertices(cell), b = cell_vertices(other);
    if (!bed.cell_is_periodic_cell(a) || !bed.cell_is_periodic_cell(b)) return false;
    if (touches_wall(a) || touches_wall(b)) {
      ++out.n_rejected_wall;
      continue;
    }
    ThroatFacet facet;
    for (int k = 0; k < 3; ++k) {
      facet.particle[k] = bed.particle(v[k]);
      facet.image[k] = {bed.image(v[k]).sx, bed.image(v[k]).sz};
    }
    facet.centroid = centroid;
    const ConstrictionPair discs = constriction_discs(spheres[0], spheres[1], spheres[2]);
    facet.diameter_tangent = diameter_of(discs.tangent);
    facet.diameter_in_facet = diameter_of(discs.in_facet);
    facet.tangent_fallback = discs.tangent.tangent_fallback;
    facet.tangent_centre_outside = discs.tangent.centre_outside;
    facet.diameter = bed.constriction() == ConstrictionDefinition::tangent ? facet.diameter_tangent
                                                                          : facet.diameter_in_facet;
    out.facets.push_back(facet);
  }
  return true;
}

}  // namespace

FacetCensus band_facets(const Bed& bed, const ThroatOptions& options) {
  bed.validate();
  if (!(options.band_low >= 0 && options.band_low < options.band_high && options.band_high <= 1))
    throw Error("the measurement band must satisfy 0 <= band_low < band_high <= 1 (fractions of h)");
  if (!(options.image_margin_over_d > 0)) throw Error("the image margin must be positive");
  PeriodicBed periodic(bed, options);
  FacetCensus out;
  out.n_bed = periodic.n_bed();
  out.n_wall = periodic.n_wall();
  // Beyond a few box lengths a failed check means a bed too sparse to be a packing.
  const double max_margin = std::max(32 * bed.d, 4 * std::max(bed.Lx, bed.Lz));
  for (double margin = options.image_margin_over_d * bed.d;; margin *= 2) {
    if (margin > max_margin)
      throw Error("the periodic triangulation could not be closed within an image margin of " +
                  io::number(max_margin / bed.d) + " d; the bed is too sparse");
    periodic.make_images(margin);
    const bool closed = options.triangulation == TriangulationKind::regular
                            ? census_of<Regular>(periodic, out)
                            : census_of<Delaunay>(periodic, out);
    if (closed) break;
  }
  out.image_margin = periodic.margin();
  out.constriction = options.constriction;
  for (const auto& f : out.facets) {
    out.n_tangent_fallback += f.tangent_fallback;
    out.n_centre_outside += f.tangent_centre_outside;
  }
  // Canonical vertex order inside a facet and facets ordered by their particles: the
  // output does not depend on CGAL's traversal order.
  for (auto& f : out.facets) {
    std::array<int, 3> idx = {0, 1, 2};
    std::sort(idx.begin(), idx.end(), [&](int a, int b) {
      return std::tie(f.particle[a], f.image[a]) < std::tie(f.particle[b], f.image[b]);
    });
    const auto particle = f.particle;
    const auto image = f.image;
    for (int k = 0; k < 3; ++k) {
      f.particle[k] = particle[idx[k]];
      f.image[k] = image[idx[k]];
    }
  }
  std::sort(out.facets.begin(), out.facets.end(), [](const ThroatFacet& a, const ThroatFacet& b) {
    return std::tie(a.particle, a.image) < std::tie(b.particle, b.image);
  });
  return out;
}

}  // namespace percola::throats
