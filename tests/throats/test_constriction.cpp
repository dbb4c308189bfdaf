// The constriction of one facet, under both definitions (tangent circle, in-facet disc),
// against numbers fixed by geometry, and against an independent numerical maximisation
// over random facets.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <random>

#include "throats/constriction.hpp"

namespace percola::throats {
namespace {

constexpr ConstrictionDefinition kBoth[] = {ConstrictionDefinition::tangent,
                                            ConstrictionDefinition::in_facet};

// A proper rotation (from a random unit quaternion) and a translation: the answer
// must not depend on where in space, or how oriented, the facet is.
struct RigidMotion {
  double m[3][3];
  Vec3 shift;
  explicit RigidMotion(std::mt19937_64& rng, double offset) {
    std::normal_distribution<double> g(0, 1);
    double q[4] = {g(rng), g(rng), g(rng), g(rng)};
    const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (auto& x : q) x /= n;
    const double w = q[0], x = q[1], y = q[2], z = q[3];
    const double r[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)},
                            {2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)},
                            {2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)}};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) m[i][j] = r[i][j];
    std::uniform_real_distribution<double> u(-offset, offset);
    shift = {u(rng), u(rng), u(rng)};
  }
  Vec3 operator()(const Vec3& p) const {
    Vec3 out;
    for (int i = 0; i < 3; ++i) out[i] = m[i][0] * p[0] + m[i][1] * p[1] + m[i][2] * p[2] + shift[i];
    return out;
  }
};

// Three mutually tangent spheres with radii r0, r1, r2, centres in the z = 0 plane.
std::array<Sphere, 3> touching_spheres(double r0, double r1, double r2) {
  const double a = r1 + r2, b = r0 + r2, c = r0 + r1;  // sides opposite to each centre
  const double x2 = (b * b + c * c - a * a) / (2 * c);  // law of cosines
  return {Sphere{{0, 0, 0}, r0}, Sphere{{c, 0, 0}, r1},
          Sphere{{x2, std::sqrt(b * b - x2 * x2), 0}, r2}};
}

TEST(ThroatsConstriction, TouchingEqualSpheresGiveTwoOverRootThreeMinusOne) {
  const double d = 5e-3;
  const double expected = (2 / std::sqrt(3.0) - 1) * d;  // circumradius d/sqrt(3) minus d/2
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    const RigidMotion move(rng, trial == 0 ? 0.0 : 0.1);  // up to 20 d away from the origin
    auto s = touching_spheres(d / 2, d / 2, d / 2);
    for (auto& sphere : s) sphere.centre = move(sphere.centre);
    for (auto def : kBoth)
      EXPECT_NEAR(constriction_diameter(s[0], s[1], s[2], def), expected, 1e-12 * expected)
          << to_string(def);
    const auto tangent = tangent_disc(s[0], s[1], s[2]);
    EXPECT_FALSE(tangent.tangent_fallback);
    EXPECT_FALSE(tangent.centre_outside);
  }
}

TEST(ThroatsConstriction, TouchingUnequalSpheresGiveTheInnerSoddyCircle) {
  // Descartes' circle theorem: k4 = k1 + k2 + k3 + 2 sqrt(k1 k2 + k2 k3 + k3 k1), k = 1/r.
  const double radii[][3] = {{1, 2, 3}, {1, 1, 1}, {0.475, 0.525, 0.5}, {0.2, 1.7, 0.9},
                             {1, 1, 30}, {0.1, 5, 5}, {2.5e-3, 2.4e-3, 2.6e-3}};
  std::mt19937_64 rng(11);
  for (const auto& r : radii) {
    const double k1 = 1 / r[0], k2 = 1 / r[1], k3 = 1 / r[2];
    const double k4 = k1 + k2 + k3 + 2 * std::sqrt(k1 * k2 + k2 * k3 + k3 * k1);
    const double expected = 2 / k4;
    const RigidMotion move(rng, 10 * r[0]);
    auto s = touching_spheres(r[0], r[1], r[2]);
    for (auto& sphere : s) sphere.centre = move(sphere.centre);
    for (auto def : kBoth) {
      EXPECT_NEAR(constriction_diameter(s[0], s[1], s[2], def), expected, 1e-12 * expected)
          << to_string(def) << ", radii " << r[0] << " " << r[1] << " " << r[2];
      // The vertex order must not matter.
      EXPECT_NEAR(constriction_diameter(s[2], s[0], s[1], def), expected, 1e-12 * expected);
      EXPECT_NEAR(constriction_diameter(s[1], s[0], s[2], def), expected, 1e-12 * expected);
    }
    // The tangent circle of touching spheres is the inner Soddy circle, centred inside.
    const auto tangent = tangent_disc(s[0], s[1], s[2]);
    EXPECT_FALSE(tangent.tangent_fallback);
    EXPECT_FALSE(tangent.centre_outside);
  }
}

