#pragma once
// What the constriction diameters of a bed say about a fine of size ratio R = d / d_f
// (docs/model.md, "Pore throats"): the passing fraction P_p(R), its quantiles in R, the
// histogram, and the two thresholds: R_t = d / the smallest open constriction (an extreme
// value, growing with the sample) and the practical one, the R at P_p = 0.99.
#include <cstdint>
#include <limits>
#include <vector>

namespace percola::throats {

struct ThroatStatistics {
  double d = 0;                                  // mean bed diameter, m
  std::vector<double> diameter;                  // constriction diameters, ascending, m
  std::vector<double> histogram_edges_over_d;    // bins + 1 edges, in units of d
  std::vector<std::int64_t> histogram_counts;    // facets per bin
  std::vector<double> R;                         // size ratios asked for
  std::vector<double> P_p;                       // P_p(R) for each of them
  // Smallest R at which P_p(R) reaches 0.5, 0.9, 0.99; +inf when never (too many closed
  // facets). R_at_P_p_99 is the practical free-sifting threshold.
  double R_at_P_p_50 = std::numeric_limits<double>::infinity();
  double R_at_P_p_90 = std::numeric_limits<double>::infinity();
  double R_at_P_p_99 = std::numeric_limits<double>::infinity();
  // d / (smallest open constriction), open meaning diameter > 0; +inf when none is open.
  double R_t = std::numeric_limits<double>::infinity();

  std::size_t n_facets() const { return diameter.size(); }
};

// P_p(R) = fraction of facets whose constriction diameter exceeds d / R (strictly:
// a fine exactly as large as the throat does not pass).
double passing_fraction(const std::vector<double>& sorted_diameters, double d, double R);

// The R at which P_p first reaches q: R_q = d / D_(1-q), with D_(p) the empirical
// p-quantile of the diameters (linear interpolation between order statistics, the
// numpy default); +inf when D_(1-q) <= 0.
double size_ratio_at_passing_fraction(const std::vector<double>& sorted_diameters, double d,
                                      double q);

// `bins` equal bins of diameter / d from 0 to `histogram_top_over_d` (when <= 0: the
// largest diameter / d, so that every facet is counted; the top edge is inclusive).
// Throws percola::Error when there are no diameters or the arguments make no sense.
ThroatStatistics throat_statistics(std::vector<double> diameters, double d,
                                   const std::vector<double>& R, int bins,
                                   double histogram_top_over_d = 0);

}  // namespace percola::throats
