#include "integrate/system.hpp"

namespace percola {

// docs/model.md, "Scene and walls": the rigid top wall, free in y and z under the bed's
// contact forces, its weight and the applied load, with a prescribed x velocity; its
// particles move with it.

void System::kick_top_wall(double half) {
  if (top.mass <= 0) return;
  const double g = params.gravity;
  if (top.free_y) top.vy += (top.contact_fy - top.mass * g - top.applied_force) / top.mass * half;
  if (top.free_z) top.vz += top.contact_fz / top.mass * half;
}

void System::drive_top_wall() {
  switch (top.drive) {
    case WallDrive::Shear: top.vx = params.gamma_dot * gap(); break;
    case WallDrive::ConstantSpeed: top.vx = top.drive_speed; break;
    case WallDrive::Fixed: top.vx = 0; break;
  }
}

void System::sync_top_particles() {
  auto& p = particles;
  const bool listed = list_.built_for(p.size());  // its top members are these particles'
  const std::size_t count = listed ? list_.top_members().size() : p.size();
  for (std::size_t e = 0; e < count; ++e) {
    const std::size_t k = listed ? list_.top_members()[e] : e;
    if (p.kind_of(k) != Kind::TopWall) continue;
    p.vx[k] = top.vx;
    p.vy[k] = top.vy;
    p.vz[k] = top.vz;
    p.wx[k] = p.wy[k] = p.wz[k] = 0;
  }
}

void System::sum_top_wall_reaction() {
  auto& p = particles;
  const std::size_t n = p.size();
  // The rigid top wall: its particles' contact forces and the top plane's reactions,
  // summed in index order. Without a particle on the top plane its reactions are +0,
  // which change no sum here (one that starts at +0 and adds no -0 never is -0), so
  // then only the wall's particles are visited.
  double bx = 0, by = 0, bz = 0;
  const bool listed = list_.built_for(n) && !top_plane_touched_.value.load(std::memory_order_relaxed);
  const std::size_t count = listed ? list_.top_members().size() : n;
  for (std::size_t e = 0; e < count; ++e) {
    const std::size_t k = listed ? list_.top_members()[e] : e;
    if (p.kind_of(k) == Kind::TopWall) {
      bx += p.fx[k], by += p.fy[k], bz += p.fz[k];
    } else if (is_integrated(p.kind_of(k))) {
      bx += planes_.top_fx[k], by += planes_.top_fy[k], bz += planes_.top_fz[k];
    }
  }
  top.contact_fx = bx, top.contact_fy = by, top.contact_fz = bz;
}

}  // namespace percola