TEST(ThroatsConstriction, OverlapShrinksTheThroatAndClosesIt) {
  // Equal spheres of diameter d at centre distance s: circumradius s / sqrt(3) minus d / 2.
  const double d = 1.0;
  for (double s : {1.0, 0.98, 0.95, 0.9}) {
    const Sphere a{{0, 0, 0}, d / 2}, b{{s, 0, 0}, d / 2}, c{{s / 2, s * std::sqrt(3.0) / 2, 0}, d / 2};
    const double expected = 2 * (s / std::sqrt(3.0) - d / 2);
    for (auto def : kBoth)
      EXPECT_NEAR(constriction_diameter(a, b, c, def), expected, 1e-13) << "s = " << s;
  }
  // s < sqrt(3) d / 2: the three overlaps cover the triangle; the facet is closed.
  const double s = 0.85;
  const Sphere a{{0, 0, 0}, 0.5}, b{{s, 0, 0}, 0.5}, c{{s / 2, s * std::sqrt(3.0) / 2, 0}, 0.5};
  for (auto def : kBoth) {
    EXPECT_EQ(constriction_diameter(a, b, c, def), 0.0) << to_string(def);
    EXPECT_LT(constriction_disc(a, b, c, def).clearance, 0.0);
  }
  // Closed under both definitions, and not a fallback of the tangent one.
  EXPECT_FALSE(tangent_disc(a, b, c).tangent_fallback);
}

TEST(ThroatsConstriction, ObtuseFacetHasItsThroatOnAnEdge) {
  // A(0,0) and B(2,0) of radius 1/2, a small sphere C(1, 0.3) of radius 0.05: the widest
  // disc centred in the triangle sits on AB where |p - A| - 1/2 = |p - C| - 0.05, i.e.
  // s - 0.45 = sqrt((s-1)^2 + 0.09), s = 0.8875 / 1.1 (or its mirror image), clearance
  // s - 1/2.
  const Sphere a{{0, 0, 0}, 0.5}, b{{2, 0, 0}, 0.5}, c{{1, 0.3, 0}, 0.05};
  const auto disc = in_facet_disc(a, b, c);
  const double s = 0.8875 / 1.1;
  EXPECT_NEAR(disc.clearance, s - 0.5, 1e-14);
  EXPECT_NEAR(disc.centre[1], 0.0, 1e-14);
  EXPECT_NEAR(std::min(disc.centre[0], 2 - disc.centre[0]), s, 1e-13);
  // The tangent circle is centred on the symmetry axis x = 1 below AB, at (1, y) with
  // sqrt(1 + y^2) = 1/2 + t and 0.3 - y = 0.05 + t: 1 + (1/4 - t)^2 = (1/2 + t)^2, so
  // t = 13/24 and y = 1/4 - t = -7/24, outside the triangle.
  const auto tangent = tangent_disc(a, b, c);
  EXPECT_NEAR(tangent.clearance, 13.0 / 24, 1e-12 * 13 / 24);
  EXPECT_NEAR(tangent.centre[0], 1.0, 1e-12);
  EXPECT_NEAR(tangent.centre[1], -7.0 / 24, 1e-12);
  EXPECT_NEAR(tangent.centre[2], 0.0, 1e-12);
  EXPECT_TRUE(tangent.centre_outside);
  EXPECT_FALSE(tangent.tangent_fallback);
  EXPECT_NEAR(constriction_diameter(a, b, c, ConstrictionDefinition::tangent), 13.0 / 12, 1e-12);
  EXPECT_NEAR(constriction_diameter(a, b, c, ConstrictionDefinition::in_facet), 2 * (s - 0.5), 1e-12);
}

