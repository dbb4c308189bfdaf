#include "throats/bed.hpp"

#include <cmath>

#include "core/error.hpp"
#include "io/hdf5_file.hpp"
#include "io/provenance.hpp"

namespace percola::throats {

void Bed::validate() const {
  const std::size_t n = position.size();
  if (radius.size() != n || kind.size() != n || (!id.empty() && id.size() != n))
    throw Error("particle arrays differ in length (position " + std::to_string(n) + ", radius " +
                std::to_string(radius.size()) + ", kind " + std::to_string(kind.size()) + ")");
  if (!(std::isfinite(Lx) && Lx > 0 && std::isfinite(Lz) && Lz > 0))
    throw Error("box lengths Lx, Lz must be positive and finite");
  if (!(std::isfinite(y_bottom) && std::isfinite(y_top) && y_top > y_bottom))
    throw Error("box wall planes must satisfy y_top > y_bottom");
  if (!(std::isfinite(d) && d > 0)) throw Error("mean bed diameter d must be positive and finite");
  for (std::size_t i = 0; i < n; ++i) {
    const auto& p = position[i];
    if (!(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2])))
      throw Error("particle " + std::to_string(id.empty() ? i : id[i]) + " has a non-finite position");
    if (!(std::isfinite(radius[i]) && radius[i] > 0))
      throw Error("particle " + std::to_string(id.empty() ? i : id[i]) +
                  " has a non-positive radius");
    if (kind[i] < kBed || kind[i] > kFine)
      throw Error("particle " + std::to_string(id.empty() ? i : id[i]) + " has unknown kind " +
                  std::to_string(kind[i]));
  }
}

Bed read_bed(const std::string& path) {
  const auto file = h5::File::open(path);
  io::check_format(file);
  Bed bed;
  const auto shape = file.shape("/particles/position");
  if (shape.size() != 2 || shape[1] != 3)
    throw Error(path + ": /particles/position must be N x 3");
  const auto xyz = file.read_doubles("/particles/position");
  bed.position.resize(shape[0]);
  for (std::size_t i = 0; i < shape[0]; ++i)
    bed.position[i] = {xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]};
  bed.radius = file.read_doubles("/particles/radius");
  bed.kind = file.read_int32("/particles/kind");
  if (file.exists("/particles/id")) bed.id = file.read_uint64("/particles/id");
  bed.Lx = file.attr_double("/box", "Lx");
  bed.Lz = file.attr_double("/box", "Lz");
  bed.y_bottom = file.attr_double("/box", "y_bottom");
  bed.y_top = file.attr_double("/box", "y_top");
  if (file.has_attr("/box", "d")) {
    bed.d = file.attr_double("/box", "d");
  } else {
    double sum = 0;
    std::size_t count = 0;
    for (std::size_t i = 0; i < bed.radius.size() && i < bed.kind.size(); ++i)
      if (bed.kind[i] == kBed) sum += 2 * bed.radius[i], ++count;
    bed.d = count ? sum / static_cast<double>(count) : 0;
  }
  try {
    bed.validate();
  } catch (const Error& e) {
    throw Error(path + ": " + e.what());
  }
  return bed;
}

}  // namespace percola::throats
