#include "analysis/measure.hpp"

#include <algorithm>
#include <cmath>

namespace percola {

double sphere_slab_volume(double r, double yc, double y0, double y1) {
  // Integral of the disc area pi (r^2 - u^2) over u in [a, b], the slab relative to the centre.
  const double a = std::max(y0 - yc, -r), b = std::min(y1 - yc, r);
  if (b <= a) return 0;
  auto F = [r](double u) { return M_PI * (r * r * u - u * u * u / 3); };
  return F(b) - F(a);
}

double band_volume_fraction(const System& s, double lo, double hi) {
  const double h = s.gap();
  const double y0 = s.box.y_bottom + lo * h, y1 = s.box.y_bottom + hi * h;
  double v = 0;
  const auto& p = s.particles;
  for (std::size_t k = 0; k < p.size(); ++k)
    if (p.kind_of(k) == Kind::Bed) v += sphere_slab_volume(p.radius[k], p.y[k], y0, y1);
  return v / (s.box.Lx * s.box.Lz * (y1 - y0));
}

double bed_kinetic_energy_per_particle(const System& s) {
  std::size_t n = 0;
  for (std::size_t k = 0; k < s.particles.size(); ++k) n += s.particles.kind_of(k) == Kind::Bed;
  return n ? s.kinetic_energy(Kind::Bed) / double(n) : 0.0;
}

}  // namespace percola
