#pragma once
// The velocity-profile control on the bed (docs/model.md, "Profile control"): the layer
// law's state and update, and the streamwise body force of either control, written once for
// the force loop and the measurements.
#include <algorithm>
#include <cstddef>
#include <vector>

#include "core/particles.hpp"

namespace percola {

// The per-particle drag's gain kappa where a drag is asked for without one (percola-equilibrate
// --control drag, percola-bench's default scene): the one home of its default.
inline constexpr double kDragKappa = 150.0;

// The control layer of a height y above the bottom plane, `per_metre` = layers / h(t) (the
// one expression that the force loop, the layer means and the reports share).
inline std::size_t layer_index(double y, double per_metre, std::size_t layers) {
  const double u = y * per_metre;
  if (!(u > 0)) return 0;  // NaN included
  return std::min(layers - 1, std::size_t(u));
}

// The layer law: the same acceleration for the bed particles of each layer about d thick,
// proportional-integral on the layer's mass-weighted mean streamwise velocity error.
class LayerControl {
 public:
  // The scheduled proportional gain K_p (1/s) for shear rate gamma_dot, gravity g, gap h and
  // timestep dt, times `gain`; 0 where the control has nothing to do (no shear, no gap).
  static double proportional_gain(double gamma_dot, double g, double h, double dt, double gain);

  // One update from the particles at the step's start (serial, in index order, so the same
  // for every thread count): layers = round(h / d) on first use; the two wall layers are
  // left alone. K_i = integral_factor K_p^2. With kp = 0 the accelerations are zero.
  void update(const Particles& p, double y_bottom, double h, double d, double gamma_dot, double dt, double kp,
              double integral_factor);

  const std::vector<double>& integral() const { return integral_; }          // m, per layer
  const std::vector<double>& acceleration() const { return acceleration_; }  // m/s^2, per layer
  void restore(std::vector<double> integral, std::vector<double> acceleration);

 private:
  std::vector<double> integral_, acceleration_;
  std::vector<double> mass_, error_;  // scratch of update()
};

// The control's streamwise force on a bed particle of mass m at height y with velocity vx,
// added to fx: the drag kappa gamma_dot m (gamma_dot (y - y_bottom) - v_x) (kgd = kappa
// gamma_dot, 0 when off) or m times its layer's acceleration (`layers` 0 when off).
struct ControlField {
  double kgd = 0, gamma_dot = 0, y_bottom = 0;
  const double* acceleration = nullptr;
  std::size_t layers = 0;
  double layers_per_metre = 0;

  bool active() const { return kgd != 0 || layers > 0; }
  double add_force_x(double fx, double m, double y, double vx) const {
    if (kgd != 0) fx += kgd * m * (gamma_dot * (y - y_bottom) - vx);
    if (layers > 0) fx += m * acceleration[layer_index(y - y_bottom, layers_per_metre, layers)];
    return fx;
  }
};

}  // namespace percola
