#include "percolation/statistics.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>

#include "core/error.hpp"

namespace percola::percolation {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Delete-one-batch jackknife of an estimator of K summed components. `parts[i]` holds the
// K components of weighted sample i (time order); `estimator` maps K totals to the value.
template <std::size_t K, class Estimator>
Estimate batch_jackknife(const std::vector<std::array<double, K>>& parts, std::size_t batches,
                         Estimator estimator) {
  const std::size_t n = parts.size();
  std::array<double, K> total{};
  for (const auto& p : parts)
    for (std::size_t c = 0; c < K; ++c) total[c] += p[c];
  const std::size_t B = std::min(batches, n);
  Estimate e = jackknife(B, [&](int b) {
    if (b < 0) return n > 0 ? estimator(total) : kNaN;
    // Batch b holds samples [b n / B, (b + 1) n / B): sizes differ by at most one.
    std::array<double, K> batch{};
    for (std::size_t i = std::size_t(b) * n / B; i < std::size_t(b + 1) * n / B; ++i)
      for (std::size_t c = 0; c < K; ++c) batch[c] += parts[i][c];
    std::array<double, K> rest{};
    for (std::size_t c = 0; c < K; ++c) rest[c] = total[c] - batch[c];
    return estimator(rest);
  });
  e.samples = n;
  return e;
}

}  // namespace

Estimate jackknife(std::size_t groups, const std::function<double(int)>& value) {
  Estimate e;
  e.value = value(-1);
  e.batches = groups;
  if (groups < 2) {
    e.standard_error = kNaN;
    return e;
  }
  std::vector<double> leave_one_out(groups);
  double mean = 0;
  for (std::size_t g = 0; g < groups; ++g) mean += leave_one_out[g] = value(int(g));
  mean /= double(groups);
  double ss = 0;
  for (double v : leave_one_out) ss += (v - mean) * (v - mean);
  e.standard_error = std::sqrt(double(groups - 1) / double(groups) * ss);
  return e;
}

Estimate ratio_of_sums(const std::vector<double>& numerator, const std::vector<double>& denominator,
                       std::size_t batches) {
  std::vector<std::array<double, 2>> parts;
  for (std::size_t i = 0; i < numerator.size() && i < denominator.size(); ++i)
    if (denominator[i] > 0) parts.push_back({numerator[i], denominator[i]});
  return batch_jackknife<2>(parts, batches, [](const std::array<double, 2>& t) {
    return t[1] > 0 ? t[0] / t[1] : kNaN;
  });
}

Estimate rms_about_mean(const std::vector<double>& count, const std::vector<double>& sum,
                        const std::vector<double>& sum_of_squares, std::size_t batches) {
  std::vector<std::array<double, 3>> parts;
  for (std::size_t i = 0; i < count.size(); ++i)
    if (count[i] > 0) parts.push_back({count[i], sum[i], sum_of_squares[i]});
  return batch_jackknife<3>(parts, batches, [](const std::array<double, 3>& t) {
    if (!(t[0] > 0)) return kNaN;
    const double mean = t[1] / t[0];
    return std::sqrt(std::max(0.0, t[2] / t[0] - mean * mean));
  });
}

void LogHistogram::add(double v) {
  if (!(v > 0)) return;
  const double at = (std::log10(v) - kFirstDecade) * kPerDecade;
  const auto bin = std::size_t(std::clamp(std::floor(at), 0.0, double(kBins - 1)));
  ++counts_[bin];
}

std::int64_t LogHistogram::total() const {
  std::int64_t n = 0;
  for (const auto c : counts_) n += c;
  return n;
}

double LogHistogram::lower_edge(std::size_t bin) {
  return std::pow(10.0, kFirstDecade + double(bin) / kPerDecade);
}

double LogHistogram::quantile(double q) const {
  const std::int64_t n = total();
  if (n == 0 || !(q > 0 && q < 1)) return std::numeric_limits<double>::quiet_NaN();
  const double want = q * double(n);
  double below = 0;
  for (std::size_t b = 0; b < kBins; ++b) {
    const double c = double(counts_[b]);
    if (c > 0 && below + c >= want) {
      const double f = (want - below) / c;
      return lower_edge(b) * std::pow(lower_edge(b + 1) / lower_edge(b), f);
    }
    below += c;
  }
  return lower_edge(kBins);
}

void LogHistogram::set_counts(std::vector<std::int64_t> c) {
  if (c.size() != kBins) throw Error("an overlap histogram needs " + std::to_string(kBins) + " bins");
  for (const auto v : c)
    if (v < 0) throw Error("an overlap histogram has a negative count");
  counts_ = std::move(c);
}

}  // namespace percola::percolation
