#pragma once
// One shear-stage run (docs/model.md, "Fines" and "Measurements"): fines of diameter d/R dropped, one after the
// other, into a sheared (or static) bed, recorded through the measurement band and
// re-inserted at the top, until a number of passes or a simulated time is reached.
//
// Coupling (docs/model.md, "Fines"):
// - two-way: the fines are System particles of kind Fine, pushing back on the bed; the
//   whole System steps at the fine's timestep (the smallest integrated particle's).
// - tracer: the bed steps alone at its own timestep; the fines are sub-cycled against it
//   (tracer.hpp), feel it and do not act on it.
// - subcycled: the bed steps at its own timestep; the fines and the bed particles they may
//   touch are sub-cycled together inside each bed step, the fine-bed forces acting on both
//   (subcycled.cpp). The fines are kept as the tracer's.
// The run holds its fines through the Fines interface (fines.hpp), one implementation each.
// Insertion (docs/model.md, "Fines"): centre 1.01 fine radii below the top plane, at a uniformly
// random (x, z) (the System's generator) where the fine overlaps no bed or wall particle,
// x velocity the top wall's prescribed one, no vertical or spanwise velocity, no spin.
#include <array>
#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "core/names.hpp"
#include "integrate/system.hpp"
#include "io/hdf5_file.hpp"
#include "percolation/fines.hpp"
#include "percolation/measurement.hpp"
#include "percolation/tracer.hpp"
#include "percolation/trajectory.hpp"

