// The periodic triangulation of a bed: perfect lattices whose facets geometry fixes,
// invariance under periodic translation, and degenerate input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <tuple>

#include "core/error.hpp"
#include "throats/statistics.hpp"
#include "throats/triangulation.hpp"
#include "throats_test_beds.hpp"

namespace percola::throats {
namespace {

using testing::fcc_bed;
using testing::jittered_bed;
using testing::simple_cubic_bed;

std::vector<double> sorted_diameters(const FacetCensus& census) {
  std::vector<double> out;
  for (const auto& f : census.facets) out.push_back(f.diameter);
  std::sort(out.begin(), out.end());
  return out;
}

// FCC with cubic cell a: per cell 8 tetrahedra and 4 octahedra, (8 * 4 + 4 * 8) / 2 = 32
// shared triangular faces of diameter (2/sqrt(3) - 1) d, plus 4 facets cutting each
// octahedron through a diagonal, of diameter (sqrt(2) - 1) d: 48 facets, a third cutting.
//
// The band is exactly three cells high, with edges a/4 from the nearest plane of
// octahedron centres (at y = 0 and a/2 modulo a). Every facet centroid lies on a multiple
// of a/6 in y, so none sits on an edge; the faces repeat with period a, and each cutting
// facet's centroid is within a/6 of its octahedron's centre, so all four cutting facets of
// an octahedron fall on the same side of either edge. Hence the band holds exactly
// 3 * 48 nx nz facets of which exactly one third cut octahedra, whichever diagonal the
// triangulation chose in each octahedron.
//
// Both constriction definitions agree here: the faces are equilateral and the cutting
// facets right-angled (the tangent centre on the hypotenuse), so no tangent centre lies
// outside its triangle and none falls back.
void check_fcc(TriangulationKind kind, ConstrictionDefinition definition) {
  SCOPED_TRACE(to_string(kind) + ", " + to_string(definition) + " constriction");
  const int nx = 3, ny = 8, nz = 3;
  const double a = std::ldexp(1.0, -8);  // 3.9 mm, exact in binary
  Bed bed = fcc_bed(nx, ny, nz, a);
  ThroatOptions options;
  options.triangulation = kind;
  options.constriction = definition;
  bed.y_bottom = 0;
  bed.y_top = 7.5 * a;
  options.band_low = 0.3;   // 2.25 a
  options.band_high = 0.7;  // 5.25 a
  const auto census = band_facets(bed, options);
  const double d = bed.d;
  const double face = (2 / std::sqrt(3.0) - 1) * d, cut = (std::sqrt(2.0) - 1) * d;
  std::size_t n_face = 0, n_cut = 0;
  for (const auto& f : census.facets) {
    EXPECT_EQ(f.diameter, definition == ConstrictionDefinition::tangent ? f.diameter_tangent
                                                                        : f.diameter_in_facet);
    EXPECT_NEAR(f.diameter_tangent, f.diameter_in_facet, 1e-12 * d);
    if (std::abs(f.diameter - face) < 1e-9 * d) ++n_face;
    else if (std::abs(f.diameter - cut) < 1e-9 * d) ++n_cut;
    else ADD_FAILURE() << "facet of diameter " << f.diameter / d << " d";
  }
  EXPECT_EQ(census.facets.size(), 3u * 48 * nx * nz);
  EXPECT_EQ(3 * n_cut, census.facets.size());
  EXPECT_EQ(n_face + n_cut, census.facets.size());
  EXPECT_EQ(census.n_rejected_hull, 0u);
  EXPECT_EQ(census.n_rejected_wall, 0u);
  EXPECT_EQ(census.n_tangent_fallback, 0u);
  EXPECT_EQ(census.n_centre_outside, 0u);
  EXPECT_EQ(census.constriction, definition);

  const auto stats = throat_statistics(sorted_diameters(census), d, {2, 2.4, 2.45, 4, 6.4, 6.5, 7}, 20);
  EXPECT_EQ(stats.P_p[0], 0.0);  // R = 2: d/R = 0.5 d > every throat
  EXPECT_EQ(stats.P_p[1], 0.0);  // R = 2.4 < 1 / (sqrt(2) - 1) = 2.414
  EXPECT_DOUBLE_EQ(stats.P_p[2], 1.0 / 3);
  EXPECT_DOUBLE_EQ(stats.P_p[3], 1.0 / 3);
  EXPECT_DOUBLE_EQ(stats.P_p[4], 1.0 / 3);  // R = 6.4 < 1 / (2/sqrt(3) - 1) = 6.464
  EXPECT_EQ(stats.P_p[5], 1.0);
  EXPECT_EQ(stats.P_p[6], 1.0);
  EXPECT_NEAR(stats.R_t, 1 / (2 / std::sqrt(3.0) - 1), 1e-9);
  EXPECT_NEAR(stats.R_at_P_p_50, 1 / (2 / std::sqrt(3.0) - 1), 1e-9);
  EXPECT_NEAR(stats.R_at_P_p_99, 1 / (2 / std::sqrt(3.0) - 1), 1e-9);
}

TEST(ThroatsTriangulation, FccDelaunayHasTwoKindsOfFacetAThirdCuttingOctahedra) {
  check_fcc(TriangulationKind::delaunay, ConstrictionDefinition::tangent);
  check_fcc(TriangulationKind::delaunay, ConstrictionDefinition::in_facet);
}

TEST(ThroatsTriangulation, FccRegularEqualsDelaunayForEqualSpheres) {
  check_fcc(TriangulationKind::regular, ConstrictionDefinition::tangent);
  check_fcc(TriangulationKind::regular, ConstrictionDefinition::in_facet);
}

// Each physical facet once: no two counted facets are periodic images of each other.
void expect_each_facet_once(const FacetCensus& census) {
  std::set<std::vector<long>> seen;
  for (const auto& f : census.facets) {
    // Translation-invariant key: particles with shifts relative to the first vertex.
    std::vector<long> key;
    for (int k = 0; k < 3; ++k) {
      key.push_back(static_cast<long>(f.particle[k]));
      key.push_back(f.image[k][0] - f.image[0][0]);
      key.push_back(f.image[k][1] - f.image[0][1]);
    }
    EXPECT_TRUE(seen.insert(key).second) << "facet counted twice";
  }
}

TEST(ThroatsTriangulation, PeriodicTranslationLeavesTheThroatsUnchanged) {
  const Bed bed = jittered_bed(4, 8, 3, 5e-3, 0.06, 42);
  for (auto kind : {TriangulationKind::delaunay, TriangulationKind::regular}) {
    ThroatOptions options;
    options.triangulation = kind;
    const auto reference = band_facets(bed, options);
    const auto expected = sorted_diameters(reference);
    ASSERT_GT(expected.size(), 500u);
    expect_each_facet_once(reference);

    // Shift by fractions of the periods and wrap back into the box; also shift by whole
    // periods without wrapping (positions far outside [0, L)).
    for (const auto& shift : std::vector<std::array<double, 2>>{{0.37, 0.61}, {0.5, 0.0}, {-2.0, 3.0}}) {
      Bed moved = bed;
      for (auto& p : moved.position) {
        p[0] += shift[0] * bed.Lx;
        p[2] += shift[1] * bed.Lz;
        if (std::floor(shift[0]) != shift[0]) p[0] -= std::floor(p[0] / bed.Lx) * bed.Lx;
        if (std::floor(shift[1]) != shift[1]) p[2] -= std::floor(p[2] / bed.Lz) * bed.Lz;
      }
      const auto got = sorted_diameters(band_facets(moved, options));
      ASSERT_EQ(got.size(), expected.size()) << to_string(kind) << " shift " << shift[0] << ", " << shift[1];
      for (std::size_t i = 0; i < got.size(); ++i)
        ASSERT_NEAR(got[i], expected[i], 1e-9 * expected[i] + 1e-15) << to_string(kind) << " facet " << i;
    }
  }
}

TEST(ThroatsTriangulation, WallCellsAreLeftOutOfAFullBand) {
  // Band over the whole gap: the facets near the walls are rejected, never counted.
  const Bed bed = jittered_bed(3, 6, 3, 5e-3, 0.05, 3);
  ThroatOptions full;
  full.band_low = 0;
  full.band_high = 1;
  const auto census = band_facets(bed, full);
  EXPECT_GT(census.n_rejected_wall, 0u);
  EXPECT_GT(census.facets.size(), 0u);
  for (const auto& f : census.facets)
    for (auto p : f.particle) EXPECT_EQ(bed.kind[p], kBed);
  // The default band is a subset.
  EXPECT_LT(band_facets(bed, ThroatOptions{}).facets.size(), census.facets.size());
}

TEST(ThroatsTriangulation, SimpleCubicLatticeGivesOnlyCubeTriangles) {
  // Eight cospherical points per cube; whatever tetrahedra the cube is split into,
  // its triangles have sides (1, 1, sqrt2), (1, sqrt2, sqrt3) or (sqrt2, sqrt2, sqrt2) a.
  const double a = std::ldexp(1.0, -7);
  const Bed bed = simple_cubic_bed(4, 8, 4, a);
  const auto census = band_facets(bed, ThroatOptions{});
  ASSERT_GT(census.facets.size(), 0u);
  expect_each_facet_once(census);
  const double allowed[] = {std::sqrt(2.0) - 1, std::sqrt(3.0) - 1, 2 * std::sqrt(2.0 / 3) - 1};
  for (const auto& f : census.facets) {
    const double x = f.diameter / a;
    EXPECT_TRUE(std::any_of(std::begin(allowed), std::end(allowed),
                            [&](double v) { return std::abs(x - v) < 1e-9; }))
        << "diameter " << x << " d";
  }
}

TEST(ThroatsTriangulation, DuplicateCentresAreAClearError) {
  Bed bed = fcc_bed(2, 4, 2, std::ldexp(1.0, -8));
  bed.position.push_back(bed.position[5]);
  bed.radius.push_back(bed.radius[5]);
  bed.kind.push_back(kBed);
  bed.id.push_back(99);
  try {
    band_facets(bed, ThroatOptions{});
    FAIL() << "no error for duplicate centres";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("same centre"), std::string::npos) << e.what();
  }
  // The same particle one period away is the same point too.
  Bed wrapped = fcc_bed(2, 4, 2, std::ldexp(1.0, -8));
  wrapped.position.push_back(wrapped.position[5]);
  wrapped.position.back()[0] += wrapped.Lx;
  wrapped.radius.push_back(wrapped.radius[5]);
  wrapped.kind.push_back(kBed);
  wrapped.id.push_back(99);
  EXPECT_THROW(band_facets(wrapped, ThroatOptions{}), Error);
}

TEST(ThroatsTriangulation, TooFewOrCoplanarBedParticlesAreAClearError) {
  Bed bed = fcc_bed(2, 4, 2, std::ldexp(1.0, -8));
  Bed three = bed;
  three.position.resize(3);
  three.radius.resize(3);
  three.kind.resize(3);
  three.id.resize(3);
  EXPECT_THROW(band_facets(three, ThroatOptions{}), Error);
  Bed empty = bed;
  empty.position.clear();
  empty.radius.clear();
  empty.kind.clear();
  empty.id.clear();
  EXPECT_THROW(band_facets(empty, ThroatOptions{}), Error);
  // Plenty of particles, but only fines and walls count against the bed: still too few.
  Bed fines = bed;
  for (auto& k : fines.kind) k = kFine;
  EXPECT_THROW(band_facets(fines, ThroatOptions{}), Error);
  // One flat layer: its images are coplanar.
  Bed layer = bed;
  for (auto& p : layer.position) p[1] = 0.5 * (bed.y_bottom + bed.y_top);
  std::size_t keep = 0;
  for (std::size_t i = 0; i < layer.size(); ++i)
    if (bed.position[i][1] == 0) {  // the y = 0 plane of the lattice, no duplicates
      layer.position[keep] = layer.position[i];
      layer.radius[keep] = layer.radius[i];
      layer.kind[keep] = layer.kind[i];
      layer.id[keep] = layer.id[i];
      ++keep;
    }
  layer.position.resize(keep);
  layer.radius.resize(keep);
  layer.kind.resize(keep);
  layer.id.resize(keep);
  EXPECT_THROW(band_facets(layer, ThroatOptions{}), Error);
}

TEST(ThroatsTriangulation, BadOptionsAndBoxesAreAClearError) {
  const Bed bed = fcc_bed(2, 4, 2, std::ldexp(1.0, -8));
  ThroatOptions inverted;
  inverted.band_low = 0.8;
  inverted.band_high = 0.2;
  EXPECT_THROW(band_facets(bed, inverted), Error);
  Bed no_box = bed;
  no_box.Lx = 0;
  EXPECT_THROW(band_facets(no_box, ThroatOptions{}), Error);
  Bed bad_kind = bed;
  bad_kind.kind[0] = 7;
  EXPECT_THROW(band_facets(bad_kind, ThroatOptions{}), Error);
  // A band that holds no facet yields no statistics.
  ThroatOptions thin;
  thin.band_low = 0.99;
  thin.band_high = 1.0;
  const auto census = band_facets(bed, thin);
  EXPECT_THROW(throat_statistics(sorted_diameters(census), bed.d, {2}, 10), Error);
}

Bed sparse_bed() {
  Bed bed;
  bed.d = 1e-3;
  bed.Lx = 8e-3;
  bed.Lz = 8e-3;
  bed.y_bottom = 0;
  bed.y_top = 8e-3;
  const Vec3 points[] = {{1e-3, 2e-3, 1e-3}, {5.3e-3, 3.1e-3, 2.2e-3}, {2.7e-3, 4.4e-3, 6.1e-3},
                         {6.6e-3, 5.9e-3, 4.8e-3}, {3.9e-3, 3.7e-3, 3.3e-3}};
  for (const auto& p : points) {
    bed.position.push_back(p);
    bed.radius.push_back(0.5e-3);
    bed.kind.push_back(kBed);
  }
  return bed;
}

TEST(ThroatsTriangulation, SparseBedGrowsTheImageMargin) {
  // Five particles in a large periodic box: the Delaunay cells are much larger than the
  // default margin of 3 d, so the margin must grow until the counted facets' cells are
  // cells of the periodic triangulation; the result then does not depend on the start.
  const Bed bed = sparse_bed();
  ThroatOptions small, large;
  small.image_margin_over_d = 0.5;
  large.image_margin_over_d = 12;
  const auto a = band_facets(bed, small), b = band_facets(bed, large);
  EXPECT_GT(a.image_margin, 0.5 * bed.d);
  const auto da = sorted_diameters(a), db = sorted_diameters(b);
  ASSERT_EQ(da.size(), db.size());
  for (std::size_t i = 0; i < da.size(); ++i) EXPECT_NEAR(da[i], db[i], 1e-12);
}

TEST(ThroatsTriangulation, SparseBedCountsTangentFallbacksAndOutsideCentres) {
  // Six particles, 0.3 to 0.6 mm in radius, in an 8 mm periodic box: the big cells have
  // flat, obtuse facets. Some tangent centres fall outside their triangles, and some
  // facets are flat enough for the tangent definition to fall back to in-facet. The
  // census counts both, and `diameter` follows the option.
  Bed bed;
  bed.d = 1e-3;
  bed.Lx = bed.Lz = 8e-3;
  bed.y_bottom = 0;
  bed.y_top = 8e-3;
  const double particles[][4] = {{6.3, 3.7, 4.8, 0.32}, {4.4, 1.3, 6.7, 0.32}, {6.1, 5.7, 5.4, 0.48},
                                 {3.8, 3.2, 7.3, 0.58}, {2.9, 2.2, 7.3, 0.60}, {6.7, 3.0, 7.5, 0.48}};
  for (const auto& p : particles) {
    bed.position.push_back({p[0] * 1e-3, p[1] * 1e-3, p[2] * 1e-3});
    bed.radius.push_back(p[3] * 1e-3);
    bed.kind.push_back(kBed);
  }
  ThroatOptions options;
  options.band_low = 0;
  options.band_high = 1;
  const auto tangent = band_facets(bed, options);
  options.constriction = ConstrictionDefinition::in_facet;
  const auto in_facet = band_facets(bed, options);
  ASSERT_EQ(tangent.facets.size(), in_facet.facets.size());
  std::size_t n_fallback = 0, n_outside = 0;
  for (std::size_t i = 0; i < tangent.facets.size(); ++i) {
    const auto& f = tangent.facets[i];
    EXPECT_EQ(f.diameter, f.diameter_tangent);
    EXPECT_EQ(in_facet.facets[i].diameter, f.diameter_in_facet);
    EXPECT_FALSE(f.tangent_fallback && f.tangent_centre_outside);
    if (f.tangent_fallback) EXPECT_EQ(f.diameter_tangent, f.diameter_in_facet);
    if (f.tangent_centre_outside) EXPECT_GT(f.diameter_tangent, f.diameter_in_facet);
    n_fallback += f.tangent_fallback;
    n_outside += f.tangent_centre_outside;
  }
  EXPECT_GT(n_fallback, 0u);
  EXPECT_GT(n_outside, 0u);
  EXPECT_EQ(tangent.n_tangent_fallback, n_fallback);
  EXPECT_EQ(tangent.n_centre_outside, n_outside);
  EXPECT_EQ(in_facet.n_tangent_fallback, n_fallback);
  EXPECT_EQ(in_facet.n_centre_outside, n_outside);
}

}  // namespace
}  // namespace percola::throats
