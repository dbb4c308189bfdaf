#include <algorithm>
#include <cmath>

#include "integrate/system.hpp"

namespace percola {

void balance_ranges(std::vector<double>& f, const std::vector<double>& time) {
  const std::size_t T = time.size();
  double total = 0;
  bool measured = f.size() == T + 1;
  for (double t : time) measured = measured && t > 0, total += t;
  if (!measured) {
    f.resize(T + 1);
    for (std::size_t b = 0; b <= T; ++b) f[b] = double(b) / double(T);
    return;
  }
  std::vector<double> g(T + 1, 0.0);
  g[T] = 1;
  double before = 0;  // the time of the ranges before range u
  std::size_t u = 0;
  for (std::size_t b = 1; b < T; ++b) {
    const double target = total * double(b) / double(T);
    while (u + 1 < T && before + time[u] < target) before += time[u], ++u;
    g[b] = f[u] + (f[u + 1] - f[u]) * std::clamp((target - before) / time[u], 0.0, 1.0);
    g[b] = std::max(g[b], g[b - 1]);
  }
  f = g;
}

namespace {
void bounds_of(const std::vector<double>& f, std::size_t size, std::vector<std::size_t>& out) {
  out.resize(f.size());
  for (std::size_t b = 0; b < f.size(); ++b) out[b] = std::size_t(std::llround(f[b] * double(size)));
  out.front() = 0, out.back() = size;
  for (std::size_t b = 1; b < out.size(); ++b) out[b] = std::clamp(out[b], out[b - 1], size);
}
}  // namespace

void System::partition_for_threads(int threads) {
  const PairTable& P = list_.pairs();
  if (parts_threads_ == threads && parts_list_ == list_.version()) return;
  const std::size_t npairs = P.size(), nslots = P.order.size(), T = std::size_t(threads);
  if (parts_threads_ != threads) {
    thread_times_.assign(T, ThreadTimes{});
    pair_fractions_.clear(), slot_fractions_.clear();
  }
  std::vector<double> time(T);
  for (std::size_t t = 0; t < T; ++t) time[t] = thread_times_[t].pairs;
  balance_ranges(pair_fractions_, time);
  for (std::size_t t = 0; t < T; ++t) time[t] = thread_times_[t].slots;
  balance_ranges(slot_fractions_, time);
  thread_times_.assign(T, ThreadTimes{});
  bounds_of(pair_fractions_, npairs, pair_bounds_);
  bounds_of(slot_fractions_, nslots, slot_bounds_);

  slot_owner_.assign(nslots + 2, 0);
  slot_tail_.assign(nslots + 2, 0);
  for (std::size_t s = 0; s < nslots; ++s) {
    const std::uint32_t k = P.order[s];
    const std::uint32_t e0 = P.offset[k], e1 = P.offset[k + 1];
    std::size_t t = 0;
    if (e0 < e1) {
      // The thread whose range holds the first pair.
      const std::size_t q = P.gather[e0] >> 1;
      while (t + 1 < T && pair_bounds_[t + 1] <= q) ++t;
    }
    const std::size_t end = pair_bounds_[t + 1];
    std::uint32_t e = e0;
    while (e < e1 && (P.gather[e] >> 1) < end) ++e;
    slot_owner_[s] = std::uint16_t(t);
    slot_tail_[s] = e;
  }
  pair_owned_.assign(npairs, 0);
  for (std::size_t t = 0; t < T; ++t)
    for (std::size_t q = pair_bounds_[t]; q < pair_bounds_[t + 1]; ++q)
      pair_owned_[q] =
          std::uint8_t((slot_owner_[P.slot_i[q]] == t ? 1u : 0u) | (slot_owner_[P.slot_j[q]] == t ? 2u : 0u));
  parts_threads_ = threads, parts_list_ = list_.version();
}

}  // namespace percola
