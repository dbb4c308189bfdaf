#include "scene/scene.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/error.hpp"

namespace percola {

void validate(const SceneConfig& c) {
  auto positive = [](double v, const char* name) {
    if (!(v > 0) || !std::isfinite(v)) throw Error(std::string(name) + " must be positive and finite");
  };
  positive(c.d, "--d");
  positive(c.gravity, "--gravity");
  positive(c.lx, "--lx");
  positive(c.lz, "--lz");
  positive(c.height, "--height");
  positive(c.skin, "--skin");
  if (!(c.polydispersity >= 0 && c.polydispersity < 1)) throw Error("--polydispersity must be in [0, 1)");
  if (!(c.fill_fraction > 0 && c.fill_fraction < 0.74)) throw Error("fill fraction must be in (0, 0.74)");
  if (!(c.wall_coverage >= 0 && c.wall_coverage <= 0.54))
    throw Error("wall coverage must be in [0, 0.54] (random sequential adsorption jams near 0.547)");
  if (c.lx < 3 || c.lz < 3) throw Error("--lx and --lz must be at least 3 (in d)");
  for (const auto& k : c.material.kind) {
    positive(k.youngs_modulus, "--youngs-modulus");
    positive(k.density, "--density");
    if (!(k.poisson > -1 && k.poisson < 0.5)) throw Error("--poisson must be in (-1, 0.5)");
  }
  for (const auto& p : c.material.pair) {
    if (!(p.restitution > 0 && p.restitution <= 1)) throw Error("--restitution must be in (0, 1]");
    if (!(p.friction >= 0) || !std::isfinite(p.friction)) throw Error("--friction must be >= 0");
  }
  if (!(c.gamma_dot >= 0) || !std::isfinite(c.gamma_dot)) throw Error("--gamma-dot must be >= 0");
  if (!(c.kappa >= 0) || !std::isfinite(c.kappa)) throw Error("--kappa must be >= 0");
}

namespace {

double sphere_mass(double r, double rho) { return rho * 4.0 / 3.0 * M_PI * r * r * r; }

// Random sequential adsorption of non-overlapping discs on the periodic plane.
void add_monolayer(System& s, Kind kind, double y_plane, double sign, const SceneConfig& c,
                   std::uint64_t& next_id) {
  const double Lx = s.box.Lx, Lz = s.box.Lz, d = c.d;
  const double target_area = c.wall_coverage * Lx * Lz;
  const double rho = c.material.kind[int(kind)].density;
  struct Disc { double x, z, r; };
  std::vector<Disc> placed;
  double area = 0;
  std::size_t failures = 0;
  while (area < target_area && failures < 200000) {
    const double r = 0.5 * d * (1 + c.polydispersity * (uniform01(s.rng) - 0.5));
    const double x = uniform01(s.rng) * Lx, z = uniform01(s.rng) * Lz;
    bool ok = true;
    for (const auto& q : placed) {
      double dx = x - q.x, dz = z - q.z;
      dx -= Lx * std::nearbyint(dx / Lx);
      dz -= Lz * std::nearbyint(dz / Lz);
      if (dx * dx + dz * dz < (r + q.r) * (r + q.r)) { ok = false; break; }
    }
    if (!ok) { ++failures; continue; }
    placed.push_back({x, z, r});
    area += M_PI * r * r;
  }
  for (const auto& q : placed)
    s.particles.add(next_id++, kind, q.r, sphere_mass(q.r, rho), q.x, y_plane + sign * q.r, q.z);
}

}  // namespace

System build_scene(const SceneConfig& c) {
  validate(c);
  System s;
  s.rng.seed(c.seed);
  s.material = c.material;
  s.box.d = c.d;
  s.box.Lx = c.lx * c.d;
  s.box.Lz = c.lz * c.d;
  s.box.y_bottom = 0;
  s.params.skin = c.skin * c.d;
  s.params.gamma_dot = c.gamma_dot;
  s.params.kappa = c.kappa;
  s.params.integrator = c.integrator;
  s.params.threads = c.threads;
  s.params.dt_fraction = c.dt_fraction;

  std::uint64_t next_id = 0;
  add_monolayer(s, Kind::BottomWall, 0.0, +1.0, c, next_id);

  // Bed: a lattice of pitch just above the largest diameter, jittered, filled bottom-up.
  const double dmax = c.d * (1 + 0.5 * c.polydispersity);
  const double pitch = 1.08 * dmax;
  const int nx = std::max(1, int(s.box.Lx / pitch)), nz = std::max(1, int(s.box.Lz / pitch));
  const double ax = s.box.Lx / nx, az = s.box.Lz / nz;
  const double mean_volume = M_PI / 6 * c.d * c.d * c.d * (1 + c.polydispersity * c.polydispersity / 4);
  const auto n_bed = std::size_t(std::llround(c.fill_fraction * s.box.Lx * s.box.Lz * c.height * c.d / mean_volume));
  const double rho_bed = c.material.kind[int(Kind::Bed)].density;
  const double jitter = 0.5 * (pitch - dmax) * 0.9;
  double y_highest = 0;
  for (std::size_t k = 0; k < n_bed; ++k) {
    const std::size_t layer = k / std::size_t(nx * nz), in_layer = k % std::size_t(nx * nz);
    const int ix = int(in_layer % nx), iz = int(in_layer / nx);
    const double r = 0.5 * c.d * (1 + c.polydispersity * (uniform01(s.rng) - 0.5));
    const double x = (ix + 0.5) * ax + jitter * (2 * uniform01(s.rng) - 1);
    const double z = (iz + 0.5) * az + jitter * (2 * uniform01(s.rng) - 1);
    const double y = 1.5 * dmax + pitch * (double(layer) + 0.5) + jitter * (2 * uniform01(s.rng) - 1);
    s.particles.add(next_id++, Kind::Bed, r, sphere_mass(r, rho_bed), x, y, z);
    y_highest = std::max(y_highest, y + r);
  }

  const double y_top = y_highest + 1.5 * dmax;
  const std::size_t first_top = s.particles.size();
  add_monolayer(s, Kind::TopWall, y_top, -1.0, c, next_id);
  double wall_mass = 0;
  for (std::size_t k = first_top; k < s.particles.size(); ++k) wall_mass += s.particles.mass[k];
  s.top.y = y_top;
  s.top.mass = c.top_wall_mass > 0 ? c.top_wall_mass : wall_mass;
  s.top.drive = WallDrive::Shear;
  s.params.gravity = c.gravity;
  if (c.overburden_pressure > 0) s.set_overburden_pressure(c.overburden_pressure);
  s.set_timestep_fraction(c.dt_fraction);
  s.initialise();
  return s;
}

}  // namespace percola
