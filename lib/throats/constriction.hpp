#pragma once
// The constriction (pore throat) of a facet of three spheres, in the plane of the three
// centres, under two definitions (docs/model.md, "Pore throats"). Pure geometry, no CGAL.
//
// - tangent (the literature's, the default): the circle externally tangent to the three
//   sphere sections (for spheres centred in the plane, their great circles of radius
//   r_k), wherever its centre falls. Of the solutions of the Apollonius problem
//   |p - c_k| = r_k + t with t > 0, the inner one is taken: a centre inside the closed
//   triangle if one has it, otherwise the one of smallest radius t.
// - in-facet: the largest disc centred inside the (closed) triangle of centres that
//   overlaps none of the three spheres.
//
// On an acute (or right) facet the tangent centre lies in the triangle and the two agree;
// on an obtuse facet it may fall outside, where the tangent circle is the larger.
//
// Rule for facets where the tangent circle does not exist or diverges (nearly collinear
// centres): the tangent definition falls back to the in-facet value, and says so
// (`tangent_fallback`), when
//   (a) the Apollonius problem has no real solution with t > 0, or
//   (b) t exceeds the circumradius of the triangle of centres, or
//   (c) t exceeds the longest edge of that triangle.
// (c) bounds the centre too: it lies within r_k + (longest edge) of every vertex. For
// equal spheres t = circumradius - r, so (c) is what catches a flat facet of equal
// spheres: with two edges of one diameter d it triggers beyond an angle of about 158 deg.
// A closed facet (the three sections cover the triangle, in-facet clearance <= 0) is
// closed under both definitions and is not a fallback.
#include <array>
#include <string>

namespace percola::throats {

using Vec3 = std::array<double, 3>;

struct Sphere {
  Vec3 centre;
  double radius;
};

enum class ConstrictionDefinition { tangent, in_facet };
std::string to_string(ConstrictionDefinition definition);  // "tangent" or "in-facet"
// Throws percola::Error for any other text.
ConstrictionDefinition constriction_definition_from_string(const std::string& text);

// The optimal disc: `clearance` = the radius of the constriction circle (for in-facet,
// max over p in the triangle of min_k(|p - c_k| - r_k)), centred at `centre`. A negative
// clearance means every point of the triangle lies inside some sphere (the facet is
// closed by overlapping contacts).
struct ConstrictionDisc {
  double clearance;
  Vec3 centre;
  // Tangent definition only: the in-facet value was used (the rule above).
  bool tangent_fallback = false;
  // Tangent definition only: the tangent circle was used and its centre lies outside the
  // closed triangle (the facet is obtuse enough for the two definitions to differ).
  bool centre_outside = false;
};

// In-facet, exact (to rounding) maximisation: the optimum is either an interior point
// equidistant from the three spheres (an Apollonius point, the centre of a circle
// externally tangent to all three), or a point on an edge where two of the distance
// functions cross (each |p - c| - r is convex along a line, so a single one has no
// interior maximum on an edge), or a vertex. Every candidate is a point of the
// triangle, so the largest value among them is the maximum.
ConstrictionDisc in_facet_disc(const Sphere& a, const Sphere& b, const Sphere& c);

// Tangent definition, with the fallback rule above.
ConstrictionDisc tangent_disc(const Sphere& a, const Sphere& b, const Sphere& c);

// Both at once (the facet frame and the Apollonius solutions are shared).
struct ConstrictionPair {
  ConstrictionDisc tangent;
  ConstrictionDisc in_facet;
};
ConstrictionPair constriction_discs(const Sphere& a, const Sphere& b, const Sphere& c);

ConstrictionDisc constriction_disc(const Sphere& a, const Sphere& b, const Sphere& c,
                                   ConstrictionDefinition definition);

// Twice the clearance, or 0 for a closed facet (clearance <= 0), in the units of the input.
double constriction_diameter(const Sphere& a, const Sphere& b, const Sphere& c,
                             ConstrictionDefinition definition);
inline double diameter_of(const ConstrictionDisc& disc) {
  return disc.clearance > 0 ? 2 * disc.clearance : 0.0;
}

}  // namespace percola::throats
