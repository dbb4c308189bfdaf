#include <cmath>

#include "integrate/system.hpp"

namespace percola {

double System::kinetic_energy(Kind kind) const {
  const auto& p = particles;
  double e = 0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.kind_of(k) != kind) continue;
    e += 0.5 * p.mass[k] * (p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k] + p.vz[k] * p.vz[k]) +
         0.5 * p.inertia(k) * (p.wx[k] * p.wx[k] + p.wy[k] * p.wy[k] + p.wz[k] * p.wz[k]);
  }
  return e;
}

double System::total_energy() const {
  const auto& p = particles;
  double e = 0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (!is_integrated(p.kind_of(k))) continue;
    e += 0.5 * p.mass[k] * (p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k] + p.vz[k] * p.vz[k]) +
         0.5 * p.inertia(k) * (p.wx[k] * p.wx[k] + p.wy[k] * p.wy[k] + p.wz[k] * p.wz[k]) +
         p.mass[k] * params.gravity * p.y[k];
  }
  return e + elastic_energy();
}

double System::elastic_energy() const {
  const auto& p = particles;
  double e = 0;
  // Elastic energy of the Hertz springs, (8/15) Y* sqrt(R*) delta^(5/2), and of the
  // tangential springs, k_t |xi|^2 / 2.
  auto spring = [](const ContactLaw& L, double rstar, double ov, double xi2) {
    const double s = std::sqrt(rstar * ov);
    return (8.0 / 15.0) * L.youngs_star * s * ov * ov + 0.5 * 8.0 * L.shear_star * s * xi2;
  };
  const PairTable& P = list_.pairs();
  for (std::size_t q = 0; q < P.size(); ++q) {
    const auto a = P.i[q], b = P.j[q];
    const double dx = p.x[a] - p.x[b] + P.shift_x[q], dy = p.y[a] - p.y[b],
                 dz = p.z[a] - p.z[b] + P.shift_z[q];
    const double ov = p.radius[a] + p.radius[b] - std::sqrt(dx * dx + dy * dy + dz * dz);
    if (ov > 0) {
      const double xi2 = P.xi_x[q] * P.xi_x[q] + P.xi_y[q] * P.xi_y[q] +
                         P.xi_z[q] * P.xi_z[q];
      e += spring(laws_[P.law[q]], P.radius_star[q], ov, xi2);
    }
  }
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (!is_integrated(p.kind_of(k))) continue;
    const double ob = p.radius[k] - (p.y[k] - box.y_bottom);
    if (ob > 0) e += spring(laws_[p.kind[k] * kNumKinds + int(Kind::BottomWall)], p.radius[k], ob, 0);
    const double ot = p.radius[k] - (top.y - p.y[k]);
    if (ot > 0) e += spring(laws_[p.kind[k] * kNumKinds + int(Kind::TopWall)], p.radius[k], ot, 0);
  }
  return e;
}

}  // namespace percola
