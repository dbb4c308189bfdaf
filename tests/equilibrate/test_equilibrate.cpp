// The equilibrate stage end to end on a small bed at gd* = 0.1: it finds P0 with the band's
// phi in 0.57..0.58 and holds it there at fixed P0, the streamwise profile is linear, the
// bed's fluctuations barely depend on the stabilising gain, a killed run resumes to the
// same state, and bad input fails cleanly.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <unistd.h>
#include <vector>

#include "io/hdf5_file.hpp"
#include "../engine/util.hpp"

namespace {

namespace fs = std::filesystem;
const std::string kBin = PERCOLA_BIN_DIR;

std::string tmp(const std::string& name) {
  return (fs::temp_directory_path() / ("percola_eq_" + std::to_string(::getpid()) + "_" + name)).string();
}

int run(const std::string& command) {
  const int status = std::system((command + " > /dev/null 2>&1").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// gd* = 0.1 at d = 5 mm, g = 9.81: gamma_dot = 0.1 / sqrt(d / g).
const double kGammaDot = 0.1 / std::sqrt(0.005 / 9.81);

class Equilibrate : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    bed_ = tmp("bed.h5");
    ASSERT_EQ(run(kBin + "/percola-prepare --quiet --lx 8 --lz 6 --height 10 --seed 8 --out " + bed_), 0);
  }
  static void TearDownTestSuite() { fs::remove(bed_); }
  static std::string equilibrate(const std::string& out, const std::string& extra = "") {
    return kBin + "/percola-equilibrate --quiet --in " + bed_ + " --out " + out + " --gamma-dot " +
           std::to_string(kGammaDot) + " " + extra;
  }
  static std::string bed_;
};
std::string Equilibrate::bed_;

TEST_F(Equilibrate, FindsP0AndHoldsPhiInRangeWithALinearProfile) {
  const auto out = tmp("a.h5");
  ASSERT_EQ(run(equilibrate(out)), 0);
  const auto f = percola::h5::File::open(out);
  EXPECT_EQ(f.attr_string("/", "stage"), "equilibrate");
  const double phi = f.attr_double("/summary", "phi");
  const double se = f.attr_double("/summary", "phi_stderr");
  const double lin = f.attr_double("/summary", "profile_linearity_error");
  std::printf("gd* = 0.1: P0 = %.1f Pa, phi = %.4f +- %.4f, I = %.3f, profile error %.3f, v_rms* %.4f\n",
              f.attr_double("/summary", "P0"), phi, se, f.attr_double("/summary", "inertial_number"), lin,
              f.attr_double("/summary", "v_rms_bed") / std::sqrt(9.81 * 0.005));
  EXPECT_EQ(f.attr_int("/summary", "converged"), 1);
  EXPECT_EQ(f.attr_int("/summary", "phi_controlled"), 1);
  EXPECT_GE(phi, 0.57);
  EXPECT_LE(phi, 0.58);
  EXPECT_LT(se, 0.002);
  // Every window of the verification at fixed P0 stays in the range, within the window
  // noise (about 0.002 on this bed).
  const auto windows = f.read_doubles("/verification/window_phi");
  EXPECT_GE(double(windows.size()) * f.attr_double("/verification", "window_strain"), 3.0 - 1e-9);
  for (double w : windows) {
    EXPECT_GT(w, 0.57 - 0.005);
    EXPECT_LT(w, 0.58 + 0.005);
  }
  EXPECT_LT(lin, 0.05) << "streamwise profile not linear within 5 % of gamma_dot h";
  fs::remove(out);
}

TEST_F(Equilibrate, BedFluctuationsBarelyDependOnTheStabilisingGain) {
  // The force acts on v_x only; the vertical fluctuations that sift fines come from the
  // shear itself (v_rms* ~ gd*). Halving or doubling kappa may change them by no more
  // than 15 %: beds of different seeds at the same kappa already differ by about 3 %
  // (0.097, 0.099, 0.101 measured), and the P0 each run settles on moves I, and with it
  // v_rms*, by a few per cent more.
  std::vector<double> vrms;
  for (const char* k : {"75", "150", "300"}) {
    const auto out = tmp(std::string("k") + k + ".h5");
    ASSERT_EQ(run(equilibrate(out, std::string("--kappa ") + k)), 0) << k;
    const auto f = percola::h5::File::open(out);
    vrms.push_back(f.attr_double("/summary", "v_rms_bed"));
    std::printf("kappa %s: v_rms_bed* = %.4f, profile error %.3f, phi %.4f\n", k,
                vrms.back() / std::sqrt(9.81 * 0.005), f.attr_double("/summary", "profile_linearity_error"),
                f.attr_double("/summary", "phi"));
    fs::remove(out);
  }
  EXPECT_NEAR(vrms[0] / vrms[1], 1.0, 0.15);
  EXPECT_NEAR(vrms[2] / vrms[1], 1.0, 0.15);
}

TEST_F(Equilibrate, KilledRunResumesToTheSameState) {
  const auto whole = tmp("whole.h5"), split = tmp("split.h5");
  ASSERT_EQ(run(equilibrate(whole)), 0);
  const std::string args = equilibrate(split, "--checkpoint-every 0.05");
  const std::string ckpt = split + ".ckpt.h5";
  percola::test::kill_at_first_checkpoint(args, ckpt);
  EXPECT_FALSE(fs::exists(split)) << "the run finished before it was killed";
  EXPECT_TRUE(fs::exists(ckpt)) << "the killed run left no checkpoint";
  ASSERT_EQ(run(args + " --resume"), 0);
  const auto a = percola::h5::File::open(whole), b = percola::h5::File::open(split);
  EXPECT_EQ(a.attr_double("/summary", "P0"), b.attr_double("/summary", "P0"));
  EXPECT_EQ(a.attr_double("/summary", "phi"), b.attr_double("/summary", "phi"));
  EXPECT_EQ(a.read_doubles("/particles/position"), b.read_doubles("/particles/position"));
  EXPECT_EQ(a.read_doubles("/history/phi"), b.read_doubles("/history/phi"));
  fs::remove(whole);
  fs::remove(split);
}

TEST_F(Equilibrate, BadInputFailsAndLeavesNoFile) {
  const auto out = tmp("bad.h5");
  for (const std::string& extra : std::vector<std::string>{"--phi-min 0.6 --phi-max 0.58", "--phi-max 0.8",
                                                           "--phi-min nan", "--kappa -1"}) {
    EXPECT_NE(run(equilibrate(out, extra)), 0) << extra;
    EXPECT_FALSE(fs::exists(out)) << extra;
  }
  EXPECT_NE(run(kBin + "/percola-equilibrate --in /nonexistent.h5 --out " + out + " --gamma-dot 1"), 0);
  EXPECT_NE(run(kBin + "/percola-equilibrate --in " + std::string(PERCOLA_TEST_DATA) + "/README.md --out " + out +
                " --gamma-dot 1"), 0);
  EXPECT_NE(run(kBin + "/percola-equilibrate --in " + bed_ + " --out " + out + " --gamma-dot -1"), 0);
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
