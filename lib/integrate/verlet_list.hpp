#pragma once
// The Verlet list (docs/model.md, "Neighbour list"): every pair of particles within the
// skin of touching at the build, the positions it was built at, the walls' shear field
// since the build, the rebuild policy, and the carrying over of contact histories through
// a rebuild.
//
// Rebuild policy (Parameters::flow_skin): the list holds while every particle's
// displacement since the build, relative to the shear field u = strain (y_build - y0) e_x
// (y0 the bottom lattice's mean height, the strain the top wall's x displacement over the
// lattices' distance), is within the skin allowance (affine_skin_allowance), or, since a
// common translation of all particles changes no separation, while half the diagonal of
// the box holding every such displacement is. Without flow_skin: while every whole
// displacement is within half the skin.
#include <cstdint>
#include <vector>

#include "core/particles.hpp"
#include "neighbour/neighbour_search.hpp"
#include "neighbour/pair_table.hpp"

namespace percola {

class VerletList {
 public:
  // Builds the list at (xb, yb, zb) for the particles `p` (their radii, kinds and ids), and
  // the shear field's reference heights: the bottom and top lattices' mean heights at the
  // build, or `bottom_plane` and `top_plane` where a lattice is missing. No histories.
  void build(const std::vector<double>& xb, const std::vector<double>& yb, const std::vector<double>& zb,
             const Particles& p, const NeighbourGeometry& g, int threads, double bottom_plane, double top_plane);
  // Builds anew at the particles' current positions and carries every contact's history
  // over: by index while the particles are those of the last build (the same ids at the
  // same indices, perhaps with more appended), by id otherwise.
  void rebuild(const Particles& p, const NeighbourGeometry& g, int threads, double bottom_plane, double top_plane);
  // Builds at the stored build positions with the shear field's strain since then, and
  // attaches the stored (id-keyed) pair histories: a checkpoint's list, exactly.
  void restore(const std::vector<double>& xb, const std::vector<double>& yb, const std::vector<double>& zb,
               const Particles& p, const NeighbourGeometry& g, int threads, double bottom_plane,
               double top_plane, const std::vector<HistoryEntry>& pair_histories, double strain);

  // The id-keyed histories of the pairs in contact, appended to `out`.
  void append_histories(const Particles& p, std::vector<HistoryEntry>& out) const;
  // Forgets the histories of particle k's pairs (it was moved elsewhere).
  void forget(std::size_t k);

  // The shear field advances with the top wall's x displacement dx (no field without two
  // lattices or planes apart).
  void shear(double dx) {
    if (height_ > 0) strain_ += dx / height_;
  }
  // Whether the list still holds every pair that can touch, given the particles' largest
  // squared displacement since the build relative to the shear field and the box [lo, hi]
  // that holds every component of those displacements (the policy above).
  bool holds(double worst2, const double lo[3], const double hi[3], double skin, bool flow_skin) const;
  // Whether the list was built for n particles (none added since), and its cell order too.
  bool built_for(std::size_t n) const { return build_x_.size() == n; }
  bool current(std::size_t n) const { return build_x_.size() == n && pairs_.order.size() == n; }

  PairTable& pairs() { return pairs_; }
  const PairTable& pairs() const { return pairs_; }
  const std::vector<double>& build_x() const { return build_x_; }
  const std::vector<double>& build_y() const { return build_y_; }
  const std::vector<double>& build_z() const { return build_z_; }
  double strain() const { return strain_; }
  double y0() const { return y0_; }
  double height() const { return height_; }
  // Changes with every build (the threads' plan follows it).
  std::uint64_t version() const { return version_; }
  // The top wall's particles at the build, in index order.
  const std::vector<std::uint32_t>& top_members() const { return top_members_; }

 private:
  void transfer_histories(std::size_t n, int threads);
  PairTable pairs_;
  std::vector<double> build_x_, build_y_, build_z_;
  double strain_ = 0, y0_ = 0, height_ = 0, reach_max_ = 0;
  std::uint64_t version_ = 0;
  std::vector<std::uint32_t> top_members_;
  // Rebuild scratch, kept so that rebuilds in the step loop do not allocate: the previous
  // list (for its histories), the ids the list was built with, the previous list's
  // contacts grouped by their first particle, and the cell search's buffers.
  PairTable old_pairs_;
  std::vector<std::uint64_t> built_ids_;
  std::vector<std::uint32_t> old_head_, old_fill_, old_index_;
  NeighbourWorkspace search_;
};

}  // namespace percola
