// percola-fit: fits the docs/model.md, "Fitted models" models to shear- and throats-stage outputs and
// writes the parameters with errors (HDF5, Markdown table, JSON summary line).
// Read, fit, write: the models and fits live in lib/fit.
#include <glob.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <set>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "fit/inputs.hpp"
#include "fit/report.hpp"
#include "fit/study.hpp"
#include "io/atomic_file.hpp"
#include "io/hdf5_file.hpp"
#include "stage/driver.hpp"

namespace {

bool has_glob_characters(const std::string& s) {
  return s.find_first_of("*?[") != std::string::npos;
}

// Expands the --in patterns with glob(3), in order, each file once. A pattern that
// matches nothing is an error; a plain path is passed on (a missing one is reported by
// the reader).
std::vector<std::string> expand_inputs(const std::vector<std::string>& patterns) {
  std::vector<std::string> files;
  std::set<std::string> seen;
  auto add = [&](const std::string& path) {
    std::error_code ec;
    auto canonical = std::filesystem::weakly_canonical(path, ec).string();
    if (ec) canonical = path;
    if (seen.insert(canonical).second) files.push_back(path);
  };
  for (const auto& pattern : patterns) {
    if (!has_glob_characters(pattern)) {
      add(pattern);
      continue;
    }
    glob_t matches{};
    const int rc = ::glob(pattern.c_str(), 0, nullptr, &matches);
    if (rc == GLOB_NOMATCH) {
      globfree(&matches);
      throw percola::Error("--in " + pattern + " matches no file");
    }
    if (rc != 0) {
      globfree(&matches);
      throw percola::Error("--in " + pattern + ": cannot expand the pattern");
    }
    for (std::size_t i = 0; i < matches.gl_pathc; ++i) add(matches.gl_pathv[i]);
    globfree(&matches);
  }
  return files;
}

std::string default_table_path(const std::string& out) {
  return std::filesystem::path(out).replace_extension(".md").string();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "percola-fit: fits the low-shear model (Eq. 2, c2 per R), its universal form (Eq. 3), "
      "the high-shear laws vp* = A_R gd*^-a and vp* = B_R vrms*^-b (one exponent for all R) "
      "and the peak of vp*(gd*) to shear- and throats-stage outputs. Scaled variables: "
      "gd* = gamma_dot sqrt(d/g), vp* = -v_p / sqrt(g d), vrms* = v_rms / sqrt(g d). "
      "Errors are 1 sigma from the unscaled covariance (input standard errors taken as known).",
      "percola-fit"};
  percola::stage::Stage stg("fit", app);
  std::vector<std::string> in_patterns;
  std::string out_path, table_path;
  bool c1_from_static = false;
  double low_shear_max_gd = 0;
  double high_shear_min_gd = 0.4, high_shear_min_vrms = 0.4;
  int threads = 1;
  app.add_option("--in", in_patterns,
                 "Shear- or throats-stage output (HDF5); repeat, or give a glob pattern "
                 "(quoted); files are told apart by their `stage` attribute")
      ->required();
  app.add_option("--out", out_path, "Output file (HDF5), written atomically")->required();
  app.add_option("--table", table_path,
                 "Markdown table of the parameters (default: --out with extension .md)");
  app.add_flag("--c1-from-static", c1_from_static,
               "Take c1 = vp* of the static-bed runs (gamma_dot = 0 s^-1, with passes) of each R "
               "instead of 0.09 sqrt(R); an R without such a run is an error");
  auto* max_gd_option = app.add_option(
      "--low-shear-max-gd", low_shear_max_gd,
      "Largest gd* (dimensionless, gamma_dot sqrt(d/g)) of the low-shear points (default: "
      "the gd* of each R's measured maximum of vp*)");
  max_gd_option->check(percola::stage::positive(1e3));
  app.add_option("--high-shear-min-gd", high_shear_min_gd,
                 "Smallest gd* (dimensionless) of the points of vp* = A_R gd*^-a")
      ->capture_default_str()
      ->check(percola::stage::positive(1e3));
  app.add_option("--high-shear-min-vrms", high_shear_min_vrms,
                 "Smallest vrms* (dimensionless, v_rms / sqrt(g d)) of the points of "
                 "vp* = B_R vrms*^-b")
      ->capture_default_str()
      ->check(percola::stage::positive(1e3));
  app.add_option("--threads", threads, "Worker threads (accepted; the fits are small and serial)")
      ->capture_default_str()
      ->check(CLI::Range(1, 1024));
  bool quiet = false;
  app.add_flag("--quiet", quiet, "no progress lines on stderr (warnings stay)");
  app.set_config("--config", "", "CLI11 config file (TOML/INI); command-line options win");

  stg.output_options({"table"});
  if (const auto rc = stg.parse(argc, argv)) return *rc;
  if (table_path.empty()) table_path = default_table_path(out_path);

  return stg.run([&] {
    const auto files = expand_inputs(in_patterns);
    stg.claim_output(out_path, files);
    if (std::filesystem::path(table_path).extension() != ".md") throw percola::Error("--table must end in .md: " + table_path);
    for (const auto& f : files) {
      std::error_code ec;
      if (std::filesystem::exists(f, ec) && std::filesystem::exists(table_path, ec) && std::filesystem::equivalent(f, table_path, ec))
        throw percola::Error("--table " + table_path + " is the same file as the input " + f);
    }
    percola::fit::FitSettings settings;
    settings.c1_from_static = c1_from_static;
    if (*max_gd_option) settings.low_shear_max_gamma_dot_star = low_shear_max_gd;
    settings.high_shear_min_gamma_dot_star = high_shear_min_gd;
    settings.high_shear_min_v_rms_star = high_shear_min_vrms;

    for (const auto& f : files)
      if (!std::filesystem::is_regular_file(f)) throw percola::Error("--in " + f + ": file not found");
    const auto inputs = percola::fit::read_fit_inputs(files);
    static std::ostream sink(nullptr);
    std::ostream& info = quiet ? sink : std::cerr;
    info << "percola-fit: read " << files.size() << " file(s)\n";
    for (const auto& f : inputs.runs_without_passes)
      info << "percola-fit: note: " << f << " has no fine passes (vp* undefined); left out of the fits\n";
    info << "percola-fit: " << inputs.shear_points.size() << " shear point(s), "
              << inputs.throats_tables.size() << " throats table(s); fitting\n";
    const auto study = percola::fit::fit_study(inputs, settings);
    for (const auto& w : study.warnings) std::cerr << "percola-fit: warning: " << w << "\n";

    // The table is written after the HDF5 file, each atomically; a failed table removes
    // the HDF5 file again, so that both appear or neither.
    auto file = percola::h5::File::create(out_path);
    stg.write_provenance(file, "fit");
    percola::fit::write_fit_file(file, study, inputs.files);
    const std::string table = percola::fit::markdown_table(study);
    file.commit();
    try {
      percola::io::write_file_atomically(table_path, table);
    } catch (...) {
      std::remove(out_path.c_str());
      throw;
    }
    info << "percola-fit: wrote " << out_path << " and " << table_path << "\n";
    std::cout << percola::fit::summary_json(study) << std::endl;
  });
}