TEST(ThroatsConstriction, ObtuseFacetOfEqualSpheresDiffersAsTheGeometrySays) {
  // Equal spheres r = 1/2 at A(0,0), B(4,0), C(1,1); the angle at C is obtuse
  // (CA.CB = -2). The circumcentre is O(2,-1) (|OA|^2 = |OC|^2 = 5), outside the triangle.
  // Tangent: equal radii put the tangent centre at O, radius sqrt(5) - 1/2.
  // In-facet: the farthest point of the triangle from its vertices is on the longest edge
  // AB where a perpendicular bisector of a short edge crosses it: equidistant from A and C
  // at (1, 0), distance 1; from B and C at (4 - 5/3, 0) = (7/3, 0), distance |BC|^2 /
  // (2 (4 - 1)) = 10/6 = 5/3 (and 7/3 from A). Radius 5/3 - 1/2 = 7/6.
  const double r = 0.5;
  const double tangent_radius = std::sqrt(5.0) - r, in_facet_radius = 7.0 / 6;
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 10; ++trial) {
    const RigidMotion move(rng, trial == 0 ? 0.0 : 3.0);
    const Sphere a{move({0, 0, 0}), r}, b{move({4, 0, 0}), r}, c{move({1, 1, 0}), r};
    const auto pair = constriction_discs(a, b, c);
    EXPECT_NEAR(pair.tangent.clearance, tangent_radius, 1e-12 * tangent_radius);
    EXPECT_NEAR(pair.in_facet.clearance, in_facet_radius, 1e-12 * in_facet_radius);
    EXPECT_TRUE(pair.tangent.centre_outside);
    EXPECT_FALSE(pair.tangent.tangent_fallback);
    const Vec3 o = move({2, -1, 0}), q = move({7.0 / 3, 0, 0});
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(pair.tangent.centre[i], o[i], 1e-12 * 4);
      EXPECT_NEAR(pair.in_facet.centre[i], q[i], 1e-12 * 4);
    }
    EXPECT_NEAR(constriction_diameter(c, a, b, ConstrictionDefinition::tangent), 2 * tangent_radius,
                2e-12 * tangent_radius);
    EXPECT_NEAR(constriction_diameter(b, c, a, ConstrictionDefinition::in_facet), 2 * in_facet_radius,
                2e-12 * in_facet_radius);
  }
}

