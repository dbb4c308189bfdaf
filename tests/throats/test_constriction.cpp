// The constriction of one facet against numbers fixed by geometry, and against an
// independent numerical maximisation over random facets.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <random>

#include "throats/constriction.hpp"

namespace percola::throats {
namespace {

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
    EXPECT_NEAR(constriction_diameter(s[0], s[1], s[2]), expected, 1e-12 * expected);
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
    EXPECT_NEAR(constriction_diameter(s[0], s[1], s[2]), expected, 1e-12 * expected)
        << "radii " << r[0] << " " << r[1] << " " << r[2];
    // The vertex order must not matter.
    EXPECT_NEAR(constriction_diameter(s[2], s[0], s[1]), expected, 1e-12 * expected);
    EXPECT_NEAR(constriction_diameter(s[1], s[0], s[2]), expected, 1e-12 * expected);
  }
}

TEST(ThroatsConstriction, OverlapShrinksTheThroatAndClosesIt) {
  // Equal spheres of diameter d at centre distance s: circumradius s / sqrt(3) minus d / 2.
  const double d = 1.0;
  for (double s : {1.0, 0.98, 0.95, 0.9}) {
    const Sphere a{{0, 0, 0}, d / 2}, b{{s, 0, 0}, d / 2}, c{{s / 2, s * std::sqrt(3.0) / 2, 0}, d / 2};
    const double expected = 2 * (s / std::sqrt(3.0) - d / 2);
    EXPECT_NEAR(constriction_diameter(a, b, c), expected, 1e-13) << "s = " << s;
  }
  // s < sqrt(3) d / 2: the three overlaps cover the triangle; the facet is closed.
  const double s = 0.85;
  const Sphere a{{0, 0, 0}, 0.5}, b{{s, 0, 0}, 0.5}, c{{s / 2, s * std::sqrt(3.0) / 2, 0}, 0.5};
  EXPECT_EQ(constriction_diameter(a, b, c), 0.0);
  EXPECT_LT(constriction_disc(a, b, c).clearance, 0.0);
}

TEST(ThroatsConstriction, ObtuseFacetHasItsThroatOnAnEdge) {
  // A(0,0) and B(2,0) of radius 1/2, a small sphere C(1, 0.3) of radius 0.05: the widest
  // disc sits on AB where |p - A| - 1/2 = |p - C| - 0.05, i.e. s - 0.45 = sqrt((s-1)^2 +
  // 0.09), s = 0.8875 / 1.1 (or its mirror image), clearance s - 1/2.
  const Sphere a{{0, 0, 0}, 0.5}, b{{2, 0, 0}, 0.5}, c{{1, 0.3, 0}, 0.05};
  const auto disc = constriction_disc(a, b, c);
  const double s = 0.8875 / 1.1;
  EXPECT_NEAR(disc.clearance, s - 0.5, 1e-14);
  EXPECT_NEAR(disc.centre[1], 0.0, 1e-14);
  EXPECT_NEAR(std::min(disc.centre[0], 2 - disc.centre[0]), s, 1e-13);
}

TEST(ThroatsConstriction, RightIsoscelesFacetOfAnOctahedron) {
  // FCC octahedron cut through a diagonal: legs d, hypotenuse sqrt(2) d, the
  // circumcentre (midpoint of the hypotenuse) lies on the triangle's edge.
  const double d = 1.0;
  const Sphere a{{0, 0, 0}, d / 2}, b{{std::sqrt(2.0) * d, 0, 0}, d / 2},
      c{{std::sqrt(2.0) * d / 2, std::sqrt(2.0) * d / 2, 0}, d / 2};
  EXPECT_NEAR(constriction_diameter(a, b, c), (std::sqrt(2.0) - 1) * d, 1e-14);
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

    const auto disc = constriction_disc(s[0], s[1], s[2]);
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
    EXPECT_EQ(constriction_diameter(s[0], s[1], s[2]), disc.clearance > 0 ? 2 * disc.clearance : 0.0);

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
  std::printf("facets: %d obtuse, %d acute, %d overlapping, %d closed, %d optimum on an edge, %d inside\n",
              n_obtuse, n_acute, n_overlapping, n_closed, n_on_edge, n_interior);
}

}  // namespace
}  // namespace percola::throats
