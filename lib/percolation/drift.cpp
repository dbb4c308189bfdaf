#include "percolation/drift.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"

namespace percola::percolation {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr std::size_t kMaxBlocks = 512;

// Least-squares slope of y against x over the finite points.
double slope(const std::vector<double>& x, const std::vector<double>& y) {
  double n = 0, sx = 0, sy = 0;
  for (std::size_t i = 0; i < x.size(); ++i)
    if (std::isfinite(y[i])) n += 1, sx += x[i], sy += y[i];
  if (n < 2) return kNaN;
  const double mx = sx / n, my = sy / n;
  double sxy = 0, sxx = 0;
  for (std::size_t i = 0; i < x.size(); ++i)
    if (std::isfinite(y[i])) sxy += (x[i] - mx) * (y[i] - my), sxx += (x[i] - mx) * (x[i] - mx);
  return sxx > 0 ? sxy / sxx : kNaN;
}

}  // namespace

DriftEstimator::DriftEstimator(const DriftSettings& s, std::size_t slots, double sample_interval)
    : s_(s), interval_(sample_interval), slots_(slots) {
  if (s.lags < 2 || s.stride < 1 || s.fit_from < 1 || s.fit_from >= s.lags || s.bins < 1 || s.block < 1)
    throw Error("drift estimator: need lags >= 2, stride >= 1, 1 <= fit_from < lags, bins >= 1");
  if (!(sample_interval > 0)) throw Error("drift estimator: the sample interval must be positive");
  for (auto& sl : slots_) sl.ring.assign(std::size_t(max_lag_samples()) + 1, Entry{});
}

void DriftEstimator::reset(std::size_t k) {
  slots_[k].head = 0;
  slots_[k].count = 0;
}

std::size_t DriftEstimator::block_of(std::int64_t sample) {
  auto b = std::size_t(sample / s_.block);
  // At most kMaxBlocks blocks: past that, neighbours merge in pairs and blocks double, so
  // that memory stays bounded and the blocks stay contiguous in time.
  while (b >= kMaxBlocks) {
    const std::size_t band_size = std::size_t(s_.lags) * 3, bin_size = std::size_t(s_.bins) * s_.lags * 2;
    const std::size_t merged = (blocks_ + 1) / 2;
    for (std::size_t i = 0; i < merged; ++i) {
      for (std::size_t c = 0; c < band_size; ++c)
        band_[i * band_size + c] = band_[2 * i * band_size + c] + (2 * i + 1 < blocks_ ? band_[(2 * i + 1) * band_size + c] : 0.0);
      for (std::size_t c = 0; c < bin_size; ++c)
        profile_[i * bin_size + c] =
            profile_[2 * i * bin_size + c] + (2 * i + 1 < blocks_ ? profile_[(2 * i + 1) * bin_size + c] : 0.0);
    }
    blocks_ = merged;
    band_.resize(blocks_ * band_size);
    profile_.resize(blocks_ * bin_size);
    s_.block *= 2;
    b = std::size_t(sample / s_.block);
  }
  if (b >= blocks_) {
    blocks_ = b + 1;
    band_.resize(blocks_ * std::size_t(s_.lags) * 3, 0.0);
    profile_.resize(blocks_ * std::size_t(s_.bins) * std::size_t(s_.lags) * 2, 0.0);
  }
  return b;
}

void DriftEstimator::add(std::size_t k, double y, double h, bool origin, bool in_band) {
  Slot& sl = slots_[k];
  const auto cap = std::int32_t(sl.ring.size());
  Entry& e = sl.ring[std::size_t(sl.head)];
  e.y = y;
  e.sample = sample_;
  e.bin = origin ? std::clamp(std::int32_t(std::floor(y / h * s_.bins)), 0, s_.bins - 1) : -1;
  e.in_band = origin && in_band;
  const std::int32_t now = sl.head;
  sl.head = (sl.head + 1) % cap;
  sl.count = std::min(sl.count + 1, cap);
  for (int j = 1; j <= s_.lags; ++j) {
    const std::int32_t back = j * s_.stride;
    if (back >= sl.count) break;
    const Entry& o = sl.ring[std::size_t((now - back + cap) % cap)];
    if (o.bin < 0) continue;
    const double dy = y - o.y;
    const std::size_t b = block_of(o.sample);
    if (o.in_band) {
      double* c = band_cell(b, j - 1);
      c[0] += 1, c[1] += dy, c[2] += dy * dy;
    }
    double* c = bin_cell(b, o.bin, j - 1);
    c[0] += 1, c[1] += dy;
  }
}

