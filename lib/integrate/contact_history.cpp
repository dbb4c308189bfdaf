#include "integrate/contact_history.hpp"

#include <algorithm>
#include <utility>

namespace percola {
namespace {
bool before(const HistoryEntry& u, const HistoryEntry& v) {
  return u.id_i != v.id_i ? u.id_i < v.id_i : u.id_j < v.id_j;
}
}  // namespace

HistoryTable::HistoryTable(std::vector<HistoryEntry> entries) : sorted_(std::move(entries)) {
  for (auto& e : sorted_)
    if (e.id_i > e.id_j) {
      std::swap(e.id_i, e.id_j);
      for (double& c : e.xi) c = -c;
    }
  std::sort(sorted_.begin(), sorted_.end(), before);
}

bool HistoryTable::find(std::uint64_t a, std::uint64_t b, double xi[3]) const {
  const bool flip = a > b;
  const std::uint64_t lo = flip ? b : a, hi = flip ? a : b;
  const auto it = std::lower_bound(sorted_.begin(), sorted_.end(), HistoryEntry{lo, hi, {}}, before);
  if (it == sorted_.end() || it->id_i != lo || it->id_j != hi) return false;
  const double s = flip ? -1.0 : 1.0;
  for (int c = 0; c < 3; ++c) xi[c] = s * it->xi[c];
  return true;
}

void HistoryTable::attach(const Particles& p, PairTable& pairs) const {
  for (std::size_t q = 0; q < pairs.size(); ++q) {
    double xi[3];
    if (find(p.id[pairs.i[q]], p.id[pairs.j[q]], xi)) {
      pairs.xi_x[q] = xi[0];
      pairs.xi_y[q] = xi[1];
      pairs.xi_z[q] = xi[2];
      pairs.touching[q] = 1;
    }
  }
}

}  // namespace percola
