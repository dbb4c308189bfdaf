#pragma once
// Contact histories keyed by particle ids (docs/model.md, "Contact law" and "Checkpoints and
// files"): what a checkpoint stores, and what carries the histories through a rebuild of
// the Verlet list when the particles are no longer those of the last build. Entries are
// kept canonical (id_i < id_j, the tangential history flipped with them) and sorted, so a
// pair is found by its two ids in either order.
#include <cstdint>
#include <vector>

#include "core/particles.hpp"
#include "neighbour/pair_table.hpp"

namespace percola {

class HistoryTable {
 public:
  HistoryTable() = default;
  explicit HistoryTable(std::vector<HistoryEntry> entries);

  std::size_t size() const { return sorted_.size(); }
  // The history of the contact of particles a and b, as seen from a (xi of a relative to
  // b), into xi; false when there is none.
  bool find(std::uint64_t a, std::uint64_t b, double xi[3]) const;
  // Gives every pair of `pairs` (indices into `p`) that has a history its history, marked
  // touching.
  void attach(const Particles& p, PairTable& pairs) const;

 private:
  std::vector<HistoryEntry> sorted_;
};

}  // namespace percola
