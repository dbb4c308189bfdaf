#include "integrate/system.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.hpp"
#include "neighbour/neighbour_search.hpp"

namespace percola {

void PlaneContacts::resize(std::size_t n) {
  for (auto* v : {&bottom_x, &bottom_y, &bottom_z, &top_x, &top_y, &top_z, &top_fx, &top_fy, &top_fz})
    v->resize(n, 0.0);
  bottom_touching.resize(n, 0);
  top_touching.resize(n, 0);
}

void System::initialise(bool evaluate_forces) {
  laws_.assign(kNumKinds * kNumKinds, ContactLaw{});
  for (int a = 0; a < kNumKinds; ++a)
    for (int b = 0; b < kNumKinds; ++b)
      laws_[a * kNumKinds + b] = material.law(Kind(a), Kind(b));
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

void System::sync_top_particles() {
  auto& p = particles;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.kind_of(k) != Kind::TopWall) continue;
    p.vx[k] = top.vx;
    p.vy[k] = top.vy;
    p.vz[k] = top.vz;
    p.wx[k] = p.wy[k] = p.wz[k] = 0;
  }
}

void System::wrap_positions() {
  auto& p = particles;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const double sx = std::floor(p.x[k] / box.Lx);
    if (sx != 0) {
      p.x[k] -= sx * box.Lx;
      p.image_x[k] += int(sx);
      if (p.x[k] >= box.Lx) p.x[k] -= box.Lx, ++p.image_x[k];  // rounding at the edge
    }
    const double sz = std::floor(p.z[k] / box.Lz);
    if (sz != 0) {
      p.z[k] -= sz * box.Lz;
      p.image_z[k] += int(sz);
      if (p.z[k] >= box.Lz) p.z[k] -= box.Lz, ++p.image_z[k];
    }
  }
}

void System::build_from(const std::vector<double>& xb, const std::vector<double>& yb,
                        const std::vector<double>& zb) {
  NeighbourGeometry g{box.Lx, box.Lz, params.skin,
                      top.mass > 0 ? top.mass : std::numeric_limits<double>::infinity()};
  build_pair_list(xb, yb, zb, particles, g, pairs_);
  build_x_ = xb;
  build_y_ = yb;
  build_z_ = zb;
  ++stats.neighbour_builds;
}

namespace {
// Looks up the history of (a, b) among sorted entries; returns false if absent.
bool find_history(const std::vector<HistoryEntry>& sorted, std::uint64_t a, std::uint64_t b,
                  double xi[3]) {
  const bool flip = a > b;
  const std::uint64_t lo = flip ? b : a, hi = flip ? a : b;
  auto it = std::lower_bound(sorted.begin(), sorted.end(), HistoryEntry{lo, hi, {}},
                             [](const HistoryEntry& u, const HistoryEntry& v) {
                               return u.id_i != v.id_i ? u.id_i < v.id_i : u.id_j < v.id_j;
                             });
  if (it == sorted.end() || it->id_i != lo || it->id_j != hi) return false;
  const double s = flip ? -1.0 : 1.0;
  for (int c = 0; c < 3; ++c) xi[c] = s * it->xi[c];
  return true;
}

std::vector<HistoryEntry> canonical(std::vector<HistoryEntry> h) {
  for (auto& e : h)
    if (e.id_i > e.id_j) {
      std::swap(e.id_i, e.id_j);
      for (double& c : e.xi) c = -c;
    }
  std::sort(h.begin(), h.end(), [](const HistoryEntry& u, const HistoryEntry& v) {
    return u.id_i != v.id_i ? u.id_i < v.id_i : u.id_j < v.id_j;
  });
  return h;
}

void attach_histories(const Particles& p, PairTable& pairs, const std::vector<HistoryEntry>& sorted) {
  for (std::size_t q = 0; q < pairs.size(); ++q) {
    double xi[3];
    if (find_history(sorted, p.id[pairs.i[q]], p.id[pairs.j[q]], xi)) {
      pairs.xi_x[q] = xi[0];
      pairs.xi_y[q] = xi[1];
      pairs.xi_z[q] = xi[2];
      pairs.touching[q] = 1;
    }
  }
}
}  // namespace