namespace percola::percolation {


// The trap detector's frame (docs/model.md, "Measurements"): the fine's vertical
// displacement over the window relative to its cage, the kCageSize bed particles nearest
// to its surface (chosen anew at every check, their mean vertical displacement between
// checks accumulated), or relative to the box.
enum class TrapFrame { Cage, Box };
inline constexpr NameTable<TrapFrame, 2> kTrapFrameNames{"trap frame", {{{TrapFrame::Cage, "cage"}, {TrapFrame::Box, "box"}}}};
inline std::string trap_frame_name(TrapFrame f) { return kTrapFrameNames.name(f); }
inline TrapFrame parse_trap_frame(const std::string& s) { return kTrapFrameNames.parse(s); }

// The cage's size, and the kCageSize bed particles (Kind::Bed) nearest to a point by
// surface gap, periodic in x and z (System indices, nearest first; -1 past the last where
// the System holds fewer).
inline constexpr std::size_t kCageSize = 4;
std::array<std::int32_t, kCageSize> nearest_cage(const Particles& p, const Box& box, const Vec3d& at);

struct ShearOptions {
  double size_ratio = 5;                 // R = d / d_f
  Coupling coupling = Coupling::TwoWay;
  std::int64_t passes = 100;             // completed passes that end the run (0: time only)
  double max_time = 100;                 // simulated s after the start
  double target_stderr = 0;              // relative standard error that ends the run (0: none; measurement.hpp)
  std::int64_t active_fines = 1;         // fines in the bed at once
  double band_low = 0.2, band_high = 0.8;  // fractions of h above the bottom plane
  // Overrides of the input's values (unset: keep the input's).
  std::optional<double> gamma_dot, overburden_pressure, kappa, dt_fraction;
  std::optional<double> fine_density, restitution_bed_fine, friction_bed_fine;
  std::optional<Integrator> integrator;
  std::optional<std::uint64_t> seed;     // reseeds the System's generator
  int threads = 1;
  double sample_interval = 0;            // s; 0: 0.1 sqrt(d/g)
  double trap_window = 5;                // in units of the fine's collision time sqrt(d_f/g)
  double trap_fraction = 0.1;            // trapped below this vertical displacement, in d_f
  double trap_exit = 0.5;                // released this far from where it was trapped, in d_f
  double trap_cutoff = 2;                // start of the survival tail, in trap windows (>= 1)
  double hold_after = 0;                 // s: a fine that goes no lower (by --trap-exit) this long is held (its pass ends); 0: never
  TrapFrame trap_frame = TrapFrame::Cage; // what the trap detector's displacement is relative to
  double fine_skin = 0.1;                // tracer neighbour skin, in d (raised if the bed is fast)
  std::size_t batches = 20;              // batches of the jackknife standard errors
  double drift_lag = 8;                  // largest lag of the drift estimator, in fine collision times
  BedInterpolation interpolation = BedInterpolation::Hermite;  // tracer only
  TrajectoryOptions trajectory;          // frames of the fines' (and the bed's) positions
};

// Throws a one-line Error naming the first bad option.
void validate(const ShearOptions& o);

// The /summary attributes and the JSON line (docs/model.md, "Stages and files"; lib/fit/inputs.cpp reads them).
struct ShearSummary {
  double R = 0, d = 0, g = 0, gamma_dot = 0, gamma_dot_star = 0;
  // v_p: the band-transit estimator, comparable with the Letter's; v_d: the bulk drift from
  // lagged displacements (drift.hpp), with the fines' vertical diffusivity D_y and
  // Pe = |v_d| L / D_y (L the band's height).
  double v_p = 0, v_p_star = 0, v_p_stderr = 0, v_p_star_stderr = 0;
  double v_d = 0, v_d_star = 0, v_d_stderr = 0, v_d_star_stderr = 0;
  double D_y = 0, D_y_stderr = 0, D_y_star = 0, Pe = 0, drift_lag_max = 0;
  double v_rms = 0, v_rms_star = 0, v_rms_star_stderr = 0, v_rms_bed = 0, v_rms_bed_star = 0;
  // The mean-depth slope (measurement.hpp): the drift of the open passes from their depth
  // against age, for runs whose passes outlast the run; the ages it was fitted over.
  double v_depth = 0, v_depth_star = 0, v_depth_stderr = 0, v_depth_star_stderr = 0;
  double depth_fit_from = 0, depth_fit_to = 0;
  std::int64_t n_passes = 0;
  // mean_trap_time: the detector's mean (set by its window); trap_time: the survival
  // curve's tail time beyond the cutoff (NaN with `trapping` "none beyond the window" or
  // "too few events beyond the cutoff").
  double trap_time = 0, trap_time_stderr = 0, trap_time_star = 0, trap_cutoff = 0;
  std::int64_t n_trap_tail = 0;
  std::string trapping;
  double mean_trap_time = 0, phi = 0, P0 = 0, restitution_bed_fine = 0, fine_density = 0;
  std::string coupling;
  double max_overlap_ratio = 0, dt_bed = 0, dt_fine = 0, dt_fraction = 0, kappa = 0;
  // The input's profile control, and its RMS force on the bed over the RMS contact force,
  // averaged over the samples.
  std::string control;
  double control_gain = 0, control_force_ratio = 0;
  double wall_seconds = 0;
  double cpu_seconds = 0;  // user + system CPU time of this run's processes, every thread, resumes included
  std::string slurm_job_id;
  // Counts of docs/model.md, "Measurements" and the run's extent.
  std::int64_t n_inserted = 0, n_never_reached_band = 0, n_left_upward = 0, n_escaped = 0,
               n_inside_at_end = 0, n_trap_events = 0, n_held = 0;
  double hold_after = 0;  // s (0: no fine is held)
  double simulated_time = 0;
  // What ended the run ("passes", "max-time" or "target-stderr"), the precision asked for
  // (0: none) and the worst relative standard error of v_d, v_p and v_rms at the end.
  std::string stopped_by;
  double target_stderr = 0, worst_relative_stderr = 0;
  // Steps taken by this run (resumes included): the bed's (System steps) and the fines'
  // (sub-steps that advance every active fine; equal to the bed's in two-way).
  std::int64_t n_bed_steps = 0, n_fine_steps = 0;
  double max_fine_overlap_ratio = 0;  // largest overlap of a fine / its radius
  // The fines' overlaps sampled at the sample interval (each fine's largest, with any bed or
  // wall sphere or plane, over its radius): the 99.9 % quantile over the samples in which
  // the fine touched something, how many those were, and their fraction of all samples.
  double fine_overlap_q999 = 0, fine_overlap_touching = 0;
  std::int64_t fine_overlap_samples = 0;
  double overlap_bound = 0;           // the System's invariant bound (set by the stage)
};

void write_summary(h5::File& f, const ShearSummary& s);
std::string summary_json(const ShearSummary& s);

// A centre for a fine of radius r just below the top plane where it overlaps no bed or wall
// particle (docs/model.md, "Fines"), drawn with `rng`; throws if none is found.
struct InsertionPoint {
  double x = 0, y = 0, z = 0;
};
InsertionPoint find_insertion_point(const System& s, double r, std::mt19937_64& rng);

// Removes every fine (and its contact histories) from a System.
void remove_fines(System& s);

class ShearRun {
 public:
  ShearRun(System bed, const ShearOptions& options);
  // Continues the run saved by write_checkpoint().
  static ShearRun from_checkpoint(const h5::File& f);

