#pragma once
// Small writers of shear- and throats-stage files in the contract's layout, a seeded
// Gaussian generator (the same numbers on every platform, unlike std::normal_distribution)
// and a scratch folder, shared by the fit tests.
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "io/hdf5_file.hpp"
#include "io/provenance.hpp"

namespace percola::fit::testing {

// Box-Muller on a 64-bit Mersenne twister: deterministic for a seed.
class GaussianNoise {
 public:
  explicit GaussianNoise(std::uint64_t seed) : engine_(seed) {}
  double operator()() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = (static_cast<double>(engine_() >> 11) + 1.0) * 0x1.0p-53;  // (0, 1]
    const double u2 = static_cast<double>(engine_() >> 11) * 0x1.0p-53;
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2 * M_PI * u2);
    has_spare_ = true;
    return r * std::cos(2 * M_PI * u2);
  }

 private:
  std::mt19937_64 engine_;
  double spare_ = 0;
  bool has_spare_ = false;
};

// One shear run, given in scaled quantities; the SI attributes follow from d and g.
struct ShearRun {
  double R = 2;
  double d = 0.005;
  double g = 9.81;
  double gamma_dot_star = 0.05;
  double v_p_star = 0.05;
  double v_p_star_stderr = 0.002;
  double v_rms_star = 0.2;
  double v_rms_star_stderr = 0.005;
  std::int64_t n_passes = 100;
  double restitution_bed_fine = 0.8;
  double fine_density = 2500;
  std::string coupling = "two-way";
  // The mean-depth slope and the insertions (written when n_inserted >= 0).
  std::int64_t n_inserted = -1;
  double v_depth_star = std::numeric_limits<double>::quiet_NaN();
  double v_depth_star_stderr = std::numeric_limits<double>::quiet_NaN();
};

inline void write_shear_file(const std::string& path, const ShearRun& run) {
  auto f = h5::File::create(path);
  io::write_provenance(f, "shear", "fixture");
  const std::string s = "/summary";
  const double velocity = std::sqrt(run.g * run.d);
  const double gamma_dot = run.gamma_dot_star * std::sqrt(run.g / run.d);
  f.set_attr(s, "R", run.R);
  f.set_attr(s, "d", run.d);
  f.set_attr(s, "g", run.g);
  f.set_attr(s, "gamma_dot", gamma_dot);
  f.set_attr(s, "gamma_dot_star", gamma_dot * std::sqrt(run.d / run.g));
  f.set_attr(s, "v_p", -run.v_p_star * velocity);
  f.set_attr(s, "v_p_star", run.v_p_star);
  f.set_attr(s, "v_p_stderr", run.v_p_star_stderr * velocity);
  f.set_attr(s, "v_p_star_stderr", run.v_p_star_stderr);
  f.set_attr(s, "v_rms", run.v_rms_star * velocity);
  f.set_attr(s, "v_rms_star", run.v_rms_star);
  f.set_attr(s, "v_rms_star_stderr", run.v_rms_star_stderr);
  f.set_attr(s, "v_rms_bed", 0.5 * run.v_rms_star * velocity);
  f.set_attr(s, "n_passes", run.n_passes);
  f.set_attr(s, "mean_trap_time", 1.0);
  f.set_attr(s, "phi", 0.575);
  f.set_attr(s, "P0", 100.0);
  f.set_attr(s, "restitution_bed_fine", run.restitution_bed_fine);
  f.set_attr(s, "fine_density", run.fine_density);
  f.set_attr(s, "coupling", run.coupling);
  if (run.n_inserted >= 0) {
    f.set_attr(s, "n_inserted", run.n_inserted);
    f.set_attr(s, "v_depth", -run.v_depth_star * velocity);
    f.set_attr(s, "v_depth_star", run.v_depth_star);
    f.set_attr(s, "v_depth_star_stderr", run.v_depth_star_stderr);
  }
  f.commit();
}

inline void write_throats_file(const std::string& path, const std::vector<double>& R,
                               const std::vector<double>& passing_probability, double d = 0.005) {
  auto f = h5::File::create(path);
  io::write_provenance(f, "throats", "fixture");
  f.write("/P_p/R", R, "1");
  f.write("/P_p/value", passing_probability, "1");
  f.set_attr("/summary", "d", d);
  f.set_attr("/summary", "R_t", 6.5);
  f.set_attr("/summary", "n_facets", std::int64_t{10000});
  f.commit();
}

// A fresh folder under the system temp dir, removed with its contents at the end.
class ScratchDir {
 public:
  explicit ScratchDir(const std::string& name)
      : path_(std::filesystem::temp_directory_path() /
              ("percola_fit_" + name + "_" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace percola::fit::testing
