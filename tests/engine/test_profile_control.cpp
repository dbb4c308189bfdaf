// The layer profile control (docs/model.md, "Profile control"): the same acceleration for
// every bed particle of a layer, so relative motion inside a layer is left alone (the drag
// damps it at the rate kappa gamma_dot); and a proportional-integral law, so a steady load
// leaves no steady velocity error (the proportional part alone cannot hold it).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "../engine/util.hpp"
#include "integrate/profile_control.hpp"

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

// The layer law on its own (lib/integrate/profile_control.hpp): the gain schedule's two
// branches and its stability cap, and one update of a layer whose particles lag the target.
TEST(LayerControl, GainScheduleBranchesAndCap) {
  const double g = 9.81, h = 0.1, dt = 1e-5;
  // Low shear: K_p = 0.5 g / (0.05 gamma_dot h) = 981 / gamma_dot at h = 0.1 m.
  EXPECT_NEAR(LayerControl::proportional_gain(0.5, g, h, dt, 1), 0.5 * g / (0.05 * 0.5 * h), 1e-9);
  // High shear: K_p = 10 gamma_dot once that is larger (gamma_dot above sqrt(98.1)).
  EXPECT_NEAR(LayerControl::proportional_gain(40, g, h, dt, 2), 2 * 10 * 40, 1e-9);
  // The explicit update's cap K_p dt <= 0.3.
  EXPECT_NEAR(LayerControl::proportional_gain(1e-3, g, h, dt, 1), 0.3 / dt, 1e-6);
  EXPECT_EQ(LayerControl::proportional_gain(0, g, h, dt, 1), 0.0);
  EXPECT_EQ(LayerControl::proportional_gain(1, g, 0, dt, 1), 0.0);
}

TEST(LayerControl, OneUpdateIsProportionalPlusIntegral) {
  const double d = 0.005, h = 5 * d, gd = 10, dt = 1e-4, kp = 50, ki_factor = 0.25;
  Particles p;
  // Two bed particles in layer 2 of 5 (heights 2.2 d and 2.8 d; masses 1 and 3) lagging the
  // target gamma_dot y by 0.01 and 0.03 m/s; one in the bottom wall layer; a fine (ignored).
  const double y1 = 2.2 * d, y2 = 2.8 * d;
  p.add(0, Kind::Bed, 0.5 * d, 1.0, 0, y1, 0, gd * y1 - 0.01, 0, 0);
  p.add(1, Kind::Bed, 0.5 * d, 3.0, 0, y2, 0, gd * y2 - 0.03, 0, 0);
  p.add(2, Kind::Bed, 0.5 * d, 1.0, 0, 0.5 * d, 0, -1.0, 0, 0);
  p.add(3, Kind::Fine, 0.05 * d, 1e-3, 0, y1, 0, 5.0, 0, 0);
  LayerControl c;
  c.update(p, 0.0, h, d, gd, dt, kp, ki_factor);
  ASSERT_EQ(c.acceleration().size(), 5u);
  const double e = (1.0 * 0.01 + 3.0 * 0.03) / 4.0;  // the layer's mass-weighted error
  EXPECT_NEAR(c.integral()[2], e * dt, 1e-15);
  EXPECT_NEAR(c.acceleration()[2], kp * e + ki_factor * kp * kp * e * dt, 1e-12);
  EXPECT_EQ(c.acceleration()[0], 0.0);  // the wall layer is left alone
  EXPECT_EQ(c.acceleration()[1], 0.0);  // an empty layer has no error
  // The same acceleration reaches every bed particle of the layer, in proportion to its mass.
  ControlField f{0.0, gd, 0.0, c.acceleration().data(), 5, 5 / h};
  EXPECT_NEAR(f.add_force_x(0.0, 3.0, y2, 0.0) / 3.0, f.add_force_x(0.0, 1.0, y1, 0.0) / 1.0, 1e-15);
  // With kp = 0 (no shear) the accelerations go to zero.
  c.update(p, 0.0, h, d, 0.0, dt, 0.0, ki_factor);
  for (double a : c.acceleration()) EXPECT_EQ(a, 0.0);
}

}  // namespace
}  // namespace percola
