#pragma once
// Named fault points for the kill-and-resume tests (docs/model.md, "Checkpoints and
// files"). With PERCOLA_FAULT=<point>:<n> in the environment, the n-th passage (counted
// from 1) of the point named <point> sends SIGKILL to the process itself, so that a test
// can stop a stage at an exact place: `step` (every integration step of prepare,
// equilibrate and shear), `write` (inside every file commit, half-way through writing the
// file's image to its temporary file), `renamed` (just after a file is renamed into
// place), `sidecar_write` and `sidecar_renamed` (the same for the XDMF sidecars) and
// `trajectory_write` (half-way through an append to a trajectory's store). Without the
// variable a fault point costs one comparison.
namespace percola::io {

void fault_point(const char* name);

}  // namespace percola::io
