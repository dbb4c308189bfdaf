// percola-fit end to end on fixture files: exit status, the JSON line, the Markdown table,
// the HDF5 result, and that a bad input leaves nothing behind.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "fit/models.hpp"
#include "fixtures.hpp"
#include "io/hdf5_file.hpp"

namespace percola::fit {
namespace {

using testing::ScratchDir;
using testing::ShearRun;

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

struct Run {
  int exit_code;
  std::string out, err;
};

Run run_fit(const ScratchDir& dir, const std::string& arguments) {
  const std::string out = dir.file("stdout.txt"), err = dir.file("stderr.txt");
  const std::string command =
      std::string(PERCOLA_BIN_DIR) + "/percola-fit " + arguments + " >" + out + " 2>" + err;
  const int status = std::system(command.c_str());
  return Run{WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
}

// Shear runs for R = 2, 3 (Eq. 2 up to the peak at gd* = 0.14, then vp* ~ 1/gd*, 2 % noise)
// and R = 7 (free sifting), and a throats table.
void write_study(const ScratchDir& dir) {
  testing::GaussianNoise noise(99);
  int index = 0;
  for (double R : {2.0, 3.0, 7.0}) {
    const double pp = R == 2 ? 0.17 : R == 3 ? 0.35 : 1.0, c2 = R == 2 ? 6.0 : 4.0;
    const double c1 = default_c1(R), peak = 0.14;
    const double at_peak = low_shear_v_p_star(peak, c1, c2, pp);
    for (double gd : {0.01, 0.02, 0.04, 0.07, 0.1, 0.14, 0.2, 0.4, 0.8, 1.6}) {
      ShearRun run;
      run.R = R;
      run.gamma_dot_star = gd;
      const double truth = gd <= peak ? low_shear_v_p_star(gd, c1, c2, pp) : at_peak * peak / gd;
      run.v_p_star_stderr = 0.02 * truth;
      run.v_p_star = truth + run.v_p_star_stderr * noise();
      run.v_rms_star = 0.8 * gd + 0.05;
      testing::write_shear_file(dir.file("shear_" + std::to_string(index++) + ".h5"), run);
    }
  }
  testing::write_throats_file(dir.file("throats.h5"), {2, 3, 4, 5, 6, 7},
                              {0.17, 0.35, 0.55, 0.75, 0.93, 1.0});
}

TEST(FitStage, FitsAStudyAndWritesItsOutputs) {
  ScratchDir dir("stage_ok");
  write_study(dir);
  const auto out = dir.file("fit.h5");
  const auto r = run_fit(dir, "--in '" + dir.file("shear_*.h5") + "' --in " +
                                  dir.file("throats.h5") + " --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto stdout_lines = lines(r.out);
  ASSERT_FALSE(stdout_lines.empty());
  const auto& json = stdout_lines.back();
  EXPECT_EQ(json.front(), '{');
  EXPECT_EQ(json.back(), '}');
  for (const char* key : {"\"c2\":", "\"C\":", "\"a\":", "\"b\":", "\"A\":", "\"B\":", "\"peaks\":",
                          "\"chi2_red\":", "\"n_points\":"})
    EXPECT_NE(json.find(key), std::string::npos) << key << " missing in " << json;
  EXPECT_EQ(json.find("nan"), std::string::npos);

  // The Markdown table next to --out.
  const auto table = slurp(dir.file("fit.md"));
  EXPECT_NE(table.find("| R | P_p | c1 | c2 |"), std::string::npos) << table;
  EXPECT_NE(table.find("| 3 |"), std::string::npos);

  const auto f = h5::File::open(out);
  EXPECT_EQ(f.attr_string("/", "stage"), "fit");
  EXPECT_TRUE(f.has_attr("/", "config"));
  EXPECT_EQ(f.attr_int("/summary", "n_groups"), 3);
  EXPECT_EQ(f.attr_int("/summary", "n_shear_files"), 30);
  // c2 for R = 2 recovered from 2 % noise within three reported errors.
  const double c2 = f.attr_double("/groups/R=2/low_shear", "c2");
  const double c2_err = f.attr_double("/groups/R=2/low_shear", "c2_stderr");
  EXPECT_LE(std::abs(c2 - 6.0), 3 * c2_err) << c2 << " +- " << c2_err;
  EXPECT_EQ(f.attr_double("/summary", "c2_R=2"), c2);
  EXPECT_EQ(f.attr_string("/groups/R=7/low_shear", "status"), "not fitted");
  EXPECT_EQ(f.read_doubles("/groups/R=2/low_shear/curve_v_p_star").size(), 201u);
  EXPECT_EQ(f.read_doubles("/groups/R=2/data/v_p_star").size(), 10u);
  EXPECT_EQ(f.read_int32("/groups/R=2/data/used_low_shear").size(), 10u);
  EXPECT_EQ(f.attr_string("/groups/R=2/data/gamma_dot", "unit"), "1/s");
  EXPECT_GT(f.read_doubles("/universal/v_p_prime").size(), 100u);
  const double a = f.attr_double("/high_shear_rate", "a");
  EXPECT_LE(std::abs(a - 1.0), 3 * f.attr_double("/high_shear_rate", "a_stderr"));
}

TEST(FitStage, TablePathAndConfigFile) {
  ScratchDir dir("stage_config");
  write_study(dir);
  const auto config = dir.file("fit.toml");
  std::ofstream(config) << "out = \"" << dir.file("from_config.h5") << "\"\n"
                        << "low-shear-max-gd = 0.05\n";
  const auto r = run_fit(dir, "--config " + config + " --in '" + dir.file("*.h5") + "' --table " +
                                  dir.file("params.md"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(std::filesystem::exists(dir.file("from_config.h5")));
  EXPECT_TRUE(std::filesystem::exists(dir.file("params.md")));
  const auto f = h5::File::open(dir.file("from_config.h5"));
  EXPECT_EQ(f.attr_int("/groups/R=2/low_shear", "n_points"), 3);  // gd* 0.01, 0.02, 0.04
}

TEST(FitStage, BadInputLeavesNoOutput) {
  ScratchDir dir("stage_bad");
  write_study(dir);
  ShearRun broken;
  broken.v_p_star = std::nan("");
  testing::write_shear_file(dir.file("shear_broken.h5"), broken);
  const auto out = dir.file("fit.h5");
  const auto r = run_fit(dir, "--in '" + dir.file("*.h5") + "' --out " + out);
  EXPECT_NE(r.exit_code, 0);
  const auto err = lines(r.err);
  ASSERT_FALSE(err.empty());
  EXPECT_EQ(err.back().rfind("percola-fit: error: ", 0), 0u) << r.err;
  EXPECT_NE(err.back().find("shear_broken.h5"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_FALSE(std::filesystem::exists(dir.file("fit.md")));
  for (const auto& entry : std::filesystem::directory_iterator(dir.path()))
    EXPECT_EQ(entry.path().string().find(".tmp."), std::string::npos) << entry.path();
}

TEST(FitStage, UsageErrors) {
  ScratchDir dir("stage_usage");
  auto r = run_fit(dir, "--in '" + dir.file("nothing_*.h5") + "' --out " + dir.file("x.h5"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("matches no file"), std::string::npos) << r.err;
  r = run_fit(dir, "--in " + dir.file("a.h5"));  // no --out
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(lines(r.err).size(), 1u) << r.err;
  r = run_fit(dir, "--help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("--low-shear-max-gd"), std::string::npos);
  EXPECT_NE(r.out.find("s^-1"), std::string::npos);
}

}  // namespace
}  // namespace percola::fit
