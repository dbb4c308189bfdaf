#pragma once
// Estimators with standard errors that stay honest for correlated samples (docs/model.md, "Measurements").
//
// Both estimators below are nonlinear in sums over samples (a ratio of sums, the root of
// a variance), and neighbouring samples are correlated: fines in the bed at the same time
// see the same pores, and successive velocity samples of one fine see the same cage. The
// standard error is therefore a delete-one-batch jackknife over contiguous batches
// ("batch means"): the samples, in time order, are cut into B batches of nearly equal
// size, each batch is left out in turn, and the spread of the B leave-one-out estimates
// gives the variance, (B-1)/B sum (theta_(b) - mean theta_(.))^2. Batches far longer than
// the correlation time are nearly independent, so correlations inside a batch cost no
// honesty; B = 20 by default.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

namespace percola::percolation {

struct Estimate {
  double value = 0;
  double standard_error = 0;  // NaN when fewer than two samples carry weight
  std::size_t samples = 0;  // samples with weight (passes with band time, samples with fines)
  std::size_t batches = 0;
};

// sum(numerator) / sum(denominator), e.g. v_p = total vertical displacement in the band /
// total residence time, one entry per pass in order of band entry. Entries with zero
// denominator carry no weight and are skipped. NaN value when no entry carries weight.
Estimate ratio_of_sums(const std::vector<double>& numerator, const std::vector<double>& denominator,
                       std::size_t batches);

// The delete-one-group jackknife of an estimate over `groups` contiguous groups:
// value(-1) is the estimate from every group, value(g) the estimate without group g; the
// error is sqrt((G-1)/G sum (value(g) - mean)^2), NaN with fewer than two groups.
Estimate jackknife(std::size_t groups, const std::function<double(int)>& value);

// Root mean square about the mean, sqrt(S2/N - (S1/N)^2), from per-sample aggregates in
// time order: count n_i, sum of values s1_i, sum of squares s2_i (each fine or bed particle
// in the band counts once per sample). Samples with n_i = 0 carry no weight.
Estimate rms_about_mean(const std::vector<double>& count, const std::vector<double>& sum,
                        const std::vector<double>& sum_of_squares, std::size_t batches);

// Counts of positive values in logarithmic bins, kPerDecade to a decade from 10^kFirstDecade
// to 10^(kFirstDecade + kDecades) (values outside go to the first or the last bin), for a
// high quantile of a long series without keeping it: the fines' overlaps sampled over a run
// (docs/model.md, "Measurements"). Bins are 2.3 % wide, so a quantile is read to about 1 %.
class LogHistogram {
 public:
  static constexpr int kPerDecade = 100, kFirstDecade = -7, kDecades = 8;
  static constexpr std::size_t kBins = std::size_t(kPerDecade) * kDecades;
  LogHistogram() : counts_(kBins, 0) {}
  void add(double v);
  std::int64_t total() const;
  // The q quantile (0 < q < 1): the value below which a fraction q of the counts lies,
  // geometric interpolation inside its bin; NaN when empty.
  double quantile(double q) const;
  static double lower_edge(std::size_t bin);  // bin's lower edge; bin kBins: the top
  const std::vector<std::int64_t>& counts() const { return counts_; }
  void set_counts(std::vector<std::int64_t> c);  // throws unless kBins of them, none negative

 private:
  std::vector<std::int64_t> counts_;
};

}  // namespace percola::percolation
