#pragma once
// The Verlet pair list of all pairs within r_i + r_j + skin, with per-pair constants
// fixed at build time (effective radius and mass, contact law), the tangential history
// of every contact, and the per-pair force slots that make the force sum deterministic:
// each pair writes its own slot, then each particle adds its slots in a fixed order, so
// 1 and 2 threads give bit-identical results.
#include <cstdint>
#include <vector>

namespace percola {

// One stored contact history. Plane contacts use the sentinel ids below for j.
struct HistoryEntry {
  std::uint64_t id_i = 0, id_j = 0;
  double xi[3] = {0, 0, 0};
};
inline constexpr std::uint64_t kBottomPlaneId = ~std::uint64_t(0);      // 2^64 - 1
inline constexpr std::uint64_t kTopPlaneId = ~std::uint64_t(0) - 1;      // 2^64 - 2

// The output of one pair in the last force evaluation, in one cache line: the force on i
// (j gets the opposite) and n x F_t (the torque on i is -r_i n x F_t, on j -r_j n x F_t).
struct alignas(64) PairForce {
  double fx = 0, fy = 0, fz = 0, cx = 0, cy = 0, cz = 0, unused0 = 0, unused1 = 0;
};

struct PairTable {
  std::vector<std::uint32_t> i, j;       // particle indices, i < j
  std::vector<double> shift_x, shift_z;  // add to x_i - x_j for the periodic image
  std::vector<double> radius_star, mass_star;
  std::vector<std::uint8_t> law;         // index kind_i * 4 + kind_j into the law table
  std::vector<double> xi_x, xi_y, xi_z;  // tangential history (m)
  std::vector<std::uint8_t> touching;
  // Outputs of the last force evaluation.
  std::vector<PairForce> force;
  // The particles in cell order at the build (slot -> particle index), and the slots of
  // each pair's i and j: the force evaluation works on a copy of the particles in this
  // order, where the partners of consecutive pairs lie close together in memory.
  std::vector<std::uint32_t> order;
  std::vector<std::uint32_t> slot_i, slot_j;
  // Per-particle gather lists (CSR): entries of particle p are
  // gather[offset[p] .. offset[p+1]), each pair index * 2 + (1 if p is j), in pair order.
  std::vector<std::uint32_t> offset;
  std::vector<std::uint32_t> gather;
  std::vector<std::uint32_t> gather_fill;  // scratch of build_gather, kept to avoid allocating

  std::size_t size() const { return i.size(); }
  void clear();
  void push(std::uint32_t a, std::uint32_t b, double sx, double sz, double rstar, double mstar,
            std::uint8_t law_index);
  void resize_outputs();
  void build_gather(std::size_t n_particles);
};

}  // namespace percola
