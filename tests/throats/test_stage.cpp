// percola-throats end to end: a written checkpoint in, an HDF5 file and a JSON line out;
// bad input gives a one-line error and no output file.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "io/hdf5_file.hpp"
#include "throats/statistics.hpp"
#include "throats/triangulation.hpp"
#include "throats_test_beds.hpp"

namespace percola::throats {
namespace {

namespace fs = std::filesystem;

class ThroatsStage : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("percola_throats_stage_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Runs the stage with `args`; returns its exit status, stdout and stderr in out_, err_.
  int run(const std::string& args) {
    const std::string command = std::string(PERCOLA_BIN_DIR) + "/percola-throats " + args + " >" +
                                (dir_ / "stdout").string() + " 2>" + (dir_ / "stderr").string();
    const int status = std::system(command.c_str());
    out_ = slurp(dir_ / "stdout");
    err_ = slurp(dir_ / "stderr");
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

  static std::string slurp(const fs::path& p) {
    std::ifstream in(p);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }

  static std::string last_line(const std::string& text) {
    std::string t = text;
    while (!t.empty() && t.back() == '\n') t.pop_back();
    const auto nl = t.rfind('\n');
    return nl == std::string::npos ? t : t.substr(nl + 1);
  }

  // The number after "key": in a flat JSON text.
  static double json_value(const std::string& json, const std::string& key) {
    const std::string quoted = "\"" + key + "\": ";
    const auto at = json.find(quoted);
    if (at == std::string::npos) throw std::runtime_error("no key " + key + " in " + json);
    return std::stod(json.substr(at + quoted.size()));
  }

  // Files in the folder other than the stage's captured output and the input.
  std::vector<std::string> stray_files(const std::string& input) const {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(dir_)) {
      const auto name = e.path().filename().string();
      if (name != "stdout" && name != "stderr" && name != input) out.push_back(name);
    }
    return out;
  }

  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  fs::path dir_;
  std::string out_, err_;
};

TEST_F(ThroatsStage, WritesThroatsAndPrintsTheJsonSummary) {
  const Bed bed = testing::jittered_bed(3, 6, 3, 5e-3, 0.05, 1);
  testing::write_checkpoint(path("bed.h5"), bed);
  ASSERT_EQ(run("--in " + path("bed.h5") + " --out " + path("throats.h5") + " --R 2,4,6.5 --bins 12"), 0)
      << err_;
  const std::string json = last_line(out_);
  ASSERT_EQ(json.front(), '{') << json;
  ASSERT_EQ(json.back(), '}') << json;
  // P_p is keyed by R exactly as written on the command line.
  EXPECT_NE(json.find("\"P_p\": {\"2\": "), std::string::npos) << json;
  EXPECT_NE(json.find(", \"4\": "), std::string::npos) << json;
  EXPECT_NE(json.find(", \"6.5\": "), std::string::npos) << json;
  EXPECT_NE(json.find("\"triangulation\": \"delaunay\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"source\": \"" + path("bed.h5") + "\""), std::string::npos) << json;
  for (const char* key : {"R_at_P_p_0.5", "R_at_P_p_0.9", "R_at_P_p_0.99", "R_t", "d"})
    EXPECT_NE(json.find("\"" + std::string(key) + "\": "), std::string::npos) << key;

  // The file agrees with the library run on the same bed, and with the JSON line.
  const auto census = band_facets(bed, ThroatOptions{});
  std::vector<double> diameters;
  for (const auto& f : census.facets) diameters.push_back(f.diameter);
  const auto stats = throat_statistics(diameters, bed.d, {2, 4, 6.5}, 12);
  const auto f = h5::File::open(path("throats.h5"));
  EXPECT_EQ(f.attr_string("/", "stage"), "throats");
  EXPECT_EQ(f.attr_int("/summary", "n_facets"), static_cast<std::int64_t>(stats.n_facets()));
  EXPECT_EQ(json_value(json, "n_facets"), static_cast<double>(stats.n_facets()));
  EXPECT_EQ(f.read_doubles("/constrictions/diameter").size(), stats.n_facets());
  EXPECT_EQ(f.attr_string("/constrictions/diameter", "unit"), "m");
  EXPECT_EQ(f.read_doubles("/constrictions/diameter_over_d").size(), stats.n_facets());
  EXPECT_EQ(f.read_doubles("/histogram/edges_over_d").size(), 13u);
  EXPECT_EQ(f.read_int64("/histogram/counts").size(), 12u);
  EXPECT_EQ(f.read_doubles("/P_p/R"), (std::vector<double>{2, 4, 6.5}));
  const auto value = f.read_doubles("/P_p/value");
  ASSERT_EQ(value.size(), 3u);
  for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(value[i], stats.P_p[i]);
  EXPECT_DOUBLE_EQ(f.attr_double("/summary", "P_p_6.5"), stats.P_p[2]);
  EXPECT_NEAR(json_value(json, "6.5"), stats.P_p[2], 1e-11);
  EXPECT_DOUBLE_EQ(f.attr_double("/summary", "R_t"), stats.R_t);
  EXPECT_NEAR(json_value(json, "R_at_P_p_0.5"), stats.R_at_P_p_50, 1e-9 * stats.R_at_P_p_50);
  EXPECT_EQ(f.attr_string("/summary", "triangulation"), "delaunay");
  EXPECT_EQ(f.attr_string("/summary", "source"), path("bed.h5"));

  // The tangent constriction by default; the in-facet one beside it, from the same facets.
  EXPECT_EQ(f.attr_string("/summary", "constriction"), "tangent");
  EXPECT_NE(json.find("\"constriction\": \"tangent\""), std::string::npos) << json;
  std::vector<double> in_facet;
  std::size_t n_fallback = 0, n_outside = 0;
  for (const auto& c : census.facets) {
    in_facet.push_back(c.diameter_in_facet);
    n_fallback += c.tangent_fallback;
    n_outside += c.tangent_centre_outside;
  }
  const auto in_facet_stats = throat_statistics(in_facet, bed.d, {2, 4, 6.5}, 12);
  EXPECT_EQ(f.read_doubles("/constrictions/diameter_in_facet"), in_facet);
  EXPECT_EQ(f.read_doubles("/constrictions/diameter_tangent"), f.read_doubles("/constrictions/diameter"));
  EXPECT_EQ(f.read_int32("/constrictions/tangent_status").size(), stats.n_facets());
  for (const char* R : {"2", "4", "6.5"}) {
    EXPECT_EQ(f.attr_double("/summary", std::string("P_p_tangent_") + R),
              f.attr_double("/summary", std::string("P_p_") + R));
  }
  EXPECT_DOUBLE_EQ(f.attr_double("/summary", "P_p_in_facet_2"), in_facet_stats.P_p[0]);
  EXPECT_DOUBLE_EQ(f.attr_double("/summary", "P_p_in_facet_6.5"), in_facet_stats.P_p[2]);
  EXPECT_EQ(f.attr_int("/summary", "n_tangent_fallback"), static_cast<std::int64_t>(n_fallback));
  EXPECT_DOUBLE_EQ(f.attr_double("/summary", "fraction_centre_outside"),
                   static_cast<double>(n_outside) / stats.n_facets());
  EXPECT_NEAR(json_value(json, "fraction_centre_outside"), static_cast<double>(n_outside) / stats.n_facets(), 1e-11);
  EXPECT_DOUBLE_EQ(f.attr_double("/summary", "R_at_P_p_0.99_in_facet"), in_facet_stats.R_at_P_p_99);
  EXPECT_NE(f.attr_string("/summary", "R_t_description").find("R_at_P_p_0.99"), std::string::npos);

  // --constriction in-facet: P_p follows the in-facet diameters; both are still written.
  ASSERT_EQ(run("--in " + path("bed.h5") + " --out " + path("in_facet.h5") +
                " --R 2,4,6.5 --bins 12 --constriction in-facet"),
            0)
      << err_;
  EXPECT_NE(last_line(out_).find("\"constriction\": \"in-facet\""), std::string::npos) << out_;
  const auto g = h5::File::open(path("in_facet.h5"));
  EXPECT_EQ(g.attr_string("/summary", "constriction"), "in-facet");
  EXPECT_EQ(g.read_doubles("/constrictions/diameter"), in_facet);
  EXPECT_EQ(g.read_doubles("/P_p/value"), in_facet_stats.P_p);
  EXPECT_EQ(g.attr_double("/summary", "P_p_tangent_6.5"), f.attr_double("/summary", "P_p_6.5"));
  EXPECT_EQ(g.attr_double("/summary", "R_t"), in_facet_stats.R_t);
  EXPECT_EQ(g.attr_int("/summary", "n_tangent_fallback"), f.attr_int("/summary", "n_tangent_fallback"));
}

TEST_F(ThroatsStage, ConfigFileAndRegularOption) {
  testing::write_checkpoint(path("bed.h5"), testing::jittered_bed(3, 6, 3, 5e-3, 0.05, 2));
  {
    std::ofstream cfg(path("throats.toml"));
    cfg << "R = [3, 6.5]\nregular = true\nband-low = 0.25\n";
  }
  // The command line wins over the file: band-high from the command line.
  ASSERT_EQ(run("--in " + path("bed.h5") + " --out " + path("t.h5") + " --config " +
                path("throats.toml") + " --band-high 0.75"),
            0)
      << err_;
  const std::string json = last_line(out_);
  EXPECT_NE(json.find("\"triangulation\": \"regular\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"P_p\": {\"3\": "), std::string::npos) << json;
  EXPECT_NE(json.find(", \"6.5\": "), std::string::npos) << json;
  EXPECT_EQ(json_value(json, "band_low"), 0.25);
  EXPECT_EQ(json_value(json, "band_high"), 0.75);
  const auto f = h5::File::open(path("t.h5"));
  EXPECT_NE(f.attr_string("/", "config").find("band-low=0.25"), std::string::npos);
}

TEST_F(ThroatsStage, HelpListsTheOptionsWithUnits) {
  ASSERT_EQ(run("--help"), 0);
  for (const char* option : {"--in", "--out", "--R", "--regular", "--constriction", "--band-low", "--band-high",
                             "--bins", "--config", "--threads", "dimensionless"})
    EXPECT_NE(out_.find(option), std::string::npos) << option;
}

TEST_F(ThroatsStage, BadInputLeavesNoOutputFile) {
  // A missing file, a file that is not HDF5, a bed too small to triangulate, a bad
  // option value: each exits non-zero with one line on stderr and writes nothing.
  Bed tiny = testing::fcc_bed(2, 4, 2, std::ldexp(1.0, -8));
  tiny.position.resize(3);
  tiny.radius.resize(3);
  tiny.kind.resize(3);
  tiny.id.resize(3);
  testing::write_checkpoint(path("tiny.h5"), tiny);
  {
    std::ofstream junk(path("junk.h5"));
    junk << "not an HDF5 file\n";
  }
  testing::write_checkpoint(path("bed.h5"), testing::fcc_bed(2, 4, 2, std::ldexp(1.0, -8)));
  const std::string out = " --out " + path("out.h5");
  for (const std::string& args :
       {"--in " + path("missing.h5") + out, "--in " + path("junk.h5") + out,
        "--in " + path("tiny.h5") + out, "--in " + path("bed.h5") + out + " --R 2,x",
        "--in " + path("bed.h5") + out + " --band-low 0.9 --band-high 0.1",
        "--in " + path("bed.h5") + out + " --no-such-option",
        "--in " + path("bed.h5") + out + " --constriction inscribed", "--in " + path("bed.h5")}) {
    EXPECT_NE(run(args), 0) << args;
    EXPECT_FALSE(fs::exists(path("out.h5"))) << args;
    ASSERT_FALSE(err_.empty()) << args;
    EXPECT_EQ(last_line(err_).rfind("percola-throats: error: ", 0), 0u) << args << ": " << err_;
    EXPECT_EQ(err_.back(), '\n');
    EXPECT_TRUE(out_.empty()) << args;
  }
  for (const auto& name : stray_files("")) {
    EXPECT_TRUE(name == "tiny.h5" || name == "junk.h5" || name == "bed.h5") << "left behind: " << name;
  }
}

}  // namespace
}  // namespace percola::throats
