#pragma once
// Material per particle kind and contact parameters per pair of kinds (docs/model.md, "Units" and "Contact law").
#include <array>
#include <cmath>
#include <string>

#include "core/particles.hpp"

namespace percola {

// Restitution and friction are set per class of pair: the published study varies the
// bed-fine restitution alone. Planes count as wall.
enum class PairClass : int { BedBed = 0, BedFine = 1, WallBed = 2, WallFine = 3 };
inline constexpr int kNumPairClasses = 4;
inline const char* pair_class_name(PairClass c) {
  switch (c) {
    case PairClass::BedBed: return "bed_bed";
    case PairClass::BedFine: return "bed_fine";
    case PairClass::WallBed: return "wall_bed";
    case PairClass::WallFine: return "wall_fine";
  }
  return "?";
}

// The class of a pair of kinds; fine-fine and wall-wall pairs never interact (-1).
inline int pair_class(Kind a, Kind b) {
  const bool fa = a == Kind::Fine, fb = b == Kind::Fine;
  const bool wa = is_wall(a), wb = is_wall(b);
  if ((fa && fb) || (wa && wb)) return -1;
  if (wa || wb) return (fa || fb) ? int(PairClass::WallFine) : int(PairClass::WallBed);
  if (fa || fb) return int(PairClass::BedFine);
  return int(PairClass::BedBed);
}

struct KindMaterial {
  double youngs_modulus = 5e7;  // Pa
  double poisson = 0.3;
  double density = 2500;        // kg/m^3
};

struct PairParameters {
  double restitution = 0.8;
  double friction = 0.5;
};

// Constants of the Hertz-Mindlin law for one pair of kinds, derived once.
struct ContactLaw {
  double youngs_star = 0;   // Y*, Pa
  double shear_star = 0;    // G*, Pa
  double damping = 0;       // -2 sqrt(5/6) beta >= 0, so gamma = damping * sqrt(S m*)
  double friction = 0;      // mu
};

struct MaterialTable {
  std::array<KindMaterial, kNumKinds> kind{};
  std::array<PairParameters, kNumPairClasses> pair{};

  // docs/model.md, "Contact law": 1/Y* and 1/G* from both kinds; beta from e.
  ContactLaw law(Kind a, Kind b) const {
    ContactLaw L;
    const int c = pair_class(a, b);
    if (c < 0) return L;
    const auto& ma = kind[int(a)];
    const auto& mb = kind[int(b)];
    L.youngs_star = 1.0 / ((1 - ma.poisson * ma.poisson) / ma.youngs_modulus +
                           (1 - mb.poisson * mb.poisson) / mb.youngs_modulus);
    L.shear_star = 1.0 / (2 * (2 - ma.poisson) * (1 + ma.poisson) / ma.youngs_modulus +
                          2 * (2 - mb.poisson) * (1 + mb.poisson) / mb.youngs_modulus);
    const double e = pair[c].restitution;
    const double le = std::log(e);
    const double beta = le / std::sqrt(le * le + M_PI * M_PI);
    L.damping = -2.0 * std::sqrt(5.0 / 6.0) * beta;
    L.friction = pair[c].friction;
    return L;
  }

  void set_all_restitution(double e) { for (auto& p : pair) p.restitution = e; }
  void set_all_friction(double mu) { for (auto& p : pair) p.friction = mu; }
  void set_all_youngs(double y) { for (auto& k : kind) k.youngs_modulus = y; }
  void set_all_poisson(double nu) { for (auto& k : kind) k.poisson = nu; }
  void set_all_density(double rho) { for (auto& k : kind) k.density = rho; }
};

// Rayleigh time of a sphere (docs/model.md, "Integration"): pi r sqrt(rho/G) / (0.1631 nu + 0.8766).
inline double rayleigh_time(double radius, double density, double youngs, double poisson) {
  const double G = youngs / (2 * (1 + poisson));
  return M_PI * radius * std::sqrt(density / G) / (0.1631 * poisson + 0.8766);
}

// Duration of an elastic Hertz impact at relative normal speed v:
// 2.87 (m*^2 / (R* Y*^2 v))^(1/5).
inline double hertz_contact_time(double mstar, double rstar, double ystar, double v) {
  return 2.87 * std::pow(mstar * mstar / (rstar * ystar * ystar * v), 0.2);
}

}  // namespace percola
