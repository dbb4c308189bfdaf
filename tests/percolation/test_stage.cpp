// percola-shear end to end (docs/model.md, "Stages and files"): the output layout the fit stage and users'
// scripts rely on, bit-for-bit resume after a SIGKILL, and one-line errors with no output
// file for bad input. The same resume in process, for both couplings, without a kill.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "io/provenance.hpp"
#include "shear_test_util.hpp"

namespace percola::percolation {
namespace {

namespace fs = std::filesystem;
using testing::bin;
using testing::run_command;
using testing::scratch;

// A prepared small bed on disk, made once per test process and removed at its end.
const std::string& bed_file() {
  struct BedFile {
    std::string path = scratch("stage_bed.h5");
    BedFile() {
      const std::string command = bin("prepare") + " --lx 6 --lz 5 --height 8 --quiet --seed 4 --out " + path + " > /dev/null";
      if (run_command(command) != 0) throw Error("percola-prepare failed");
    }
    ~BedFile() { fs::remove(path); }
  };
  static const BedFile bed;
  return bed.path;
}

std::string last_line(const std::string& path) {
  std::ifstream in(path);
  std::string line, last;
  while (std::getline(in, line))
    if (!line.empty()) last = line;
  return last;
}

// The summary attributes of the fit stage's contract (lib/fit/inputs.cpp) and the issue.
const std::vector<std::string> kSummaryKeys = {
    "R", "d", "g", "gamma_dot", "gamma_dot_star", "v_p", "v_p_star", "v_p_stderr", "v_p_star_stderr",
    "v_rms", "v_rms_star", "v_rms_star_stderr", "v_rms_bed", "v_rms_bed_star", "n_passes",
    "mean_trap_time", "phi", "P0", "restitution_bed_fine", "fine_density", "coupling",
    "max_overlap_ratio", "dt_bed", "dt_fine", "dt_fraction", "kappa", "wall_seconds", "SLURM_JOB_ID"};

// Bit-for-bit equality of two datasets (NaN marks what a pass has not reached).
bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0);
}

// Everything in the summary except the wall-clock time, as text.
std::string summary_text(const h5::File& f) {
  std::ostringstream out;
  out.precision(17);
  for (const auto& name : f.attr_names("/summary")) {
    if (name == "wall_seconds" || name == "cpu_seconds" || name == "units") continue;
    out << name << "=";
    if (name == "coupling" || name == "SLURM_JOB_ID" || name == "v_p_estimator" || name == "trapping" || name == "control" ||
        name == "stopped_by")
      out << f.attr_string("/summary", name);
    else if (name.rfind("n_", 0) == 0) out << f.attr_int("/summary", name);
    else out << f.attr_double("/summary", name);
    out << "\n";
  }
  return out.str();
}

const std::string kSheared = " --gamma-dot 4.43 --kappa 150 --quiet";

TEST(ShearStage, OutputLayoutAndSummary) {
  const std::string out = scratch("layout.h5"), log = scratch("layout.log");
  ASSERT_EQ(run_command(bin("shear") + " --in " + bed_file() + " --out " + out + kSheared +
                        " --R 7 --coupling tracer --passes 3 --active-fines 2 --max-time 3 --seed 2 > " + log),
            0);
  const auto f = h5::File::open(out);
  EXPECT_EQ(f.attr_string("/", "stage"), "shear");
  for (const auto& key : kSummaryKeys) EXPECT_TRUE(f.has_attr("/summary", key)) << key;
  const double d = f.attr_double("/summary", "d"), g = f.attr_double("/summary", "g");
  const double v_p = f.attr_double("/summary", "v_p");
  const auto n_passes = f.attr_int("/summary", "n_passes");
  EXPECT_GE(n_passes, 3);
  EXPECT_EQ(f.attr_string("/summary", "coupling"), "tracer");
  EXPECT_DOUBLE_EQ(f.attr_double("/summary", "R"), 7.0);
  EXPECT_NEAR(f.attr_double("/summary", "v_p_star"), -v_p / std::sqrt(g * d), 1e-12);
  EXPECT_NEAR(f.attr_double("/summary", "v_rms_star"), f.attr_double("/summary", "v_rms") / std::sqrt(g * d), 1e-12);
  EXPECT_NEAR(f.attr_double("/summary", "gamma_dot_star"), 4.43 * std::sqrt(d / g), 1e-12);
  EXPECT_LT(v_p, 0) << "fines percolate downward";
  EXPECT_GT(f.attr_double("/summary", "v_p_stderr"), 0);
  EXPECT_GT(f.attr_double("/summary", "dt_bed"), f.attr_double("/summary", "dt_fine"));
  // Datasets with units.
  for (const std::string name :
       {"/passes/entry_time", "/passes/exit_time", "/passes/entry_height", "/passes/exit_height",
        "/passes/band_displacement", "/passes/band_time", "/passes/status", "/trapping/duration",
        "/depth/time", "/depth/mean_depth", "/samples/time", "/samples/sum_vy_fine", "/samples/phi",
        "/particles/position", "/contacts/tangential_history", "/tracer/neighbours/tangential_history"}) {
    EXPECT_TRUE(f.exists(name)) << name;
    if (f.exists(name)) EXPECT_TRUE(f.has_attr(name, "unit")) << name;
  }
  // + the passes in flight: each of the 2 slots holds one, or a completed pass's fine that
  // is still followed for the drift's lags.
  const auto records = std::int64_t(f.read_doubles("/passes/entry_time").size());
  EXPECT_GE(records, n_passes);
  EXPECT_LE(records, n_passes + 2);
  EXPECT_TRUE(f.exists("/drift/mean_displacement"));
  EXPECT_LT(f.attr_double("/summary", "v_d"), 0) << "the bulk drift is downward too";
  // The final System is a valid checkpoint.
  const System s = read_state(f, {"shear"});
  EXPECT_GT(s.particles.size(), 200u);
  EXPECT_DOUBLE_EQ(s.params.gamma_dot, 4.43);
  // The JSON line repeats the summary.
  const std::string json = last_line(log);
  ASSERT_FALSE(json.empty());
  EXPECT_EQ(json.front(), '{');
  const auto at = json.find("\"v_p_star\": ");
  ASSERT_NE(at, std::string::npos);
  EXPECT_NEAR(std::stod(json.substr(at + 12)), f.attr_double("/summary", "v_p_star"), 1e-12);
  EXPECT_NE(json.find("\"coupling\": \"tracer\""), std::string::npos);
  fs::remove(out);
  fs::remove(log);
}

