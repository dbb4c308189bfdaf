#pragma once
// Trajectories of a shear run on request (docs/model.md, "Stages and files"). Every
// `every` simulated seconds, from the run's start, a frame: the System's time, the
// positions of the first K fines (slots 0 .. K-1) with the pass each belongs to, and
// optionally the positions of every bed and wall particle.
//
// Frames are buffered and appended by flush() to an append-only store beside the output
// (OUT.ckpt.trajectory, raw frames after a short header). A checkpoint records how many
// frames the store holds; a resumed run cuts the store back to that count and goes on, so
// its trajectory is the uninterrupted run's, bit for bit. The store is never rewritten:
// a checkpoint costs only the frames since the last one. At the end the output receives
// the frames as extensible datasets under /trajectory.
//
// Bounds: a frame is 8 + 32 K bytes (+ 24 per bed particle with `bed`); at most
// kMaxTrajectoryFrames frames and at most max_mb megabytes are recorded (the run goes on,
// the output says that the trajectory was cut), at most kFlushBytes are buffered in
// memory, and the output, built in memory, holds the trajectory once more at the end.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "contact/hertz_mindlin.hpp"
#include "core/particles.hpp"
#include "io/hdf5_file.hpp"

namespace percola::percolation {

struct TrajectoryOptions {
  double every = 0;        // s between frames; 0: no trajectory
  std::int64_t fines = 0;  // fines recorded (the first slots); 0: every active fine
  bool bed = false;        // also every bed and wall particle
  double max_mb = 500;     // recording stops before the frames exceed this (10^6 bytes)
};
inline constexpr std::uint64_t kMaxTrajectoryFrames = 100000;
inline constexpr std::size_t kFlushBytes = std::size_t(8) << 20;

// Throws a one-line Error naming the first bad option.
void validate(const TrajectoryOptions& o, std::int64_t active_fines);

class Trajectory {
 public:
  Trajectory() = default;  // no trajectory
  // `p`: the System's particles; its bed and wall particles are the ones `bed` records.
  Trajectory(const TrajectoryOptions& o, std::size_t active_fines, const Particles& p);

  bool enabled() const { return options_.every > 0; }
  const TrajectoryOptions& options() const { return options_; }
  std::size_t fines() const { return fines_; }
  std::size_t frame_bytes() const;
  std::uint64_t frames() const { return stored_ + buffered_; }
  std::uint64_t max_frames() const;
  bool cut() const { return enabled() && frames() >= max_frames(); }
  // Whether the next frame falls due at `elapsed` s after the run's start (steps of dt).
  bool due(double elapsed, double dt) const {
    return enabled() && !cut() && elapsed + 0.5 * dt >= double(frames()) * options_.every;
  }
  // One frame at System time t: slot k's fine at position(k), in pass pass(k).
  void record(double t, const std::function<Vec3d(std::size_t)>& position,
              const std::function<std::int64_t(std::size_t)>& pass, const Particles& p);

  // Attaches the store: `fresh` empties it (a new run); otherwise it must hold at least the
  // frames the checkpoint recorded and is cut back to them.
  void attach(const std::string& store, bool fresh);
  const std::string& store() const { return store_; }
  // Appends the buffered frames to the store and syncs it (fault point
  // `trajectory_write` half-way through).
  void flush();

  // The recorder's state under `group` of a checkpoint (after flush(): nothing buffered).
  void write_state(h5::File& f, const std::string& group) const;
  void read_state(const h5::File& f, const std::string& group, const Particles& p);
  // /trajectory of the output from the store (after flush()), with the fines' radius and
  // the recorded bed particles' ids, kinds and radii from `p`.
  void write_output(h5::File& f, const Particles& p, double fine_radius) const;

 private:
  void bed_indices(const Particles& p);
  TrajectoryOptions options_;
  std::size_t fines_ = 0;
  std::vector<std::size_t> bed_;           // System indices of the recorded bed and wall particles
  std::vector<unsigned char> buffer_;      // frames not yet in the store
  std::uint64_t stored_ = 0, buffered_ = 0;
  std::string store_;
};

}  // namespace percola::percolation
