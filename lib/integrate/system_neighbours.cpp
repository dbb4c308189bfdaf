// The System's side of its Verlet list (integrate/verlet_list.hpp): the periodic wrap
// before a rebuild, the id-keyed histories of pairs and planes for checkpoints, the
// restore of a checkpoint's list, and the re-insertion of a particle elsewhere.
#include <cmath>
#include <limits>

#include "core/error.hpp"
#include "integrate/system.hpp"

namespace percola {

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

NeighbourGeometry System::neighbour_geometry() const {
  return {box.Lx, box.Lz, params.skin, top.mass > 0 ? top.mass : std::numeric_limits<double>::infinity()};
}

void System::rebuild_neighbours() {
  // Histories travel with the particles, so a rebuild never loses or mixes them up.
  wrap_positions();
  list_.rebuild(particles, neighbour_geometry(), params.threads, box.y_bottom, top.y);
  ++stats.neighbour_builds;
}

std::vector<HistoryEntry> System::contact_histories() const {
  std::vector<HistoryEntry> h;
  const auto& p = particles;
  list_.append_histories(p, h);
  for (std::size_t k = 0; k < p.size() && k < planes_.bottom_touching.size(); ++k) {
    if (planes_.bottom_touching[k])
      h.push_back({p.id[k], kBottomPlaneId, {planes_.bottom_x[k], planes_.bottom_y[k], planes_.bottom_z[k]}});
    if (planes_.top_touching[k])
      h.push_back({p.id[k], kTopPlaneId, {planes_.top_x[k], planes_.top_y[k], planes_.top_z[k]}});
  }
  return h;
}

void System::restore_neighbour_state(std::vector<double> xb, std::vector<double> yb,
                                     std::vector<double> zb, const std::vector<HistoryEntry>& h,
                                     double affine_strain) {
  derive_laws();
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
  list_.restore(xb, yb, zb, particles, neighbour_geometry(), params.threads, box.y_bottom, top.y, pair_h,
                affine_strain);
  ++stats.neighbour_builds;
}

void System::teleport(std::size_t k, double x, double y, double z, double vx, double vy, double vz) {
  auto& p = particles;
  p.x[k] = x, p.y[k] = y, p.z[k] = z;
  p.vx[k] = vx, p.vy[k] = vy, p.vz[k] = vz;
  p.wx[k] = p.wy[k] = p.wz[k] = 0;
  p.fx[k] = p.fy[k] = p.fz[k] = 0;
  p.tx[k] = p.ty[k] = p.tz[k] = 0;
  list_.forget(k);
  if (k < planes_.bottom_touching.size()) {
    planes_.bottom_touching[k] = planes_.top_touching[k] = 0;
    planes_.bottom_x[k] = planes_.bottom_y[k] = planes_.bottom_z[k] = 0;
    planes_.top_x[k] = planes_.top_y[k] = planes_.top_z[k] = 0;
  }
  rebuild_neighbours();
}

}  // namespace percola
