// percola-fit: fits the SPEC section 8 models to shear- and throats-stage outputs and
// writes the parameters with errors (HDF5, Markdown table, JSON summary line).
// Read, fit, write: the models and fits live in lib/fit.
#include <glob.h>
#include <unistd.h>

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
#include "io/hdf5_file.hpp"
#include "io/provenance.hpp"
#include "io/stage.hpp"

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

// A file written under a temporary name, removed unless renamed into place.
struct TemporaryFile {
  std::string path;
  bool kept = false;
  ~TemporaryFile() {
    if (!kept) std::remove(path.c_str());
  }
};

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
  max_gd_option->check(CLI::PositiveNumber);
  app.add_option("--high-shear-min-gd", high_shear_min_gd,
                 "Smallest gd* (dimensionless) of the points of vp* = A_R gd*^-a")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--high-shear-min-vrms", high_shear_min_vrms,
                 "Smallest vrms* (dimensionless, v_rms / sqrt(g d)) of the points of "
                 "vp* = B_R vrms*^-b")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--threads", threads, "Worker threads (accepted; the fits are small and serial)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.set_config("--config", "", "CLI11 config file (TOML/INI); command-line options win");

  try {
    percola::io::last_value_wins(app);
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help
    std::cerr << "percola-fit: error: " << e.what() << "\n";
    return 2;
  }
  if (table_path.empty()) table_path = default_table_path(out_path);

  try {
    percola::fit::FitSettings settings;
    settings.c1_from_static = c1_from_static;
    if (*max_gd_option) settings.low_shear_max_gamma_dot_star = low_shear_max_gd;
    settings.high_shear_min_gamma_dot_star = high_shear_min_gd;
    settings.high_shear_min_v_rms_star = high_shear_min_vrms;

    const auto files = expand_inputs(in_patterns);
    std::cerr << "percola-fit: reading " << files.size() << " file(s)\n";
    const auto inputs = percola::fit::read_fit_inputs(files);
    for (const auto& f : inputs.runs_without_passes)
      std::cerr << "percola-fit: note: " << f << " has no fine passes (vp* undefined); left out of the fits\n";
    std::cerr << "percola-fit: " << inputs.shear_points.size() << " shear point(s), "
              << inputs.throats_tables.size() << " throats table(s); fitting\n";
    const auto study = percola::fit::fit_study(inputs, settings);
    for (const auto& w : study.warnings) std::cerr << "percola-fit: warning: " << w << "\n";

    // Both outputs appear only when complete: the table goes to a temporary file that is
    // renamed after the HDF5 file is committed.
    auto file = percola::h5::File::create(out_path);
    percola::io::write_provenance(file, "fit", app.config_to_str(true, false));
    percola::fit::write_fit_file(file, study, inputs.files);
    TemporaryFile table_tmp{table_path + ".tmp." + std::to_string(::getpid())};
    {
      std::ofstream table(table_tmp.path);
      table << percola::fit::markdown_table(study);
      if (!table.good()) throw percola::Error("cannot write " + table_path);
    }
    file.commit();
    std::error_code ec;
    std::filesystem::rename(table_tmp.path, table_path, ec);
    if (ec) {
      std::remove(out_path.c_str());
      throw percola::Error("cannot write " + table_path + ": " + ec.message());
    }
    table_tmp.kept = true;
    std::cerr << "percola-fit: wrote " << out_path << " and " << table_path << "\n";
    std::cout << percola::fit::summary_json(study) << std::endl;
  } catch (const std::exception& e) {
    std::cerr << "percola-fit: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
