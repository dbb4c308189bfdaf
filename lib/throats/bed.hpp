#pragma once
// The part of a checkpoint that the throats stage needs: particle centres, radii and
// kinds, and the box (periodic in x and z, bounded by two wall planes in y).
#include <cstdint>
#include <string>
#include <vector>

#include "throats/constriction.hpp"

namespace percola::throats {

// Particle kinds of the checkpoint format.
enum ParticleKind : std::int32_t { kBed = 0, kBottomWall = 1, kTopWall = 2, kFine = 3 };

struct Bed {
  std::vector<Vec3> position;      // m; may lie slightly outside [0, Lx) x [0, Lz)
  std::vector<double> radius;      // m
  std::vector<std::int32_t> kind;  // ParticleKind
  std::vector<std::uint64_t> id;   // for messages; empty means "index"
  double Lx = 0, Lz = 0;           // periodic lengths, m
  double y_bottom = 0, y_top = 0;  // wall planes, m
  double d = 0;                    // mean bed diameter, m

  std::size_t size() const { return position.size(); }
  // Throws percola::Error when sizes disagree or values are not physical.
  void validate() const;
};

// Reads /particles/{position,radius,kind,id} and the /box attributes of a percola
// checkpoint (format checked). When /box has no `d`, the mean diameter of the bed
// particles (kind 0) is used.
Bed read_bed(const std::string& path);

}  // namespace percola::throats
