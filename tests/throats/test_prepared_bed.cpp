// On a bed settled by percola-prepare, plain Delaunay and the regular (radius^2-weighted)
// triangulation give P_p within 0.03 of each other at every R: for a 10 % polydisperse
// bed the weights move few facets.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <unistd.h>

#include "io/hdf5_file.hpp"

namespace {

namespace fs = std::filesystem;

int run(const std::string& command) {
  const int status = std::system((command + " > /dev/null 2>&1").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(ThroatsOnPreparedBed, DelaunayAndRegularAgreeWithin003) {
  const std::string bin = PERCOLA_BIN_DIR;
  const std::string stem = (fs::temp_directory_path() / ("percola_tp_" + std::to_string(::getpid()))).string();
  ASSERT_EQ(run(bin + "/percola-prepare --quiet --lx 8 --lz 8 --height 12 --seed 4 --out " + stem + "_bed.h5"), 0);
  ASSERT_EQ(run(bin + "/percola-throats --in " + stem + "_bed.h5 --out " + stem + "_del.h5"), 0);
  ASSERT_EQ(run(bin + "/percola-throats --regular --in " + stem + "_bed.h5 --out " + stem + "_reg.h5"), 0);
  const auto del = percola::h5::File::open(stem + "_del.h5");
  const auto reg = percola::h5::File::open(stem + "_reg.h5");
  const auto R = del.read_doubles("/P_p/R");
  const auto pd = del.read_doubles("/P_p/value"), pr = reg.read_doubles("/P_p/value");
  ASSERT_EQ(pd.size(), pr.size());
  for (std::size_t k = 0; k < R.size(); ++k) {
    std::printf("R = %.1f: P_p delaunay %.4f, regular %.4f\n", R[k], pd[k], pr[k]);
    EXPECT_NEAR(pd[k], pr[k], 0.03) << "R = " << R[k];
  }
  // The published range at phi ~ 0.58: P_p rises from about 0.17 (R = 2) to 0.93 (R = 6).
  EXPECT_LT(pd.front(), pd.back());
  for (const char* suffix : {"_bed.h5", "_del.h5", "_reg.h5"}) fs::remove(stem + suffix);
}

}  // namespace
