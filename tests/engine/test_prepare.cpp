// The prepare stage end to end: a settled bed on a small box, reproducible by seed,
// resumable after a kill, started from a LIGGGHTS dump, and refusing bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>
#include <unistd.h>

#include "core/particles.hpp"
#include "io/hdf5_file.hpp"
#include "util.hpp"

namespace percola {
namespace {

namespace fs = std::filesystem;
const std::string kPrepare = std::string(PERCOLA_BIN_DIR) + "/percola-prepare";

std::string tmp(const std::string& name) {
  return (fs::temp_directory_path() / ("percola_prep_" + std::to_string(::getpid()) + "_" + name)).string();
}

int run(const std::string& args) {
  const int status = std::system((kPrepare + " " + args + " > /dev/null 2>&1").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

const std::string kSmallBox = "--lx 8 --lz 6 --height 10 --quiet";

TEST(Prepare, AnOptionGivenTwiceTakesItsLastValue) {
  // A study's general options followed by more specific ones: --lx 3 then --lx 8 builds
  // the 8 d box.
  const auto out = tmp("twice.h5");
  ASSERT_EQ(run("--lx 3 --lz 6 --height 10 --quiet --lx 8 --out " + out), 0);
  const auto f = h5::File::open(out);
  EXPECT_NEAR(f.attr_double("/box", "Lx"), 8 * f.attr_double("/box", "d"), 1e-12);
  fs::remove(out);
}

TEST(Prepare, SoftParticlesUnderALoadSettleWithinTheEnergyCheck) {
  // Y = 5e6 Pa spheres settling under P0 = 1064 Pa store much elastic energy in their
  // contacts, and velocity Verlet's energy oscillates about its shadow energy by a small
  // fraction of it (1.6e-4 N m g d here, above the check's fixed tolerance of 1e-4): the
  // check allows 1 % of the largest elastic energy on top, so this bed settles, while a
  // timestep that is really too large still stops (next test in test_invariants.cpp).
  const auto out = tmp("soft.h5");
  ASSERT_EQ(run("--lx 10 --lz 5 --height 10 --seed 3 --youngs-modulus 5e6 --poisson 0.4 --overburden-pressure 1064 "
                "--quiet --out " + out), 0);
  EXPECT_TRUE(fs::exists(out));
  fs::remove(out);
}

TEST(Prepare, SmallBoxSettlesWithoutOverlapAndWallsInPlace) {
  const auto out = tmp("a.h5");
  ASSERT_EQ(run(kSmallBox + " --seed 5 --out " + out), 0);
  const auto f = h5::File::open(out);
  EXPECT_EQ(f.attr_string("/", "stage"), "prepare");
  const auto pos = f.read_doubles("/particles/position");
  const auto rad = f.read_doubles("/particles/radius");
  const auto kind = f.read_int32("/particles/kind");
  const double Lx = f.attr_double("/box", "Lx"), Lz = f.attr_double("/box", "Lz");
  const double yb = f.attr_double("/box", "y_bottom"), yt = f.attr_double("/box", "y_top");
  const double d = f.attr_double("/box", "d");
  const std::size_t n = rad.size();
  double worst = 0;
  std::size_t n_bed = 0;
  for (std::size_t a = 0; a < n; ++a) {
    if (kind[a] == int(Kind::Bed)) {
      ++n_bed;
      EXPECT_GT(pos[3 * a + 1], yb) << "bed particle below the bottom plane";
      EXPECT_LT(pos[3 * a + 1], yt) << "bed particle above the top plane";
    }
    if (kind[a] == int(Kind::BottomWall)) EXPECT_NEAR(pos[3 * a + 1], yb + rad[a], 1e-15);
    if (kind[a] == int(Kind::TopWall)) EXPECT_NEAR(pos[3 * a + 1], yt - rad[a], 1e-12);
    for (std::size_t b = a + 1; b < n; ++b) {
      if (kind[a] != int(Kind::Bed) || kind[b] != int(Kind::Bed)) continue;
      double dx = pos[3 * a] - pos[3 * b], dy = pos[3 * a + 1] - pos[3 * b + 1], dz = pos[3 * a + 2] - pos[3 * b + 2];
      dx -= Lx * std::nearbyint(dx / Lx);
      dz -= Lz * std::nearbyint(dz / Lz);
      worst = std::max(worst, rad[a] + rad[b] - std::sqrt(dx * dx + dy * dy + dz * dz));
    }
  }
  std::printf("prepare 8x6x10: %zu bed particles, largest bed overlap %.2e d, band phi %.4f, h = %.2f d\n",
              n_bed, worst / d, f.attr_double("/summary", "phi"), (yt - yb) / d);
  EXPECT_LT(worst, 0.01 * d);
  // A random loose-to-dense packing of frictional spheres: between random loose (0.55)
  // and random close packing (0.64).
  EXPECT_GT(f.attr_double("/summary", "phi"), 0.55);
  EXPECT_LT(f.attr_double("/summary", "phi"), 0.64);
  EXPECT_LT(f.attr_double("/summary", "kinetic_ratio"), 1e-6);

  // The same seed again: identical particle data.
  const auto again = tmp("b.h5");
  ASSERT_EQ(run(kSmallBox + " --seed 5 --out " + again), 0);
  const auto g = h5::File::open(again);
  EXPECT_EQ(g.read_doubles("/particles/position"), pos);
  EXPECT_EQ(g.read_doubles("/particles/velocity"), f.read_doubles("/particles/velocity"));
  fs::remove(out);
  fs::remove(again);
}

TEST(Prepare, KilledRunResumesToTheSameBed) {
  const auto whole = tmp("whole.h5"), split = tmp("split.h5");
  ASSERT_EQ(run(kSmallBox + " --seed 2 --out " + whole), 0);
  // Kill it part-way (SIGKILL, no chance to clean up), then resume from its checkpoint.
  const std::string args = kSmallBox + " --seed 2 --checkpoint-every 0.02 --out " + split;
  percola::test::kill_at_first_checkpoint(kPrepare + " " + args, split + ".ckpt.h5");
  EXPECT_FALSE(fs::exists(split)) << "the run finished before it was killed";
  EXPECT_TRUE(fs::exists(split + ".ckpt.h5")) << "the killed run left no checkpoint";
  ASSERT_EQ(run(args + " --resume"), 0);
  EXPECT_FALSE(fs::exists(split + ".ckpt.h5")) << "the checkpoint is removed once the output is complete";
  const auto a = h5::File::open(whole), b = h5::File::open(split);
  EXPECT_EQ(a.read_doubles("/particles/position"), b.read_doubles("/particles/position"));
  EXPECT_EQ(a.read_doubles("/particles/angular_velocity"), b.read_doubles("/particles/angular_velocity"));
  EXPECT_EQ(a.read_uint64("/contacts/id_i"), b.read_uint64("/contacts/id_i"));
  EXPECT_EQ(a.read_doubles("/contacts/tangential_history"), b.read_doubles("/contacts/tangential_history"));
  fs::remove(whole);
  fs::remove(split);
}

// With seed 3 one loose sphere keeps rolling on a plane (no rolling resistance in the
// model): the settling criterion leaves out the most energetic 1 % and still settles.
TEST(Prepare, ARollingRattlerDoesNotBlockSettling) {
  const auto out = tmp("rattler.h5");
  ASSERT_EQ(run(kSmallBox + " --seed 3 --out " + out), 0);
  const auto f = h5::File::open(out);
  EXPECT_LT(f.attr_double("/summary", "settle_time"), 3.0);
  fs::remove(out);
}

TEST(Prepare, FromLiggghtsDump) {
  const auto out = tmp("dump.h5");
  ASSERT_EQ(run("--quiet --youngs-modulus 5e6 --poisson 0.4 --from-liggghts-dump " +
                std::string(PERCOLA_TEST_DATA) + "/liggghts_small.dump --out " + out), 0);
  const auto f = h5::File::open(out);
  const auto kind = f.read_int32("/particles/kind");
  std::size_t bed = 0, bottom = 0;
  for (auto k : kind) bed += k == int(Kind::Bed), bottom += k == int(Kind::BottomWall);
  EXPECT_EQ(bottom, 200u);
  EXPECT_EQ(bed, 598u);
  EXPECT_DOUBLE_EQ(f.attr_double("/box", "Lx"), 0.1);
  EXPECT_DOUBLE_EQ(f.attr_double("/box", "Lz"), 0.05);
  EXPECT_DOUBLE_EQ(f.attr_double("/box", "y_bottom"), 0.0);
  EXPECT_DOUBLE_EQ(f.attr_double("/material", "youngs_modulus_bed"), 5e6);
  fs::remove(out);
}

TEST(Prepare, BadInputFailsAndLeavesNoFile) {
  const auto out = tmp("bad.h5");
  for (const std::string& bad : std::vector<std::string>{"--lx -1", "--height nan", "--polydispersity 1.5", "--restitution 0",
                                "--from-liggghts-dump /nonexistent.dump", "--from-liggghts-dump " +
                                std::string(PERCOLA_TEST_DATA) + "/README.md"}) {
    EXPECT_NE(run("--quiet " + bad + " --out " + out), 0) << bad;
    EXPECT_FALSE(fs::exists(out)) << bad;
  }
}

}  // namespace
}  // namespace percola
