// The sub-cycled two-way coupling (docs/model.md, "Fines"; tracer.hpp, TracerFines::subcycle):
// impulse multiple time stepping. Over one bed step dt the System has given every bed
// particle half a kick from its bed-bed (slow) force and drifted it (System::begin_step); the
// bed particles in the fines' neighbour lists, their partners, are put back where the step
// started and, with the fines, sub-stepped n times by velocity Verlet at h = dt / n under the
// fine-bed (fast) forces, which act on both sides; then the System evaluates the slow forces
// at the new positions and gives the second half kick (System::end_step). Every other bed
// particle's drift is the partners' path without fast forces, so the step is the impulse
// (r-RESPA) splitting: second order, symplectic for conservative forces, and exactly
// momentum-conserving (every fast force has its reaction in the same sub-step).
//
// The wall particles are moved by the walls: a bottom-wall particle is fixed (infinitely
// heavy), a top-wall particle moves with the rigid top wall, linearly through the step, and
// its reactions, with the top plane's, kick the top wall body (free in y and z). The fast
// force on a partner at a step's start is the sum of its contacts' reactions at the last
// sub-step, stored with the contacts (a re-inserted fine takes its reactions with it).
#include <cmath>
#include <limits>

#include "core/error.hpp"
#include "io/format.hpp"
#include "percolation/tracer.hpp"

