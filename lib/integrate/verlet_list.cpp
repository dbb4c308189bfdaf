#include "integrate/verlet_list.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "integrate/contact_history.hpp"

namespace percola {

void VerletList::build(const std::vector<double>& xb, const std::vector<double>& yb, const std::vector<double>& zb,
                       const Particles& p, const NeighbourGeometry& g, int threads, double bottom_plane,
                       double top_plane) {
  build_pair_list(xb, yb, zb, p, g, pairs_, search_, threads);
  ++version_;
  build_x_ = xb;
  build_y_ = yb;
  build_z_ = zb;
  built_ids_ = p.id;
  // The shear field's reference heights: the lattices' mean heights at the build, or the
  // planes where there is no lattice.
  double y0 = 0, y1 = 0, rmax = 0;
  std::size_t n0 = 0, n1 = 0;
  top_members_.clear();
  for (std::size_t k = 0; k < p.size(); ++k) {
    rmax = std::max(rmax, p.radius[k]);
    if (p.kind_of(k) == Kind::BottomWall) y0 += yb[k], ++n0;
    if (p.kind_of(k) == Kind::TopWall) y1 += yb[k], ++n1, top_members_.push_back(std::uint32_t(k));
  }
  y0_ = n0 > 0 ? y0 / double(n0) : bottom_plane;
  const double top_y = n1 > 0 ? y1 / double(n1) : top_plane;
  height_ = top_y - y0_ > 0 ? top_y - y0_ : 0.0;
  strain_ = 0;
  reach_max_ = 2 * rmax;
}

void VerletList::rebuild(const Particles& p, const NeighbourGeometry& g, int threads, double bottom_plane,
                         double top_plane) {
  const auto& ids = p.id;
  const bool same = built_ids_.size() <= ids.size() && std::equal(built_ids_.begin(), built_ids_.end(), ids.begin());
  std::vector<HistoryEntry> by_id;
  if (!same) {
    for (std::size_t q = 0; q < pairs_.size(); ++q)
      if (pairs_.touching[q] && pairs_.i[q] < built_ids_.size() && pairs_.j[q] < built_ids_.size())
        by_id.push_back({built_ids_[pairs_.i[q]], built_ids_[pairs_.j[q]],
                         {pairs_.xi_x[q], pairs_.xi_y[q], pairs_.xi_z[q]}});
  }
  std::swap(pairs_, old_pairs_);
  build(p.x, p.y, p.z, p, g, threads, bottom_plane, top_plane);
  if (same) {
    transfer_histories(p.size(), threads);
  } else {
    HistoryTable(std::move(by_id)).attach(p, pairs_);
  }
}

void VerletList::transfer_histories(std::size_t n, int threads) {
  // The previous list's contacts grouped by their first particle (counting sort), then
  // each new pair looks among the few contacts of its first particle. Both lists have
  // i < j, so a history is copied as it is.
  const PairTable& O = old_pairs_;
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
#pragma omp parallel for num_threads(threads) schedule(static)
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

void VerletList::restore(const std::vector<double>& xb, const std::vector<double>& yb, const std::vector<double>& zb,
                         const Particles& p, const NeighbourGeometry& g, int threads, double bottom_plane,
                         double top_plane, const std::vector<HistoryEntry>& pair_histories, double strain) {
  build(xb, yb, zb, p, g, threads, bottom_plane, top_plane);
  strain_ = strain;
  HistoryTable(pair_histories).attach(p, pairs_);
}

void VerletList::append_histories(const Particles& p, std::vector<HistoryEntry>& out) const {
  for (std::size_t q = 0; q < pairs_.size(); ++q)
    if (pairs_.touching[q])
      out.push_back({p.id[pairs_.i[q]], p.id[pairs_.j[q]], {pairs_.xi_x[q], pairs_.xi_y[q], pairs_.xi_z[q]}});
}

void VerletList::forget(std::size_t k) {
  for (std::size_t q = 0; q < pairs_.size(); ++q)
    if (pairs_.i[q] == k || pairs_.j[q] == k) {
      pairs_.touching[q] = 0;
      pairs_.xi_x[q] = pairs_.xi_y[q] = pairs_.xi_z[q] = 0;
    }
}

bool VerletList::holds(double worst2, const double lo[3], const double hi[3], double skin, bool flow_skin) const {
  const double allowance = affine_skin_allowance(strain_, reach_max_, skin);
  const double a2 = allowance * allowance;
  double box2 = 0;
  for (int c = 0; c < 3; ++c) box2 += 0.25 * (hi[c] - lo[c]) * (hi[c] - lo[c]);
  return allowance > 0 && (worst2 <= a2 || (flow_skin && box2 <= a2));
}

}  // namespace percola
