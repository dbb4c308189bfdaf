#pragma once
// The constriction (pore throat) of a facet of three spheres: the largest disc in the
// plane of the three centres, centred inside the (closed) triangle they span, that
// overlaps none of the three spheres (SPEC section 7). Pure geometry, no CGAL.
#include <array>

namespace percola::throats {

using Vec3 = std::array<double, 3>;

struct Sphere {
  Vec3 centre;
  double radius;
};

// The optimal disc: `clearance` = max over p in the triangle of min_k(|p - c_k| - r_k),
// attained at `centre`. A negative clearance means every point of the triangle lies
// inside some sphere (the facet is closed by overlapping contacts).
struct ConstrictionDisc {
  double clearance;
  Vec3 centre;
};

// Exact (to rounding) maximisation: the optimum is either an interior point
// equidistant from the three spheres (an Apollonius point, the centre of a circle
// externally tangent to all three), or a point on an edge where two of the distance
// functions cross (each |p - c| - r is convex along a line, so a single one has no
// interior maximum on an edge), or a vertex. Every candidate is a point of the
// triangle, so the largest value among them is the maximum.
ConstrictionDisc constriction_disc(const Sphere& a, const Sphere& b, const Sphere& c);

// Twice the clearance, or 0 for a closed facet (clearance <= 0), in the units of the input.
double constriction_diameter(const Sphere& a, const Sphere& b, const Sphere& c);

}  // namespace percola::throats
