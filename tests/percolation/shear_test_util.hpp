#pragma once
// Small beds and scratch files for the shear-stage tests.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "integrate/system.hpp"
#include "percolation/shear_run.hpp"
#include "state/checkpoint.hpp"

namespace percola::percolation::testing {

namespace fs = std::filesystem;

inline std::string scratch(const std::string& name) {
  return (fs::temp_directory_path() / ("percola_shear_" + std::to_string(::getpid()) + "_" + name)).string();
}

inline int run_command(const std::string& command) {
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

inline std::string bin(const std::string& stage) { return std::string(PERCOLA_BIN_DIR) + "/percola-" + stage; }

// A small settled bed from percola-prepare: 6 x 5 d, bed height 8 d by default (h is
// about 10 d, 265 bed particles; it settles in well under a second).
inline System prepared_bed(std::uint64_t seed = 1, double height = 8, const std::string& extra = "") {
  const std::string out = scratch("bed_" + std::to_string(seed) + ".h5");
  const std::string command = bin("prepare") + " --lx 6 --lz 5 --height " + std::to_string(height) +
                              " --quiet --seed " + std::to_string(seed) + " " + extra + " --out " + out +
                              " > /dev/null";
  if (run_command(command) != 0) throw Error("percola-prepare failed: " + command);
  System s = read_checkpoint(out, {"prepare"});
  fs::remove(out);
  return s;
}

// The prepared bed sheared without fines for `strain` strain units at gamma_dot, with the
// stabilising force of gain kappa (default 150, the equilibrate stage's, which keeps the
// profile linear) and overburden pressure P0 (0: the wall's weight). On the default small
// bed at gd* = 0.1 this holds the band at phi of about 0.57.
inline System sheared_bed(double gamma_dot, double strain, double kappa = 150.0, double P0 = 0,
                          std::uint64_t seed = 1) {
  System s = prepared_bed(seed);
  s.params.gamma_dot = gamma_dot;
  s.params.kappa = kappa;
  if (P0 > 0) s.set_overburden_pressure(P0);
  s.top.drive = WallDrive::Shear;
  const auto steps = std::uint64_t(strain / gamma_dot / s.params.dt);
  s.run(steps);
  return s;
}

// An empty periodic box of 10 x 10 d between a bottom plane at y = 0 and a fixed top plane
// at 20 d, under gravity: walls only, no particles.
inline System empty_box(double d = 0.005) {
  System s;
  s.box.Lx = s.box.Lz = 10 * d;
  s.box.y_bottom = 0;
  s.box.d = d;
  s.top.y = 20 * d;
  s.top.mass = 0;
  s.top.drive = WallDrive::Fixed;
  s.params.gravity = 9.81;
  s.params.skin = 0.2 * d;
  s.params.dt_fraction = 0.2;
  s.set_timestep_fraction(0.2);
  s.initialise();
  return s;
}

}  // namespace percola::percolation::testing
