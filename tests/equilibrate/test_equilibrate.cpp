// The equilibrate stage end to end on a small bed at gd* = 0.1: it finds P0 with the band's
// phi in 0.57..0.58 and holds it there at fixed P0, the streamwise profile is linear, the
// bed's fluctuations barely depend on the control's gain, a killed run resumes to the
// same state, and bad input fails cleanly; the layer profile control holds the profile at
// low and high shear.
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

TEST_F(Equilibrate, BedFluctuationsBarelyDependOnTheControlGain) {
  // The layer control steers each layer's mean and leaves relative motion alone; its
  // integral carries the steady load, so halving or doubling its gain may change the
  // vertical fluctuations that sift fines (v_rms* ~ gd*) by no more than 15 %: beds of
  // different seeds already differ by about 3 %, and the P0 each run settles on moves I,
  // and with it v_rms*, by a few per cent more.
  std::vector<double> vrms;
  for (const char* k : {"0.5", "1", "2"}) {
    const auto out = tmp(std::string("g") + k + ".h5");
    ASSERT_EQ(run(equilibrate(out, std::string("--control-gain ") + k)), 0) << k;
    const auto f = percola::h5::File::open(out);
    vrms.push_back(f.attr_double("/summary", "v_rms_bed"));
    std::printf("gain %s: v_rms_bed* = %.4f, profile error %.3f, phi %.4f, control/contact force %.3f\n", k,
                vrms.back() / std::sqrt(9.81 * 0.005), f.attr_double("/summary", "profile_linearity_error"),
                f.attr_double("/summary", "phi"), f.attr_double("/summary", "control_force_ratio"));
    fs::remove(out);
  }
  EXPECT_NEAR(vrms[0] / vrms[1], 1.0, 0.15);
  EXPECT_NEAR(vrms[2] / vrms[1], 1.0, 0.15);
}

TEST_F(Equilibrate, TheLayerControlHoldsTheProfileAtLowAndHighShear) {
  // docs/model.md, "Profile control": linear within 5 % of gamma_dot h at gd* = 0.01,
  // where the drag lets the bed creep under a sliding top layer, and at gd* = 1, where the
  // control's RMS force is below a tenth of the contact force's. Short runs: a wide phi
  // range, so that the first window lands in it, and a verification of 0.5 strain units at
  // gd* = 0.01 (a few seconds) and 2 at gd* = 1 (a fraction of a second).
  for (const double gd : {0.01, 1.0}) {
    const auto out = tmp("lin.h5");
    const std::string cmd = kBin + "/percola-equilibrate --quiet --in " + bed_ + " --out " + out + " --gamma-dot " +
                            std::to_string(gd / std::sqrt(0.005 / 9.81)) +
                            " --spinup-strain 0.5 --window-strain 0.25 --max-windows 8 --phi-min 0.50 --phi-max 0.62"
                            " --verify-strain " + (gd < 0.1 ? "0.5" : "2");
    ASSERT_EQ(run(cmd), 0) << gd;
    const auto f = percola::h5::File::open(out);
    const double lin = f.attr_double("/summary", "profile_linearity_error");
    const double ratio = f.attr_double("/summary", "control_force_ratio");
    std::printf("gd* = %g, layer control: profile error %.4f, control/contact force %.3f, K_p %.0f 1/s\n", gd, lin,
                ratio, f.attr_double("/summary", "control_proportional_gain"));
    EXPECT_EQ(f.attr_string("/summary", "control"), "layer");
    // A verification ran (its windows averaged the profile), whether or not its halves agreed.
    ASSERT_GE(f.read_doubles("/verification/window_phi").size(), 2u) << gd;
    EXPECT_LT(lin, 0.05) << gd;
    if (gd >= 1) EXPECT_LT(ratio, 0.1);
    fs::remove(out);
  }
  // The drag at the same low shear rate does not hold it: its force kappa gamma_dot m dv is
  // far below the frictional load mu g m at gd* = 0.01.
  const auto out = tmp("lin-drag.h5");
  ASSERT_EQ(run(kBin + "/percola-equilibrate --quiet --in " + bed_ + " --out " + out + " --gamma-dot " +
                std::to_string(0.01 / std::sqrt(0.005 / 9.81)) +
                " --spinup-strain 0.5 --window-strain 0.25 --max-windows 8 --phi-min 0.50 --phi-max 0.62"
                " --verify-strain 0.5 --control drag --kappa 150"),
            0);
  const auto f = percola::h5::File::open(out);
  const double lin = f.attr_double("/summary", "profile_linearity_error");
  std::printf("gd* = 0.01, drag kappa = 150: profile error %.4f\n", lin);
  EXPECT_GT(lin, 0.1);
  fs::remove(out);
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