std::vector<HistoryEntry> System::contact_histories() const {
  std::vector<HistoryEntry> h;
  const auto& p = particles;
  for (std::size_t q = 0; q < pairs_.size(); ++q)
    if (pairs_.touching[q])
      h.push_back({p.id[pairs_.i[q]], p.id[pairs_.j[q]], {pairs_.xi_x[q], pairs_.xi_y[q], pairs_.xi_z[q]}});
  for (std::size_t k = 0; k < p.size() && k < planes_.bottom_touching.size(); ++k) {
    if (planes_.bottom_touching[k])
      h.push_back({p.id[k], kBottomPlaneId, {planes_.bottom_x[k], planes_.bottom_y[k], planes_.bottom_z[k]}});
    if (planes_.top_touching[k])
      h.push_back({p.id[k], kTopPlaneId, {planes_.top_x[k], planes_.top_y[k], planes_.top_z[k]}});
  }
  return h;
}

void System::rebuild_neighbours() {
  // Histories travel by particle ids, so a rebuild never loses or mixes them up.
  std::vector<HistoryEntry> old;
  const auto& p = particles;
  for (std::size_t q = 0; q < pairs_.size(); ++q)
    if (pairs_.touching[q])
      old.push_back({p.id[pairs_.i[q]], p.id[pairs_.j[q]], {pairs_.xi_x[q], pairs_.xi_y[q], pairs_.xi_z[q]}});
  wrap_positions();
  build_from(particles.x, particles.y, particles.z);
  attach_histories(particles, pairs_, canonical(std::move(old)));
}

void System::restore_neighbour_state(std::vector<double> xb, std::vector<double> yb,
                                     std::vector<double> zb, const std::vector<HistoryEntry>& h) {
  laws_.assign(kNumKinds * kNumKinds, ContactLaw{});
  for (int a = 0; a < kNumKinds; ++a)
    for (int b = 0; b < kNumKinds; ++b) laws_[a * kNumKinds + b] = material.law(Kind(a), Kind(b));
  planes_.resize(particles.size());
  std::vector<HistoryEntry> pair_h;
  const auto index = particles.index_of_ids();
  for (const auto& e : h) {
    if (e.id_j == kBottomPlaneId || e.id_j == kTopPlaneId) {
      auto it = index.find(e.id_i);
      if (it == index.end()) throw Error("contact history names unknown particle id " + std::to_string(e.id_i));
      const std::size_t k = it->second;
      if (e.id_j == kBottomPlaneId) {
        planes_.bottom_x[k] = e.xi[0], planes_.bottom_y[k] = e.xi[1], planes_.bottom_z[k] = e.xi[2];
        planes_.bottom_touching[k] = 1;
      } else {
        planes_.top_x[k] = e.xi[0], planes_.top_y[k] = e.xi[1], planes_.top_z[k] = e.xi[2];
        planes_.top_touching[k] = 1;
      }
    } else {
      pair_h.push_back(e);
    }
  }
  build_from(xb, yb, zb);
  attach_histories(particles, pairs_, canonical(std::move(pair_h)));
}

void System::teleport(std::size_t k, double x, double y, double z, double vx, double vy, double vz) {
  auto& p = particles;
  p.x[k] = x, p.y[k] = y, p.z[k] = z;
  p.vx[k] = vx, p.vy[k] = vy, p.vz[k] = vz;
  p.wx[k] = p.wy[k] = p.wz[k] = 0;
  p.fx[k] = p.fy[k] = p.fz[k] = 0;
  p.tx[k] = p.ty[k] = p.tz[k] = 0;
  for (std::size_t q = 0; q < pairs_.size(); ++q)
    if (pairs_.i[q] == k || pairs_.j[q] == k) {
      pairs_.touching[q] = 0;
      pairs_.xi_x[q] = pairs_.xi_y[q] = pairs_.xi_z[q] = 0;
    }
  if (k < planes_.bottom_touching.size()) {
    planes_.bottom_touching[k] = planes_.top_touching[k] = 0;
    planes_.bottom_x[k] = planes_.bottom_y[k] = planes_.bottom_z[k] = 0;
    planes_.top_x[k] = planes_.top_y[k] = planes_.top_z[k] = 0;
  }
  rebuild_neighbours();
}

