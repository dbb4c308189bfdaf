#pragma once
// The complete state of a simulation and its time stepping: particles, the two wall
// planes, the rigid top wall body, contact histories, clock and random-number state.
// Everything a checkpoint must hold lives here (lib/state/checkpoint.hpp writes it).
#include <atomic>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "contact/hertz_mindlin.hpp"
#include "core/material.hpp"
#include "core/names.hpp"
#include "core/particles.hpp"
#include "neighbour/neighbour_search.hpp"
#include "neighbour/pair_table.hpp"
#include "integrate/profile_control.hpp"
#include "integrate/verlet_list.hpp"

namespace percola {

// The periodic box and the fixed bottom plane (docs/model.md, "Scene and walls").
struct Box {
  double Lx = 0, Lz = 0;   // m
  double y_bottom = 0;     // bottom wall plane (m)
  double d = 0.005;        // mean bed diameter (m), the unit of the reports
};

// How the rigid top wall moves in x.
enum class WallDrive : std::int32_t { Shear = 0, ConstantSpeed = 1, Fixed = 2 };

// The rigid top wall: its plane and its attached particles move as one body, free in y
// and z (contact forces, weight, applied load), with a prescribed x velocity.
struct TopWall {
  double y = 0;                   // plane height (m)
  double x_offset = 0, z_offset = 0;  // displacement since creation (m)
  double vx = 0, vy = 0, vz = 0;  // m/s
  double mass = 0;                // kg
  double applied_force = 0;       // N, pushing down on the bed (positive)
  WallDrive drive = WallDrive::Shear;
  double drive_speed = 0;         // m/s, for ConstantSpeed
  bool free_y = true, free_z = true;
  // From the last force evaluation: total force of the bed on the wall (N).
  double contact_fx = 0, contact_fy = 0, contact_fz = 0;
};

// The velocity-profile control on the bed (docs/model.md, "Profile control"): a drag on
// each particle, or the same acceleration for every bed particle of a layer about d thick,
// from a proportional-integral law on the layer's mean streamwise velocity.
enum class ProfileControl : std::int32_t { Drag = 0, Layer = 1 };
inline constexpr NameTable<ProfileControl, 2> kProfileControlNames{
    "profile control", {{{ProfileControl::Layer, "layer"}, {ProfileControl::Drag, "drag"}}}};
inline const char* profile_control_name(ProfileControl c) { return kProfileControlNames.name(c); }
inline ProfileControl parse_profile_control(const std::string& name) { return kProfileControlNames.parse(name); }

struct Parameters {
  double gravity = 9.81;          // m/s^2, acting in -y
  double dt = 0;                  // s
  double dt_fraction = 0.2;       // of the Rayleigh time
  double gamma_dot = 0;           // 1/s
  ProfileControl control = ProfileControl::Drag;
  double kappa = 0;               // drag: its gain (dimensionless)
  double control_gain = 1;        // layer: multiplier of the scheduled proportional gain
  double control_integral = 0.25; // layer: K_i = control_integral K_p^2 (0.25 critical; 0 none)
  double skin = 0;                // m
  // Rebuild the neighbour list when the particles' displacements relative to the flow use
  // up the skin, rather than their whole displacements: relative to the walls' shear field
  // (affine_skin_allowance()) and to the best common translation of all particles, which
  // changes no separation. A bed carried by the shear keeps its list for longer. Without,
  // a rebuild whenever some particle has moved half the skin.
  bool flow_skin = true;
  Integrator integrator = Integrator::Improved;
  int threads = 1;
};

// Per-particle history of the contacts with the two planes.
struct PlaneContacts {
  std::vector<double> bottom_x, bottom_y, bottom_z, top_x, top_y, top_z;
  std::vector<std::uint8_t> bottom_touching, top_touching;
  std::vector<double> top_fx, top_fy, top_fz;  // force of particle on the top plane (N)
  void resize(std::size_t n);
};

struct RunStatistics {
  std::uint64_t neighbour_builds = 0;
  double max_overlap_ratio = 0;   // largest overlap / smaller radius seen so far
  double last_max_overlap_ratio = 0;  // in the last force evaluation
};

class System {
 public:
  Particles particles;
  Box box;
  TopWall top;
  Parameters params;
  MaterialTable material;
  std::mt19937_64 rng{12345};
  double time = 0;            // s
  std::uint64_t step_count = 0;
  RunStatistics stats;

  // Derives the contact laws and builds the neighbour list; call after setting up the
  // particles or changing material or walls, then forces are evaluated once if
  // `evaluate_forces` (not when restoring a checkpoint whose forces are stored).
  void initialise(bool evaluate_forces = true);

