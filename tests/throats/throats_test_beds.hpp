#pragma once
// Small beds for the throats tests: perfect lattices, jittered lattices, and a writer
// for the minimal checkpoint layout the throats stage reads.
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "io/hdf5_file.hpp"
#include "io/provenance.hpp"
#include "throats/bed.hpp"

namespace percola::throats::testing {

// Face-centred cubic lattice with cubic cell a along x, y, z: nx x ny x nz cells,
// nearest-neighbour distance a / sqrt(2) = d, touching spheres of radius d / 2. The box is
// periodic with Lx = nx a, Lz = nz a; the walls are at y = 0 and y = ny a (none of
// their particles are present). With a a power of two every centre is exact in binary,
// so the cospherical octahedra are exactly cospherical.
inline Bed fcc_bed(int nx, int ny, int nz, double a) {
  Bed bed;
  const double basis[4][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
  bed.d = a / std::sqrt(2.0);
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      for (int k = 0; k < nz; ++k)
        for (const auto& b : basis) {
          bed.position.push_back({(i + b[0]) * a, (j + b[1]) * a, (k + b[2]) * a});
          bed.radius.push_back(bed.d / 2);
          bed.kind.push_back(kBed);
        }
  for (std::size_t i = 0; i < bed.size(); ++i) bed.id.push_back(1000 + i);
  bed.Lx = nx * a;
  bed.Lz = nz * a;
  bed.y_bottom = 0;
  bed.y_top = ny * a;
  return bed;
}

// Simple cubic lattice of spacing a (= d): every cube is an 8-point cospherical cell.
inline Bed simple_cubic_bed(int nx, int ny, int nz, double a) {
  Bed bed;
  bed.d = a;
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      for (int k = 0; k < nz; ++k) {
        bed.position.push_back({i * a, j * a, k * a});
        bed.radius.push_back(a / 2);
        bed.kind.push_back(kBed);
      }
  bed.Lx = nx * a;
  bed.Lz = nz * a;
  bed.y_bottom = -0.5 * a;
  bed.y_top = (ny - 0.5) * a;
  return bed;
}

// A disordered, dense, polydisperse bed: FCC centres jittered by up to `jitter` d in
// each coordinate, radii uniform in [0.95, 1.05] d / 2 (10 % polydispersity), with a
// square monolayer of wall particles below (kind 1) and above (kind 2) it.
inline Bed jittered_bed(int nx, int ny, int nz, double d, double jitter, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> shake(-jitter * d, jitter * d);
  std::uniform_real_distribution<double> size(0.95, 1.05);
  const double a = d * std::sqrt(2.0);
  Bed bed = fcc_bed(nx, ny, nz, a);
  double diameter_sum = 0;
  for (std::size_t i = 0; i < bed.size(); ++i) {
    for (auto& c : bed.position[i]) c += shake(rng);
    bed.position[i][1] += 1.2 * d;  // room for the bottom wall layer
    bed.radius[i] = size(rng) * d / 2;
    diameter_sum += 2 * bed.radius[i];
  }
  bed.d = diameter_sum / static_cast<double>(bed.size());
  bed.y_bottom = 0;
  bed.y_top = (ny - 0.5) * a + 2.4 * d;
  // Walls: one layer of bed-sized spheres one radius from each plane.
  const int wx = static_cast<int>(std::floor(nx * a / d)), wz = static_cast<int>(std::floor(nz * a / d));
  for (int kind : {kBottomWall, kTopWall})
    for (int i = 0; i < wx; ++i)
      for (int k = 0; k < wz; ++k) {
        const double y = kind == kBottomWall ? bed.y_bottom + d / 2 : bed.y_top - d / 2;
        bed.position.push_back({(i + 0.5) * nx * a / wx, y, (k + 0.5) * nz * a / wz});
        bed.radius.push_back(d / 2);
        bed.kind.push_back(kind);
        bed.id.push_back(bed.id.size() + 1000);
      }
  return bed;
}

// Writes the minimum checkpoint layout the throats stage reads.
inline void write_checkpoint(const std::string& path, const Bed& bed) {
  auto f = h5::File::create(path);
  io::write_provenance(f, "prepare", "# test bed\n");
  std::vector<double> xyz;
  for (const auto& p : bed.position) xyz.insert(xyz.end(), p.begin(), p.end());
  f.write("/particles/position", xyz, "m", {bed.size(), 3});
  f.write("/particles/radius", bed.radius, "m");
  f.write("/particles/kind", bed.kind, "1");
  std::vector<std::uint64_t> id = bed.id;
  if (id.empty())
    for (std::size_t i = 0; i < bed.size(); ++i) id.push_back(i);
  f.write("/particles/id", id, "1");
  f.set_attr("/box", "Lx", bed.Lx);
  f.set_attr("/box", "Lz", bed.Lz);
  f.set_attr("/box", "y_bottom", bed.y_bottom);
  f.set_attr("/box", "y_top", bed.y_top);
  f.set_attr("/box", "d", bed.d);
  f.commit();
}

}  // namespace percola::throats::testing
