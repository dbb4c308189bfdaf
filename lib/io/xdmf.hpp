#pragma once
// The XDMF sidecar of an HDF5 file that holds particles (docs/model.md, "Stages and files"):
// OUT.xdmf beside OUT.h5, an XML description of /particles as points with their radius,
// kind, id, velocity and angular velocity, and of the box, that points into the HDF5
// datasets by name instead of copying them. ParaView opens the .xdmf directly (Point
// Gaussian, scaled by radius, shows the spheres). Written atomically (io/atomic_file.hpp).
#include <string>

namespace percola::io {

// "run.h5" -> "run.xdmf", "run.ckpt.h5" -> "run.ckpt.xdmf"; a name without ".h5" gets
// ".xdmf" appended.
std::string xdmf_path(const std::string& h5_path);

// "run.h5" -> "run.fines.xdmf": the tracer's fines (/tracer), which are no particles of
// the bed's system, in a second sidecar.
std::string fines_xdmf_path(const std::string& h5_path);

// Writes the sidecar of the committed file `h5_path` (and the fines' sidecar where it has
// /tracer) and returns its path, or returns an empty string (and writes nothing) when the
// file has no /particles/position.
std::string write_xdmf_sidecar(const std::string& h5_path);

}  // namespace percola::io
