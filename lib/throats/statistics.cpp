#include "throats/statistics.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"

namespace percola::throats {

double passing_fraction(const std::vector<double>& sorted_diameters, double d, double R) {
  if (sorted_diameters.empty()) return 0;
  const double fine_diameter = d / R;
  const auto first_larger =
      std::upper_bound(sorted_diameters.begin(), sorted_diameters.end(), fine_diameter);
  return static_cast<double>(sorted_diameters.end() - first_larger) /
         static_cast<double>(sorted_diameters.size());
}

double size_ratio_at_passing_fraction(const std::vector<double>& sorted_diameters, double d,
                                      double q) {
  const double inf = std::numeric_limits<double>::infinity();
  if (sorted_diameters.empty()) return inf;
  const double position = (1 - q) * static_cast<double>(sorted_diameters.size() - 1);
  const auto below = static_cast<std::size_t>(std::floor(position));
  const std::size_t above = std::min(below + 1, sorted_diameters.size() - 1);
  const double t = position - static_cast<double>(below);
  const double quantile =
      sorted_diameters[below] + t * (sorted_diameters[above] - sorted_diameters[below]);
  return quantile > 0 ? d / quantile : inf;
}

ThroatStatistics throat_statistics(std::vector<double> diameters, double d,
                                   const std::vector<double>& R, int bins,
                                   double histogram_top_over_d) {
  if (diameters.empty()) throw Error("no facets in the measurement band");
  if (!(d > 0 && std::isfinite(d))) throw Error("mean bed diameter d must be positive");
  if (bins < 1) throw Error("the histogram needs at least one bin");
  for (double r : R)
    if (!(r > 0 && std::isfinite(r))) throw Error("size ratios R must be positive and finite");
  ThroatStatistics s;
  s.d = d;
  std::sort(diameters.begin(), diameters.end());
  s.diameter = std::move(diameters);

  double top = histogram_top_over_d > 0 ? histogram_top_over_d : s.diameter.back() / d;
  if (!(top > 0)) top = 1;  // every facet closed: any range shows them in bin 0
  s.histogram_edges_over_d.resize(bins + 1);
  for (int b = 0; b <= bins; ++b) s.histogram_edges_over_d[b] = top * b / bins;
  s.histogram_counts.assign(bins, 0);
  for (double D : s.diameter) {
    const double x = D / d;
    if (x > top) continue;
    const int b = std::min(bins - 1, static_cast<int>(x / top * bins));
    ++s.histogram_counts[b];
  }

  s.R = R;
  for (double r : R) s.P_p.push_back(passing_fraction(s.diameter, d, r));
  s.R_at_P_p_50 = size_ratio_at_passing_fraction(s.diameter, d, 0.5);
  s.R_at_P_p_90 = size_ratio_at_passing_fraction(s.diameter, d, 0.9);
  s.R_at_P_p_99 = size_ratio_at_passing_fraction(s.diameter, d, 0.99);
  const auto first_open = std::upper_bound(s.diameter.begin(), s.diameter.end(), 0.0);
  if (first_open != s.diameter.end()) s.R_t = d / *first_open;
  return s;
}

}  // namespace percola::throats
