#pragma once
// Measurements on a System (docs/model.md, "Measurements").
#include <vector>

#include "integrate/system.hpp"

namespace percola {

// Volume of a sphere of radius r centred at height yc that lies between y0 and y1.
double sphere_slab_volume(double r, double yc, double y0, double y1);

// Bed volume fraction of the slab [y_bottom + lo h, y_bottom + hi h], with the exact
// volume of each bed sphere inside it.
double band_volume_fraction(const System& s, double lo = 0.2, double hi = 0.8);

// Mean kinetic energy per bed particle (J).
double bed_kinetic_energy_per_particle(const System& s);
// The same, leaving out the most energetic fraction `trim` of the bed particles (J).
double bed_trimmed_kinetic_energy(const System& s, double trim);

}  // namespace percola

namespace percola {

// Bed profiles across the gap in `bins` equal slabs from y_bottom to the top plane:
// volume fraction (exact sphere-slab volumes) and mean streamwise velocity (by particle).
struct GapProfiles {
  std::vector<double> y;        // slab centres (m above y_bottom)
  std::vector<double> phi;      // volume fraction
  std::vector<double> vx;       // mean v_x of bed particles with centres in the slab (m/s)
  std::vector<std::size_t> count;
};
GapProfiles gap_profiles(const System& s, int bins);

// Largest |<v_x> - gamma_dot (y - y_bottom)| / (gamma_dot h) over the slabs whose centres
// lie in the band [lo h, hi h].
double profile_linearity_error(const GapProfiles& p, double gamma_dot, double h, double lo, double hi);

// Vertical-velocity fluctuation of bed particles in the band: RMS of v_y about its mean (m/s).
double bed_vertical_rms(const System& s, double lo = 0.2, double hi = 0.8);

// RMS over bed particles of the stabilising force and of the contact force (N), from the
// forces of the last evaluation (contact = total - gravity - stabilising).
struct ForceRms { double stabilising = 0, contact = 0; };
ForceRms bed_force_rms(const System& s);

}  // namespace percola