  // One velocity-Verlet step.
  void step();
  // The same step in two halves, for a coupling that moves particles in between (the
  // sub-cycled fines, percolation/tracer.hpp): begin_step() gives every integrated particle
  // half a kick from its stored force and drifts it a whole step (the top wall and its
  // particles moved with it); end_step() rebuilds the neighbour list if the displacements
  // since its build, as they are then, may have used up the skin, evaluates the forces and
  // gives the second half kick. begin_step(); end_step() is step() to rounding (not bit for
  // bit: the packing and the threads' fused pass are left out).
  void begin_step();
  void end_step();
  void run(std::uint64_t n) {
    for (std::uint64_t k = 0; k < n; ++k) step();
  }

  // dt = fraction * Rayleigh time of the smallest integrated particle (docs/model.md, "Integration").
  double rayleigh_timestep(double fraction) const;
  void set_timestep_fraction(double fraction);

  double gap() const { return top.y - box.y_bottom; }  // h(t)
  // Normal stress P0 that the wall exerts on the bed when at rest: (load + weight)/area.
  double overburden_pressure() const {
    return (top.applied_force + top.mass * params.gravity) / (box.Lx * box.Lz);
  }
  void set_overburden_pressure(double p0) {
    top.applied_force = p0 * box.Lx * box.Lz - top.mass * params.gravity;
  }

  // Contact histories as id-keyed entries (pairs in contact and plane contacts).
  std::vector<HistoryEntry> contact_histories() const;
  // Restores the neighbour list exactly as built at the given reference positions, with the
  // shear field's strain accumulated since that build, and attaches histories; used by
  // checkpoint reading.
  void restore_neighbour_state(std::vector<double> xb, std::vector<double> yb,
                               std::vector<double> zb, const std::vector<HistoryEntry>& h,
                               double affine_strain = 0);
  // The shear field of the skin criterion (Parameters::flow_skin): its strain since the
  // neighbour build, u = strain (y_build - y0) e_x, from the bottom lattice's mean height y0
  // to the top lattice's (the rate is the top wall's x speed over that height). Zero
  // without walls to define it.
  double affine_strain() const { return list_.strain(); }
  double affine_height() const { return list_.height(); }
  const std::vector<double>& build_x() const { return list_.build_x(); }
  const std::vector<double>& build_y() const { return list_.build_y(); }
  const std::vector<double>& build_z() const { return list_.build_z(); }
  const PairTable& pairs() const { return list_.pairs(); }
  const VerletList& verlet_list() const { return list_; }
  const PlaneContacts& planes() const { return planes_; }
  PlaneContacts& planes_mut() { return planes_; }

  // The profile control. Its force on bed particle k at the last force evaluation (N, in
  // x); the layer law's proportional gain K_p (1/s, 0 without a layer control at this
  // shear rate); its per-layer state, the integral of each layer's velocity error (m) and
  // the acceleration it applied (m/s^2), for checkpoints.
  double control_force_x(std::size_t k) const;
  double control_proportional_gain() const;
  const std::vector<double>& control_layer_integral() const { return layer_control_.integral(); }
  const std::vector<double>& control_layer_acceleration() const { return layer_control_.acceleration(); }
  void restore_control_state(std::vector<double> integral, std::vector<double> acceleration);

  double kinetic_energy(Kind k) const;   // translational + rotational (J)
  // Total mechanical energy of the integrated particles: kinetic, gravitational
  // (relative to y = 0) and elastic Hertz energy of every contact (J).
  double total_energy() const;
  // The elastic part alone: normal and tangential springs of every contact (J).
  double elastic_energy() const;

  // Forces from the current state (also advances contact histories by one dt).
  void compute_forces();
  // Rebuilds the neighbour list now (normally done when the skin is used up).
  void rebuild_now() { rebuild_neighbours(); }
  // Moves particle k to a new place with a new velocity (re-insertion of a fine): its
  // contact histories are cleared and the neighbour list is rebuilt. Forces on it are
  // re-evaluated at the next step.
  void teleport(std::size_t k, double x, double y, double z, double vx, double vy, double vz);

