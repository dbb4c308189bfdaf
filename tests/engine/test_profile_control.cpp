// The layer profile control (docs/model.md, "Profile control"): the same acceleration for
// every bed particle of a layer, so relative motion inside a layer is left alone (the drag
// damps it at the rate kappa gamma_dot); and a proportional-integral law, so a steady load
// leaves no steady velocity error (the proportional part alone cannot hold it).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "../engine/util.hpp"

namespace percola {
namespace {

using test::empty_system;
using test::sphere_mass;

// Two bed particles of unequal mass (radii 0.45 d and 0.55 d, masses 1 : 1.83) in the same
// layer (the second of four, away from the walls), out of contact, moving apart in x at 0.02 m/s; no gravity, gamma_dot = 10 1/s.
struct Pair {
  double relative_start = 0, relative_end = 0, mean_error = 0;
};

Pair run_pair(ProfileControl control) {
  const double d = 0.005;
  System s = empty_system(10 * d, 10 * d, 4 * d);
  s.params.gamma_dot = 10;
  s.params.control = control;
  s.params.kappa = control == ProfileControl::Drag ? 150 : 0;
  const double ra = 0.45 * d, rb = 0.55 * d, y = 1.5 * d;  // layer 1 of 4
  s.particles.add(0, Kind::Bed, ra, sphere_mass(ra), 3 * d, y, 5 * d, -0.01, 0, 0);
  s.particles.add(1, Kind::Bed, rb, sphere_mass(rb), 6 * d, y, 5 * d, 0.01, 0, 0);
  s.set_timestep_fraction(0.2);
  s.initialise();
  Pair out;
  out.relative_start = s.particles.vx[1] - s.particles.vx[0];
  // 0.4 s: 20 of the layer law's time constants 2 / K_p (K_p = 10 gamma_dot here, no
  // gravity to schedule it up; the critically damped error is then 21 exp(-20) = 4e-8 of
  // its start), 600 drag times 1 / (kappa gamma_dot).
  s.run(std::uint64_t(std::ceil(0.4 / s.params.dt)));
  const auto& p = s.particles;
  out.relative_end = p.vx[1] - p.vx[0];
  const double target = s.params.gamma_dot * y;
  out.mean_error = (p.mass[0] * p.vx[0] + p.mass[1] * p.vx[1]) / (p.mass[0] + p.mass[1]) - target;
  return out;
}

TEST(ProfileControl, TheLayerLawLeavesRelativeMotionAlone) {
  const Pair layer = run_pair(ProfileControl::Layer);
  const Pair drag = run_pair(ProfileControl::Drag);
  std::printf("relative velocity 0.02 m/s after 0.4 s: layer law %.3e (mean error %.2e m/s), drag %.3e\n",
              layer.relative_end, layer.mean_error, drag.relative_end);
  EXPECT_NEAR(layer.relative_end, layer.relative_start, 1e-9 * std::abs(layer.relative_start));
  // The layer's mean reaches the target gamma_dot y = 0.075 m/s.
  EXPECT_LT(std::abs(layer.mean_error), 1e-4 * 0.075);
  // The drag damps the relative motion as exp(-kappa gamma_dot t) = exp(-600).
  EXPECT_LT(std::abs(drag.relative_end), 1e-3 * std::abs(drag.relative_start));
}

// One bed particle squeezed between the two fixed planes (overlap 1e-5 m on each side,
// friction 0.5): it cannot roll on both, so it slides against a steady friction of about
// 350 m/s^2 per unit mass. Its layer (the only one) has the target gamma_dot h / 2 with
// gamma_dot = 10 1/s: 0.0247 m/s.
double squeezed_error(double integral) {
  const double d = 0.005, r = 0.5 * d, h = 2 * r - 2e-5;
  System s = empty_system(10 * d, 10 * d, h);
  s.params.gravity = 9.81;
  s.params.gamma_dot = 10;
  s.params.control = ProfileControl::Layer;
  s.params.control_integral = integral;
  s.particles.add(0, Kind::Bed, r, sphere_mass(r), 5 * d, 0.5 * h, 5 * d);
  s.set_timestep_fraction(0.2);
  s.initialise();
  s.run(std::uint64_t(std::ceil(0.2 / s.params.dt)));
  const double target = s.params.gamma_dot * (s.particles.y[0] - s.box.y_bottom);
  std::printf("squeezed particle, K_i = %.2f K_p^2 (K_p = %.0f 1/s): v_x %.4e m/s against the target %.4e\n",
              integral, s.control_proportional_gain(), s.particles.vx[0], target);
  return (s.particles.vx[0] - target) / target;
}

TEST(ProfileControl, TheIntegralTermLeavesNoSteadyError) {
  // The proportional part alone: K_p e is at most 1982 x 0.0247 = 49 m/s^2 per unit mass,
  // below the friction, so the particle stays put (error -1).
  EXPECT_LT(squeezed_error(0.0), -0.5);
  // With the integral (critically damped), the particle slides at the target.
  EXPECT_LT(std::abs(squeezed_error(0.25)), 1e-3);
}

}  // namespace
}  // namespace percola
