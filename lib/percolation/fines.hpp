#pragma once
// The fines of a shear run behind one interface (docs/model.md, "Fines"), one implementation
// per coupling, so that ShearRun never asks which (a fourth coupling is one more
// implementation and one more name in kCouplingNames):
// - two-way: the fines are System particles of kind Fine, pushing back on the bed; the whole
//   System steps at the fine's timestep;
// - tracer: TracerFines sub-cycled against the bed's interpolated motion, no reaction
//   (tracer.hpp);
// - subcycled: TracerFines sub-cycled together with the bed particles they may touch, the
//   fine-bed forces on both (subcycled.cpp).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "contact/hertz_mindlin.hpp"
#include "core/names.hpp"
#include "integrate/system.hpp"
#include "io/hdf5_file.hpp"
#include "percolation/tracer.hpp"

namespace percola::percolation {

enum class Coupling { TwoWay, Tracer, Subcycled };
inline constexpr NameTable<Coupling, 3> kCouplingNames{
    "coupling", {{{Coupling::TwoWay, "two-way"}, {Coupling::Tracer, "tracer"}, {Coupling::Subcycled, "subcycled"}}}};
inline const char* coupling_name(Coupling c) { return kCouplingNames.name(c); }
inline Coupling parse_coupling(const std::string& name) { return kCouplingNames.parse(name); }

// What the fines are: radius and mass, and for the sub-cycled ones the neighbour skin option
// (in d) and the bed's interpolation (the tracer's).
struct FineSetup {
  double radius = 0, mass = 0, density = 0;
  double skin = 0.1;  // in d
  BedInterpolation interpolation = BedInterpolation::Hermite;
};

class Fines {
 public:
  virtual ~Fines() = default;
  // Puts the fines at `first` (each overlapping nothing) with the x velocity vx0, no other
  // motion, and sets the System's timestep to `fraction` of the Rayleigh time of what it
  // integrates; the System is initialised (its forces not evaluated).
  virtual void start(System& s, const std::vector<Vec3d>& first, double vx0, double fraction, const FineSetup& f) = 0;
  // Fine k at a new place (overlapping nothing) with the x velocity vx0, no spin, no history.
  virtual void place(System& s, std::size_t k, const Vec3d& at, double vx0) = 0;
  // One step of the bed with the fines.
  virtual void advance(System& s) = 0;
  virtual Vec3d position(const System& s, std::size_t k) const = 0;
  virtual double vy(const System& s, std::size_t k) const = 0;
  virtual double dt(const System& s) const = 0;  // the fines' timestep (s)
  virtual std::int64_t substeps() const = 0;      // fine sub-steps in one advance()
  // The fines' largest overlap over their radius, or NaN where the System's statistic holds it.
  virtual double max_overlap_ratio() const = 0;
  // Their state in a checkpoint or an output (with the System's, which write_state writes),
  // and back; read() checks that there are n of them.
  virtual void write(h5::File& f, const System& s) const = 0;
  virtual void read(const h5::File& f, const System& s, std::size_t n) = 0;
  // The sub-cycled fines, where they are (tests and diagnostics); otherwise null.
  virtual const TracerFines* tracer() const { return nullptr; }
};

std::unique_ptr<Fines> make_fines(Coupling c);

}  // namespace percola::percolation
