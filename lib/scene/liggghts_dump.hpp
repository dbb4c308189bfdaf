#pragma once
// Starting from a LIGGGHTS text dump (`ITEM: ATOMS id type radius mass x y z vx vy vz
// omegax omegay omegaz`), so that users bring their existing beds and both codes can
// start from the same particles.
#include <map>
#include <string>

#include "integrate/system.hpp"

namespace percola {

// LIGGGHTS atom type -> percola kind. Default: 1 bed, 2 bottom wall, 3 top wall, 4 fine.
std::map<int, Kind> default_type_kinds();
// Parses "1=bed,2=bottom_wall,3=top_wall,4=fine".
std::map<int, Kind> parse_type_kinds(const std::string& text);

// Reads the dump into a System: the periodic lengths from the x and z box bounds; the
// bottom plane at the lowest bottom-wall particle's base, the top plane at the highest
// top-wall particle's top (a LIGGGHTS wall of particles has no plane; the plane then sits
// behind the particles, where it touches nothing); the top body's mass the sum of its
// particles' masses. Material and parameters are left at their defaults.
System read_liggghts_dump(const std::string& path, const std::map<int, Kind>& type_kinds);

}  // namespace percola
