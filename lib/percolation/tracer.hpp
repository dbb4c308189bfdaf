#pragma once
// Tracer coupling of fines (docs/model.md, "Fines"): the bed forces act on the fines, the fines do
// not act on the bed. The bed keeps its own timestep; each bed step is tiled exactly by an
// integer number of fine sub-steps (velocity Verlet, the System's scheme), during which a
// fine meets the bed particles, the wall particles and the two planes where they are
// inside the step:
//   - positions and velocities inside the step from the cubic Hermite interpolant of the
//     step's start and end states (positions unwrapped across the periodic boundaries
//     through the image counters, so that the displacement over the step is the physical
//     one), angular velocities linear; the top wall's plane the same way;
//   - the fine-bed neighbour list is valid for a whole bed step: it is rebuilt at step
//     boundaries when the fine's displacement plus a bound on any bed particle's path
//     through the step (chord plus the Hermite bulge, (4/27) dt (|v0| + |v1|)) would use up
//     half the skin, and checked at every sub-step;
//   - the effective mass of every fine contact is the fine's mass (bed and walls infinitely
//     heavy), and no reaction reaches the bed.
// Tangential histories live per fine, one per neighbouring bed particle (carried across
// list rebuilds by the bed particle's id) and per plane, and travel in checkpoints.
#include <cstdint>
#include <string>
#include <vector>

#include "core/names.hpp"
#include "contact/hertz_mindlin.hpp"
#include "integrate/system.hpp"
#include "io/hdf5_file.hpp"

namespace percola::percolation {

// How the bed moves inside one of its steps as the fines' sub-steps see it. Hermite is the
// model; the other two exist to show, in tests, what an inconsistent interpolation does.
enum class BedInterpolation {
  Hermite,  // cubic Hermite of start and end positions and velocities
  Linear,   // positions linear in time, velocities the step's mean (piecewise constant)
  Hold,     // the step's end state throughout (positions and velocities piecewise constant)
};
inline constexpr NameTable<BedInterpolation, 3> kInterpolationNames{
    "bed interpolation",
    {{{BedInterpolation::Hermite, "hermite"}, {BedInterpolation::Linear, "linear"}, {BedInterpolation::Hold, "hold"}}}};
inline const char* interpolation_name(BedInterpolation i) { return kInterpolationNames.name(i); }
inline BedInterpolation parse_interpolation(const std::string& s) { return kInterpolationNames.parse(s); }

// The state of every System particle and of the top wall at the start of a bed step.
struct BedStepStart {
  std::vector<double> x, y, z, vx, vy, vz, wx, wy, wz;
  std::vector<std::int32_t> image_x, image_z;
  double top_y = 0, top_vx = 0, top_vy = 0, top_vz = 0;
  double top_x_offset = 0, top_z_offset = 0;
  std::uint64_t step = 0;  // the System's step count
  void capture(const System& s);
};

// One bed (or wall) particle near a fine.
struct FineNeighbour {
  std::uint32_t bed = 0;  // index in the System's particles
  // Whole periods between the unwrapped positions, fine minus bed, fixed at the build:
  // the separation is (x_f - x_b) + L (image_f - image_b - period).
  std::int32_t period_x = 0, period_z = 0;
  Vec3d tangential_history;  // m; the fine is i, the bed particle j
  bool touching = false;
  // Sub-cycled coupling: the contact's force and torque on the bed particle at the last
  // sub-step (N, N m; zero for the tracer and out of contact).
  Vec3d reaction_force, reaction_torque;
};

struct PlaneHistory {
  Vec3d tangential_history;
  bool touching = false;
  Vec3d reaction_force;  // sub-cycled coupling, top plane: the force on the top wall body (N)
};

struct TracerStatistics {
  std::uint64_t list_builds = 0;      // global rebuilds of the fine-bed lists
  std::uint64_t emergency_builds = 0; // rebuilds of one fine's list inside a bed step
  double max_overlap_ratio = 0;       // largest fine overlap / fine radius
};

class TracerFines {
 public:
  // Per fine (wrapped positions with image counters, as the System keeps them).
  std::vector<double> x, y, z, vx, vy, vz, wx, wy, wz, fx, fy, fz, tx, ty, tz;
  std::vector<std::int32_t> image_x, image_z;
  std::vector<double> radius, mass;
  std::vector<std::vector<FineNeighbour>> neighbours;
  std::vector<PlaneHistory> bottom_plane, top_plane;

  std::size_t size() const { return x.size(); }

