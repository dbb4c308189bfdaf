#pragma once
// What the shear stage measures about its fines (docs/model.md, "Measurements"), fed one step at a time
// with heights and velocities; it knows nothing of how the fines are integrated.
//
// - Passes. A pass is one insertion of a fine. Its band residence (time and vertical
//   displacement inside the band) is accumulated step by step, each step's segment
//   clipped to the band by linear interpolation, so crossings are timed within a step.
//   A pass ends when the fine reaches the bottom of the band (completed), when it leaves
//   the gap (escaped), when it has gone no lower by the trap exit distance for the hold
//   time (held: a static bed's closed pore; optional, docs/model.md, "Held fines"), or at
//   the end of the run (inside the band, above it after leaving it upward, or never having
//   reached it).
// - v_p = total band displacement / total band residence time over all passes but the
//   held ones, those still inside at the end included; standard error by batch jackknife over passes in
//   order of band entry (statistics.hpp).
// - v_rms of the fines' vertical velocity about its mean, from samples at a fixed interval
//   over the fines inside the band (each fine once per sample); standard error by batch
//   jackknife over passes in order of band entry (a fine's samples within one pass are
//   strongly correlated, different passes nearly independent, as for v_p). The same for
//   the bed particles inside the band, with the jackknife over contiguous blocks of
//   samples in time.
// - Trapping (docs/model.md, "Trapping time"). Checks fall every window/8. In the
//   detector's frame (the fine's height less its cage's accumulated vertical displacement,
//   shear_run.hpp, or its plain height), an event starts on a still window, a displacement
//   over the trailing window below the threshold, and runs from that window's start while
//   the fine stays within the exit distance of where it started, to its last check there;
//   an event still open when its pass ends is kept as censored (released = 0). The
//   window decides which stays are seen (those longer than W), not how long they last.
//   The trapping time reported is the tail time of the survival curve of the events that
//   start in the band, beyond a cutoff c >= W raised to the tail time itself where that is
//   longer: from the mean excess duration beyond c (censored events add their exposure;
//   durations on the check grid taken as geometric). With fewer than kMinTailEvents
//   released events beyond the cutoff asked for there is no trapping beyond the window
//   (free sifting), and with fewer beyond the raised cutoff too few events; neither gives
//   a number.
// - Mean depth below the insertion height against the time since insertion, sampled with
//   the v_rms samples, over all passes observed at that age: a pass that ended early
//   (completed or escaped) keeps its last depth for the rest of the run, up to the age of
//   the longest pass.
// - The mean-depth slope v_depth: the least-squares slope of the mean depth of the open
//   passes against their age, over the ages from a quarter of A to A, A the largest age that
//   at least half as many passes reach as the most-sampled age; standard error by a
//   jackknife over groups of passes (insertion order modulo the batches). It needs no pass
//   to reach the band: the drift of runs whose passes outlast the run (docs/model.md,
//   "Measurements").
// - The bulk drift v_d and the diffusivity D_y from lagged displacements (drift.hpp): a
//   completed pass's fine is followed for the largest lag before it is re-inserted
//   (the slot's "extension"), counting in nothing else.
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "io/hdf5_file.hpp"
#include "percolation/drift.hpp"
#include "percolation/statistics.hpp"

