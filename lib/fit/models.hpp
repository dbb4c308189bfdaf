#pragma once
// The percolation-velocity models of docs/model.md, "Fitted models" (Gao et al., Letter Eqs. 2 and 3,
// and the high-shear power laws), in the dimensionless variables of docs/model.md, "Units":
// gd* = gamma_dot sqrt(d/g), vp* = -v_p / sqrt(g d), vrms* = v_rms / sqrt(g d).
// Plain functions of doubles; the fits in fits.hpp use templated copies of the same
// expressions for automatic differentiation.
#include <cmath>

namespace percola::fit {

// c1 of the static-bed untrapped velocity v_ps = -c1 sqrt(g d) at phi ~ 0.58, e = 0.8
// (Gao et al. 2023, quoted in the Letter): c1 = 0.09 sqrt(R).
inline double default_c1(double size_ratio) { return 0.09 * std::sqrt(size_ratio); }

// ln P_p, written as log1p(P_p - 1) so that it keeps its relative accuracy for
// P_p close to 1 (P_p - 1 is exact there).
inline double log_passing_probability(double passing_probability) {
  return std::log1p(passing_probability - 1.0);
}

// (1 - exp(-x)) / x for x >= 0, the shape shared by Eqs. 2 and 3. expm1 keeps it
// accurate for small x; the series takes over where x is too small for the division.
inline double trapping_factor(double x) {
  if (x < 1e-8) return 1.0 - 0.5 * x;
  return -std::expm1(-x) / x;
}

// The Letter's Eq. 2 in scaled form. With L = ln P_p <= 0,
//   vp* = -gd* / (c2 L) (1 - P_p^(c1 c2 / gd*)) = c1 (1 - exp(-x)) / x,  x = -c1 c2 L / gd*.
// P_p = 1 (free sifting) is the limit x = 0: vp* = c1, i.e. v_p = v_ps = -c1 sqrt(g d),
// for every shear rate. A static bed (gd* = 0) with P_p < 1 traps every fine: vp* = 0.
inline double low_shear_v_p_star(double gamma_dot_star, double c1, double c2,
                                 double passing_probability) {
  const double log_pp = log_passing_probability(passing_probability);
  if (log_pp == 0.0) return c1;
  if (gamma_dot_star <= 0.0) return 0.0;
  const double x = -c1 * c2 * log_pp / gamma_dot_star;
  return c1 * trapping_factor(x);
}

// Eq. 2 in SI units: v_p (m/s, negative = downward) at shear rate gamma_dot (1/s).
inline double low_shear_v_p(double gamma_dot, double d, double g, double c1, double c2,
                            double passing_probability) {
  const double gamma_dot_star = gamma_dot * std::sqrt(d / g);
  return -std::sqrt(g * d) * low_shear_v_p_star(gamma_dot_star, c1, c2, passing_probability);
}

// The model parameter of Eq. 3, C with 1/C = c1 c2 ln P_p (C < 0 for P_p < 1).
inline double universal_rate_constant(double c1, double c2, double passing_probability) {
  return 1.0 / (c1 * c2 * log_passing_probability(passing_probability));
}

// Rescaled shear rate gd' = -C gd* of Eq. 3.
inline double rescaled_shear_rate(double gamma_dot_star, double c1, double c2,
                                  double passing_probability) {
  return -universal_rate_constant(c1, c2, passing_probability) * gamma_dot_star;
}

// Eq. 3: v_p / v_ps = gd' (1 - exp(-1/gd')); tends to 1 as gd' -> infinity (free sifting).
inline double universal_v_p_ratio(double rescaled_rate) {
  if (rescaled_rate <= 0.0) return 0.0;
  if (std::isinf(rescaled_rate)) return 1.0;
  return trapping_factor(1.0 / rescaled_rate);
}

// High-shear laws (docs/model.md, "Fitted models"): vp* = A_R gd*^-a (gd* >= 0.4), vp* = B_R vrms*^-b (vrms* >= 0.4).
inline double power_law(double prefactor, double exponent, double x) {
  return prefactor * std::pow(x, -exponent);
}

}  // namespace percola::fit