DriftResults DriftEstimator::results(std::size_t batches) const {
  DriftResults r;
  const int L = s_.lags;
  for (int j = 1; j <= L; ++j) r.lag.push_back(double(j * s_.stride) * interval_);
  // Blocks with origins, merged into contiguous groups.
  std::vector<std::size_t> used;
  for (std::size_t b = 0; b < blocks_; ++b) {
    double n = 0;
    for (int j = 0; j < L; ++j) n += band_[(b * L + j) * 3];
    for (int i = 0; i < s_.bins && n == 0; ++i)
      for (int j = 0; j < L; ++j) n += profile_[((b * s_.bins + i) * L + j) * 2];
    if (n > 0) used.push_back(b);
  }
  const std::size_t groups = std::min(batches, used.size());
  std::vector<int> group_of(blocks_, -1);
  for (std::size_t u = 0; u < used.size(); ++u) group_of[used[u]] = int(u * groups / used.size());
  std::vector<double> fit_lag(r.lag.begin() + (s_.fit_from - 1), r.lag.end());

  // Band sums without group g (g = -1: all).
  auto band_sums = [&](int g) {
    std::vector<double> s(std::size_t(L) * 3, 0.0);
    for (std::size_t b = 0; b < blocks_; ++b)
      if (group_of[b] >= 0 && group_of[b] != g)
        for (std::size_t i = 0; i < s.size(); ++i) s[i] += band_[b * L * 3 + i];
    return s;
  };
  auto moments = [&](const std::vector<double>& s, std::vector<double>& mean, std::vector<double>& var) {
    mean.assign(std::size_t(L), kNaN), var.assign(std::size_t(L), kNaN);
    for (int j = 0; j < L; ++j) {
      const double n = s[j * 3];
      if (n < 2) continue;
      mean[j] = s[j * 3 + 1] / n;
      var[j] = (s[j * 3 + 2] - n * mean[j] * mean[j]) / (n - 1);
    }
  };
  auto fit = [&](const std::vector<double>& per_lag) {
    return slope(fit_lag, std::vector<double>(per_lag.begin() + (s_.fit_from - 1), per_lag.end()));
  };
  {
    const auto s = band_sums(-1);
    moments(s, r.mean, r.variance);
    for (int j = 0; j < L; ++j) r.count.push_back(s[j * 3]);
  }
  r.v_d = jackknife(groups, [&](int g) {
    std::vector<double> m, v;
    moments(band_sums(g), m, v);
    return fit(m);
  });
  r.D_y = jackknife(groups, [&](int g) {
    std::vector<double> m, v;
    moments(band_sums(g), m, v);
    return 0.5 * fit(v);
  });
  r.v_d.samples = r.D_y.samples = std::size_t(r.count.empty() ? 0 : r.count.back());

  for (int i = 0; i < s_.bins; ++i) {
    r.profile_low.push_back(double(i) / s_.bins);
    r.profile_high.push_back(double(i + 1) / s_.bins);
    auto bin_mean = [&](int g) {
      std::vector<double> m(std::size_t(L), kNaN);
      for (int j = 0; j < L; ++j) {
        double n = 0, s1 = 0;
        for (std::size_t b = 0; b < blocks_; ++b)
          if (group_of[b] >= 0 && group_of[b] != g) {
            const double* c = &profile_[((b * s_.bins + i) * L + j) * 2];
            n += c[0], s1 += c[1];
          }
        if (n >= 2) m[j] = s1 / n;
      }
      return m;
    };
    const Estimate e = jackknife(groups, [&](int g) { return fit(bin_mean(g)); });
    double n = 0;
    for (std::size_t b = 0; b < blocks_; ++b) n += profile_[((b * s_.bins + i) * L + (L - 1)) * 2];
    r.profile_v.push_back(e.value);
    r.profile_se.push_back(e.standard_error);
    r.profile_count.push_back(n);
  }
  return r;
}