namespace percola::percolation {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

enum class PassStatus : std::int32_t {
  Completed = 0,         // reached the bottom of the band
  InsideAtEnd = 1,       // inside the band when the run ended
  NeverReachedBand = 2,  // above the band when the run ended, never having entered it
  AboveBandAtEnd = 3,    // had entered, left upward, and was above the band at the end
  Escaped = 4,           // left the gap between the two planes
  Held = 5,              // no lower by the trap exit distance for the hold time, then taken out
};
inline constexpr const char* kPassStatusMapping =
    "0=completed,1=inside_at_end,2=never_reached_band,3=above_band_at_end,4=escaped,5=held";

// Heights are measured above the bottom plane (m), times are the System's clock (s).
struct PassRecord {
  std::int64_t index = 0;                         // insertion order
  std::int32_t slot = 0;                          // which active fine
  double insert_time = 0, insert_height = 0;
  double entry_time = kNaN, entry_height = kNaN;  // first entry into the band
  double exit_time = kNaN, exit_height = kNaN;    // reaching the bottom of the band
  double band_displacement = 0;                   // m, negative downward
  double band_time = 0;                           // s
  double end_time = kNaN, end_depth = kNaN;       // when the pass ended, depth then (m)
  std::int32_t left_upward = 0;                   // upward exits through the band's top
  PassStatus status = PassStatus::NeverReachedBand;
  // The pass's velocity samples inside the band: count, sum of v_y, sum of v_y^2.
  double vy_samples = 0, vy_sum = 0, vy2_sum = 0;
};

struct TrapEvent {
  double start_time = 0, duration = 0, height = 0;  // s, s, m above the bottom plane
  bool released = false;                            // false: still trapped when its pass ended
  bool in_band = false;                             // where it started
  std::int64_t pass = 0;                            // index into the pass records
};

struct MeasurementSettings {
  double band_low = 0.2, band_high = 0.8;  // fractions of h above the bottom plane
  double sample_interval = 0;              // s
  double trap_window = 0;                  // s
  double trap_threshold = 0;               // m: an event starts when the window's displacement is below it
  double trap_exit = 0;                    // m: and ends when the fine is this far from where it started
  double trap_cutoff = 0;                  // s, >= trap_window: where the survival tail starts
  double hold_after = 0;                   // s: a fine that goes no lower (by trap_exit) this long is held; 0: never
  std::size_t batches = 20;                // for the standard errors
  DriftSettings drift;
};

// A step's event for one fine.
enum class StepEvent { None, ReachedBandBottom };

struct Results {
  std::vector<PassRecord> passes;   // every pass, in order of insertion
  std::vector<TrapEvent> traps;
  Estimate v_p, v_rms, v_rms_bed;
  double phi = kNaN;                // mean over samples
  double mean_trap_time = kNaN;     // released events that started inside the band
  Estimate trap_tail;               // tail time beyond the cutoff (s); NaN: no tail
  std::int64_t n_trap_tail = 0;     // released events beyond the cutoff
  double trap_tail_cutoff = kNaN;   // s: the cutoff used (the requested one, or the tail time if longer)
  bool trap_beyond_window = false;  // at least kMinTailEvents released events beyond the cutoff asked for
  std::int64_t n_passes = 0, n_inserted = 0, n_never_reached_band = 0, n_left_upward = 0,
               n_escaped = 0, n_inside_at_end = 0, n_trap_events = 0, n_held = 0;
  std::vector<double> depth_time, depth_mean, depth_count;
  Estimate v_depth;                         // m/s, negative downward; NaN: too few ages
  double depth_fit_from = kNaN, depth_fit_to = kNaN;  // s: the ages of its fit
  DriftResults drift;
};

// The precision stop (docs/model.md, "Measurements", "Runs that stop at a precision").
// A run asked for a relative standard error F looks at checks that fall when the completed
// passes reach c_0 = kPrecisionMinPasses, c_{k+1} = c_k + floor(c_k / 20) (every 5 % more
// passes; a function of the count alone, so that a resumed run looks where the
// uninterrupted one does). At the first look at which the bulk drift v_d, the band-transit
// v_p and the fines' v_rms each have a standard error of at most F of their magnitude, with
// at least kPrecisionMinPasses passes and kPrecisionMinBatches jackknife batches behind
// each, the run commits to stop after kPrecisionConfirm more of the passes it has, with no
// further look. Stopping at the look itself would pick runs whose error happened to read
// low: on synthetic runs that rule covered the true drift within 2 standard errors in 88 %
// of them, the confirming stretch in 95 %, as runs of a fixed length do
// (tests/percolation/test_precision_stop.cpp).
inline constexpr std::int64_t kPrecisionMinPasses = 100;
inline constexpr std::size_t kPrecisionMinBatches = 20;
inline constexpr double kPrecisionConfirm = 0.25;
bool precision_check_due(std::int64_t passes_before, std::int64_t passes_after);
struct PrecisionVerdict {
  bool reached = false;
  // The largest of the three relative standard errors (NaN when one is undefined), and
  // which quantity it is.
  double worst_relative_error = kNaN;
  const char* worst = "";
};
PrecisionVerdict precision_verdict(const Results& r, double target);

class PercolationMeasurement;
// The rule's state over a run (checkpointed by the shear stage).
struct PrecisionStop {
  double target = 0;                  // F; 0: no precision stop
  std::int64_t stop_at = 0;           // completed passes that end the run once reached (0: not yet)
  double last_relative_error = kNaN;  // at the last look (progress lines)
  // After a step that took the completed passes from `before` to `after`: looks if due.
  void update(std::int64_t before, std::int64_t after, const PercolationMeasurement& m, double t);
  bool done(std::int64_t passes) const { return target > 0 && stop_at > 0 && passes >= stop_at; }
};

// Pass records as columns under `group` (one dataset per field, each with its unit).
void write_pass_records(h5::File& f, const std::string& group, const std::vector<PassRecord>& passes);

class PercolationMeasurement {
 public:
  static constexpr int kWindowChecks = 8;  // trap checks per window
  static constexpr int kMinTailEvents = 10;
  static constexpr int kDepthSlopeBin = 64;  // sample intervals per age bin of the depth slope

  PercolationMeasurement() = default;
  PercolationMeasurement(const MeasurementSettings& settings, std::size_t slots, double start_time,
                         double y_bottom);

  const MeasurementSettings& settings() const { return settings_; }
  double start_time() const { return start_time_; }
  std::int64_t completed_passes() const { return completed_; }
  std::size_t slots() const { return slots_.size(); }

