#pragma once
// Settling a bed under gravity with the top wall resting on it (prepare stage).
#include <cstdint>
#include <functional>

#include "integrate/system.hpp"

namespace percola {

struct SettleOptions {
  // Settled when the mean kinetic energy per bed particle, in units of m g d (m the mean
  // bed-particle mass), leaving out the most energetic 1 % (rattlers: with no rolling
  // resistance a loose sphere can roll on a plane for ever), is below this (1e-6: a typical speed of 1.4e-3 sqrt(g d), about
  // 0.3 mm/s at d = 5 mm), the top wall carries at least 90 % of its weight plus load, and
  // both hold at `sustained_checks` consecutive checks.
  double kinetic_threshold = 1e-6;
  double check_interval = 0.005;  // s of simulated time between checks
  int sustained_checks = 3;
  double max_time = 10.0;         // s of simulated time
};

// State of the settling loop that a checkpoint must carry.
struct SettleState {
  std::int64_t consecutive = 0;
  double kinetic_ratio = 0;  // at the last check
  double load_ratio = 0;     // wall contact force / (weight + load), at the last check
};

// Steps until settled or max_time; `on_check` is called after each check (progress,
// checkpoints). Returns true when settled.
// `after_step` runs after every step (the invariant checks).
bool settle(System& s, const SettleOptions& o, SettleState& state,
            const std::function<void(const System&, const SettleState&)>& on_check = {},
            const std::function<void(const System&)>& after_step = {});

}  // namespace percola
