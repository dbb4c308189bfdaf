#pragma once
// Invariants every run watches (cheap, always on): no tunnelling (the largest overlap
// relative to the smaller radius stays under a bound), no escape from the gap between the
// walls, no NaN or infinite state, and, in a scene with no driving, no growth of the total
// energy. A violation is an InvariantViolation naming the particle(s), the step and the
// likely cause.
#include <cstdint>
#include <string>

#include "core/error.hpp"
#include "integrate/system.hpp"

namespace percola {

class InvariantViolation : public Error {
 public:
  explicit InvariantViolation(const std::string& what) : Error(what) {}
};

struct InvariantOptions {
  double overlap_bound = 0;         // largest overlap / smaller radius; 0: default_overlap_bound
  bool check_energy = false;        // only for undriven scenes (no shear, walls at rest)
  double energy_tolerance = 1e-4;   // growth allowed, in units of N m g d (N bed particles),
                                    // plus kVerletEnergyFraction of the largest elastic energy
  std::uint64_t every = 50;         // steps between checks
};

// The default overlap bound: 10 times the static Hertz overlap of two bed spheres pressed
// by the largest load in the scene (the overburden P0 plus the bed's own weight, on the
// area d^2 of one sphere), and at least 0.1 (a tenth of the smaller radius, already far
// beyond Hertz theory's small-strain range; normal collisions and settling stay below it).
double default_overlap_bound(const System& s);

// A contact of a fine of radius r_f (two-way coupling) has its own default bound: the same
// load pressed through a fine-bed contact, 10 times its static Hertz overlap relative to
// r_f (larger than the bed's by about (d / d_f)^(4/3): a fine wedged in a throat carries a
// bed particle's load on a far smaller contact), at least the bed's bound and at most
// kFineOverlapCap of r_f. An explicit --overlap-bound applies to every contact.
inline constexpr double kFineOverlapCap = 0.5;

// The energy check allows, beyond its tolerance, this fraction of the largest elastic energy
// stored in the contacts so far: velocity Verlet's energy oscillates about a conserved
// shadow energy by a fraction of order (omega dt)^2 of the spring energy, without growing
// (soft spheres settling under a load: test Prepare.SoftParticlesUnderALoad...).
inline constexpr double kVerletEnergyFraction = 0.01;
double default_fine_overlap_bound(const System& s, double fine_radius);

class InvariantGuard {
 public:
  InvariantGuard() = default;
  InvariantGuard(const System& s, const InvariantOptions& o);
  // Checks when `every` steps have passed since the last check (or always if `force`).
  void check(const System& s, bool force = false);
  double overlap_bound() const { return bound_; }

 private:
  double fine_bound(const System& s, double fine_radius);
  bool explicit_bound_ = false;
  double fine_radius_ = -1, fine_bound_ = 0, largest_elastic_ = 0;
  InvariantOptions o_;
  double bound_ = 0.1;
  double energy_scale_ = 0;
  double lowest_energy_ = 0;
  std::uint64_t last_check_ = 0;
  bool have_energy_ = false;
};

// On a violation a stage writes the state beside its output, OUT.diagnostic.h5 (stage
// "<stage>-diagnostic"), and returns its path.
std::string write_diagnostic(const std::string& out, const System& s, const std::string& stage,
                             const std::string& config);

}  // namespace percola
