#include "scene/settle.hpp"

#include <algorithm>
#include <cmath>

#include "analysis/measure.hpp"

namespace percola {

bool settle(System& s, const SettleOptions& o, SettleState& state,
            const std::function<void(const System&, const SettleState&)>& on_check,
            const std::function<void(const System&)>& after_step) {
  const auto check_steps = std::max<std::uint64_t>(1, std::uint64_t(std::llround(o.check_interval / s.params.dt)));
  double mass = 0;
  std::size_t n = 0;
  for (std::size_t k = 0; k < s.particles.size(); ++k)
    if (s.particles.kind_of(k) == Kind::Bed) mass += s.particles.mass[k], ++n;
  const double unit = (n ? mass / double(n) : 1.0) * s.params.gravity * s.box.d;
  const double load = s.top.mass * s.params.gravity + s.top.applied_force;
  // A state that is already settled (a checkpoint written at the final check) is done.
  if (state.consecutive >= o.sustained_checks) return true;
  while (s.time < o.max_time) {
    s.step();
    if (after_step) after_step(s);
    if (s.step_count % check_steps != 0) continue;
    state.kinetic_ratio = bed_trimmed_kinetic_energy(s, 0.01) / unit;
    state.load_ratio = load > 0 ? s.top.contact_fy / load : 1.0;
    const bool quiet = state.kinetic_ratio < o.kinetic_threshold && state.load_ratio > 0.9;
    state.consecutive = quiet ? state.consecutive + 1 : 0;
    if (on_check) on_check(s, state);
    if (state.consecutive >= o.sustained_checks) return true;
  }
  return false;
}

}  // namespace percola
