#pragma once
// The XDMF sidecar of an HDF5 file that holds particles (docs/model.md, "Stages and files"):
// OUT.xdmf beside OUT.h5, an XML description of /particles as points with their radius,
// kind, id, velocity and angular velocity, and of the box, that points into the HDF5
// datasets by name instead of copying them. ParaView opens the .xdmf directly (Point
// Gaussian, scaled by radius, shows the spheres).
#include <string>
#include <utility>
#include <vector>

#include "io/hdf5_file.hpp"

namespace percola::io {

// "run.h5" -> "run.xdmf", "run.ckpt.h5" -> "run.ckpt.xdmf"; a name without ".h5" gets
// ".xdmf" appended.
std::string xdmf_path(const std::string& h5_path);

// "run.h5" -> "run.fines.xdmf": the tracer's fines (/tracer), which are no particles of
// the bed's system, in a second sidecar.
std::string fines_xdmf_path(const std::string& h5_path);

// "run.h5" -> "run.trajectory.xdmf": a shear run's /trajectory as a temporal collection
// (one grid per frame; ParaView plays it).
std::string trajectory_xdmf_path(const std::string& h5_path);

// Every sidecar name that `h5_path` can have (to remove them with the file).
std::vector<std::string> sidecar_paths(const std::string& h5_path);

// The sidecars of `f` (open, before or after its commit; named after f.path()) as (path,
// XML text): the particles', the fines' where the file has /tracer and the trajectory's
// where it has /trajectory; none when it has no /particles/position. The caller writes them (atomically) once the file is committed.
std::vector<std::pair<std::string, std::string>> xdmf_sidecars(const h5::File& f);

}  // namespace percola::io
