#pragma once
// The pore throats of a bed: the facets of the Delaunay (or regular) triangulation of
// the bed-particle centres, periodic in x and z, inside the measurement band
// (docs/model.md, "Pore throats"). The CGAL code lives in triangulation.cpp only.
//
// Rules (also in the README):
// - Vertices: bed particles (kind 0) and wall particles (kinds 1, 2); fines (kind 3)
//   are ignored. Periodicity in x and z comes from image copies of every vertex
//   particle within a margin of the primary cell [0, Lx) x [0, Lz).
// - Each physical facet is counted once: it is taken from the image copy whose
//   smallest vertex (ordered by particle index, then image shift) is a primary copy.
//   Both cells sharing a counted facet are checked to be cells of the periodic
//   triangulation (their circumscribed, or for `regular` orthogonal, spheres lie inside
//   the replicated region); otherwise the margin is doubled and the bed triangulated again.
// - A facet counts when its three vertices are bed particles, its centroid (the mean
//   of the three centres) lies in the band y_bottom + [band_low, band_high) h, and
//   neither of the two cells sharing it touches a wall particle or is an infinite
//   (convex-hull) cell.
// - Input that cannot be triangulated is a percola::Error: fewer than 4 bed particles,
//   coplanar bed particles, two vertex particles with the same centre.
#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "throats/bed.hpp"

namespace percola::throats {

enum class TriangulationKind { delaunay, regular };
std::string to_string(TriangulationKind kind);  // "delaunay" or "regular"

struct ThroatOptions {
  TriangulationKind triangulation = TriangulationKind::delaunay;
  double band_low = 0.2;   // band bottom, fraction of h = y_top - y_bottom above y_bottom
  double band_high = 0.8;  // band top, same units
  double image_margin_over_d = 3.0;  // initial image margin in units of d (grown as needed)
  // Which constriction `ThroatFacet::diameter` holds (both are computed for every facet).
  ConstrictionDefinition constriction = ConstrictionDefinition::tangent;
};

struct ThroatFacet {
  std::array<std::size_t, 3> particle;  // indices into the Bed arrays
  std::array<std::array<int, 2>, 3> image;  // (x, z) image shift of each vertex, in Lx, Lz
  Vec3 centroid;                        // mean of the three (image) centres, m
  double diameter;                      // constriction diameter, m, of options.constriction
  double diameter_tangent;              // tangent-circle diameter (in-facet where it fell back), m
  double diameter_in_facet;             // in-facet disc diameter, m
  bool tangent_fallback;                // the tangent definition fell back to in-facet
  bool tangent_centre_outside;          // the tangent circle's centre lies outside the triangle
};

struct FacetCensus {
  std::vector<ThroatFacet> facets;  // counted facets, sorted by particle indices
  std::size_t n_bed = 0;            // bed particles triangulated
  std::size_t n_wall = 0;           // wall particles triangulated
  std::size_t n_vertices = 0;       // triangulation vertices, images included
  std::size_t n_rejected_wall = 0;  // band facets of cells that touch a wall particle
  std::size_t n_rejected_hull = 0;  // band facets on the convex hull of the bed
  double image_margin = 0;          // margin finally used, m
  ConstrictionDefinition constriction = ConstrictionDefinition::tangent;  // of `diameter`
  std::size_t n_tangent_fallback = 0;  // counted facets whose tangent value fell back
  std::size_t n_centre_outside = 0;    // counted facets whose tangent centre is outside
};

// Throws percola::Error for input that cannot be triangulated (see above).
FacetCensus band_facets(const Bed& bed, const ThroatOptions& options);

}  // namespace percola::throats
