#pragma once
// What percola-fit writes: the HDF5 result (parameters with errors, the data as used,
// model curves on a fine grid for plots), the Markdown table of parameters and the
// one-line JSON summary. Layout documented in write_fit_file.
#include <string>
#include <vector>

#include "fit/study.hpp"
#include "io/hdf5_file.hpp"

namespace percola::fit {

// Writes everything into `file` (created by the caller, who commits it) except the
// provenance. Layout:
//   /summary                         attributes repeating the JSON summary, flattened
//                                    ("c2_R=2", "c2_stderr_R=2", "a", "a_stderr", ...)
//   /universal/{gamma_dot_prime, v_p_prime}           Eq. 3 on a log grid
//   /high_shear_rate, /high_shear_fluctuation         attributes of the joint fits (a, b)
//   /groups/R=<label>                attributes R, d, g, restitution_bed_fine, c1, P_p, ...
//     data/...                       the points, with masks used_low_shear, ...
//     low_shear/                     c2, C with errors; curve_gamma_dot_star, curve_v_p_star
//                                    (and at c2 -+ 1 sigma); gamma_dot_prime, v_p_prime of
//                                    the sheared points (Eq. 3 scaling)
//     peak/                          fitted and measured peak
//     high_shear_rate/, high_shear_fluctuation/   A_R, B_R with errors and curves
// `inputs` is stored as the root attribute `inputs` (one path a line); data/source_index
// points into it.
void write_fit_file(h5::File& file, const StudyFit& study, const std::vector<std::string>& inputs);

// Markdown table of the parameters, one row per group, then the joint exponents and the
// reasons of every fit that was not made.
std::string markdown_table(const StudyFit& study);

// One-line JSON object: c2, C, a, b, A, B, peaks, chi2_red, n_points (keys by group label).
std::string summary_json(const StudyFit& study);

}  // namespace percola::fit
