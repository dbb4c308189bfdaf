#pragma once
// Cell-list construction of the Verlet pair list, periodic in x and z. Pairs that can
// never interact (two wall particles, two fines) are never looked for.
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "core/particles.hpp"
#include "neighbour/pair_table.hpp"

namespace percola {

struct NeighbourGeometry {
  double Lx = 0, Lz = 0;  // periodic lengths (m)
  double skin = 0;        // m
  double top_body_mass = std::numeric_limits<double>::infinity();  // kg
};

// Effective mass m* of a pair: a frozen particle counts as infinitely heavy, a top-wall
// particle with the mass of the rigid body it belongs to.
double contact_mass(Kind k, double m, double top_body_mass);
inline double effective_mass(double ma, double mb) {
  if (ma == std::numeric_limits<double>::infinity()) return mb;
  if (mb == std::numeric_limits<double>::infinity()) return ma;
  return ma * mb / (ma + mb);
}

// Scratch memory of the list builds, kept between builds so that a rebuild in the step
// loop allocates nothing once the buffers have grown to the scene's size.
struct NeighbourWorkspace {
  // Cell geometry of the last build and, per cell, its distinct neighbour cells with an
  // index not below its own (each pair of cells is visited once, from the lower one).
  int ncx = 0, ncy = 0, ncz = 0;
  std::vector<std::uint32_t> stencil_start;
  std::vector<std::uint32_t> stencil;
  // Particles sorted by cell (counting sort, stable in particle index), with their
  // coordinates, radii and kinds copied in that order for a contiguous inner loop.
  std::vector<std::uint32_t> cell_start, members, fill;
  std::vector<std::uint32_t> cell;
  std::vector<double> xs, ys, zs, rs;
  std::vector<std::int32_t> ks;
  // Per-thread pieces of the list, in cell order: the slots of the pair's two particles
  // (the one whose cells are searched first) and the periods of its minimum image,
  // (nx + 1) + 3 (nz + 1); `count` entries are in use.
  struct Chunk {
    std::vector<std::uint32_t> slot_a, slot_b;
    std::vector<std::int8_t> periods;
    std::vector<std::uint32_t> far_a, far_b;  // a row's pairs out of contact, until it is done
    std::vector<std::int8_t> far_periods;
    std::size_t count = 0;
  };
  std::vector<Chunk> chunks;
  std::vector<int> bounds;            // cell range of each thread
  std::vector<std::size_t> offsets;   // where each thread's piece starts in the list
};

// Builds `pairs` from the positions x, y, z (which must lie in [0, Lx) x [0, Lz)).
// Throws if the box is too short for a unique minimum image. Each pair has i < j (particle
// indices); pairs come in the order of the cells of the particle whose cell is lower, so
// that consecutive pairs share particles, each row of cells along x with its pairs in
// contact first. The list (content and order) depends on the
// positions and particles only, never on `threads`.
void build_pair_list(const std::vector<double>& x, const std::vector<double>& y,
                     const std::vector<double>& z, const Particles& p,
                     const NeighbourGeometry& g, PairTable& pairs, NeighbourWorkspace& ws,
                     int threads = 1);
// The same with a scratch workspace of its own.
void build_pair_list(const std::vector<double>& x, const std::vector<double>& y,
                     const std::vector<double>& z, const Particles& p,
                     const NeighbourGeometry& g, PairTable& pairs);

// How far each particle may stray from a shear field before a list built with `skin` can
// miss a contact. Measure each particle's displacement since the build against the affine
// field u = strain (y_build - y0) e_x, d_i = (x_i - x_i,build) - u(y_i,build). A pair left
// out of the list was at least c + skin apart (c = r_i + r_j <= reach_max); the field maps
// its separation by the shear matrix I + strain e_x e_y^T, which shortens no vector by
// more than its smallest singular value, sigma = sqrt(1 + strain^2 / 4) - |strain| / 2, so
// the pair is still apart while
//   2 max|d_i| < skin - (1 - sigma) (reach_max + skin).
// Returns half the right-hand side (negative once the strain alone uses up the skin). At
// zero strain it is skin / 2: the usual criterion, displacements since the build.
inline double affine_skin_allowance(double strain, double reach_max, double skin) {
  const double a = strain < 0 ? -strain : strain;
  const double sigma = std::sqrt(1.0 + 0.25 * a * a) - 0.5 * a;
  return 0.5 * (skin - (1.0 - sigma) * (reach_max + skin));
}

// Every interacting pair within r_i + r_j + skin by brute force, as sorted id pairs
// (smaller id first); for tests.
std::vector<std::pair<std::uint64_t, std::uint64_t>> brute_force_pairs(
    const Particles& p, const NeighbourGeometry& g);

}  // namespace percola
