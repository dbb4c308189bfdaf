#pragma once
// Writing a file once, safely (docs/model.md, "Checkpoints and files"): the bytes go to a
// temporary file beside the target, created with O_CREAT|O_EXCL|O_NOFOLLOW (a planted
// link is never followed), synced to disk, renamed over the target, and the folder is
// synced, so that a kill or a power cut leaves either the old target or the complete new
// one. Any failure (a full disk, a read-only folder) is a one-line percola::Error and
// leaves no temporary file.
#include <string>
#include <string_view>

namespace percola::io {

// The temporary name of `path` for this process: "<path>.tmp.<pid>".
std::string temporary_path(const std::string& path);

// `fault` names its fault points (io/fault.hpp): "<fault>write" half-way through the bytes,
// "<fault>renamed" just after the rename; "" for the files of a stage's results, "sidecar_"
// for their viewer sidecars, so that "write:k" and "renamed:k" count the HDF5 files alone.
void write_file_atomically(const std::string& path, std::string_view bytes, const std::string& fault = "");

// Removes every "<path>.tmp.*" left by killed runs (call under the output's lock).
// Returns how many were removed.
int remove_orphan_temporaries(const std::string& path);

}  // namespace percola::io
