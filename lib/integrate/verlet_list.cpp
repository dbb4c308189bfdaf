#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.hpp"
#include "integrate/system.hpp"
#include "neighbour/neighbour_search.hpp"

namespace percola {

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

}  // namespace percola