TEST(ThroatsConstriction, CollinearAndNearlyCollinearFacetsFallBackToInFacet) {
  // Collinear centres: no tangent circle at all (the Apollonius problem is degenerate).
  {
    const Sphere a{{0, 0, 0}, 0.4}, b{{1, 0, 0}, 0.4}, c{{2.5, 0, 0}, 0.4};
    const auto pair = constriction_discs(a, b, c);
    EXPECT_TRUE(pair.tangent.tangent_fallback);
    EXPECT_FALSE(pair.tangent.centre_outside);
    // The widest disc on the segment sits in the gap between b and c: (1.5 - 0.8) / 2.
    EXPECT_NEAR(pair.in_facet.clearance, 0.35, 1e-14);
    EXPECT_EQ(pair.tangent.clearance, pair.in_facet.clearance);
  }
  // Nearly collinear equal spheres: A(0,0), B(2.2,0), C(1.1,0.1), r = 1/2. The tangent
  // circle is the circumcircle shrunk by r: circumradius |AC|^2 |AB| / (4 area) =
  // 1.22 * 2.2 / 0.44 = 6.1, t = 5.6, wider than the longest edge 2.2: rule (c).
  {
    const Sphere a{{0, 0, 0}, 0.5}, b{{2.2, 0, 0}, 0.5}, c{{1.1, 0.1, 0}, 0.5};
    const auto pair = constriction_discs(a, b, c);
    EXPECT_TRUE(pair.tangent.tangent_fallback);
    EXPECT_EQ(pair.tangent.clearance, pair.in_facet.clearance);
    EXPECT_EQ(constriction_diameter(a, b, c, ConstrictionDefinition::tangent),
              constriction_diameter(a, b, c, ConstrictionDefinition::in_facet));
    EXPECT_GT(pair.in_facet.clearance, 0.0);
    EXPECT_LT(pair.in_facet.clearance, 0.1);
  }
  // Just inside the bound: two edges of one diameter at 150 deg, touching spheres of
  // diameter 1: circumradius 1 / (2 cos 75 deg) = 1.93, t = 1.43 < longest edge 1.93.
  {
    const double half = 75.0 * M_PI / 180;
    const Sphere a{{-std::sin(half), 0, 0}, 0.5}, b{{std::sin(half), 0, 0}, 0.5},
        c{{0, std::cos(half), 0}, 0.5};
    const auto disc = tangent_disc(a, b, c);
    EXPECT_FALSE(disc.tangent_fallback);
    EXPECT_TRUE(disc.centre_outside);
    const double t = 1 / (2 * std::cos(half)) - 0.5;
    EXPECT_NEAR(disc.clearance, t, 1e-12 * t);
  }
}

TEST(ThroatsConstriction, RightIsoscelesFacetOfAnOctahedron) {
  // FCC octahedron cut through a diagonal: legs d, hypotenuse sqrt(2) d, the
  // circumcentre (midpoint of the hypotenuse) lies on the triangle's edge.
  const double d = 1.0;
  const Sphere a{{0, 0, 0}, d / 2}, b{{std::sqrt(2.0) * d, 0, 0}, d / 2},
      c{{std::sqrt(2.0) * d / 2, std::sqrt(2.0) * d / 2, 0}, d / 2};
  for (auto def : kBoth)
    EXPECT_NEAR(constriction_diameter(a, b, c, def), (std::sqrt(2.0) - 1) * d, 1e-14) << to_string(def);
  // A right angle puts the tangent centre on the hypotenuse: it counts as inside.
  EXPECT_FALSE(tangent_disc(a, b, c).centre_outside);
}

// ---- independent check: bisection on the clearance t ---------------------------------
// The set F_t of points of the triangle outside all discs |p - c_k| < r_k + t shrinks
// as t grows and is empty beyond the maximum. A non-empty F_t contains a corner of
// its boundary: a vertex of the triangle, an edge-circle intersection or a
// circle-circle intersection inside the triangle. Bisection on t with that test finds
// the maximum without the Apollonius construction used by the code under test.
struct Planar {
  double x[3], y[3], r[3];
};

Planar to_plane(const std::array<Sphere, 3>& s) {
  // Gram-Schmidt on (c1 - c0, c2 - c0).
  Vec3 u, v;
  for (int i = 0; i < 3; ++i) u[i] = s[1].centre[i] - s[0].centre[i];
  for (int i = 0; i < 3; ++i) v[i] = s[2].centre[i] - s[0].centre[i];
  const double lu = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
  for (auto& c : u) c /= lu;
  const double vu = v[0] * u[0] + v[1] * u[1] + v[2] * u[2];
  Vec3 w = {v[0] - vu * u[0], v[1] - vu * u[1], v[2] - vu * u[2]};
  const double lw = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
  return {{0, lu, vu}, {0, 0, lw}, {s[0].radius, s[1].radius, s[2].radius}};
}

bool in_triangle(const Planar& t, double px, double py, double tol) {
  auto cross = [&](int a, int b) {
    return (t.x[b] - t.x[a]) * (py - t.y[a]) - (t.y[b] - t.y[a]) * (px - t.x[a]);
  };
  const double area = (t.x[1] - t.x[0]) * (t.y[2] - t.y[0]) - (t.y[1] - t.y[0]) * (t.x[2] - t.x[0]);
  return cross(0, 1) / area >= -tol && cross(1, 2) / area >= -tol && cross(2, 0) / area >= -tol;
}

