// Restart and threads: N steps in one run equal N/2 steps, a checkpoint, a fresh process
// state read from the file and N/2 more, bit for bit (positions, velocities, contact
// histories); and 1 and 2 threads give bit-identical trajectories.
#include <gtest/gtest.h>

#include <filesystem>
#include <unistd.h>

#include "scene/scene.hpp"
#include "state/checkpoint.hpp"

namespace percola {
namespace {

System small_sheared_bed(int threads) {
  SceneConfig c;
  c.lx = 6;
  c.lz = 5;
  c.height = 5;
  c.seed = 3;
  c.gamma_dot = 5;
  c.kappa = 1;
  c.threads = threads;
  System s = build_scene(c);
  s.run(8000);  // let the lattice collapse so that many contacts carry history
  // A few fines, which interact with bed and walls only.
  std::uint64_t id = s.particles.next_id();
  for (int k = 0; k < 4; ++k) {
    const double r = c.d / 10;
    s.particles.add(id++, Kind::Fine, r, 2500 * 4.0 / 3.0 * M_PI * r * r * r, (1 + k) * c.d,
                    s.top.y - 2 * c.d, 2 * c.d, 0, -0.1, 0);
  }
  s.set_timestep_fraction(0.2);
  s.initialise();
  return s;
}

void expect_identical(const System& a, const System& b) {
  ASSERT_EQ(a.particles.size(), b.particles.size());
  EXPECT_EQ(a.step_count, b.step_count);
  EXPECT_EQ(a.time, b.time);
  for (auto member : {&Particles::x, &Particles::y, &Particles::z, &Particles::vx, &Particles::vy,
                      &Particles::vz, &Particles::wx, &Particles::wy, &Particles::wz}) {
    const auto& u = a.particles.*member;
    const auto& v = b.particles.*member;
    for (std::size_t k = 0; k < u.size(); ++k) ASSERT_EQ(u[k], v[k]) << "particle " << k;
  }
  EXPECT_EQ(a.top.y, b.top.y);
  EXPECT_EQ(a.top.vy, b.top.vy);
  const auto ha = a.contact_histories(), hb = b.contact_histories();
  ASSERT_EQ(ha.size(), hb.size());
  for (std::size_t k = 0; k < ha.size(); ++k) {
    ASSERT_EQ(ha[k].id_i, hb[k].id_i);
    ASSERT_EQ(ha[k].id_j, hb[k].id_j);
    for (int c = 0; c < 3; ++c) ASSERT_EQ(ha[k].xi[c], hb[k].xi[c]);
  }
}

TEST(Restart, CheckpointContinuesBitForBit) {
  const std::uint64_t n = 1000;
  System whole = small_sheared_bed(1);
  ASSERT_GT(whole.contact_histories().size(), 100u);
  System first = whole;
  whole.run(n);
  const std::uint64_t start = first.step_count;
  first.run(n / 2);
  // Mid-list: the shear field of the skin criterion has strained since the last build,
  // and the file carries that strain (a step just after a rebuild has none yet).
  while (first.affine_strain() == 0.0 && first.step_count - start < n - 1) first.step();
  const std::uint64_t done = first.step_count - start;
  const std::string path =
      (std::filesystem::temp_directory_path() / ("percola_restart_" + std::to_string(::getpid()) + ".h5")).string();
  EXPECT_NE(first.affine_strain(), 0.0);
  write_checkpoint(path, first, "test", "restart test");
  System resumed = read_checkpoint(path);
  EXPECT_EQ(resumed.affine_strain(), first.affine_strain());
  EXPECT_EQ(resumed.affine_height(), first.affine_height());
  resumed.params.threads = 1;
  std::filesystem::remove(path);
  resumed.run(n - done);
  expect_identical(whole, resumed);
  EXPECT_GT(whole.stats.neighbour_builds, 5u);
}

// The bed stepped `steps` steps on one thread and on `threads`: the same bits. Returns the
// neighbour builds of the run.
std::uint64_t expect_threads_identical(int threads, std::uint64_t steps) {
  System one = small_sheared_bed(1);
  System many = one;
  many.params.threads = threads;
  one.run(steps);
  many.run(steps);
  expect_identical(one, many);
  return many.stats.neighbour_builds;
}

TEST(Restart, OneAndTwoThreadsAreBitIdentical) { expect_threads_identical(2, 1000); }

// Three threads on this bed: the ranges of pairs and slots move with the threads' measured
// times at every rebuild (and the slots' owners with them), and nothing may follow.
TEST(Restart, ThreeThreadsWithMovingRangesAreBitIdenticalToOne) {
  EXPECT_GT(expect_threads_identical(3, 600), 5u);
}

TEST(Restart, ThreadRangesFollowTheMeasuredTimes) {
  // Thread 0 took 3 s over [0, 0.5) and thread 1 1 s over [0.5, 1): half of the 4 s is
  // two thirds of thread 0's range.
  std::vector<double> f{0.0, 0.5, 1.0};
  balance_ranges(f, {3.0, 1.0});
  ASSERT_EQ(f.size(), 3u);
  EXPECT_DOUBLE_EQ(f[1], 1.0 / 3.0);
  // Equal times keep the bounds; three threads, the middle one slow.
  balance_ranges(f, {1.0, 1.0});
  EXPECT_DOUBLE_EQ(f[1], 1.0 / 3.0);
  std::vector<double> g{0.0, 0.25, 0.75, 1.0};
  balance_ranges(g, {1.0, 4.0, 1.0});  // 6 s: 2 s each
  EXPECT_DOUBLE_EQ(g[1], 0.25 + 0.5 * 0.25);
  EXPECT_DOUBLE_EQ(g[2], 0.25 + 0.5 * 0.75);
  // No times yet (or a thread with none): even bounds.
  std::vector<double> h;
  balance_ranges(h, {0.0, 0.0});
  EXPECT_EQ(h, (std::vector<double>{0.0, 0.5, 1.0}));
}

TEST(Restart, BadFilesAreClearErrors) {
  EXPECT_THROW(read_checkpoint("/nonexistent/file.h5"), Error);
  const std::string junk = (std::filesystem::temp_directory_path() / "percola_junk.h5").string();
  {
    FILE* f = std::fopen(junk.c_str(), "w");
    std::fputs("not hdf5", f);
    std::fclose(f);
  }
  EXPECT_THROW(read_checkpoint(junk), Error);
  // A truncated checkpoint.
  System s = small_sheared_bed(1);
  const std::string good = (std::filesystem::temp_directory_path() / "percola_good.h5").string();
  write_checkpoint(good, s, "prepare", "");
  const auto size = std::filesystem::file_size(good);
  std::filesystem::copy_file(good, junk, std::filesystem::copy_options::overwrite_existing);
  std::filesystem::resize_file(junk, size / 2);
  EXPECT_THROW(read_checkpoint(junk), Error);
  // The wrong stage, and a newer format version.
  EXPECT_THROW(read_checkpoint(good, {"equilibrate"}), Error);
  EXPECT_NO_THROW(read_checkpoint(good, {"prepare"}));
  {
    auto f = h5::File::create(junk);
    f.set_attr("/", "stage", "prepare");
    f.set_attr("/", "format_version", std::int64_t(99));
    f.commit();
  }
  try {
    read_checkpoint(junk);
    FAIL() << "a newer format must be refused";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("newer"), std::string::npos) << e.what();
  }
  std::filesystem::remove(junk);
  std::filesystem::remove(good);
}

TEST(Restart, AbandonedWriteLeavesNoFile) {
  const std::string path = (std::filesystem::temp_directory_path() / "percola_abandoned.h5").string();
  std::filesystem::remove(path);
  {
    auto f = h5::File::create(path);
    f.set_attr("/", "stage", "x");
    // no commit: as if the program stopped here
  }
  EXPECT_FALSE(std::filesystem::exists(path));
  for (const auto& e : std::filesystem::directory_iterator(std::filesystem::temp_directory_path()))
    EXPECT_EQ(e.path().string().find("percola_abandoned.h5.tmp"), std::string::npos);
}

}  // namespace
}  // namespace percola
