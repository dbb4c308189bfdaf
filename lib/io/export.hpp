#pragma once
// Particle files for other viewers (docs/model.md, "Stages and files"): one frame of a
// percola HDF5 file's particles as a LAMMPS/LIGGGHTS text dump (OVITO reads it; so does
// percola-prepare --from-liggghts-dump) or as legacy VTK (an unstructured grid of vertices) (ParaView, VisIt).
#include <cstdint>
#include <string>
#include <vector>

namespace percola::io {

// The particles of one file: /particles, and a tracer run's fines (/tracer, kind 3, ids
// after the largest particle id), with the box and the clock.
struct ParticleFrame {
  std::vector<double> position, velocity, angular_velocity;  // N x 3, row-major
  std::vector<double> radius, mass;
  std::vector<std::uint64_t> id;
  std::vector<std::int32_t> kind;  // 0 bed, 1 bottom wall, 2 top wall, 3 fine
  double Lx = 0, Lz = 0, y_bottom = 0, y_top = 0, time = 0;
  std::int64_t step = 0;
  std::size_t size() const { return radius.size(); }
};

// Throws percola::Error naming the file when it holds no /particles.
ParticleFrame read_particle_frame(const std::string& h5_path);

// The frames of a shear run's /trajectory (percola-shear --trajectory-every): in each, the
// recorded bed and wall particles (with --trajectory-bed) and the recorded fines (kind 3,
// ids after the largest particle id, slot by slot), positions only (velocity, angular
// velocity and mass empty); time the frame's, step its index. Throws when there is none.
std::vector<ParticleFrame> read_trajectory_frames(const std::string& h5_path);

// `ITEM: ATOMS id type radius mass x y z vx vy vz omegax omegay omegaz`, LIGGGHTS types
// kind + 1 (1 bed, 2 bottom wall, 3 top wall, 4 fine), every number with 17 significant
// digits, so that reading it back gives the same doubles. A frame of positions only (no
// velocities: a trajectory's) has `ITEM: ATOMS id type radius x y z`.
std::string lammps_dump(const ParticleFrame& f);
// Legacy VTK (version 3.0, ASCII), an UNSTRUCTURED_GRID of vertex cells (what ParaView and
// meshio both read): the points with radius, kind, id,
// mass, velocity and angular_velocity as point data (radius, kind and id for a frame of
// positions only).
std::string legacy_vtk(const ParticleFrame& f, const std::string& title);

}  // namespace percola::io
