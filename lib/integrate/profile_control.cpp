#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "integrate/profile_control.hpp"
#include "integrate/system.hpp"

namespace percola {

namespace {
// The layer law's gain schedule (docs/model.md, "Profile control"): at low shear the
// proportional part alone holds a frictional load mu g per unit mass to a velocity error of
// kLinearity gamma_dot h (K_p = mu g / (kLinearity gamma_dot h)); at high shear K_p is
// kHighShear gamma_dot, a correction within 1/10 of a strain time (20 gamma_dot, measured
// on a 12 d tall bed at gd* = 1, took the layers' own fluctuations down, v_rms of the bed by
// 10 %, and doubled the control force). K_p dt is kept at most
// kStable, well inside the explicit update's bound (K_p dt < 1 for the lagged law).
constexpr double kFrictionLoad = 0.5, kLinearity = 0.05, kHighShear = 10, kStable = 0.3;
}  // namespace

double LayerControl::proportional_gain(double gamma_dot, double g, double h, double dt, double gain) {
  if (!(gamma_dot > 0) || !(dt > 0) || !(h > 0)) return 0;
  const double low = kFrictionLoad * g / (kLinearity * gamma_dot * h);
  const double high = kHighShear * gamma_dot;
  return std::min(kStable / dt, gain * std::max(low, high));
}

void LayerControl::update(const Particles& p, double y_bottom, double h, double d, double gamma_dot, double dt,
                          double kp, double integral_factor) {
  if (kp == 0) {
    std::fill(acceleration_.begin(), acceleration_.end(), 0.0);
    return;
  }
  if (integral_.empty()) {
    const std::size_t layers = std::size_t(std::max(1L, std::lround(h / d)));
    integral_.assign(layers, 0.0);
    acceleration_.assign(layers, 0.0);
  }
  const std::size_t layers = integral_.size();
  mass_.assign(layers, 0.0);
  error_.assign(layers, 0.0);
  const double per_metre = double(layers) / h;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.kind_of(k) != Kind::Bed) continue;
    const std::size_t l = layer_index(p.y[k] - y_bottom, per_metre, layers);
    mass_[l] += p.mass[k];
    error_[l] += p.mass[k] * (gamma_dot * (p.y[k] - y_bottom) - p.vx[k]);
  }
  const double ki = integral_factor * kp * kp;
  // The layers next to the walls are left to the walls: there the wall particles, at rest
  // or at the wall's speed gamma_dot h with their centres a radius inside the planes, hold
  // the bed off the target by about gamma_dot r, and a control would only fight them.
  for (std::size_t l = layers > 2 ? 1 : 0; l < (layers > 2 ? layers - 1 : layers); ++l) {
    const double e = mass_[l] > 0 ? error_[l] / mass_[l] : 0.0;
    integral_[l] += e * dt;
    acceleration_[l] = kp * e + ki * integral_[l];
  }
}

void LayerControl::restore(std::vector<double> integral, std::vector<double> acceleration) {
  if (integral.size() != acceleration.size()) throw Error("inconsistent profile-control state");
  integral_ = std::move(integral);
  acceleration_ = std::move(acceleration);
}

double System::control_proportional_gain() const {
  if (params.control != ProfileControl::Layer) return 0;
  return LayerControl::proportional_gain(params.gamma_dot, params.gravity, gap(), params.dt, params.control_gain);
}

void System::update_layer_control() {
  layer_control_.update(particles, box.y_bottom, gap(), box.d, params.gamma_dot, params.dt,
                        control_proportional_gain(), params.control_integral);
}

ControlField System::control_field() const {
  ControlField c;
  c.kgd = params.control == ProfileControl::Drag ? params.kappa * params.gamma_dot : 0.0;
  c.gamma_dot = params.gamma_dot;
  c.y_bottom = box.y_bottom;
  const auto& a = layer_control_.acceleration();
  c.acceleration = a.data();
  c.layers = params.control == ProfileControl::Layer ? a.size() : 0;
  c.layers_per_metre = c.layers > 0 ? double(c.layers) / gap() : 0.0;
  return c;
}

double System::control_force_x(std::size_t k) const {
  const auto& p = particles;
  if (p.kind_of(k) != Kind::Bed) return 0;
  return control_field().add_force_x(0.0, p.mass[k], p.y[k], p.vx[k]);
}

void System::restore_control_state(std::vector<double> integral, std::vector<double> acceleration) {
  layer_control_.restore(std::move(integral), std::move(acceleration));
}

}  // namespace percola
