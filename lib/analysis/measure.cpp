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

double bed_trimmed_kinetic_energy(const System& s, double trim) {
  const auto& p = s.particles;
  std::vector<double> e;
  for (std::size_t k = 0; k < p.size(); ++k)
    if (p.kind_of(k) == Kind::Bed)
      e.push_back(0.5 * p.mass[k] * (p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k] + p.vz[k] * p.vz[k]) +
                  0.5 * p.inertia(k) * (p.wx[k] * p.wx[k] + p.wy[k] * p.wy[k] + p.wz[k] * p.wz[k]));
  if (e.empty()) return 0;
  std::sort(e.begin(), e.end());
  const std::size_t keep = e.size() - std::size_t(trim * double(e.size()));
  double sum = 0;
  for (std::size_t k = 0; k < keep; ++k) sum += e[k];
  return keep ? sum / double(keep) : 0;
}

}  // namespace percola

namespace percola {

GapProfiles gap_profiles(const System& s, int bins) {
  GapProfiles out;
  const double h = s.gap(), w = h / bins;
  out.y.resize(bins), out.phi.assign(bins, 0), out.vx.assign(bins, 0), out.count.assign(bins, 0);
  for (int b = 0; b < bins; ++b) out.y[b] = (b + 0.5) * w;
  const auto& p = s.particles;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.kind_of(k) != Kind::Bed) continue;
    const double y = p.y[k] - s.box.y_bottom;
    const int lo = std::max(0, int((y - p.radius[k]) / w)), hi = std::min(bins - 1, int((y + p.radius[k]) / w));
    for (int b = lo; b <= hi; ++b)
      out.phi[b] += sphere_slab_volume(p.radius[k], y, b * w, (b + 1) * w);
    const int c = int(y / w);
    if (c >= 0 && c < bins) out.vx[c] += p.vx[k], ++out.count[c];
  }
  for (int b = 0; b < bins; ++b) {
    out.phi[b] /= s.box.Lx * s.box.Lz * w;
    if (out.count[b]) out.vx[b] /= double(out.count[b]);
  }
  return out;
}

double profile_linearity_error(const GapProfiles& p, double gamma_dot, double h, double lo, double hi) {
  if (!(gamma_dot > 0)) return 0;
  double worst = 0;
  for (std::size_t b = 0; b < p.y.size(); ++b)
    if (p.y[b] >= lo * h && p.y[b] <= hi * h && p.count[b])
      worst = std::max(worst, std::fabs(p.vx[b] - gamma_dot * p.y[b]) / (gamma_dot * h));
  return worst;
}

double bed_vertical_rms(const System& s, double lo, double hi) {
  const double h = s.gap();
  double sum = 0, sum2 = 0;
  std::size_t n = 0;
  const auto& p = s.particles;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.kind_of(k) != Kind::Bed) continue;
    const double y = p.y[k] - s.box.y_bottom;
    if (y < lo * h || y > hi * h) continue;
    sum += p.vy[k], sum2 += p.vy[k] * p.vy[k], ++n;
  }
  if (n < 2) return 0;
  const double mean = sum / double(n);
  return std::sqrt(std::max(0.0, sum2 / double(n) - mean * mean));
}

ForceRms bed_force_rms(const System& s) {
  const auto& p = s.particles;
  double st2 = 0, c2 = 0;
  std::size_t n = 0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.kind_of(k) != Kind::Bed) continue;
    const double m = p.mass[k];
    const double fs = s.control_force_x(k);
    const double cx = p.fx[k] - fs, cy = p.fy[k] + m * s.params.gravity, cz = p.fz[k];
    st2 += fs * fs, c2 += cx * cx + cy * cy + cz * cz, ++n;
  }
  ForceRms r;
  if (n) r.stabilising = std::sqrt(st2 / double(n)), r.contact = std::sqrt(c2 / double(n));
  return r;
}

}  // namespace percola
