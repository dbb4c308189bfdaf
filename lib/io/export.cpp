#include "io/export.hpp"

#include <algorithm>
#include <cstdio>
#include <sstream>

#include "core/error.hpp"
#include "io/format.hpp"
#include "io/hdf5_file.hpp"

namespace percola::io {

ParticleFrame read_particle_frame(const std::string& h5_path) {
  const auto f = h5::File::open(h5_path);
  if (!f.exists("/particles/position")) throw Error(h5_path + ": no /particles (not a file of particles)");
  ParticleFrame p;
  p.position = f.read_doubles("/particles/position");
  p.velocity = f.read_doubles("/particles/velocity");
  p.angular_velocity = f.read_doubles("/particles/angular_velocity");
  p.radius = f.read_doubles("/particles/radius");
  p.mass = f.read_doubles("/particles/mass");
  p.id = f.read_uint64("/particles/id");
  p.kind = f.read_int32("/particles/kind");
  const std::size_t n = p.radius.size();
  if (p.position.size() != 3 * n || p.velocity.size() != 3 * n || p.angular_velocity.size() != 3 * n ||
      p.mass.size() != n || p.id.size() != n || p.kind.size() != n)
    throw Error(h5_path + ": the /particles datasets disagree in length");
  if (f.exists("/tracer/position")) {
    const auto pos = f.read_doubles("/tracer/position"), vel = f.read_doubles("/tracer/velocity"),
               ang = f.read_doubles("/tracer/angular_velocity"), rad = f.read_doubles("/tracer/radius"),
               mass = f.read_doubles("/tracer/mass");
    if (pos.size() != 3 * rad.size() || vel.size() != pos.size() || ang.size() != pos.size() ||
        mass.size() != rad.size())
      throw Error(h5_path + ": the /tracer datasets disagree in length");
    std::uint64_t next = 0;
    for (auto id : p.id) next = std::max(next, id + 1);
    for (std::size_t i = 0; i < rad.size(); ++i) {
      for (int c = 0; c < 3; ++c) {
        p.position.push_back(pos[3 * i + c]);
        p.velocity.push_back(vel[3 * i + c]);
        p.angular_velocity.push_back(ang[3 * i + c]);
      }
      p.radius.push_back(rad[i]);
      p.mass.push_back(mass[i]);
      p.id.push_back(next + i);
      p.kind.push_back(3);
    }
  }
  p.Lx = f.attr_double("/box", "Lx");
  p.Lz = f.attr_double("/box", "Lz");
  p.y_bottom = f.attr_double("/box", "y_bottom");
  p.y_top = f.attr_double("/box", "y_top");
  if (f.has_attr("/clock", "time")) p.time = f.attr_double("/clock", "time");
  if (f.has_attr("/clock", "step")) p.step = f.attr_int("/clock", "step");
  return p;
}

std::vector<ParticleFrame> read_trajectory_frames(const std::string& h5_path) {
  const auto f = h5::File::open(h5_path);
  if (!f.exists("/trajectory/time"))
    throw Error(h5_path + ": no /trajectory (record one with percola-shear --trajectory-every)");
  const auto time = f.read_doubles("/trajectory/time");
  const auto fine_pos = f.read_doubles("/trajectory/fine_position");
  const auto fine_radius = f.read_doubles("/trajectory/fine_radius");
  const std::size_t F = time.size(), K = fine_radius.size();
  const bool bed = f.exists("/trajectory/bed_position");
  const auto bed_pos = bed ? f.read_doubles("/trajectory/bed_position") : std::vector<double>{};
  const auto bed_id = bed ? f.read_uint64("/trajectory/bed_id") : std::vector<std::uint64_t>{};
  const auto bed_kind = bed ? f.read_int32("/trajectory/bed_kind") : std::vector<std::int32_t>{};
  const auto bed_radius = bed ? f.read_doubles("/trajectory/bed_radius") : std::vector<double>{};
  const std::size_t N = bed_radius.size();
  if (fine_pos.size() != F * K * 3 || bed_pos.size() != F * N * 3 || bed_id.size() != N || bed_kind.size() != N)
    throw Error(h5_path + ": the /trajectory datasets disagree in length");
  std::uint64_t next = 0;
  if (f.exists("/particles/id"))
    for (auto id : f.read_uint64("/particles/id")) next = std::max(next, id + 1);
  std::vector<ParticleFrame> frames(F);
  for (std::size_t q = 0; q < F; ++q) {
    ParticleFrame& p = frames[q];
    p.position.assign(bed_pos.begin() + std::ptrdiff_t(q * N * 3), bed_pos.begin() + std::ptrdiff_t((q + 1) * N * 3));
    p.position.insert(p.position.end(), fine_pos.begin() + std::ptrdiff_t(q * K * 3),
                      fine_pos.begin() + std::ptrdiff_t((q + 1) * K * 3));
    p.radius = bed_radius;
    p.radius.insert(p.radius.end(), fine_radius.begin(), fine_radius.end());
    p.id = bed_id;
    for (std::size_t k = 0; k < K; ++k) p.id.push_back(next + k);
    p.kind = bed_kind;
    p.kind.resize(N + K, 3);
    p.Lx = f.attr_double("/box", "Lx");
    p.Lz = f.attr_double("/box", "Lz");
    p.y_bottom = f.attr_double("/box", "y_bottom");
    p.y_top = f.attr_double("/box", "y_top");
    p.time = time[q];
    p.step = std::int64_t(q);
  }
  return frames;
}

std::string lammps_dump(const ParticleFrame& f) {
  const std::size_t n = f.size();
  const bool positions_only = f.velocity.empty();
  // The y bounds hold every particle: from the lowest to the highest sphere surface.
  double lo = f.y_bottom, hi = f.y_top;
  for (std::size_t i = 0; i < n; ++i) {
    lo = std::min(lo, f.position[3 * i + 1] - f.radius[i]);
    hi = std::max(hi, f.position[3 * i + 1] + f.radius[i]);
  }
  std::ostringstream o;
  o << "ITEM: TIMESTEP\n" << f.step << "\nITEM: NUMBER OF ATOMS\n" << n << "\n"
    << "ITEM: BOX BOUNDS pp ff pp\n0 " << exact(f.Lx) << "\n" << exact(lo) << " " << exact(hi) << "\n0 " << exact(f.Lz) << "\n"
    << (positions_only ? "ITEM: ATOMS id type radius x y z\n"
                       : "ITEM: ATOMS id type radius mass x y z vx vy vz omegax omegay omegaz\n");
  for (std::size_t i = 0; i < n; ++i) {
    o << f.id[i] << " " << f.kind[i] + 1 << " " << exact(f.radius[i]);
    if (!positions_only) o << " " << exact(f.mass[i]);
    for (const auto* a : {&f.position, &f.velocity, &f.angular_velocity})
      if (!a->empty())
        for (int c = 0; c < 3; ++c) o << " " << exact((*a)[3 * i + c]);
    o << "\n";
  }
  return o.str();
}

std::string legacy_vtk(const ParticleFrame& f, const std::string& title) {
  const std::size_t n = f.size();
  std::ostringstream o;
  std::string t = title;
  std::replace(t.begin(), t.end(), '\n', ' ');
  o << "# vtk DataFile Version 3.0\n" << t.substr(0, 255) << "\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS " << n << " double\n";
  for (std::size_t i = 0; i < n; ++i)
    o << exact(f.position[3 * i]) << " " << exact(f.position[3 * i + 1]) << " " << exact(f.position[3 * i + 2]) << "\n";
  o << "CELLS " << n << " " << 2 * n << "\n";
  for (std::size_t i = 0; i < n; ++i) o << "1 " << i << "\n";
  o << "CELL_TYPES " << n << "\n";  // 1: VTK_VERTEX
  for (std::size_t i = 0; i < n; ++i) o << "1\n";
  o << "POINT_DATA " << n << "\n";
  auto scalars = [&](const char* name, const char* type, auto value) {
    o << "SCALARS " << name << " " << type << " 1\nLOOKUP_TABLE default\n";
    for (std::size_t i = 0; i < n; ++i) o << value(i) << "\n";
  };
  scalars("radius", "double", [&](std::size_t i) { return exact(f.radius[i]); });
  if (!f.mass.empty()) scalars("mass", "double", [&](std::size_t i) { return exact(f.mass[i]); });
  scalars("kind", "int", [&](std::size_t i) { return std::to_string(f.kind[i]); });
  scalars("id", "long", [&](std::size_t i) { return std::to_string(f.id[i]); });
  if (f.velocity.empty()) return o.str();  // a trajectory's frame: positions only
  auto vectors = [&](const char* name, const std::vector<double>& a) {
    o << "VECTORS " << name << " double\n";
    for (std::size_t i = 0; i < n; ++i) o << exact(a[3 * i]) << " " << exact(a[3 * i + 1]) << " " << exact(a[3 * i + 2]) << "\n";
  };
  vectors("velocity", f.velocity);
  vectors("angular_velocity", f.angular_velocity);
  return o.str();
}

}  // namespace percola::io