// A run killed part-way (SIGKILL: no chance to clean up) and resumed from its checkpoint
// ends with the same summary and data as the unsplit run.
void killed_run_resumes(const std::string& coupling_args, const std::string& name) {
  const std::string whole = scratch(name + "_whole.h5"), split = scratch(name + "_split.h5");
  const std::string args = " --in " + bed_file() + kSheared + coupling_args + " --checkpoint-every 0.01";
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(run_command(bin("shear") + args + " --out " + whole + " > /dev/null"), 0);
  const double unsplit = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // Kill it at about half its duration (the result must not depend on when).
  char timeout[32];
  std::snprintf(timeout, sizeof timeout, "%.2f", std::max(0.3, 0.5 * unsplit));
  run_command("timeout -s KILL " + std::string(timeout) + " " + bin("shear") + args + " --out " + split +
              " > /dev/null 2>&1");
  EXPECT_FALSE(fs::exists(split)) << "a killed run must leave no output";
  const bool had_checkpoint = fs::exists(split + ".ckpt.h5");
  ASSERT_EQ(run_command(bin("shear") + args + " --resume --out " + split + " > /dev/null"), 0);
  EXPECT_FALSE(fs::exists(split + ".ckpt.h5")) << "the checkpoint is removed once the output is complete";
  const auto a = h5::File::open(whole), b = h5::File::open(split);
  EXPECT_EQ(summary_text(a), summary_text(b));
  for (const std::string set : {"/passes/exit_time", "/passes/band_time", "/passes/vy2_sum", "/samples/sum_vy_fine",
                                "/samples/phi", "/depth/mean_depth", "/trapping/duration", "/particles/position",
                                "/particles/velocity", "/contacts/tangential_history"})
    EXPECT_TRUE(same_bits(a.read_doubles(set), b.read_doubles(set))) << set;
  std::printf("%s resume: the killed run (after %s s of %.1f s) %s a checkpoint; summary identical: %s\n",
              name.c_str(), timeout, unsplit, had_checkpoint ? "had left" : "had not yet written",
              summary_text(a) == summary_text(b) ? "yes" : "no");
  fs::remove(whole);
  fs::remove(split);
}

TEST(ShearStage, KilledTracerRunResumesBitForBit) {
  killed_run_resumes(" --R 6 --coupling tracer --passes 3 --active-fines 3 --max-time 1.5 --seed 9", "tracer");
}

TEST(ShearStage, KilledTwoWayRunResumesBitForBit) {
  killed_run_resumes(" --R 3 --coupling two-way --passes 2 --active-fines 3 --max-time 0.25 --seed 9", "two-way");
}

