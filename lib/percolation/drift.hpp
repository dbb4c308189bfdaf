#pragma once
// The fines' bulk drift velocity v_d and vertical diffusivity D_y from lagged vertical
// displacements (docs/model.md, "Measurements").
//
// At every sample, each fine whose pass is open (inserted, not yet at the bottom of the
// band) is an origin; its displacement y(t0 + lag) - y(t0) is recorded for a set of lags,
// following the fine after its pass has ended for as long as the largest lag (its
// re-insertion waits for that). Origins are kept by where they start: inside the band for
// v_d and D_y, and in bins across the gap for the drift's profile.
//
// Why lags, and why a slope: the mean displacement M(lag) of origins inside the band is
// v_d lag for a fine driven by white noise (an Ito increment has zero mean whatever came
// before), whatever the diffusivity's profile and wherever the band's edges absorb or
// reflect. A fine whose velocity stays correlated over a time tau adds a constant offset
// once lag >> tau (its velocity at t0 is correlated with its height), which the slope of
// M against lag does not see. So v_d is the least-squares slope of M(lag) over the upper
// lags, and D_y half the slope of the displacements' variance. Both are free of the
// absorbing band bottom that biases the band-transit v_p (Pe = |v_d| L / D_y). Standard
// errors by a jackknife over contiguous blocks of origin samples, merged into batches.
#include <cstdint>
#include <string>
#include <vector>

#include "io/hdf5_file.hpp"
#include "percolation/statistics.hpp"

namespace percola::percolation {

struct DriftSettings {
  int lags = 12;       // lags j * stride samples, j = 1 .. lags
  int stride = 1;      // samples per lag step
  int fit_from = 4;    // the slopes use lags fit_from .. lags
  int bins = 10;       // profile bins across the gap, h / bins each
  int block = 256;     // origin samples per jackknife block
};

struct DriftResults {
  std::vector<double> lag;                    // s
  std::vector<double> mean, variance, count;  // band origins, per lag (m, m^2, 1)
  Estimate v_d, D_y;                          // m/s (negative downward), m^2/s
  std::vector<double> profile_low, profile_high;  // bin edges, fractions of h
  std::vector<double> profile_v, profile_se, profile_count;
};

class DriftEstimator {
 public:
  DriftEstimator() = default;
  DriftEstimator(const DriftSettings& s, std::size_t slots, double sample_interval);

  const DriftSettings& settings() const { return s_; }
  int max_lag_samples() const { return s_.lags * s_.stride; }
  double max_lag() const { return max_lag_samples() * interval_; }
  std::size_t slots() const { return slots_.size(); }

  // Starts a new pass in slot k (its earlier heights are forgotten).
  void reset(std::size_t k);
  // One sample of slot k: height above the bottom plane y (m), gap h (m), whether its pass
  // is still open (an origin) and whether it lies in the band.
  void add(std::size_t k, double y, double h, bool origin, bool in_band);
  // After the slots of one sample.
  void next_sample() { ++sample_; }

  DriftResults results(std::size_t batches) const;

  void write(h5::File& f, const std::string& group) const;
  void read(const h5::File& f, const std::string& group);

 private:
  struct Entry {
    double y = 0;
    std::int64_t sample = -1;
    std::int32_t bin = -1;  // -1: not an origin
    std::int32_t in_band = 0;
  };
  struct Slot {
    std::vector<Entry> ring;
    std::int32_t head = 0, count = 0;
  };
  std::size_t block_of(std::int64_t sample);
  double* band_cell(std::size_t block, int lag) { return &band_[(block * s_.lags + lag) * 3]; }
  double* bin_cell(std::size_t block, int bin, int lag) {
    return &profile_[((block * s_.bins + bin) * s_.lags + lag) * 2];
  }

  DriftSettings s_;
  double interval_ = 0;
  std::int64_t sample_ = 0;
  std::vector<Slot> slots_;
  std::size_t blocks_ = 0;
  std::vector<double> band_;     // blocks x lags x (n, sum, sum of squares)
  std::vector<double> profile_;  // blocks x bins x lags x (n, sum)
};

}  // namespace percola::percolation
