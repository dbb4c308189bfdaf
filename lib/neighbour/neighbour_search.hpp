#pragma once
// Cell-list construction of the Verlet pair list, periodic in x and z. Pairs that can
// never interact (two wall particles, two fines) are never looked for.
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

// Builds `pairs` from the positions x, y, z (which must lie in [0, Lx) x [0, Lz)).
// Throws if the box is too short for a unique minimum image.
void build_pair_list(const std::vector<double>& x, const std::vector<double>& y,
                     const std::vector<double>& z, const Particles& p,
                     const NeighbourGeometry& g, PairTable& pairs);

// Every interacting pair within r_i + r_j + skin by brute force, as sorted id pairs
// (smaller id first); for tests.
std::vector<std::pair<std::uint64_t, std::uint64_t>> brute_force_pairs(
    const Particles& p, const NeighbourGeometry& g);

}  // namespace percola