  // Sets up `count` fines of radius r and mass m (placed later with place()), with
  // sub-steps of at most `max_fine_dt` tiling each bed step of `s`, and a neighbour skin
  // (m). The contact laws come from s.material for kind Fine.
  void configure(const System& s, std::size_t count, double r, double m, double max_fine_dt,
                 double skin, BedInterpolation interpolation = BedInterpolation::Hermite);

  // Puts fine k at a new place with a new velocity, no spin and no contact history; its
  // force is its weight (the caller guarantees that it overlaps nothing).
  void place(std::size_t k, double px, double py, double pz, double pvx, double pvy, double pvz,
             double gravity);

  // Advances every fine through the bed step that `s` has just taken from `start`.
  void advance(const System& s, const BedStepStart& start);

  // The sub-cycled coupling (percolation/subcycled.cpp; docs/model.md, "Fines"), called
  // between s.begin_step() and s.end_step(), `start` the state before begin_step(): the
  // fines and the bed particles in their neighbour lists (their partners) are sub-stepped
  // together through the bed step, the fine-bed forces acting on both sides (impulse
  // multiple time stepping: the bed-bed forces kick at the bed step, the fine-bed ones at
  // every sub-step); the partners' final states replace their drift, and the top wall body
  // takes the reactions of the fines that touch it.
  void subcycle(System& s, const BedStepStart& start);
  bool coupled() const { return coupled_; }

  double fine_dt() const { return fine_dt_; }
  std::int64_t substeps() const { return substeps_; }
  double skin() const { return skin_; }
  const TracerStatistics& stats() const { return stats_; }
  BedInterpolation interpolation() const { return interpolation_; }

  // Checkpoint: everything advance() depends on, under `group`.
  void write(h5::File& f, const std::string& group, const System& s) const;
  void read(const h5::File& f, const std::string& group, const System& s);

 private:
  struct StepKinematics {
    double dt = 0;          // the bed step (s)
    double Lx = 0, Lz = 0;
    double bed_bound = 0;   // bound on any particle's distance from its list reference (m)
  };
  void build_lists(const System& s);
  void emergency_build(std::size_t k, const System& s, const BedStepStart& start,
                       const StepKinematics& kin, double frac, double extra_reach);
  // Force and torque on fine k at the sub-step's end; returns its largest overlap ratio.
  double compute_force(std::size_t k, const System& s, const BedStepStart& start,
                       const StepKinematics& kin, double frac_end, double frac_mid);
  double bed_path_bound(const System& s, const BedStepStart& start) const;
  // subcycle()'s forces on fine k at the end of its sub-step `frac` of the bed step, the
  // reactions stored with its contacts; returns its largest overlap ratio.
  double coupled_force(std::size_t k, const System& s, const BedStepStart& start, const StepKinematics& kin,
                       double frac);
  void refresh_laws(const System& s);

  double fine_dt_ = 0;
  std::int64_t substeps_ = 1;
  double skin_ = 0;
  BedInterpolation interpolation_ = BedInterpolation::Hermite;
  std::vector<LawFactors> laws_;  // fine against each kind
  // Neighbour-list reference: unwrapped fine positions, and every System particle's
  // position and image counters, at the last global build.
  std::vector<double> ref_x_, ref_y_, ref_z_;
  std::vector<double> bed_ref_x_, bed_ref_y_, bed_ref_z_;
  std::vector<std::int32_t> bed_ref_image_x_, bed_ref_image_z_;
  bool rebuild_pending_ = true;
  // build_lists()'s cell grid of the bed and its scratch, kept between builds.
  struct Grid {
    std::vector<std::uint32_t> members, start, sorted, fill;
    std::vector<int> cell_of, cells;
    std::vector<FineNeighbour> list;
  } grid_;
  TracerStatistics stats_;
  // Sub-cycled coupling: whether subcycle() has run (the reactions then travel in
  // checkpoints), its partners (System indices, the order they were found in) and each
  // System particle's slot among them (-1: none), their fast forces and torques.
  bool coupled_ = false;
  std::vector<std::uint32_t> partners_;
  std::vector<std::int32_t> partner_slot_;
  std::vector<double> pfx_, pfy_, pfz_, ptx_, pty_, ptz_;
  // bed_path_bound()'s maxima at the end of the last bed step it saw (the System's step
  // count then, and the list build they are measured from): the next step's start values,
  // so that each step measures only its end.
  struct BoundCache {
    bool valid = false;
    std::uint64_t step = 0, builds = 0;
    std::size_t particles = 0;
    double drift2 = 0, v2 = 0;
  };
  mutable BoundCache bound_cache_;
};

}  // namespace percola::percolation
