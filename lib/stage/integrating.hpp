#pragma once
// The parts of the stage driver that integrate a System (prepare, equilibrate, shear):
// the checkpoint cadence and the invariant guard with its diagnostic file
// (docs/model.md, "Stages and files").
#include <cmath>
#include <string>

#include "analysis/invariants.hpp"
#include "io/fault.hpp"
#include "stage/driver.hpp"

namespace percola::stage {

// Due every `every` simulated seconds after the last write; never when `every` is 0.
class Cadence {
 public:
  Cadence(double every, double now) : every_(every), next_(every > 0 ? now + every : INFINITY) {}
  bool due(double t) const { return t >= next_; }
  void written(double t) { next_ = t + every_; }

 private:
  double every_, next_;
};

// After every step: the fault point `step`, then the invariants; a violation writes the
// state to a diagnostic file beside the output and ends the run with an error naming it.
inline void after_step(InvariantGuard& guard, const System& s, const Stage& stage) {
  io::fault_point("step");
  try {
    guard.check(s);
  } catch (const InvariantViolation& e) {
    const auto diag = write_diagnostic(stage.out(), s, stage.name(), stage.config());
    throw Error(std::string(e.what()) + "; state written to " + diag);
  }
}

}  // namespace percola::stage