namespace percola::percolation {
namespace {
inline double norm2(double a, double b, double c) { return a * a + b * b + c * c; }
}  // namespace

double TracerFines::coupled_force(std::size_t k, const System& s, const BedStepStart& start,
                                  const StepKinematics& kin, double frac) {
  const auto& p = s.particles;
  const double h = fine_dt_;
  const Integrator scheme = s.params.integrator;
  const double r = radius[k], m = mass[k];
  const double top_mass = s.top.mass > 0 ? s.top.mass : std::numeric_limits<double>::infinity();
  double Fx = 0, Fy = 0, Fz = 0, Tx = 0, Ty = 0, Tz = 0;
  double max_ratio = 0;
  auto apply = [&](ContactInput& c, const LawFactors& law, Vec3d& xi) {
    const ContactOutput out = hertz_mindlin(c, law, h, scheme, xi);
    Fx += out.force.x, Fy += out.force.y, Fz += out.force.z;
    Tx -= r * out.normal_x_tangential.x, Ty -= r * out.normal_x_tangential.y, Tz -= r * out.normal_x_tangential.z;
    max_ratio = std::max(max_ratio, c.overlap / r);
    return out;
  };

  for (auto& nb : neighbours[k]) {
    const std::uint32_t b = nb.bed;
    const Kind kind = p.kind_of(b);
    // A partner where it is now; a wall particle on its wall's straight path through the step
    // (no wrap happens inside a step: the image counters are the step start's).
    const bool partner = kind == Kind::Bed;
    const double bx = partner ? p.x[b] : start.x[b] + frac * (p.x[b] - start.x[b]);
    const double by = partner ? p.y[b] : start.y[b] + frac * (p.y[b] - start.y[b]);
    const double bz = partner ? p.z[b] : start.z[b] + frac * (p.z[b] - start.z[b]);
    const double rx = (x[k] - bx) + kin.Lx * double(image_x[k] - p.image_x[b] - nb.period_x);
    const double ry = y[k] - by;
    const double rz = (z[k] - bz) + kin.Lz * double(image_z[k] - p.image_z[b] - nb.period_z);
    const double rb = p.radius[b], reach = r + rb;
    const double r2 = norm2(rx, ry, rz);
    if (r2 >= reach * reach) {
      nb.touching = false;
      nb.tangential_history = {};
      nb.reaction_force = nb.reaction_torque = {};
      continue;
    }
    const double dist = std::sqrt(r2);
    ContactInput c;
    c.normal = {rx / dist, ry / dist, rz / dist};
    c.overlap = reach - dist;
    // Half-step velocities on both sides (the sub-step's middle), as the System's pairs.
    c.velocity = {vx[k] - p.vx[b], vy[k] - p.vy[b], vz[k] - p.vz[b]};
    c.spin = {r * wx[k] + rb * p.wx[b], r * wy[k] + rb * p.wy[b], r * wz[k] + rb * p.wz[b]};
    if (scheme == Integrator::Improved) {
      const double hx = rx - 0.5 * h * c.velocity.x, hy = ry - 0.5 * h * c.velocity.y, hz = rz - 0.5 * h * c.velocity.z;
      const double hl = std::sqrt(norm2(hx, hy, hz));
      c.half_normal = {hx / hl, hy / hl, hz / hl};
    } else {
      c.half_normal = c.normal;
    }
    c.radius_star = r * rb / (r + rb);
    c.mass_star = effective_mass(m, contact_mass(kind, p.mass[b], top_mass));
    nb.touching = true;
    const ContactOutput out = apply(c, laws_[p.kind[b]], nb.tangential_history);
    // On the bed particle: the opposite force, and the torque -r_b (n x F_t).
    nb.reaction_force = {-out.force.x, -out.force.y, -out.force.z};
    nb.reaction_torque = {-rb * out.normal_x_tangential.x, -rb * out.normal_x_tangential.y,
                          -rb * out.normal_x_tangential.z};
  }

  // Bottom plane, normal +y, fixed.
  const double ob = r - (y[k] - s.box.y_bottom);
  if (ob > 0) {
    ContactInput c;
    c.normal = c.half_normal = {0, 1, 0};
    c.overlap = ob;
    c.velocity = {vx[k], vy[k], vz[k]};
    c.spin = {r * wx[k], r * wy[k], r * wz[k]};
    c.radius_star = r;
    c.mass_star = m;
    bottom_plane[k].touching = true;
    apply(c, laws_[int(Kind::BottomWall)], bottom_plane[k].tangential_history);
  } else if (bottom_plane[k].touching) {
    bottom_plane[k] = {};
  }
  // Top plane, normal -y, on the top wall's straight path through the step.
  const auto& t = s.top;
  const double y_top = start.top_y + frac * (t.y - start.top_y);
  const double ot = r - (y_top - y[k]);
  if (ot > 0) {
    ContactInput c;
    c.normal = c.half_normal = {0, -1, 0};
    c.overlap = ot;
    c.velocity = {vx[k] - t.vx, vy[k] - t.vy, vz[k] - t.vz};
    c.spin = {r * wx[k], r * wy[k], r * wz[k]};
    c.radius_star = r;
    c.mass_star = effective_mass(m, top_mass);
    top_plane[k].touching = true;
    const ContactOutput out = apply(c, laws_[int(Kind::TopWall)], top_plane[k].tangential_history);
    top_plane[k].reaction_force = {-out.force.x, -out.force.y, -out.force.z};
  } else if (top_plane[k].touching) {
    top_plane[k] = {};
  }

  fx[k] = Fx, fy[k] = Fy - m * s.params.gravity, fz[k] = Fz;
  tx[k] = Tx, ty[k] = Ty, tz[k] = Tz;
  return max_ratio;
}

void TracerFines::subcycle(System& s, const BedStepStart& start) {
  if (size() == 0) return;
  auto& p = s.particles;
  const std::size_t N = p.size();
  if (start.x.size() != N) throw Error("sub-cycled fines: the bed step's start does not match the System");
  if (s.step_count != start.step)
    throw Error("sub-cycled fines: subcycle() must come between the System's begin_step() and end_step()");
  StepKinematics kin;
  kin.dt = s.params.dt;
  kin.Lx = s.box.Lx;
  kin.Lz = s.box.Lz;
  if (std::abs(fine_dt_ * double(substeps_) - kin.dt) > 1e-12 * kin.dt)
    throw Error("sub-cycled fines: the bed timestep changed since the fines were configured");
  coupled_ = true;

  // The lists hold through the whole step, as the tracer's: they are rebuilt (the bed where
  // its slow drift ends, the fines where they start) when a fine's drift plus the bound on
  // the bed's path would use half the skin. The partners' fast motion inside one step is
  // far below the skin's other half (a fine's momentum over a partner R^3 times heavier).
  bool rebuild = rebuild_pending_ || bed_ref_x_.size() != N;
  double bound = 0;
  if (!rebuild) {
    bound = bed_path_bound(s, start);
    for (std::size_t k = 0; k < size() && !rebuild; ++k) {
      const double d = std::sqrt(norm2(x[k] + kin.Lx * image_x[k] - ref_x_[k], y[k] - ref_y_[k],
                                       z[k] + kin.Lz * image_z[k] - ref_z_[k]));
      rebuild = d + bound >= 0.5 * skin_;
    }
  }
  if (rebuild) {
    rebuild_pending_ = false;
    build_lists(s);
    bound = bed_path_bound(s, start);
  }
  if (bound >= 0.5 * skin_)
    throw Error("sub-cycled fines: bed particles move " + io::number(bound) +
                " m in one bed step, more than half the fines' neighbour skin; raise --fine-skin");

  // The partners: the bed particles in the fines' lists, in the order first met.
  for (std::uint32_t b : partners_) partner_slot_[b] = -1;  // only the last step's are set
  partner_slot_.resize(N, -1);
  partners_.clear();
  for (std::size_t k = 0; k < size(); ++k)
    for (const auto& nb : neighbours[k])
      if (p.kind_of(nb.bed) == Kind::Bed && partner_slot_[nb.bed] < 0) {
        partner_slot_[nb.bed] = std::int32_t(partners_.size());
        partners_.push_back(nb.bed);
      }
  for (auto* v : {&pfx_, &pfy_, &pfz_, &ptx_, &pty_, &ptz_}) v->assign(partners_.size(), 0.0);
  // The fast forces on the partners and the top wall body: the sums of the reactions stored
  // with the contacts (at the step's start, the last sub-step's).
  double top_fy = 0, top_fz = 0;
  auto gather = [&] {
    for (auto* v : {&pfx_, &pfy_, &pfz_, &ptx_, &pty_, &ptz_}) std::fill(v->begin(), v->end(), 0.0);
    top_fy = top_fz = 0;
    for (std::size_t k = 0; k < size(); ++k) {
      for (const auto& nb : neighbours[k]) {
        const Kind kind = p.kind_of(nb.bed);
        if (kind == Kind::TopWall) top_fy += nb.reaction_force.y, top_fz += nb.reaction_force.z;
        if (kind != Kind::Bed) continue;
        const auto q = std::size_t(partner_slot_[nb.bed]);
        pfx_[q] += nb.reaction_force.x, pfy_[q] += nb.reaction_force.y, pfz_[q] += nb.reaction_force.z;
        ptx_[q] += nb.reaction_torque.x, pty_[q] += nb.reaction_torque.y, ptz_[q] += nb.reaction_torque.z;
      }
      top_fy += top_plane[k].reaction_force.y, top_fz += top_plane[k].reaction_force.z;
    }
  };
  gather();
  // The partners go back to the step's start; their velocities keep the slow half kick.
  for (std::uint32_t b : partners_) {
    if (p.image_x[b] != start.image_x[b] || p.image_z[b] != start.image_z[b])
      throw Error("internal: a particle was wrapped inside a bed step");
    p.x[b] = start.x[b], p.y[b] = start.y[b], p.z[b] = start.z[b];
  }
  auto& top = s.top;
  const double top_inverse_mass = top.mass > 0 ? 1.0 / top.mass : 0.0;
  const bool top_y_free = top.free_y && top.mass > 0, top_z_free = top.free_z && top.mass > 0;

  const double h = fine_dt_, half = 0.5 * h, n = double(substeps_);
  auto kick = [&] {
    for (std::size_t k = 0; k < size(); ++k) {
      const double im = half / mass[k], ii = half / (0.4 * mass[k] * radius[k] * radius[k]);
      vx[k] += fx[k] * im, vy[k] += fy[k] * im, vz[k] += fz[k] * im;
      wx[k] += tx[k] * ii, wy[k] += ty[k] * ii, wz[k] += tz[k] * ii;
    }
    for (std::size_t q = 0; q < partners_.size(); ++q) {
      const std::uint32_t b = partners_[q];
      const double im = half / p.mass[b], ii = half / (0.4 * p.mass[b] * p.radius[b] * p.radius[b]);
      p.vx[b] += pfx_[q] * im, p.vy[b] += pfy_[q] * im, p.vz[b] += pfz_[q] * im;
      p.wx[b] += ptx_[q] * ii, p.wy[b] += pty_[q] * ii, p.wz[b] += ptz_[q] * ii;
    }
    if (top_y_free) top.vy += top_fy * half * top_inverse_mass;
    if (top_z_free) top.vz += top_fz * half * top_inverse_mass;
  };
  double max_ratio = 0;
  for (std::int64_t j = 0; j < substeps_; ++j) {
    kick();
    for (std::size_t k = 0; k < size(); ++k) {
      x[k] += vx[k] * h, y[k] += vy[k] * h, z[k] += vz[k] * h;
      const double d = std::sqrt(norm2(x[k] + kin.Lx * image_x[k] - ref_x_[k], y[k] - ref_y_[k],
                                       z[k] + kin.Lz * image_z[k] - ref_z_[k]));
      if (d + bound >= skin_)
        throw Error("sub-cycled fines: a fine moved " + io::number(d) +
                    " m from its neighbour list's reference inside one bed step; raise --fine-skin");
    }
    for (std::uint32_t b : partners_) p.x[b] += p.vx[b] * h, p.y[b] += p.vy[b] * h, p.z[b] += p.vz[b] * h;
    const double frac = double(j + 1) / n;
    for (std::size_t k = 0; k < size(); ++k) max_ratio = std::max(max_ratio, coupled_force(k, s, start, kin, frac));
    gather();
    kick();
  }
  stats_.max_overlap_ratio = std::max(stats_.max_overlap_ratio, max_ratio);
  for (std::size_t k = 0; k < size(); ++k)
    if (!std::isfinite(x[k] + y[k] + z[k] + vx[k] + vy[k] + vz[k]))
      throw Error("sub-cycled fines: a fine's state became non-finite (timestep too large?)");
}

}  // namespace percola::percolation