void DriftEstimator::write(h5::File& f, const std::string& g) const {
  f.set_attr(g, "lags", std::int64_t(s_.lags));
  f.set_attr(g, "stride", std::int64_t(s_.stride));
  f.set_attr(g, "fit_from", std::int64_t(s_.fit_from));
  f.set_attr(g, "bins", std::int64_t(s_.bins));
  f.set_attr(g, "block", std::int64_t(s_.block));
  f.set_attr(g, "interval", interval_);
  f.set_attr(g, "sample", sample_);
  f.set_attr(g, "blocks", std::int64_t(blocks_));
  f.write(g + "/band_sums", band_, "per block and lag: origins (1), sum of displacements (m), of squares (m^2)",
          {blocks_, std::size_t(s_.lags), 3});
  f.write(g + "/profile_sums", profile_, "per block, bin and lag: origins (1), sum of displacements (m)",
          {blocks_, std::size_t(s_.bins), std::size_t(s_.lags), 2});
  const std::size_t cap = std::size_t(max_lag_samples()) + 1;
  std::vector<double> y;
  std::vector<std::int64_t> sample, state;
  for (const auto& sl : slots_) {
    for (const auto& e : sl.ring) {
      y.push_back(e.y);
      sample.push_back(e.sample);
      state.push_back(std::int64_t(e.bin) * 2 + e.in_band);
    }
    state.push_back(sl.head), state.push_back(sl.count);
  }
  f.write(g + "/ring_y", y, "m (heights of each slot's last samples)", {slots_.size(), cap});
  f.write(g + "/ring_sample", sample, "1 (sample index)", {slots_.size(), cap});
  f.write(g + "/ring_state", state, "1 (2 bin + in band per entry; then head, count)", {slots_.size(), cap + 2});
}

void DriftEstimator::read(const h5::File& f, const std::string& g) {
  s_.lags = int(f.attr_int(g, "lags"));
  s_.stride = int(f.attr_int(g, "stride"));
  s_.fit_from = int(f.attr_int(g, "fit_from"));
  s_.bins = int(f.attr_int(g, "bins"));
  s_.block = int(f.attr_int(g, "block"));
  interval_ = f.attr_double(g, "interval");
  sample_ = f.attr_int(g, "sample");
  blocks_ = std::size_t(f.attr_int(g, "blocks"));
  band_ = f.read_doubles(g + "/band_sums");
  profile_ = f.read_doubles(g + "/profile_sums");
  if (band_.size() != blocks_ * s_.lags * 3 || profile_.size() != blocks_ * s_.bins * s_.lags * 2)
    throw Error(f.path() + ": inconsistent drift sums");
  const std::size_t cap = std::size_t(max_lag_samples()) + 1;
  const auto y = f.read_doubles(g + "/ring_y");
  const auto sample = f.read_int64(g + "/ring_sample");
  const auto state = f.read_int64(g + "/ring_state");
  const std::size_t n = y.size() / cap;
  if (y.size() != n * cap || sample.size() != n * cap || state.size() != n * (cap + 2))
    throw Error(f.path() + ": inconsistent drift rings");
  slots_.assign(n, {});
  for (std::size_t k = 0; k < n; ++k) {
    Slot& sl = slots_[k];
    sl.ring.resize(cap);
    for (std::size_t i = 0; i < cap; ++i) {
      Entry& e = sl.ring[i];
      e.y = y[k * cap + i];
      e.sample = sample[k * cap + i];
      const std::int64_t st = state[k * (cap + 2) + i];
      e.bin = std::int32_t(st >= 0 ? st / 2 : -1);
      e.in_band = std::int32_t(st >= 0 ? st % 2 : 0);
    }
    sl.head = std::int32_t(state[k * (cap + 2) + cap]);
    sl.count = std::int32_t(state[k * (cap + 2) + cap + 1]);
  }
}

}  // namespace percola::percolation
