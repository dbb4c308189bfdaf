// The trajectory recorder (lib/percolation/trajectory.hpp): its frame schedule, its bounds,
// the append-only store cut back to a checkpoint's frames, and the output's datasets.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "core/error.hpp"
#include "io/hdf5_file.hpp"
#include "percolation/trajectory.hpp"

using namespace percola;
using namespace percola::percolation;

namespace {

// Three bed particles and one wall particle (fines are no particles of this set).
Particles bed() {
  Particles p;
  p.add(0, Kind::Bed, 1e-3, 1e-5, 0.001, 0.002, 0.003, 0, 0, 0);
  p.add(1, Kind::Bed, 1e-3, 1e-5, 0.004, 0.005, 0.006, 0, 0, 0);
  p.add(2, Kind::BottomWall, 1e-3, 1e-5, 0.007, 0.0, 0.009, 0, 0, 0);
  p.add(3, Kind::Fine, 2e-4, 1e-7, 0.01, 0.01, 0.01, 0, 0, 0);
  return p;
}

std::string temp_store(const char* name) {
  return (std::filesystem::temp_directory_path() / (std::string(name) + "." + std::to_string(::getpid()))).string();
}

// Frame q: fine k at (q, k, q + k) m, in pass 10 q + k.
void record(Trajectory& t, int q, const Particles& p) {
  t.record(0.5 * q, [&](std::size_t k) { return Vec3d{double(q), double(k), double(q + int(k))}; },
           [&](std::size_t k) { return std::int64_t(10 * q + int(k)); }, p);
}

}  // namespace

TEST(Trajectory, FramesFallDueEveryIntervalFromTheStart) {
  const Particles p = bed();
  Trajectory t({0.5, 0, false, 500}, 2, p);
  ASSERT_TRUE(t.enabled());
  EXPECT_EQ(t.fines(), 2u);
  EXPECT_EQ(t.frame_bytes(), 8u + 32u * 2u);
  EXPECT_TRUE(t.due(0, 0.01));  // frame 0 at the start
  record(t, 0, p);
  EXPECT_FALSE(t.due(0.48, 0.01));
  EXPECT_TRUE(t.due(0.496, 0.01));  // within half a step of 0.5 s
  EXPECT_FALSE(Trajectory().due(1.0, 0.01));  // no trajectory asked for
}

TEST(Trajectory, BoundsCutTheRecording) {
  const Particles p = bed();
  // The bed's three non-fine particles: 8 + 32 + 72 bytes a frame; 300 bytes hold 2 frames.
  Trajectory t({0.5, 1, true, 300e-6}, 4, p);
  EXPECT_EQ(t.frame_bytes(), 8u + 32u + 72u);
  EXPECT_EQ(t.max_frames(), 2u);
  for (int q = 0; q < 5; ++q) record(t, q, p);
  EXPECT_EQ(t.frames(), 2u);
  EXPECT_TRUE(t.cut());
  EXPECT_FALSE(t.due(10.0, 0.01));
  EXPECT_EQ(Trajectory({0.5, 0, false, 1e6}, 1, p).max_frames(), kMaxTrajectoryFrames);
}

TEST(Trajectory, AStoreIsCutBackToTheCheckpointsFramesAndGivesTheOutput) {
  const Particles p = bed();
  const std::string store = temp_store("percola_trajectory_store");
  Trajectory t({0.5, 0, true, 500}, 2, p);
  t.attach(store, true);
  for (int q = 0; q < 3; ++q) record(t, q, p);
  t.flush();
  auto ckpt = h5::File::create(temp_store("percola_trajectory_ckpt") + ".h5");
  t.write_state(ckpt, "/trajectory_state");
  // Frames after the checkpoint reach the store; then the run is killed.
  for (int q = 3; q < 5; ++q) record(t, q, p);
  t.flush();
  EXPECT_EQ(std::filesystem::file_size(store), 64u + 5u * t.frame_bytes());

  Trajectory resumed;
  resumed.read_state(ckpt, "/trajectory_state", p);
  EXPECT_EQ(resumed.frames(), 3u);
  resumed.attach(store, false);
  EXPECT_EQ(std::filesystem::file_size(store), 64u + 3u * t.frame_bytes());
  record(resumed, 3, p);
  resumed.flush();

  auto out = h5::File::create(temp_store("percola_trajectory_out") + ".h5");
  resumed.write_output(out, p, 2e-4);
  const auto time = out.read_doubles("/trajectory/time");
  ASSERT_EQ(time.size(), 4u);
  EXPECT_EQ(time[3], 1.5);
  EXPECT_EQ(out.shape("/trajectory/fine_position"), (std::vector<std::size_t>{4, 2, 3}));
  const auto pos = out.read_doubles("/trajectory/fine_position");
  EXPECT_EQ(pos[(3 * 2 + 1) * 3 + 2], 4.0);  // frame 3, fine 1: z = q + k
  const auto pass = out.read_int64("/trajectory/fine_pass");
  EXPECT_EQ(pass[3 * 2 + 1], 31);
  EXPECT_EQ(out.shape("/trajectory/bed_position"), (std::vector<std::size_t>{4, 3, 3}));
  EXPECT_EQ(out.read_doubles("/trajectory/bed_position")[2 * 3 + 2], 0.009);  // the wall particle's z
  EXPECT_EQ(out.read_uint64("/trajectory/bed_id"), (std::vector<std::uint64_t>{0, 1, 2}));

  // A store shorter than its checkpoint says is refused, not silently continued.
  std::filesystem::resize_file(store, 64 + t.frame_bytes());
  Trajectory short_store;
  short_store.read_state(ckpt, "/trajectory_state", p);
  EXPECT_THROW(short_store.attach(store, false), Error);
  std::filesystem::remove(store);
  EXPECT_THROW(short_store.attach(store, false), Error);
}

TEST(Trajectory, OptionsAreChecked) {
  EXPECT_THROW(validate(TrajectoryOptions{-1, 0, false, 500}, 4), Error);
  EXPECT_THROW(validate(TrajectoryOptions{0.1, 5, false, 500}, 4), Error);
  EXPECT_THROW(validate(TrajectoryOptions{0.1, 0, false, 0}, 4), Error);
  EXPECT_NO_THROW(validate(TrajectoryOptions{0.1, 4, true, 500}, 4));
}