  // A new pass in slot k: inserted at time t, height y (absolute), with the band [lo, hi].
  void open(std::size_t k, double t, double y, double lo, double hi);
  // The slot's fine moved from (t0, y0) to (t1, y1) with the band [lo, hi] (absolute).
  StepEvent track(std::size_t k, double t0, double y0, double t1, double y1, double lo, double hi);
  // Ends the slot's pass at time t, height y (absolute). A completed pass's fine then
  // stays in the bed, followed for the drift's largest lag, until ready_for_insertion().
  void close(std::size_t k, PassStatus status, double t, double y);
  bool in_extension(std::size_t k) const { return slots_[k].extension; }
  std::int64_t pass_index(std::size_t k) const { return slots_[k].pass.index; }
  bool ready_for_insertion(std::size_t k) const {
    return !slots_[k].extension || slots_[k].extension_samples >= drift_.max_lag_samples();
  }

  // Schedules (sample and trap-check times are t_start + n * interval).
  bool sample_due(double t) const;
  bool trap_check_due(double t) const;
  // y: the fine's height (absolute); y_frame: its height in the detector's frame, the
  // fine's height less its cage's accumulated vertical displacement (shear_run.hpp), or y.
  void trap_check(std::size_t k, double t, double y, double y_frame, double lo, double hi);
  void trap_check(std::size_t k, double t, double y, double lo, double hi) { trap_check(k, t, y, y, lo, hi); }
  void finish_trap_checks(double t);  // advances the trap-check schedule past t
  // At time t: slot k's fine has gone no lower than its lowest height by the trap exit
  // distance for at least the hold time (a fine rattling in a closed pore as much as one
  // resting in it; the caller then closes the pass as Held and inserts a new fine).
  bool hold_due(std::size_t k, double t) const {
    const Slot& sl = slots_[k];
    return settings_.hold_after > 0 && !sl.extension && t - sl.progress_time >= settings_.hold_after;
  }
  // One sample: the vertical velocity of each slot's fine that is inside the band, the
  // aggregates over the bed particles inside the band, and the band's volume fraction.
  void add_sample(double t, const std::vector<std::uint8_t>& fine_in_band,
                  const std::vector<double>& fine_vy, double n_bed, double sum_bed,
                  double sum2_bed, double phi);
  // At a sample, before add_sample(): slot k's height (absolute), the band [lo, hi] and the
  // gap h, for the depth curve and the drift.
  void add_height(std::size_t k, double t, double y, double lo, double hi, double h);

  const DriftEstimator& drift() const { return drift_; }

  // Running v_p (m/s) for progress lines.
  double running_v_p() const;

  // Everything, with the open passes ended as at the end of a run at time t_end.
  Results results(double t_end) const;

  // The sample series as stored (for output).
  const std::vector<double>& sample_time() const { return sample_time_; }
  void write_samples(h5::File& f, const std::string& group) const;
  void clear_samples();  // forget the velocity samples so far (tests: measure after a transient)

  void write(h5::File& f, const std::string& group) const;
  void read(const h5::File& f, const std::string& group);

 private:
  struct Slot {
    PassRecord pass;
    bool entered = false, inside = false;
    bool extension = false;               // pass completed, followed for the drift's lags
    std::int32_t extension_samples = 0;
    double last_height = 0;  // m above the bottom plane, at the last step
    // Trapping: the last kWindowChecks + 1 checks (ring buffer) and the open event.
    std::vector<double> window_t, window_y, window_frame;
    std::int32_t window_head = 0, window_count = 0;
    bool trapped = false, trap_in_band = false;
    double trap_start = 0, trap_last = 0, trap_height = 0;
    double trap_frame = 0;  // the detector-frame height where the open event started
    // The pass's progress: its height when it last went lower by the trap exit distance, and when.
    double progress_height = 0, progress_time = 0;
  };
  void end_trap(std::size_t k, bool released);

  MeasurementSettings settings_;
  double start_time_ = 0, y_bottom_ = 0;
  std::vector<Slot> slots_;
  std::vector<PassRecord> finished_;
  std::vector<TrapEvent> traps_;
  std::int64_t completed_ = 0, inserted_ = 0;
  std::int64_t next_sample_ = 0, next_trap_check_ = 0;
  // Samples in time order.
  std::vector<double> sample_time_, n_fine_, sum_fine_, sum2_fine_, n_bed_, sum_bed_, sum2_bed_, phi_;
  // Depth below insertion, by age bins of one sample interval.
  std::vector<double> depth_sum_, depth_count_;
  // The open passes' depths for the depth slope: age bins of kDepthSlopeBin sample intervals
  // x groups of passes (index modulo batches), sums and counts.
  std::vector<double> slope_sum_, slope_count_;
  void depth_slope(Results& r) const;
  DriftEstimator drift_;
};

}  // namespace percola::percolation
