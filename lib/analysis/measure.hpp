#pragma once
// Measurements on a System (SPEC section 6).
#include "integrate/system.hpp"

namespace percola {

// Volume of a sphere of radius r centred at height yc that lies between y0 and y1.
double sphere_slab_volume(double r, double yc, double y0, double y1);

// Bed volume fraction of the slab [y_bottom + lo h, y_bottom + hi h], with the exact
// volume of each bed sphere inside it.
double band_volume_fraction(const System& s, double lo = 0.2, double hi = 0.8);

// Mean kinetic energy per bed particle (J).
double bed_kinetic_energy_per_particle(const System& s);

}  // namespace percola
