#pragma once
// The two halves of a velocity-Verlet step for one particle (docs/model.md,
// "Integration"), written once: System's first pass (kick, drift, packing) and its force
// gather (the second kick) call them.
#include <cstddef>

#include "core/particles.hpp"

namespace percola::verlet {

// Half a kick from the force and torque given: v += F dt/2m, omega += T dt/2I, with the
// solid sphere's I = 0.4 m r^2 (Particles::inertia).
[[gnu::always_inline]] inline void half_kick(Particles& p, std::size_t k, double half, double fx, double fy,
                                             double fz, double tx, double ty, double tz) {
  const double im = half / p.mass[k];
  const double ii = half / (0.4 * p.mass[k] * p.radius[k] * p.radius[k]);
  p.vx[k] = p.vx[k] + fx * im, p.vy[k] = p.vy[k] + fy * im, p.vz[k] = p.vz[k] + fz * im;
  p.wx[k] = p.wx[k] + tx * ii, p.wy[k] = p.wy[k] + ty * ii, p.wz[k] = p.wz[k] + tz * ii;
}

// The first half of a step: an integrated particle gets half a kick from its stored force
// and drifts a whole step; a top-wall particle moves with the wall's velocity (tvx, tvy,
// tvz) and has no spin; a frozen one stays.
[[gnu::always_inline]] inline void pre_force(Particles& p, std::size_t k, Kind kind, double half, double dt,
                                             double tvx, double tvy, double tvz) {
  if (is_integrated(kind)) {
    half_kick(p, k, half, p.fx[k], p.fy[k], p.fz[k], p.tx[k], p.ty[k], p.tz[k]);
    p.x[k] = p.x[k] + p.vx[k] * dt, p.y[k] = p.y[k] + p.vy[k] * dt, p.z[k] = p.z[k] + p.vz[k] * dt;
  } else if (kind == Kind::TopWall) {
    p.x[k] = p.x[k] + tvx * dt, p.y[k] = p.y[k] + tvy * dt, p.z[k] = p.z[k] + tvz * dt;
    p.vx[k] = tvx, p.vy[k] = tvy, p.vz[k] = tvz;
    p.wx[k] = p.wy[k] = p.wz[k] = 0;
  }
}

}  // namespace percola::verlet