bool clearance_at_least(const Planar& t, double clearance, double scale) {
  double rho[3];
  for (int k = 0; k < 3; ++k) rho[k] = t.r[k] + clearance;
  const double tol = 1e-13 * scale;
  auto outside_all = [&](double px, double py) {
    for (int k = 0; k < 3; ++k)
      if (rho[k] > 0 && std::hypot(px - t.x[k], py - t.y[k]) < rho[k] - tol) return false;
    return true;
  };
  for (int k = 0; k < 3; ++k)
    if (outside_all(t.x[k], t.y[k])) return true;
  for (int a = 0; a < 3; ++a) {
    const int b = (a + 1) % 3;
    const double ex = t.x[b] - t.x[a], ey = t.y[b] - t.y[a];
    for (int k = 0; k < 3; ++k) {
      if (rho[k] <= 0) continue;
      // |A + s e - c_k|^2 = rho_k^2
      const double fx = t.x[a] - t.x[k], fy = t.y[a] - t.y[k];
      const double qa = ex * ex + ey * ey, qb = 2 * (ex * fx + ey * fy),
                   qc = fx * fx + fy * fy - rho[k] * rho[k];
      const double disc = qb * qb - 4 * qa * qc;
      if (disc < 0) continue;
      for (double sign : {-1.0, 1.0}) {
        const double s = (-qb + sign * std::sqrt(disc)) / (2 * qa);
        if (s >= 0 && s <= 1 && outside_all(t.x[a] + s * ex, t.y[a] + s * ey)) return true;
      }
    }
  }
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j) {
      if (rho[i] <= 0 || rho[j] <= 0) continue;
      const double dx = t.x[j] - t.x[i], dy = t.y[j] - t.y[i], dist = std::hypot(dx, dy);
      if (dist > rho[i] + rho[j] || dist < std::abs(rho[i] - rho[j]) || dist == 0) continue;
      const double along = (dist * dist + rho[i] * rho[i] - rho[j] * rho[j]) / (2 * dist);
      const double half_chord = std::sqrt(std::max(0.0, rho[i] * rho[i] - along * along));
      for (double sign : {-1.0, 1.0}) {
        const double px = t.x[i] + (along * dx - sign * half_chord * dy) / dist;
        const double py = t.y[i] + (along * dy + sign * half_chord * dx) / dist;
        if (in_triangle(t, px, py, 1e-12) && outside_all(px, py)) return true;
      }
    }
  return false;
}