bool System::needs_rebuild() const {
  const auto& p = particles;
  const std::size_t n = p.size();
  if (build_x_.size() != n) return true;
  const double limit2 = 0.25 * params.skin * params.skin;
  double worst = 0;
#pragma omp parallel for num_threads(params.threads) schedule(static) reduction(max : worst)
  for (std::size_t k = 0; k < n; ++k) {
    const double dx = p.x[k] - build_x_[k], dy = p.y[k] - build_y_[k], dz = p.z[k] - build_z_[k];
    worst = std::max(worst, dx * dx + dy * dy + dz * dz);
  }
  return worst > limit2;
}

void System::compute_forces() {
  auto& p = particles;
  const std::size_t n = p.size();
  const double dt = params.dt;
  const Integrator scheme = params.integrator;
  const int threads = params.threads;
  auto& P = pairs_;
  const std::size_t npairs = P.size();
  double max_ratio = 0;

#pragma omp parallel num_threads(threads)
  {
#pragma omp for schedule(static) reduction(max : max_ratio)
    for (std::size_t q = 0; q < npairs; ++q) {
      const std::uint32_t a = P.i[q], b = P.j[q];
      const double dx = p.x[a] - p.x[b] + P.shift_x[q];
      const double dy = p.y[a] - p.y[b];
      const double dz = p.z[a] - p.z[b] + P.shift_z[q];
      const double reach = p.radius[a] + p.radius[b];
      const double r2 = dx * dx + dy * dy + dz * dz;
      if (r2 >= reach * reach) {
        P.touching[q] = 0;
        P.xi_x[q] = P.xi_y[q] = P.xi_z[q] = 0;
        P.f_x[q] = P.f_y[q] = P.f_z[q] = 0;
        P.c_x[q] = P.c_y[q] = P.c_z[q] = 0;
        continue;
      }
      const double dist = std::sqrt(r2);
      ContactInput c;
      c.normal = {dx / dist, dy / dist, dz / dist};
      c.overlap = reach - dist;
      c.velocity = {p.vx[a] - p.vx[b], p.vy[a] - p.vy[b], p.vz[a] - p.vz[b]};
      c.spin = {p.radius[a] * p.wx[a] + p.radius[b] * p.wx[b],
                p.radius[a] * p.wy[a] + p.radius[b] * p.wy[b],
                p.radius[a] * p.wz[a] + p.radius[b] * p.wz[b]};
      if (scheme == Integrator::Improved) {
        const double hx = dx - 0.5 * dt * c.velocity.x, hy = dy - 0.5 * dt * c.velocity.y,
                     hz = dz - 0.5 * dt * c.velocity.z;
        const double hl = std::sqrt(hx * hx + hy * hy + hz * hz);
        c.half_normal = {hx / hl, hy / hl, hz / hl};
      } else {
        c.half_normal = c.normal;
      }
      c.radius_star = P.radius_star[q];
      c.mass_star = P.mass_star[q];
      Vec3d xi{P.xi_x[q], P.xi_y[q], P.xi_z[q]};
      const ContactOutput out = hertz_mindlin(c, laws_[P.law[q]], dt, scheme, xi);
      P.xi_x[q] = xi.x, P.xi_y[q] = xi.y, P.xi_z[q] = xi.z;
      P.touching[q] = 1;
      P.f_x[q] = out.force.x, P.f_y[q] = out.force.y, P.f_z[q] = out.force.z;
      P.c_x[q] = out.normal_x_tangential.x, P.c_y[q] = out.normal_x_tangential.y,
      P.c_z[q] = out.normal_x_tangential.z;
      max_ratio = std::max(max_ratio, c.overlap / std::min(p.radius[a], p.radius[b]));
    }

    // Each particle adds its own pair slots in list order: deterministic for any
    // number of threads. Then planes, gravity and the stabilising force.
    const double g = params.gravity;
    const double kgd = params.kappa * params.gamma_dot;
    const double y_bottom = box.y_bottom;
    const ContactLaw* laws = laws_.data();
#pragma omp for schedule(static) reduction(max : max_ratio)
    for (std::size_t k = 0; k < n; ++k) {
      const Kind kind = p.kind_of(k);
      double fx = 0, fy = 0, fz = 0, tx = 0, ty = 0, tz = 0;
      const double r = p.radius[k];
      for (std::uint32_t e = P.offset[k]; e < P.offset[k + 1]; ++e) {
        const std::uint32_t code = P.gather[e];
        const std::uint32_t q = code >> 1;
        if (code & 1u) {
          fx -= P.f_x[q], fy -= P.f_y[q], fz -= P.f_z[q];
        } else {
          fx += P.f_x[q], fy += P.f_y[q], fz += P.f_z[q];
        }
        tx -= r * P.c_x[q], ty -= r * P.c_y[q], tz -= r * P.c_z[q];
      }
      if (is_integrated(kind)) {
        const double m = p.mass[k];
        // Bottom plane, normal +y.
        const double ob = r - (p.y[k] - y_bottom);
        if (ob > 0) {
          ContactInput c;
          c.normal = c.half_normal = {0, 1, 0};
          c.overlap = ob;
          c.velocity = {p.vx[k], p.vy[k], p.vz[k]};
          c.spin = {r * p.wx[k], r * p.wy[k], r * p.wz[k]};
          c.radius_star = r;
          c.mass_star = m;
          Vec3d xi{planes_.bottom_x[k], planes_.bottom_y[k], planes_.bottom_z[k]};
          const auto out = hertz_mindlin(c, laws[int(kind) * kNumKinds + int(Kind::BottomWall)],
                                         dt, scheme, xi);
          planes_.bottom_x[k] = xi.x, planes_.bottom_y[k] = xi.y, planes_.bottom_z[k] = xi.z;
          planes_.bottom_touching[k] = 1;
          fx += out.force.x, fy += out.force.y, fz += out.force.z;
          tx -= r * out.normal_x_tangential.x, ty -= r * out.normal_x_tangential.y,
              tz -= r * out.normal_x_tangential.z;
          max_ratio = std::max(max_ratio, ob / r);
        } else if (planes_.bottom_touching[k]) {
          planes_.bottom_touching[k] = 0;
          planes_.bottom_x[k] = planes_.bottom_y[k] = planes_.bottom_z[k] = 0;
        }
        // Top plane, normal -y; it moves with the rigid body.
        const double ot = r - (top.y - p.y[k]);
        if (ot > 0) {
          ContactInput c;
          c.normal = c.half_normal = {0, -1, 0};
          c.overlap = ot;
          c.velocity = {p.vx[k] - top.vx, p.vy[k] - top.vy, p.vz[k] - top.vz};
          c.spin = {r * p.wx[k], r * p.wy[k], r * p.wz[k]};
          c.radius_star = r;
          c.mass_star = top.mass > 0 ? effective_mass(m, top.mass) : m;
          Vec3d xi{planes_.top_x[k], planes_.top_y[k], planes_.top_z[k]};
          const auto out =
              hertz_mindlin(c, laws[int(kind) * kNumKinds + int(Kind::TopWall)], dt, scheme, xi);
          planes_.top_x[k] = xi.x, planes_.top_y[k] = xi.y, planes_.top_z[k] = xi.z;
          planes_.top_touching[k] = 1;
          fx += out.force.x, fy += out.force.y, fz += out.force.z;
          tx -= r * out.normal_x_tangential.x, ty -= r * out.normal_x_tangential.y,
              tz -= r * out.normal_x_tangential.z;
          planes_.top_fx[k] = -out.force.x, planes_.top_fy[k] = -out.force.y,
          planes_.top_fz[k] = -out.force.z;
          max_ratio = std::max(max_ratio, ot / r);
        } else {
          if (planes_.top_touching[k]) {
            planes_.top_touching[k] = 0;
            planes_.top_x[k] = planes_.top_y[k] = planes_.top_z[k] = 0;
          }
          planes_.top_fx[k] = planes_.top_fy[k] = planes_.top_fz[k] = 0;
        }
        fy -= m * g;
        // SPEC section 2: F_x = kappa gamma_dot m (gamma_dot (y - y_bottom) - v_x), bed only.
        if (kind == Kind::Bed && kgd != 0)
          fx += kgd * m * (params.gamma_dot * (p.y[k] - y_bottom) - p.vx[k]);
      }
      p.fx[k] = fx, p.fy[k] = fy, p.fz[k] = fz;
      p.tx[k] = tx, p.ty[k] = ty, p.tz[k] = tz;
    }
  }

  // The rigid top wall: its particles' contact forces and the top plane's reactions,
  // summed in index order.
  double bx = 0, by = 0, bz = 0;
  for (std::size_t k = 0; k < n; ++k) {
    if (p.kind_of(k) == Kind::TopWall) {
      bx += p.fx[k], by += p.fy[k], bz += p.fz[k];
    } else if (is_integrated(p.kind_of(k))) {
      bx += planes_.top_fx[k], by += planes_.top_fy[k], bz += planes_.top_fz[k];
    }
  }
  top.contact_fx = bx, top.contact_fy = by, top.contact_fz = bz;
  stats.last_max_overlap_ratio = max_ratio;
  stats.max_overlap_ratio = std::max(stats.max_overlap_ratio, max_ratio);
}

