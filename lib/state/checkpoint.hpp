#pragma once
// Checkpoints: the complete state of a System in HDF5 (docs/model.md, "Stages and files" layout), so that a
// run split by a checkpoint continues bit for bit as the unsplit run. Writing is atomic
// (temporary file, then rename).
#include <string>
#include <vector>

#include "integrate/system.hpp"
#include "io/hdf5_file.hpp"

namespace percola {

// Writes every part of the state into an open file (the caller adds provenance and
// stage-specific groups, then commits).
void write_state(h5::File& f, const System& s);

// Reads a state written by write_state. `allowed_stages` empty accepts any stage.
// Errors (missing file, truncated, wrong stage, newer format) are one-line percola::Error.
System read_state(const h5::File& f, const std::vector<std::string>& allowed_stages = {});

// Refuses a state with a non-finite position or velocity, a radius or mass that is not
// positive, or a particle outside the walls' gap (names `source` and the particle).
void validate_state(const System& s, const std::string& source);

// Convenience: a complete checkpoint file for `stage`.
void write_checkpoint(const std::string& path, const System& s, const std::string& stage,
                      const std::string& config_text);
System read_checkpoint(const std::string& path, const std::vector<std::string>& allowed_stages = {});


}  // namespace percola