  // One step of the System (two-way) or one bed step with its fine sub-steps (tracer),
  // then the band bookkeeping, re-insertions, trap checks and samples that fall due.
  void advance();
  bool finished() const;
  void run();  // advance() until finished()
  double elapsed() const { return s_.time - measurement_.start_time(); }
  double progress() const;  // fraction done, by passes or time, whichever is further

  const System& system() const { return s_; }
  const ShearOptions& options() const { return options_; }
  // The tracer's or the sub-cycled coupling's fines (throws for two-way).
  const TracerFines& tracer() const;
  const PercolationMeasurement& measurement() const { return measurement_; }
  // The trajectory recorder: the stage attaches its store and flushes it before each
  // checkpoint and before the output.
  Trajectory& trajectory() { return trajectory_; }
  const Trajectory& trajectory() const { return trajectory_; }
  PercolationMeasurement& measurement() { return measurement_; }
  std::size_t fine_count() const { return std::size_t(options_.active_fines); }
  double fine_y(std::size_t k) const;
  double fine_vy(std::size_t k) const;
  Vec3d fine_position(std::size_t k) const;  // inside the periodic box up to the skin (m)
  double fine_radius() const { return fine_radius_; }
  double dt_fine() const;
  double dt_bed() const { return s_.params.dt; }

  Results results() const { return measurement_.results(s_.time); }
  const LogHistogram& fine_overlaps() const { return fine_overlaps_; }  // the sampled overlaps (summary)
  ShearSummary summary(double wall_seconds_this_process) const;

  // Run length may change on resume (continuing to more passes, a later time or another
  // precision).
  void set_run_length(std::int64_t passes, double max_time, double target_stderr);
  // Throws if `o` asks for a different run than the one in the checkpoint.
  void check_resume_compatible(const ShearOptions& o) const;
  double wall_seconds_before() const { return wall_seconds_before_; }
  void set_wall_seconds_before(double s) { wall_seconds_before_ = s; }
  void set_threads(int threads) { s_.params.threads = threads; }

  // The complete state (System, fines, accumulators) into an open file; the caller adds
  // provenance and commits.
  void write_checkpoint(h5::File& f, double wall_seconds_this_process) const;
  // The stage output: final System (a valid checkpoint), passes, trapping, depth, samples,
  // summary.
  void write_output(h5::File& f, const ShearSummary& summary) const;

 private:
  ShearRun() = default;
  void insert(std::size_t k);
  void after_step(double t0);
  void band_limits(double& lo, double& hi) const;
  double wall_x_velocity() const;

  System s_;
  ShearOptions options_;
  std::unique_ptr<Fines> fines_;
  PercolationMeasurement measurement_;
  std::vector<double> y_before_;
  // The trap detector's cages, per fine: kCageSize System indices (all -1 when none
  // is chosen yet), their mean height when chosen (m) and the accumulated vertical
  // displacement of the successive cages (m).
  std::vector<std::int32_t> cage_;
  std::vector<double> cage_height_, cage_offset_;
  void update_cages();  // at a trap check: accumulate each cage's displacement, choose anew
  void record_frame();
  Trajectory trajectory_;
  double fine_radius_ = 0, fine_mass_ = 0, fine_density_ = 0;
  double wall_seconds_before_ = 0;
  // CPU seconds of the processes before this one (from the checkpoint), and this process's
  // CPU clock when the run started or was read back.
  double cpu_seconds_before_ = 0, cpu_at_start_ = 0;
  double cpu_seconds() const;
  PrecisionStop precision_;  // checkpointed, so that a resumed run stops where the uninterrupted one does
  // Fine k's largest overlap now (with bed and wall spheres and the two planes) over its radius; 0: touching nothing.
  double fine_overlap_ratio(std::size_t k) const;
  LogHistogram fine_overlaps_;            // the touching samples' ratios (checkpointed)
  std::int64_t fine_overlap_samples_ = 0;  // every fine sample, touching or not
  // Steps of this run: the System's step count at its start, and the fines' sub-steps.
  std::uint64_t first_step_ = 0;
  std::int64_t fine_steps_ = 0;
  // Sums over the samples of the RMS control and contact forces on the bed (N).
  double control_rms_sum_ = 0, contact_rms_sum_ = 0;
};

}  // namespace percola::percolation
