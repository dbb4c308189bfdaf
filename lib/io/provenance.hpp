#pragma once
// What makes every percola file self-describing: the stage that wrote it, the
// format and program versions, and the resolved configuration as text.
#include <cstdlib>
#include <string>

#include "io/hdf5_file.hpp"

namespace percola::io {

inline constexpr std::int64_t kFormatVersion = 1;

inline std::string program_version() {
#ifdef PERCOLA_VERSION
  return PERCOLA_VERSION;
#else
  return "unknown";
#endif
}

// Root attributes `stage`, `format_version`, `percola_version`, `config`, and where it ran:
// `slurm_job_id` and `slurm_step_id` (empty outside SLURM).
inline void write_provenance(h5::File& f, const std::string& stage, const std::string& config) {
  f.set_attr("/", "stage", stage);
  f.set_attr("/", "format_version", kFormatVersion);
  f.set_attr("/", "percola_version", program_version());
  f.set_attr("/", "config", config);
  const char* job = std::getenv("SLURM_JOB_ID");
  const char* step = std::getenv("SLURM_STEP_ID");
  f.set_attr("/", "slurm_job_id", std::string(job ? job : ""));
  f.set_attr("/", "slurm_step_id", std::string(step ? step : ""));
}

// A file written by a newer percola, or one without the attributes, is refused with a
// clear message rather than misread.
inline void check_format(const h5::File& f) {
  if (!f.has_attr("/", "format_version") || !f.has_attr("/", "stage"))
    throw Error(f.path() + " is not a percola file (no stage/format_version attributes)");
  const auto v = f.attr_int("/", "format_version");
  if (v > kFormatVersion)
    throw Error(f.path() + " has format version " + std::to_string(v) +
                ", newer than this percola reads (" + std::to_string(kFormatVersion) +
                "); upgrade percola");
}

}  // namespace percola::io