double clearance_by_bisection(const Planar& t, double scale) {
  double lo = -std::max({t.r[0], t.r[1], t.r[2]});  // every disc empty: all of T is free
  double hi = 0;
  for (int k = 0; k < 3; ++k) hi = std::max(hi, std::hypot(t.x[k] - t.x[(k + 1) % 3], t.y[k] - t.y[(k + 1) % 3]));
  for (int it = 0; it < 200 && hi - lo > 1e-16 * scale; ++it) {
    const double mid = 0.5 * (lo + hi);
    (clearance_at_least(t, mid, scale) ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// Largest clearance over a barycentric grid with n intervals per side: a lower bound
// on the maximum that misses it by at most (longest edge) / n, since the clearance is
// 1-Lipschitz.
double clearance_by_sampling(const Planar& t, int n) {
  double best = -1e300;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; i + j <= n; ++j) {
      const double l1 = double(i) / n, l2 = double(j) / n, l0 = 1 - l1 - l2;
      const double px = l0 * t.x[0] + l1 * t.x[1] + l2 * t.x[2];
      const double py = l0 * t.y[0] + l1 * t.y[1] + l2 * t.y[2];
      double m = 1e300;
      for (int k = 0; k < 3; ++k) m = std::min(m, std::hypot(px - t.x[k], py - t.y[k]) - t.r[k]);
      best = std::max(best, m);
    }
  return best;
}

TEST(ThroatsConstriction, MatchesIndependentMaximisationOnRandomFacets) {
  std::mt19937_64 rng(20240601);
  std::uniform_real_distribution<double> u01(0, 1);
  const double d = 1.0;
  int n_obtuse = 0, n_acute = 0, n_overlapping = 0, n_closed = 0, n_on_edge = 0, n_interior = 0;
  int n_outside = 0, n_fallback = 0;
  for (int trial = 0; trial < 1000; ++trial) {
    std::array<Sphere, 3> s;
    if (trial % 2 == 0) {
      // Near-contact facets: side = (r_i + r_j)(1 + gap), gaps from overlap to open.
      double r[3], side[3];
      for (auto& x : r) x = 0.5 * d * (0.3 + 1.4 * u01(rng));
      for (;;) {
        for (int k = 0; k < 3; ++k) side[k] = (r[(k + 1) % 3] + r[(k + 2) % 3]) * (0.65 + 1.0 * u01(rng));
        if (side[0] < side[1] + side[2] && side[1] < side[0] + side[2] && side[2] < side[0] + side[1]) break;
      }
      const double c = side[2], b = side[1], a = side[0];
      const double x2 = (b * b + c * c - a * a) / (2 * c);
      s = {Sphere{{0, 0, 0}, r[0]}, Sphere{{c, 0, 0}, r[1]}, Sphere{{x2, std::sqrt(b * b - x2 * x2), 0}, r[2]}};
    } else {
      // Anything: centres anywhere in a 2 d cube, radii 0.05 d .. 0.8 d.
      for (auto& sphere : s) {
        sphere.centre = {2 * d * u01(rng), 2 * d * u01(rng), 2 * d * u01(rng)};
        sphere.radius = d * (0.05 + 0.75 * u01(rng));
      }
    }
    const RigidMotion move(rng, 5 * d);
    for (auto& sphere : s) sphere.centre = move(sphere.centre);

    const auto pair = constriction_discs(s[0], s[1], s[2]);
    const auto& disc = pair.in_facet;
    const Planar t = to_plane(s);
    const double bisection = clearance_by_bisection(t, d);
    const double tol = 1e-9 * std::max(std::abs(bisection), 1e-3 * d);
    ASSERT_NEAR(disc.clearance, bisection, tol) << "trial " << trial;

    // No sampled point of the triangle beats it, and it is within the grid's resolution.
    double longest = 0;
    for (int k = 0; k < 3; ++k)
      longest = std::max(longest, std::hypot(t.x[k] - t.x[(k + 1) % 3], t.y[k] - t.y[(k + 1) % 3]));
    const int n = 60;
    const double sampled = clearance_by_sampling(t, n);
    ASSERT_LE(sampled, disc.clearance + 1e-12 * d) << "trial " << trial;
    ASSERT_GE(sampled, disc.clearance - longest / n) << "trial " << trial;

    // The reported centre is a point of the triangle with that clearance.
    double at_centre = 1e300;
    for (const auto& sphere : s) {
      double dist2 = 0;
      for (int i = 0; i < 3; ++i) dist2 += std::pow(disc.centre[i] - sphere.centre[i], 2);
      at_centre = std::min(at_centre, std::sqrt(dist2) - sphere.radius);
    }
    ASSERT_NEAR(at_centre, disc.clearance, 1e-12 * d);
    EXPECT_EQ(constriction_diameter(s[0], s[1], s[2], ConstrictionDefinition::in_facet),
              disc.clearance > 0 ? 2 * disc.clearance : 0.0);

    // The tangent circle, where taken, touches all three sections from outside, lies
    // within the stated bounds, and is at least as wide as the in-facet disc (the in-facet
    // optimum is a point of the same clearance function, restricted to the triangle).
    const auto& tangent = pair.tangent;
    if (disc.clearance <= 0) {
      EXPECT_EQ(tangent.clearance, disc.clearance);
      EXPECT_FALSE(tangent.tangent_fallback);
    } else if (tangent.tangent_fallback) {
      EXPECT_EQ(tangent.clearance, disc.clearance);
      ++n_fallback;
    } else {
      double longest = 0, area2 = 0, product = 1;
      for (int k = 0; k < 3; ++k) {
        const double e = std::hypot(t.x[k] - t.x[(k + 1) % 3], t.y[k] - t.y[(k + 1) % 3]);
        longest = std::max(longest, e);
        product *= e;
      }
      area2 = std::abs((t.x[1] - t.x[0]) * (t.y[2] - t.y[0]) - (t.y[1] - t.y[0]) * (t.x[2] - t.x[0]));
      ASSERT_GT(tangent.clearance, 0.0);
      ASSERT_LE(tangent.clearance, longest * (1 + 1e-12));
      ASSERT_LE(tangent.clearance, product / (2 * area2) * (1 + 1e-12));
      ASSERT_GE(tangent.clearance, disc.clearance - 1e-12 * d) << "trial " << trial;
      for (const auto& sphere : s) {
        double dist2 = 0;
        for (int i = 0; i < 3; ++i) dist2 += std::pow(tangent.centre[i] - sphere.centre[i], 2);
        ASSERT_NEAR(std::sqrt(dist2) - sphere.radius, tangent.clearance, 1e-10 * (d + tangent.clearance))
            << "trial " << trial;
      }
      if (tangent.centre_outside) {
        ++n_outside;
      } else {
        ASSERT_NEAR(tangent.clearance, disc.clearance, 1e-12 * d) << "trial " << trial;
      }
    }

    // Census of the kinds of facet covered.
    double side2[3];
    for (int k = 0; k < 3; ++k) {
      const auto& p = s[(k + 1) % 3].centre;
      const auto& q = s[(k + 2) % 3].centre;
      side2[k] = std::pow(p[0] - q[0], 2) + std::pow(p[1] - q[1], 2) + std::pow(p[2] - q[2], 2);
    }
    const bool obtuse = side2[0] > side2[1] + side2[2] || side2[1] > side2[0] + side2[2] ||
                        side2[2] > side2[0] + side2[1];
    (obtuse ? n_obtuse : n_acute)++;
    bool overlapping = false;
    for (int k = 0; k < 3; ++k)
      overlapping |= std::sqrt(side2[k]) < s[(k + 1) % 3].radius + s[(k + 2) % 3].radius;
    n_overlapping += overlapping;
    n_closed += disc.clearance <= 0;
    // Optimum on an edge: the centre is (numerically) on one of the three edge lines.
    double min_height = 1e300;
    for (int k = 0; k < 3; ++k) {
      const auto& p = s[(k + 1) % 3].centre;
      const auto& q = s[(k + 2) % 3].centre;
      Vec3 e, w;
      for (int i = 0; i < 3; ++i) e[i] = q[i] - p[i], w[i] = disc.centre[i] - p[i];
      const Vec3 cr = {e[1] * w[2] - e[2] * w[1], e[2] * w[0] - e[0] * w[2], e[0] * w[1] - e[1] * w[0]};
      min_height = std::min(min_height, std::sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]) /
                                            std::sqrt(side2[k]));
    }
    (min_height < 1e-9 * d ? n_on_edge : n_interior)++;
  }
  // Every kind of facet was exercised.
  EXPECT_GE(n_obtuse, 100);
  EXPECT_GE(n_acute, 100);
  EXPECT_GE(n_overlapping, 100);
  EXPECT_GE(n_closed, 20);
  EXPECT_GE(n_on_edge, 50);
  EXPECT_GE(n_interior, 100);
  EXPECT_GE(n_outside, 50);
  std::printf("facets: %d obtuse, %d acute, %d overlapping, %d closed, %d optimum on an edge, %d inside; "
              "tangent centre outside %d, tangent fallback %d\n",
              n_obtuse, n_acute, n_overlapping, n_closed, n_on_edge, n_interior, n_outside, n_fallback);
}

}  // namespace
}  // namespace percola::throats
