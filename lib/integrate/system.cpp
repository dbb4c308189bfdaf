#include "integrate/system.hpp"

#include <omp.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>

#include "core/error.hpp"
#include "neighbour/neighbour_search.hpp"
#include "integrate/verlet.hpp"

namespace percola {

void PlaneContacts::resize(std::size_t n) {
  for (auto* v : {&bottom_x, &bottom_y, &bottom_z, &top_x, &top_y, &top_z, &top_fx, &top_fy, &top_fz})
    v->resize(n, 0.0);
  bottom_touching.resize(n, 0);
  top_touching.resize(n, 0);
}

void System::derive_laws() {
  laws_.assign(kNumKinds * kNumKinds, ContactLaw{});
  pair_laws_.assign(kNumKinds * kNumKinds, LawFactors{});
  for (int a = 0; a < kNumKinds; ++a)
    for (int b = 0; b < kNumKinds; ++b) {
      const ContactLaw L = material.law(Kind(a), Kind(b));
      laws_[a * kNumKinds + b] = L;
      pair_laws_[a * kNumKinds + b] = law_factors(L);
    }
}

void System::initialise(bool evaluate_forces) {
  derive_laws();
  planes_.resize(particles.size());
  if (params.dt <= 0) set_timestep_fraction(params.dt_fraction);
  if (params.skin <= 0) params.skin = 0.2 * box.d;
  if (box.Lx <= 0 || box.Lz <= 0) throw Error("box lengths must be positive");
  sync_top_particles();
  rebuild_neighbours();
  if (evaluate_forces) compute_forces();
}

double System::rayleigh_timestep(double fraction) const {
  double t = std::numeric_limits<double>::infinity();
  bool any = false;
  for (std::size_t k = 0; k < particles.size(); ++k) {
    if (!is_integrated(particles.kind_of(k))) continue;
    any = true;
    const double r = particles.radius[k];
    const double rho = particles.mass[k] / (4.0 / 3.0 * M_PI * r * r * r);
    const auto& m = material.kind[particles.kind[k]];
    t = std::min(t, rayleigh_time(r, rho, m.youngs_modulus, m.poisson));
  }
  if (!any) {
    const auto& m = material.kind[int(Kind::Bed)];
    t = rayleigh_time(0.5 * box.d, m.density, m.youngs_modulus, m.poisson);
  }
  return fraction * t;
}

void System::set_timestep_fraction(double fraction) {
  if (!(fraction > 0 && fraction <= 1))
    throw Error("timestep fraction must be in (0, 1] of the Rayleigh time, got " +
                std::to_string(fraction));
  params.dt_fraction = fraction;
  params.dt = rayleigh_timestep(fraction);
}

double System::kick_and_pack(std::size_t s0, std::size_t s1, double half, double dt, double lo[3],
                             double hi[3]) {
  auto& p = particles;
  const std::uint32_t* order = list_.pairs().order.data();
  const double tvx = top.vx, tvy = top.vy, tvz = top.vz;
  const double strain = list_.strain(), y0 = list_.y0();
  const double* build_x = list_.build_x().data();
  const double* build_y = list_.build_y().data();
  const double* build_z = list_.build_z().data();
  double worst = 0;
  double lx = lo[0], ly = lo[1], lz = lo[2], hx = hi[0], hy = hi[1], hz = hi[2];
  for (std::size_t s = s0; s < s1; ++s) {
    const std::uint32_t k = order[s];
    verlet::pre_force(p, k, p.kind_of(k), half, dt, tvx, tvy, tvz);
    packed_position_[s] = {p.x[k], p.y[k], p.z[k], p.radius[k]};
    packed_motion_[s] = {p.vx[k], p.vy[k], p.vz[k], 0.0, p.wx[k], p.wy[k], p.wz[k], 0.0};
    // The displacement since the build relative to the shear field.
    const double dx = (p.x[k] - build_x[k]) - strain * (build_y[k] - y0);
    const double dy = p.y[k] - build_y[k], dz = p.z[k] - build_z[k];
    worst = std::max(worst, dx * dx + dy * dy + dz * dz);
    lx = std::min(lx, dx), ly = std::min(ly, dy), lz = std::min(lz, dz);
    hx = std::max(hx, dx), hy = std::max(hy, dy), hz = std::max(hz, dz);
  }
  lo[0] = lx, lo[1] = ly, lo[2] = lz, hi[0] = hx, hi[1] = hy, hi[2] = hz;
  return worst;
}

void System::step() {
  auto& p = particles;
  const std::size_t n = p.size();
  const double dt = params.dt, half = 0.5 * dt;
  start_step(half, dt);

  // The particles' half kick and drift (the top wall's particles move with it), the
  // largest displacement since the neighbour build and the packed copies for the pair
  // kernel, in one pass in the list's cell order (so that each thread keeps to its own
  // part of the bed for the whole step).
  const bool list_current = list_.current(n);
  bool rebuild = !list_current, forces_done = false;
  const double inf = std::numeric_limits<double>::infinity();
  if (list_current) {
    size_packed_storage();
    // Whether the list still holds every pair that can touch (the rebuild policy,
    // integrate/verlet_list.hpp).
    auto holds = [&](double worst, const double lo[3], const double hi[3]) {
      return list_.holds(worst, lo, hi, params.skin, params.flow_skin);
    };
    if (params.threads <= 1) {
      double lo[3] = {inf, inf, inf}, hi[3] = {-inf, -inf, -inf};
      const double worst = kick_and_pack(0, n, half, dt, lo, hi);
      rebuild = !holds(worst, lo, hi);
    } else {
      // One parallel region for the step while the list holds: each thread's half kicks and
      // drifts, then, once all are done and every thread has taken the same decision from
      // their displacements, the forces.
      prepare_forces();
      kick_parts_.resize(std::size_t(params.threads));
      double max_ratio = 0, max_pair_ratio = 0;
      bool held = false;
#pragma omp parallel num_threads(params.threads) reduction(max : max_pair_ratio, max_ratio)
      {
        const std::size_t T = std::size_t(omp_get_num_threads()), t = std::size_t(omp_get_thread_num());
        const bool planned = T == std::size_t(params.threads);
        const std::size_t s0 = planned ? slot_bounds_[t] : n * t / T;
        const std::size_t s1 = planned ? slot_bounds_[t + 1] : n * (t + 1) / T;
        KickPart& part = kick_parts_[t];
        part = KickPart{0.0, {inf, inf, inf}, {-inf, -inf, -inf}};
        const double t0 = omp_get_wtime();
        part.worst = kick_and_pack(s0, s1, half, dt, part.lo, part.hi);
        if (planned) thread_times_[t].slots += omp_get_wtime() - t0;
#pragma omp barrier
        double worst = 0, lo[3] = {inf, inf, inf}, hi[3] = {-inf, -inf, -inf};
        for (std::size_t u = 0; u < T; ++u) {
          const KickPart& q = kick_parts_[u];
          worst = std::max(worst, q.worst);
          for (int c = 0; c < 3; ++c) lo[c] = std::min(lo[c], q.lo[c]), hi[c] = std::max(hi[c], q.hi[c]);
        }
        const bool ok = holds(worst, lo, hi);
        if (ok) forces_in_region(true, false, max_pair_ratio, max_ratio);
        if (t == 0) held = ok;
      }
      rebuild = !held;
      if (held) finish_forces(std::max(max_ratio, max_pair_ratio)), forces_done = true;
    }
  } else {
    // The list is out of date (particles were added): index order, no packing.
    for (std::size_t k = 0; k < n; ++k) verlet::pre_force(p, k, p.kind_of(k), half, dt, top.vx, top.vy, top.vz);
  }
  // A rebuild when the displacements relative to the flow may have used up the skin.
  if (rebuild) rebuild_neighbours();

  // Forces, then the second half kick of the particles (inside the same pass) and of the
  // top wall, whose particles follow it.
  if (!forces_done) evaluate_forces(true, rebuild);
  kick_top_wall(half);
  sync_top_particles();
  time += dt;
  ++step_count;
}

void System::start_step(double half, double dt) {
  if (params.control == ProfileControl::Layer) update_layer_control();
  // The top wall (free in y and z): half a kick from the forces of the last evaluation;
  // its x velocity is prescribed; then it moves a whole step.
  kick_top_wall(half);
  drive_top_wall();
  top.y += top.vy * dt;
  top.x_offset += top.vx * dt;
  top.z_offset += top.vz * dt;
  // The shear field moves the top lattice with the wall (its particles move vx dt).
  if (params.flow_skin) list_.shear(top.vx * dt);
}

void System::begin_step() {
  auto& p = particles;
  const double dt = params.dt, half = 0.5 * dt;
  start_step(half, dt);
  for (std::size_t k = 0; k < p.size(); ++k) verlet::pre_force(p, k, p.kind_of(k), half, dt, top.vx, top.vy, top.vz);
}

void System::end_step() {
  const auto& p = particles;
  const std::size_t n = p.size();
  bool rebuild = !list_.current(n);
  if (!rebuild) {
    // The displacements since the build relative to the shear field, as kick_and_pack()
    // measures them, of the positions as they are now.
    const double inf = std::numeric_limits<double>::infinity();
    double worst = 0, lo[3] = {inf, inf, inf}, hi[3] = {-inf, -inf, -inf};
    const double strain = list_.strain(), y0 = list_.y0();
    const auto &bx = list_.build_x(), &by = list_.build_y(), &bz = list_.build_z();
    for (std::size_t k = 0; k < n; ++k) {
      const double d[3] = {(p.x[k] - bx[k]) - strain * (by[k] - y0), p.y[k] - by[k], p.z[k] - bz[k]};
      worst = std::max(worst, d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
      for (int c = 0; c < 3; ++c) lo[c] = std::min(lo[c], d[c]), hi[c] = std::max(hi[c], d[c]);
    }
    rebuild = !list_.holds(worst, lo, hi, params.skin, params.flow_skin);
  }
  if (rebuild) rebuild_neighbours();
  evaluate_forces(true, true);
  kick_top_wall(0.5 * params.dt);
  sync_top_particles();
  time += params.dt;
  ++step_count;
}


}  // namespace percola
