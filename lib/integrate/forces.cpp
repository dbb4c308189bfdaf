#include <omp.h>

#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "integrate/pair_kernel.hpp"
#include "integrate/profile_control.hpp"
#include "integrate/system.hpp"
#include "integrate/verlet.hpp"

namespace percola {

using kernel::kPairSign;
using kernel::pair_forces;

void System::compute_forces() { evaluate_forces(false, true); }

void System::size_packed_storage() {
  const std::size_t nslots = list_.pairs().order.size();
  if (packed_position_.size() != nslots + 2) {
    packed_position_.resize(nslots + 2);
    packed_motion_.resize(nslots + 2);
    packed_position_[nslots] = {1.0, 0.0, 0.0, 0.0};  // the padding pair: 1 m apart
    packed_position_[nslots + 1] = {0.0, 0.0, 0.0, 0.0};
  }
}

void System::prepare_forces() {
  const std::size_t n = particles.size(), nslots = list_.pairs().order.size();
  if (nslots != n)
    throw Error("the neighbour list is out of date: " + std::to_string(n) + " particles, " +
                std::to_string(nslots) + " in the list (call initialise() after adding particles)");
  size_packed_storage();
  // Each thread sums the pair forces of the slots it owns as it computes them; the other
  // slots' terms are written per pair and added by the gather (the same sums, bit for bit,
  // for any number of threads).
  if (slot_sums_.size() != nslots + 2) slot_sums_.assign(nslots + 2, SlotSum{});
  if (params.threads > 1) partition_for_threads(params.threads);
  top_plane_touched_.value.store(false, std::memory_order_relaxed);
}

void System::forces_in_region(bool kick, bool pack, double& max_pair_ratio, double& max_ratio) {
  auto& p = particles;
  const double dt = params.dt;
  const Integrator scheme = params.integrator;
  const int threads = params.threads;
  const double half = 0.5 * dt;
  auto& P = list_.pairs();
  const std::size_t npairs = P.size();
  const std::size_t nslots = P.order.size();
  SlotSum* const sums = slot_sums_.data();
  const bool shared = threads > 1;  // slots owned by several threads (partition_for_threads())
  const std::uint32_t* const tail = slot_tail_.data();
  // Contiguous ranges: each thread packs, computes and gathers about the same region of the
  // bed (cell order), so its data stay in its own core's cache. No result depends on which
  // thread computes what.
  const std::size_t T = std::size_t(omp_get_num_threads()), t = std::size_t(omp_get_thread_num());
  // The planned ranges; should OpenMP give another number of threads, even ones, and
  // every slot's terms then go through the gather.
  const bool planned = T == std::size_t(threads);
  const bool owned = planned;  // the running sums follow the owners of these ranges
  const std::size_t q0 = planned && T > 1 ? pair_bounds_[t] : npairs * t / T;
  const std::size_t q1 = planned && T > 1 ? pair_bounds_[t + 1] : npairs * (t + 1) / T;
  const std::size_t s0 = planned && T > 1 ? slot_bounds_[t] : nslots * t / T;
  const std::size_t s1 = planned && T > 1 ? slot_bounds_[t + 1] : nslots * (t + 1) / T;
  const double t_start = T > 1 ? omp_get_wtime() : 0.0;
  if (pack) {
    for (std::size_t s = s0; s < s1; ++s) {
      const std::uint32_t k = P.order[s];
      packed_position_[s] = {p.x[k], p.y[k], p.z[k], p.radius[k]};
      packed_motion_[s] = {p.vx[k], p.vy[k], p.vz[k], 0.0, p.wx[k], p.wy[k], p.wz[k], 0.0};
    }
#pragma omp barrier
  }
  const double t_pairs = T > 1 ? omp_get_wtime() : 0.0;
  {
    // Pair forces: each thread a contiguous range of pairs (each pair is independent).
    const auto dummy = std::uint32_t(nslots);
    SlotSum* const own_sums = owned ? sums : nullptr;
    const auto* pos = packed_position_.data();
    const auto* mot = packed_motion_.data();
    const auto* laws = pair_laws_.data();
    const std::uint8_t* owned = pair_owned_.data();
    if (scheme == Integrator::Improved && shared)
      pair_forces<true, true>(P, pos, mot, dummy, laws, dt, q0, q1, max_pair_ratio, own_sums, owned);
    else if (scheme == Integrator::Improved)
      pair_forces<true, false>(P, pos, mot, dummy, laws, dt, q0, q1, max_pair_ratio, own_sums, owned);
    else if (shared)
      pair_forces<false, true>(P, pos, mot, dummy, laws, dt, q0, q1, max_pair_ratio, own_sums, owned);
    else
      pair_forces<false, false>(P, pos, mot, dummy, laws, dt, q0, q1, max_pair_ratio, own_sums, owned);
  }
  const double t_pairs_end = T > 1 ? omp_get_wtime() : 0.0;
#pragma omp barrier
  const double t_gather = T > 1 ? omp_get_wtime() : 0.0;

  // Each particle's sum of its pair terms, in list order: its owner's running sum, then
  // the later threads' terms. Then planes, gravity and the stabilising force.
  const double g = params.gravity;
  const double y_bottom = box.y_bottom;
  const ControlField control = control_field();
  const bool controlled = control.active();
  const LawFactors* laws = pair_laws_.data();
  // Particles in cell order (neighbours' pair slots lie close together); a particle's
  // sum does not depend on the order in which particles are visited.
  for (std::size_t s = s0; s < s1; ++s) {
    const std::size_t k = P.order[s];
    const Kind kind = p.kind_of(k);
    double fx = 0, fy = 0, fz = 0, tx = 0, ty = 0, tz = 0;
    const double r = p.radius[k];
    std::uint32_t e0 = P.offset[k];
    if (owned) {
      SlotSum& S = sums[s];
      fx = S.fx, fy = S.fy, fz = S.fz, tx = S.tx, ty = S.ty, tz = S.tz;
      S = SlotSum{};  // ready for the next evaluation
      e0 = shared ? tail[s] : P.offset[k + 1];
    }
    for (std::uint32_t e = e0; e < P.offset[k + 1]; ++e) {
      const std::uint32_t code = P.gather[e];
      // Pairs out of contact add zeros, which change no sum: left out, as the running
      // sums leave them out.
      if (!P.touching[code >> 1]) continue;
      const PairForce& F = P.force[code >> 1];
      // j gets the opposite force: adding -F is subtracting F, exactly; the sign from a
      // table, since a branch on it would be mispredicted half the time.
      const double sign = kPairSign[code & 1u];
      fx = std::fma(sign, F.fx, fx), fy = std::fma(sign, F.fy, fy), fz = std::fma(sign, F.fz, fz);
      tx = std::fma(-r, F.cx, tx), ty = std::fma(-r, F.cy, ty), tz = std::fma(-r, F.cz, tz);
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
        top_plane_touched_.value.store(true, std::memory_order_relaxed);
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
      // docs/model.md, "Profile control": the drag or the layer's acceleration, bed only.
      if (kind == Kind::Bed && controlled) fx = control.add_force_x(fx, m, p.y[k], p.vx[k]);
    }
    p.fx[k] = fx, p.fy[k] = fy, p.fz[k] = fz;
    p.tx[k] = tx, p.ty[k] = ty, p.tz[k] = tz;
    // The second half kick of the step (the post-force half of velocity Verlet).
    if (kick && is_integrated(kind)) verlet::half_kick(p, k, half, fx, fy, fz, tx, ty, tz);
  }
  if (planned && T > 1) {
    ThreadTimes& times = thread_times_[t];
    times.pairs += t_pairs_end - t_pairs;
    times.slots += (t_pairs - t_start) + (omp_get_wtime() - t_gather);
  }
}

void System::finish_forces(double max_ratio) {
  sum_top_wall_reaction();
  stats.last_max_overlap_ratio = max_ratio;
  stats.max_overlap_ratio = std::max(stats.max_overlap_ratio, max_ratio);
}

void System::evaluate_forces(bool kick, bool pack) {
  prepare_forces();
  double max_ratio = 0, max_pair_ratio = 0;
#pragma omp parallel num_threads(params.threads) reduction(max : max_pair_ratio, max_ratio)
  forces_in_region(kick, pack, max_pair_ratio, max_ratio);
  finish_forces(std::max(max_ratio, max_pair_ratio));
}

}  // namespace percola
