#pragma once
// Progress with an estimate of the time left, on stderr, at most every few seconds.
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>

namespace percola::io {

class Progress {
 public:
  Progress(std::string label, std::uint64_t total, double interval_s = 5.0, bool enabled = true)
      : label_(std::move(label)), total_(total), interval_(interval_s), enabled_(enabled),
        start_(clock::now()), last_(start_) {}

  // `extra` is appended to the line (e.g. a running measurement).
  void update(std::uint64_t done, const std::string& extra = "") {
    update_fraction(total_ ? double(done) / double(total_) : 1.0, extra);
  }
  // The same with the fraction done given by the stage's own measure of completion
  // (settled fraction, windows, passes or simulated time, whichever ends the run).
  void update_fraction(double frac, const std::string& extra = "") {
    if (!enabled_) return;
    const auto now = clock::now();
    if (std::chrono::duration<double>(now - last_).count() < interval_ && frac < 1) return;
    last_ = now;
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    frac = frac > 1 ? 1 : (frac > 0 ? frac : 0);
    const double left = frac > 0 ? elapsed * (1 - frac) / frac : 0;
    std::fprintf(stderr, "%s: %5.1f%%  elapsed %s  left ~%s%s%s\n", label_.c_str(), 100 * frac,
                 format(elapsed).c_str(), format(left).c_str(), extra.empty() ? "" : "  ",
                 extra.c_str());
  }
  double elapsed() const { return std::chrono::duration<double>(clock::now() - start_).count(); }

  static std::string format(double s) {
    char buf[32];
    if (s < 120) std::snprintf(buf, sizeof buf, "%.0fs", s);
    else if (s < 7200) std::snprintf(buf, sizeof buf, "%.1fmin", s / 60);
    else std::snprintf(buf, sizeof buf, "%.1fh", s / 3600);
    return buf;
  }

 private:
  using clock = std::chrono::steady_clock;
  std::string label_;
  std::uint64_t total_;
  double interval_;
  bool enabled_;
  clock::time_point start_, last_;
};

}  // namespace percola::io