void System::step() {
  auto& p = particles;
  const std::size_t n = p.size();
  const double dt = params.dt, half = 0.5 * dt;

  // Half kick of the integrated particles and the top wall (free in y and z), then
  // (first half only) the drift.
  auto half_kick = [&](bool drift) {
#pragma omp parallel for num_threads(params.threads) schedule(static)
    for (std::size_t k = 0; k < n; ++k) {
      if (!is_integrated(p.kind_of(k))) continue;
      const double im = half / p.mass[k];
      const double ii = half / p.inertia(k);
      p.vx[k] += p.fx[k] * im, p.vy[k] += p.fy[k] * im, p.vz[k] += p.fz[k] * im;
      p.wx[k] += p.tx[k] * ii, p.wy[k] += p.ty[k] * ii, p.wz[k] += p.tz[k] * ii;
      if (drift) p.x[k] += p.vx[k] * dt, p.y[k] += p.vy[k] * dt, p.z[k] += p.vz[k] * dt;
    }
    if (top.mass > 0) {
      const double g = params.gravity;
      if (top.free_y) top.vy += (top.contact_fy - top.mass * g - top.applied_force) / top.mass * half;
      if (top.free_z) top.vz += top.contact_fz / top.mass * half;
    }
  };
  half_kick(true);

  // The top wall's x velocity is prescribed.
  switch (top.drive) {
    case WallDrive::Shear: top.vx = params.gamma_dot * gap(); break;
    case WallDrive::ConstantSpeed: top.vx = top.drive_speed; break;
    case WallDrive::Fixed: top.vx = 0; break;
  }
  top.y += top.vy * dt;
  top.x_offset += top.vx * dt;
  top.z_offset += top.vz * dt;
  for (std::size_t k = 0; k < n; ++k) {
    if (p.kind_of(k) != Kind::TopWall) continue;
    p.x[k] += top.vx * dt, p.y[k] += top.vy * dt, p.z[k] += top.vz * dt;
  }
  sync_top_particles();

  if (needs_rebuild()) rebuild_neighbours();
  compute_forces();
  half_kick(false);
  sync_top_particles();
  time += dt;
  ++step_count;
}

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
  // Elastic energy of the Hertz springs, (8/15) Y* sqrt(R*) delta^(5/2), and of the
  // tangential springs, k_t |xi|^2 / 2.
  auto spring = [](const ContactLaw& L, double rstar, double ov, double xi2) {
    const double s = std::sqrt(rstar * ov);
    return (8.0 / 15.0) * L.youngs_star * s * ov * ov + 0.5 * 8.0 * L.shear_star * s * xi2;
  };
  for (std::size_t q = 0; q < pairs_.size(); ++q) {
    const auto a = pairs_.i[q], b = pairs_.j[q];
    const double dx = p.x[a] - p.x[b] + pairs_.shift_x[q], dy = p.y[a] - p.y[b],
                 dz = p.z[a] - p.z[b] + pairs_.shift_z[q];
    const double ov = p.radius[a] + p.radius[b] - std::sqrt(dx * dx + dy * dy + dz * dz);
    if (ov > 0) {
      const double xi2 = pairs_.xi_x[q] * pairs_.xi_x[q] + pairs_.xi_y[q] * pairs_.xi_y[q] +
                         pairs_.xi_z[q] * pairs_.xi_z[q];
      e += spring(laws_[pairs_.law[q]], pairs_.radius_star[q], ov, xi2);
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