 private:
  void rebuild_neighbours();
  NeighbourGeometry neighbour_geometry() const;
  // The layer control's accelerations for this step's force evaluation, from the state at
  // the step's start (serial and in index order, so the same for every thread count).
  void update_layer_control();
  // The start of a step before the particles move: the layer control's update, the top
  // wall's half kick, prescribed x velocity and move, and the shear field's advance.
  void start_step(double half, double dt);
  // The control's body force as the force loop and control_force_x() apply it.
  ControlField control_field() const;
  // Forces from the current state; with `kick`, also the second half kick of the
  // integrated particles (step()). Without `pack`, the packed copies of the particles are
  // taken as current (step() writes them in its first half).
  void evaluate_forces(bool kick, bool pack);
  // Its three parts: the checks and the threads' ranges; the work of one thread, called by
  // every thread of a parallel region (it synchronises them), which raises the largest
  // overlap ratios of the pairs and of the planes; the top body's contact force and the
  // statistics.
  void prepare_forces();
  void forces_in_region(bool kick, bool pack, double& max_pair_ratio, double& max_ratio);
  void finish_forces(double max_ratio);
  // The first half of step() for the slots [s0, s1) of the pair list's order: half kick and
  // drift, the top wall's particles moved with it, the packed copies written; returns the
  // largest squared displacement since the neighbour build, relative to the shear field,
  // and widens [lo, hi] to hold every component of those displacements.
  double kick_and_pack(std::size_t s0, std::size_t s1, double half, double dt, double lo[3], double hi[3]);
  void size_packed_storage();
  // With several threads: each thread's range of pairs and of slots for the current list,
  // balanced by the times the threads took since the last list, and the slots' owners and
  // gather tails (below) for those ranges.
  void partition_for_threads(int threads);
  void wrap_positions();
  // The top wall (top_wall.cpp): half a kick of the body from the last forces; its
  // prescribed x velocity; the sum of the bed's forces on it from the last evaluation.
  void kick_top_wall(double half);
  void drive_top_wall();
  void sum_top_wall_reaction();
  void sync_top_particles();
  void derive_laws();

  // The particles as the pair kernel reads them, copied at every force evaluation in the
  // pair list's cell order (PairTable::order), each in one or two cache lines; two more
  // slots hold a pair that never touches, for padding.
  struct alignas(32) PackedPosition {
    double x = 0, y = 0, z = 0, r = 0;
  };
  struct alignas(64) PackedMotion {
    double vx = 0, vy = 0, vz = 0, unused0 = 0, wx = 0, wy = 0, wz = 0, unused1 = 0;
  };

  LayerControl layer_control_;
  std::vector<ContactLaw> laws_;  // kind_i * 4 + kind_j
  std::vector<LawFactors> pair_laws_;  // the same, as the law uses them
  std::vector<PackedPosition> packed_position_;
  // Per slot, the running sums of the pair forces and torques on its particle, kept by the
  // thread that owns the slot (zero between evaluations).
  struct alignas(64) SlotSum {
    double fx = 0, fy = 0, fz = 0, tx = 0, ty = 0, tz = 0, unused0 = 0, unused1 = 0;
  };
  std::vector<SlotSum> slot_sums_;
  // With several threads (for the list of version `parts_list_` and `parts_threads_`
  // threads): thread t computes the pairs [pair_bounds_[t], pair_bounds_[t + 1]) and steps
  // and gathers the slots [slot_bounds_[t], slot_bounds_[t + 1]). The bounds, as fractions
  // of the list, follow the threads' measured times (`thread_times_`, since the last list),
  // so that no thread waits long for the others; no result depends on them. Per slot: the
  // thread that owns its running sum (the one whose range holds its first pair; scratch of
  // the partition) and the first of its gather entries beyond that range; per pair, which
  // of its two slots its own thread owns.
  struct alignas(64) ThreadTimes {
    double pairs = 0, slots = 0;  // seconds in the pair kernel; stepping and gathering
  };
  std::vector<ThreadTimes> thread_times_;
  // Each thread's largest squared displacement since the build and the box of its
  // displacements, in the first half of a step.
  struct alignas(64) KickPart {
    double worst = 0, lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
  };
  std::vector<KickPart> kick_parts_;
  // Whether the last force evaluation found a particle on the top plane.
  struct Flag {  // set by any thread; copied with the System
    std::atomic<bool> value{false};
    Flag() = default;
    Flag(const Flag& o) : value(o.value.load(std::memory_order_relaxed)) {}
    Flag& operator=(const Flag& o) {
      value.store(o.value.load(std::memory_order_relaxed), std::memory_order_relaxed);
      return *this;
    }
  } top_plane_touched_;
  std::vector<double> pair_fractions_, slot_fractions_;
  std::vector<std::size_t> pair_bounds_, slot_bounds_;
  std::vector<std::uint16_t> slot_owner_;
  std::vector<std::uint32_t> slot_tail_;
  std::vector<std::uint8_t> pair_owned_;  // bit 0: the i slot, bit 1: the j slot
  std::uint64_t parts_list_ = 0;
  int parts_threads_ = 0;
  std::vector<PackedMotion> packed_motion_;
  VerletList list_;
  PlaneContacts planes_;
};

// Moves the bounds f (fractions of a list, 0 = f[0] <= ... <= f[T] = 1, one range per
// thread) so that each thread gets the same share of the time, taking each thread's
// measured time as spread evenly over its range; even bounds where a time is missing.
void balance_ranges(std::vector<double>& f, const std::vector<double>& time);

}  // namespace percola