// In process: a run written to a checkpoint mid-way and continued from the file equals
// the unsplit run, for both couplings (fine state, histories and accumulators included).
void checkpoint_continues(Coupling coupling, double hold_after = 0) {
  const System bed = testing::sheared_bed(4.43, 0.2);
  ShearOptions o;
  o.hold_after = hold_after;
  o.size_ratio = coupling == Coupling::Tracer ? 5 : 3;
  o.coupling = coupling;
  o.passes = 0;
  o.max_time = 0.25;
  o.active_fines = 4;
  o.seed = 31;
  ShearRun whole(bed, o), first(bed, o);
  whole.run();
  while (first.elapsed() < 0.11) first.advance();
  const std::string path = scratch(std::string("inproc_") + coupling_name(coupling) + ".h5");
  {
    auto f = h5::File::create(path);
    io::write_provenance(f, "shear-checkpoint", "test");
    first.write_checkpoint(f, 0);
    f.commit();
  }
  ShearRun resumed = ShearRun::from_checkpoint(h5::File::open(path));
  fs::remove(path);
  resumed.check_resume_compatible(o);
  resumed.run();
  ShearSummary a = whole.summary(0), b = resumed.summary(0);
  a.cpu_seconds = b.cpu_seconds = 0;  // the clock, not the run
  EXPECT_EQ(summary_json(a), summary_json(b));
  for (std::size_t k = 0; k < whole.fine_count(); ++k) {
    EXPECT_EQ(whole.fine_y(k), resumed.fine_y(k));
    EXPECT_EQ(whole.fine_vy(k), resumed.fine_vy(k));
  }
  EXPECT_EQ(whole.system().particles.x, resumed.system().particles.x);
  EXPECT_EQ(whole.system().particles.vy, resumed.system().particles.vy);
  EXPECT_EQ(whole.system().time, resumed.system().time);
  const Results ra = whole.results(), rb = resumed.results();
  ASSERT_EQ(ra.passes.size(), rb.passes.size());
  for (std::size_t i = 0; i < ra.passes.size(); ++i) {
    EXPECT_EQ(ra.passes[i].band_time, rb.passes[i].band_time);
    EXPECT_EQ(ra.passes[i].vy2_sum, rb.passes[i].vy2_sum);
  }
  ASSERT_EQ(ra.traps.size(), rb.traps.size());
  EXPECT_GT(ra.passes.size(), 0u);
  EXPECT_EQ(ra.n_held, rb.n_held);
  if (hold_after > 0) EXPECT_GT(ra.n_held, 0) << "no fine was held: the test does not test the hold";
  if (coupling == Coupling::Tracer) {
    EXPECT_EQ(whole.tracer().x, resumed.tracer().x);
    EXPECT_EQ(whole.tracer().wz, resumed.tracer().wz);
  }
  // A different run is refused.
  ShearOptions other = o;
  other.size_ratio = 6;
  EXPECT_THROW(resumed.check_resume_compatible(other), Error);
}

TEST(ShearStage, CheckpointContinuesBitForBitTracer) { checkpoint_continues(Coupling::Tracer); }
TEST(ShearStage, CheckpointContinuesBitForBitTwoWay) { checkpoint_continues(Coupling::TwoWay); }
// Held fines (a hold far shorter than the study's, so that some are held in 0.25 s): the
// progress of each pass travels in the checkpoint.
TEST(ShearStage, CheckpointContinuesBitForBitWithHeldFines) { checkpoint_continues(Coupling::Tracer, 0.02); }

TEST(ShearStage, BadInputFailsWithOneLineAndNoFile) {
  const std::string out = scratch("bad.h5"), err = scratch("bad.err");
  const std::string base = " --passes 1 --quiet --out " + out;
  const std::string junk = scratch("junk.h5");
  {
    std::ofstream j(junk);
    j << "not hdf5";
  }
  const std::string wrong_stage = scratch("wrong_stage.h5");
  {
    auto f = h5::File::create(wrong_stage);
    io::write_provenance(f, "throats", "test");
    f.commit();
  }
  const std::string bed = "--in " + bed_file() + " --max-time 0.01";
  const std::vector<std::string> cases = {
      bed + " --R 1",
      bed + " --R 60",
      bed + " --R nan",
      bed + " --gamma-dot nan",
      bed + " --gamma-dot -1",
      bed + " --P0 -5",
      bed + " --band-low 0.9 --band-high 0.5",
      bed + " --active-fines 0",
      bed + " --dt-fraction 2",
      bed + " --restitution-bed-fine 0",
      "--in " + bed_file() + " --max-time inf",
      "--in /nonexistent/bed.h5 --max-time 0.01",
      "--in " + junk + " --max-time 0.01",
      "--in " + wrong_stage + " --max-time 0.01",
  };
  for (const auto& c : cases) {
    fs::remove(out);
    const int rc = run_command(bin("shear") + " " + c + base + " > /dev/null 2> " + err);
    EXPECT_NE(rc, 0) << c;
    EXPECT_FALSE(fs::exists(out)) << c;
    std::ifstream in(err);
    std::string first, rest;
    std::getline(in, first);
    std::getline(in, rest, '\0');
    EXPECT_EQ(first.rfind("percola-shear: error: ", 0), 0u) << c << " -> " << first;
    EXPECT_TRUE(rest.empty()) << c << " -> more than one line: " << rest;
  }
  EXPECT_NE(run_command(bin("shear") + " --in " + bed_file() + " --out bad.txt --quiet > /dev/null 2>&1"), 0);
  fs::remove(junk);
  fs::remove(wrong_stage);
  fs::remove(err);
}

}  // namespace
}  // namespace percola::percolation
