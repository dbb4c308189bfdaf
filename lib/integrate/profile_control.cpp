#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "integrate/profile_control.hpp"
#include "integrate/system.hpp"

namespace percola {

const char* profile_control_name(ProfileControl c) { return c == ProfileControl::Layer ? "layer" : "drag"; }

ProfileControl parse_profile_control(const std::string& name) {
  if (name == "layer") return ProfileControl::Layer;
  if (name == "drag") return ProfileControl::Drag;
  throw Error("unknown profile control '" + name + "' (use layer or drag)");
}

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

double System::control_proportional_gain() const {
  if (params.control != ProfileControl::Layer || !(params.gamma_dot > 0) || !(params.dt > 0)) return 0;
  const double h = gap();
  if (!(h > 0)) return 0;
  const double low = kFrictionLoad * params.gravity / (kLinearity * params.gamma_dot * h);
  const double high = kHighShear * params.gamma_dot;
  return std::min(kStable / params.dt, params.control_gain * std::max(low, high));
}

std::size_t System::control_layer(double y, std::size_t layers) const {
  return layer_index(y - box.y_bottom, double(layers) / gap(), layers);
}

void System::update_layer_control() {
  const double kp = control_proportional_gain();
  if (kp == 0) {
    std::fill(layer_accel_.begin(), layer_accel_.end(), 0.0);
    return;
  }
  if (layer_integral_.empty()) {
    const std::size_t layers = std::size_t(std::max(1L, std::lround(gap() / box.d)));
    layer_integral_.assign(layers, 0.0);
    layer_accel_.assign(layers, 0.0);
  }
  const std::size_t layers = layer_integral_.size();
  layer_mass_.assign(layers, 0.0);
  layer_error_.assign(layers, 0.0);
  const auto& p = particles;
  const double per_metre = double(layers) / gap();
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.kind_of(k) != Kind::Bed) continue;
    const std::size_t l = layer_index(p.y[k] - box.y_bottom, per_metre, layers);
    layer_mass_[l] += p.mass[k];
    layer_error_[l] += p.mass[k] * (params.gamma_dot * (p.y[k] - box.y_bottom) - p.vx[k]);
  }
  const double ki = params.control_integral * kp * kp;
  // The layers next to the walls are left to the walls: there the wall particles, at rest
  // or at the wall's speed gamma_dot h with their centres a radius inside the planes, hold
  // the bed off the target by about gamma_dot r, and a control would only fight them.
  for (std::size_t l = layers > 2 ? 1 : 0; l < (layers > 2 ? layers - 1 : layers); ++l) {
    const double e = layer_mass_[l] > 0 ? layer_error_[l] / layer_mass_[l] : 0.0;
    layer_integral_[l] += e * params.dt;
    layer_accel_[l] = kp * e + ki * layer_integral_[l];
  }
}

double System::control_force_x(std::size_t k) const {
  const auto& p = particles;
  if (p.kind_of(k) != Kind::Bed) return 0;
  if (params.control == ProfileControl::Drag)
    return params.kappa * params.gamma_dot * p.mass[k] * (params.gamma_dot * (p.y[k] - box.y_bottom) - p.vx[k]);
  if (layer_accel_.empty()) return 0;
  return p.mass[k] * layer_accel_[control_layer(p.y[k], layer_accel_.size())];
}

void System::restore_control_state(std::vector<double> integral, std::vector<double> acceleration) {
  if (integral.size() != acceleration.size()) throw Error("inconsistent profile-control state");
  layer_integral_ = std::move(integral);
  layer_accel_ = std::move(acceleration);
}

}  // namespace percola
