#pragma once
// The layer profile control's shared pieces (docs/model.md, "Profile control").
#include <algorithm>
#include <cstddef>

namespace percola {

// The control layer of a height y above the bottom plane, `per_metre` = layers / h(t) (the
// one expression that the force loop, the layer means and the reports share).
inline std::size_t layer_index(double y, double per_metre, std::size_t layers) {
  const double u = y * per_metre;
  if (!(u > 0)) return 0;  // NaN included
  return std::min(layers - 1, std::size_t(u));
}

}  // namespace percola
