#include "throats/constriction.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.hpp"

namespace percola::throats {

std::string to_string(ConstrictionDefinition definition) {
  return definition == ConstrictionDefinition::tangent ? "tangent" : "in-facet";
}

ConstrictionDefinition constriction_definition_from_string(const std::string& text) {
  if (text == "tangent") return ConstrictionDefinition::tangent;
  if (text == "in-facet") return ConstrictionDefinition::in_facet;
  throw Error("constriction definition '" + text + "': expected tangent or in-facet");
}

namespace {

struct Vec2 {
  double x, y;
};

Vec2 operator+(Vec2 a, Vec2 b) { return {a.x + b.x, a.y + b.y}; }
Vec2 operator-(Vec2 a, Vec2 b) { return {a.x - b.x, a.y - b.y}; }
Vec2 operator*(double s, Vec2 a) { return {s * a.x, s * a.y}; }
double dot(Vec2 a, Vec2 b) { return a.x * b.x + a.y * b.y; }
double norm(Vec2 a) { return std::hypot(a.x, a.y); }

Vec3 sub3(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double dot3(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double norm3(const Vec3& a) { return std::sqrt(dot3(a, a)); }

// Real roots of a t^2 + 2 h t + c = 0, in the cancellation-free form
// q = -(h + sign(h) sqrt(h^2 - a c)), t = q / a and c / q.
int quadratic_roots(double a, double h, double c, double roots[2]) {
  double disc = h * h - a * c;
  if (disc < 0) {
    // A double root (tangency) may come out slightly negative from rounding.
    if (disc < -1e-12 * (h * h + std::abs(a * c))) return 0;
    disc = 0;
  }
  const double q = -(h + std::copysign(std::sqrt(disc), h));
  int n = 0;
  if (a != 0) roots[n++] = q / a;
  if (q != 0) roots[n++] = c / q;
  else if (a == 0 && h != 0) roots[n++] = -c / (2 * h);
  return n;
}

// The facet in its own plane: vertex 0 at the origin, vertex 1 on the +x axis.
class PlanarFacet {
 public:
  PlanarFacet(const Sphere& s0, const Sphere& s1, const Sphere& s2) {
    // Put the longest edge on the x axis: the best-conditioned frame.
    const Sphere* s[3] = {&s0, &s1, &s2};
    const double l01 = norm3(sub3(s1.centre, s0.centre));
    const double l12 = norm3(sub3(s2.centre, s1.centre));
    const double l20 = norm3(sub3(s0.centre, s2.centre));
    if (l12 >= l01 && l12 >= l20) std::rotate(s, s + 1, s + 3);       // base 1-2
    else if (l20 >= l01 && l20 >= l12) std::rotate(s, s + 2, s + 3);  // base 2-0
    origin_ = s[0]->centre;
    const Vec3 b = sub3(s[1]->centre, origin_);
    const Vec3 w = sub3(s[2]->centre, origin_);
    const double base = norm3(b);
    e1_ = {0, 0, 0};
    e2_ = {0, 0, 0};
    if (base > 0) e1_ = {b[0] / base, b[1] / base, b[2] / base};
    const double wx = dot3(w, e1_);
    const Vec3 perp = {w[0] - wx * e1_[0], w[1] - wx * e1_[1], w[2] - wx * e1_[2]};
    const double wy = norm3(perp);
    if (wy > 0) e2_ = {perp[0] / wy, perp[1] / wy, perp[2] / wy};
    p_[0] = {0, 0};
    p_[1] = {base, 0};
    p_[2] = {wx, wy};
    for (int k = 0; k < 3; ++k) r_[k] = s[k]->radius;
  }

  // min_k(|p - c_k| - r_k): the radius of the largest disc centred at p that
  // overlaps none of the spheres (negative inside a sphere).
  double clearance(Vec2 p) const {
    double m = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 3; ++k) m = std::min(m, norm(p - p_[k]) - r_[k]);
    return m;
  }

  void consider(Vec2 p) {
    const double v = clearance(p);
    if (v > best_value_) {
      best_value_ = v;
      best_ = p;
    }
  }

  // The point on edge i->j where |p - c_i| - r_i = |p - c_k| - r_k. With p = c_i + s u,
  // |p - c_i| = s and squaring |p - c_k| = s + (r_k - r_i) leaves an equation linear
  // in s: s (2 u.(c_i - c_k) - 2 dr) = dr^2 - |c_i - c_k|^2.
  void consider_edge_crossing(int i, int j, int k) {
    const Vec2 e = p_[j] - p_[i];
    const double length = norm(e);
    if (length == 0) return;
    const Vec2 u = (1 / length) * e;
    const Vec2 w = p_[i] - p_[k];
    const double dr = r_[k] - r_[i];
    const double denominator = 2 * (dot(u, w) - dr);
    const double s = (dr * dr - dot(w, w)) / denominator;
    if (!std::isfinite(s)) return;
    consider(p_[i] + std::clamp(s, 0.0, length) * u);
  }

  // The point on edge i->j equidistant (|p - c| - r) from its own two end spheres.
  void consider_edge_midpoint(int i, int j) {
    const Vec2 e = p_[j] - p_[i];
    const double length = norm(e);
    if (length == 0) return;
    const double s = 0.5 * (length + r_[i] - r_[j]);
    consider(p_[i] + (std::clamp(s, 0.0, length) / length) * e);
  }

  // Circles externally tangent to all three: |p - c_k| = r_k + t for all k (the
  // Apollonius problem). Subtracting the k = 0 equation from the others gives p = A + B t;
  // substituting into |p|^2 = (r_0 + t)^2 gives a quadratic in t. Its roots with
  // r_k + t < 0 for some k are circles enclosing (not touching from outside) a section;
  // they are returned too, and the callers keep t > 0. Returns the number of solutions.
  int apollonius_solutions(Vec2 centre[2], double radius[2]) const {
    const double det = 4 * (p_[1].x * p_[2].y - p_[1].y * p_[2].x);
    if (det == 0 || !std::isfinite(det)) return 0;
    // Rows: 2 p.c_k = |c_k|^2 - r_k^2 + r_0^2 - 2 t (r_k - r_0), k = 1, 2.
    double rhs_const[2], rhs_t[2];
    for (int k = 1; k <= 2; ++k) {
      rhs_const[k - 1] = dot(p_[k], p_[k]) - r_[k] * r_[k] + r_[0] * r_[0];
      rhs_t[k - 1] = -2 * (r_[k] - r_[0]);
    }
    auto solve = [&](const double rhs[2]) {
      // Cramer's rule for [2 c_1; 2 c_2] p = rhs.
      return Vec2{(rhs[0] * 2 * p_[2].y - rhs[1] * 2 * p_[1].y) / det,
                  (2 * p_[1].x * rhs[1] - 2 * p_[2].x * rhs[0]) / det};
    };
    const Vec2 A = solve(rhs_const);
    const Vec2 B = solve(rhs_t);
    double roots[2];
    const int n = quadratic_roots(dot(B, B) - 1, dot(A, B) - r_[0], dot(A, A) - r_[0] * r_[0], roots);
    int m = 0;
    for (int k = 0; k < n; ++k) {
      if (!std::isfinite(roots[k])) continue;
      centre[m] = A + roots[k] * B;
      radius[m] = roots[k];
      ++m;
    }
    return m;
  }

  // Interior Apollonius points: candidates of the in-facet maximisation.
  void consider_apollonius_points() {
    Vec2 centre[2];
    double radius[2];
    const int n = apollonius_solutions(centre, radius);
    for (int m = 0; m < n; ++m)
      if (inside(centre[m])) consider(centre[m]);
  }

  ConstrictionDisc solve() {
    best_value_ = -std::numeric_limits<double>::infinity();
    for (int k = 0; k < 3; ++k) consider(p_[k]);
    for (int i = 0; i < 3; ++i) {
      const int j = (i + 1) % 3, k = (i + 2) % 3;
      consider_edge_midpoint(i, j);
      consider_edge_crossing(i, j, k);
      consider_edge_crossing(j, i, k);
    }
    consider_apollonius_points();
    return {best_value_, to_space(best_)};
  }

  // The tangent definition, given this facet's in-facet disc (the fallback).
  ConstrictionDisc solve_tangent(const ConstrictionDisc& in_facet) const {
    // A closed facet stays closed: no passage through the triangle.
    if (!(in_facet.clearance > 0)) return in_facet;
    Vec2 centre[2];
    double radius[2];
    const int n = apollonius_solutions(centre, radius);
    int chosen = -1;
    bool chosen_inside = false;
    for (int m = 0; m < n; ++m) {
      if (!(radius[m] > 0)) continue;
      const bool in = inside(centre[m]);
      // The inner circle: a centre in the triangle first, then the smaller radius.
      if (chosen < 0 || (in && !chosen_inside) || (in == chosen_inside && radius[m] < radius[chosen])) {
        chosen = m;
        chosen_inside = in;
      }
    }
    if (chosen < 0 || !(radius[chosen] <= circumradius()) || !(radius[chosen] <= longest_edge())) {
      ConstrictionDisc out = in_facet;
      out.tangent_fallback = true;
      return out;
    }
    ConstrictionDisc out{radius[chosen], to_space(centre[chosen])};
    out.centre_outside = !chosen_inside;
    return out;
  }

 private:
  Vec3 to_space(Vec2 p) const {
    return {origin_[0] + p.x * e1_[0] + p.y * e2_[0], origin_[1] + p.x * e1_[1] + p.y * e2_[1],
            origin_[2] + p.x * e1_[2] + p.y * e2_[2]};
  }

  // p_[1] lies on the x axis and the first edge is the longest (see the constructor).
  double longest_edge() const { return p_[1].x; }

  // abc / (4 area); +inf for collinear centres.
  double circumradius() const {
    const double area2 = p_[1].x * p_[2].y;  // twice the area
    if (!(area2 > 0)) return std::numeric_limits<double>::infinity();
    return p_[1].x * norm(p_[2]) * norm(p_[2] - p_[1]) / (2 * area2);
  }

  // Closed triangle, with a rounding allowance: an Apollonius point on an edge (the
  // octahedron-cutting facet of FCC has its circumcentre on the hypotenuse) counts.
  bool inside(Vec2 p) const {
    if (p_[2].y <= 0 || p_[1].x <= 0) return false;
    const double l2 = p.y / p_[2].y;
    const double l1 = (p.x - l2 * p_[2].x) / p_[1].x;
    const double l0 = 1 - l1 - l2;
    constexpr double tol = 1e-12;
    return l0 >= -tol && l1 >= -tol && l2 >= -tol;
  }

  Vec3 origin_, e1_, e2_;
  Vec2 p_[3];
  double r_[3];
  Vec2 best_{0, 0};
  double best_value_ = 0;
};

}  // namespace

ConstrictionDisc in_facet_disc(const Sphere& a, const Sphere& b, const Sphere& c) {
  PlanarFacet facet(a, b, c);
  return facet.solve();
}

ConstrictionDisc tangent_disc(const Sphere& a, const Sphere& b, const Sphere& c) {
  return constriction_discs(a, b, c).tangent;
}

ConstrictionPair constriction_discs(const Sphere& a, const Sphere& b, const Sphere& c) {
  PlanarFacet facet(a, b, c);
  ConstrictionPair out;
  out.in_facet = facet.solve();
  out.tangent = facet.solve_tangent(out.in_facet);
  return out;
}

ConstrictionDisc constriction_disc(const Sphere& a, const Sphere& b, const Sphere& c,
                                   ConstrictionDefinition definition) {
  return definition == ConstrictionDefinition::tangent ? tangent_disc(a, b, c)
                                                       : in_facet_disc(a, b, c);
}

double constriction_diameter(const Sphere& a, const Sphere& b, const Sphere& c,
                             ConstrictionDefinition definition) {
  return diameter_of(constriction_disc(a, b, c, definition));
}

}  // namespace percola::throats
