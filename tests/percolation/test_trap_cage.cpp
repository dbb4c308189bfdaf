// The trap detector's cage (docs/model.md, "Trapping time"): the four bed particles nearest
// to a fine's surface, found across the periodic boundaries, ordered nearest first, and
// only among bed particles (walls and fines are not a cage).
#include <gtest/gtest.h>

#include "percolation/shear_run.hpp"

namespace percola::percolation {
namespace {

TEST(TrapCage, NearestBySurfaceGapAcrossThePeriodicBoundary) {
  Box box;
  box.Lx = 0.1, box.Lz = 0.08, box.y_bottom = 0;
  Particles p;
  // Surface gaps from the point (0.001, 0.05, 0.04), listed with each particle:
  p.add(1, Kind::Bed, 0.004, 1, 0.098, 0.05, 0.04);    // across x: distance 0.003, gap -0.001
  p.add(2, Kind::Bed, 0.002, 1, 0.001, 0.056, 0.04);   // distance 0.006, gap 0.004
  p.add(3, Kind::Bed, 0.0025, 1, 0.001, 0.05, 0.0795); // distance 0.0395, gap 0.037: fifth
  p.add(4, Kind::BottomWall, 0.003, 1, 0.001, 0.05, 0.041);  // nearest, but a wall particle
  p.add(5, Kind::Fine, 0.001, 1, 0.001, 0.0505, 0.04);       // nearest, but a fine
  p.add(6, Kind::Bed, 0.003, 1, 0.001, 0.04, 0.04);    // distance 0.010, gap 0.007
  p.add(7, Kind::Bed, 0.003, 1, 0.001, 0.03, 0.04);    // distance 0.020, gap 0.017
  p.add(8, Kind::Bed, 0.003, 1, 0.050, 0.05, 0.04);    // distance 0.049, gap 0.046
  const auto cage = nearest_cage(p, box, {0.001, 0.05, 0.04});
  EXPECT_EQ(cage[0], 0);
  EXPECT_EQ(cage[1], 1);
  EXPECT_EQ(cage[2], 5);
  EXPECT_EQ(cage[3], 6);
  // At z = 0 the point is 0.0005 from particle 3 through the z boundary (gap -0.002), which
  // then leads.
  const auto wrapped = nearest_cage(p, box, {0.001, 0.05, 0.0});
  EXPECT_EQ(wrapped[0], 2);
}

TEST(TrapCage, FewerBedParticlesLeaveTheRestEmpty) {
  Box box;
  box.Lx = box.Lz = 0.1;
  Particles p;
  for (int i = 0; i < 3; ++i) p.add(std::uint64_t(i), Kind::Bed, 0.002, 1, 0.01 * i, 0.01, 0.01);
  const auto cage = nearest_cage(p, box, {0, 0.01, 0.01});
  EXPECT_EQ(cage[0], 0);
  EXPECT_EQ(cage[2], 2);
  EXPECT_EQ(cage[3], -1);
}

}  // namespace
}  // namespace percola::percolation
