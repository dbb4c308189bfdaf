// The tracer integrator against the engine itself (docs/model.md, "Fines"):
// - a fine bouncing on a frozen sphere and the bottom plane follows the same trajectory as
//   the same fine integrated by the System (two-way), where the bed's reaction does not
//   matter (infinitely heavy);
// - a fine resting in a pocket of rigid wall spheres that translates at constant speed
//   stays at rest relative to it, as in the System: the bed's motion inside each step is
//   the integrator's own (Hermite of a uniform motion is exact), where a bed frozen at each
//   step's end state jolts it once per step;
// - the fine-bed neighbour list never misses a contact, in a sheared bed with a skin so
//   small that it is rebuilt every few steps.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "shear_test_util.hpp"

namespace percola::percolation {
namespace {

const double d = 0.005;

double mass_of(double r, double rho = 2500) { return rho * 4.0 / 3.0 * M_PI * r * r * r; }

// An empty 10 d x 10 d box under gravity with a fixed top plane at 10 d.
System box() {
  System s;
  s.box.Lx = s.box.Lz = 10 * d;
  s.box.d = d;
  s.top.y = 10 * d;
  s.top.mass = 0;
  s.top.drive = WallDrive::Fixed;
  s.params.gravity = 9.81;
  s.params.skin = 0.2 * d;
  return s;
}

// Steps a System holding one fine (released at rest at height y0 near the box's centre)
// and a tracer twin (the same System without the fine) side by side; returns the largest
// height difference of the fine at the bed-step ends over `duration`.
template <class Setup>
double twin_difference(Setup setup, double rf, double y0, double duration, BedInterpolation interpolation,
                       double* late_vrms_two_way = nullptr, double* late_vrms_tracer = nullptr,
                       double* fine_overlap = nullptr) {
  System bed = box();
  setup(bed);
  System two_way = bed;
  const std::size_t k = two_way.particles.add(two_way.particles.next_id(), Kind::Fine, rf, mass_of(rf),
                                              5 * d + 0.1 * rf, 5 * d, 5 * d - 0.07 * rf, two_way.top.vx);
  two_way.particles.y[k] = y0;
  two_way.set_timestep_fraction(0.2);
  two_way.initialise();
  bed.set_timestep_fraction(0.2);
  bed.initialise();
  TracerFines fines;
  fines.configure(bed, 1, rf, mass_of(rf), two_way.params.dt * (1 + 1e-9), 0.1 * d, interpolation);
  fines.place(0, two_way.particles.x[k], two_way.particles.y[k], two_way.particles.z[k], two_way.top.vx, 0, 0,
              bed.params.gravity);
  const auto substeps = std::uint64_t(fines.substeps());
  BedStepStart start;
  double worst = 0, s2_two_way = 0, s2_tracer = 0;
  std::uint64_t late = 0;
  while (bed.time < duration) {
    start.capture(bed);
    bed.step();
    fines.advance(bed, start);
    for (std::uint64_t j = 0; j < substeps; ++j) two_way.step();
    worst = std::max(worst, std::abs(two_way.particles.y[k] - fines.y[0]));
    if (bed.time > 0.5 * duration) {  // vertical v_rms over the second half
      s2_two_way += two_way.particles.vy[k] * two_way.particles.vy[k];
      s2_tracer += fines.vy[0] * fines.vy[0];
      ++late;
    }
  }
  if (late_vrms_two_way) *late_vrms_two_way = std::sqrt(s2_two_way / double(late));
  if (late_vrms_tracer) *late_vrms_tracer = std::sqrt(s2_tracer / double(late));
  if (fine_overlap) *fine_overlap = fines.stats().max_overlap_ratio;
  return worst;
}

TEST(Tracer, BounceOnAFrozenSphereFollowsTheSystem) {
  // A frozen sphere on the bottom plane under the fine: the fine hits it, rolls off and
  // bounces on the plane; both integrators see an infinitely heavy partner.
  const double rf = d / 6;
  auto setup = [](System& s) { s.particles.add(0, Kind::BottomWall, 0.5 * d, mass_of(0.5 * d), 5 * d, 0.5 * d, 5 * d); };
  double overlap = 0;
  const double worst = twin_difference(setup, rf, 2.2 * d, 0.08, BedInterpolation::Hermite, nullptr, nullptr, &overlap);
  std::printf("fine on a frozen sphere: largest height difference tracer - System %.3e m over 0.08 s "
              "(largest overlap %.3g r_f)\n", worst, overlap);
  EXPECT_GT(overlap, 1e-3) << "the fine must hit the sphere";
  // Same law, same timestep: rounding differences only, grown through a few impacts.
  EXPECT_LT(worst, 1e-9);
}

TEST(Tracer, ListRebuildsInsideABedStepChangeNothing) {
  // The same fall onto a frozen sphere with a skin of 6 micrometres, less than the fine
  // travels in one bed step near impact: its list is rebuilt inside bed steps, and the
  // trajectory is the one with a skin of 0.1 d, bit for bit.
  System bed = box();
  bed.particles.add(0, Kind::BottomWall, 0.5 * d, mass_of(0.5 * d), 5 * d, 0.5 * d, 5 * d);
  bed.set_timestep_fraction(0.2);
  bed.initialise();
  const double rf = d / 6;
  TracerFines wide, narrow;
  for (auto* f : {&wide, &narrow}) {
    f->configure(bed, 1, rf, mass_of(rf), bed.params.dt / 3, f == &wide ? 0.1 * d : 6e-6);
    f->place(0, 5 * d + 0.1 * rf, 2.2 * d, 5 * d - 0.07 * rf, 0, 0, 0, bed.params.gravity);
  }
  BedStepStart start;
  while (bed.time < 0.08) {
    start.capture(bed);
    bed.step();
    wide.advance(bed, start);
    narrow.advance(bed, start);
    ASSERT_EQ(wide.y[0], narrow.y[0]) << "at t = " << bed.time;
    ASSERT_EQ(wide.vx[0], narrow.vx[0]) << "at t = " << bed.time;
  }
  std::printf("in-step list rebuilds: %llu (skin 6 um), trajectories identical\n",
              (unsigned long long)narrow.stats().emergency_builds);
  EXPECT_GT(narrow.stats().emergency_builds, 0u);
  EXPECT_GT(narrow.stats().max_overlap_ratio, 1e-3);
}

TEST(Tracer, FineRestingInAMovingRigidPocketStaysAtRest) {
  // Three rigid wall spheres (a top-wall body, held in y and z) touching in a triangle,
  // translating at 0.05 m/s: the fine settles into the pocket between them and rides along.
  const double rf = d / 6, speed = 0.05;
  auto setup = [&](System& s) {
    const double r = 0.5 * d, y = 0.5 * d + 0.01 * d;
    for (int i = 0; i < 3; ++i) {
      const double a = 2 * M_PI * i / 3;
      s.particles.add(i, Kind::TopWall, r, mass_of(r), 5 * d + r / std::sqrt(3.0) * 2 * std::cos(a), y,
                      5 * d + r / std::sqrt(3.0) * 2 * std::sin(a));
    }
    s.top.mass = 1e6;
    s.top.free_y = s.top.free_z = false;
    s.top.drive = WallDrive::ConstantSpeed;
    s.top.drive_speed = speed;
    s.top.vx = speed;
  };
  double vrms_two_way = 0, vrms_tracer = 0, vrms_hold = 0, unused = 0;
  // Released just above its resting place (0.84 d) in the pocket.
  const double y0 = 0.9 * d;
  const double worst = twin_difference(setup, rf, y0, 0.25, BedInterpolation::Hermite, &vrms_two_way, &vrms_tracer);
  const double worst_hold = twin_difference(setup, rf, y0, 0.25, BedInterpolation::Hold, &unused, &vrms_hold);
  std::printf("fine in a pocket moving at %.2f m/s: height difference tracer - System %.3e m (bed frozen at step "
              "ends: %.3e m); vertical v_rms over the last 0.125 s %.2e (System), %.2e (tracer), %.2e (frozen "
              "steps) m/s\n",
              speed, worst, worst_hold, vrms_two_way, vrms_tracer, vrms_hold);
  EXPECT_LT(worst, 1e-7);
  // At rest as in the System; a bed frozen at each step's end jolts the fine once per step.
  EXPECT_LT(vrms_tracer, 1e-3 * vrms_hold);
  EXPECT_LT(vrms_tracer, std::max(10 * vrms_two_way, 1e-12));
  EXPECT_GT(vrms_hold, 1e-6);
}

TEST(Tracer, NeighbourListNeverMissesAContact) {
  // R = 8 fines in the small sheared bed with a skin of 0.02 d: after every bed step,
  // every bed or wall particle overlapping a fine must be in its list.
  const System bed = testing::sheared_bed(4.43, 0.2);
  ShearOptions o;
  o.size_ratio = 8;
  o.coupling = Coupling::Tracer;
  o.passes = 0;
  o.max_time = 0.25;
  o.active_fines = 16;
  o.fine_skin = 0.02;
  o.seed = 41;
  ShearRun run(bed, o);
  std::uint64_t contacts = 0, missing = 0;
  while (!run.finished()) {
    run.advance();
    const auto& s = run.system();
    const auto& p = s.particles;
    const auto& f = run.tracer();
    for (std::size_t k = 0; k < f.size(); ++k)
      for (std::size_t b = 0; b < p.size(); ++b) {
        double dx = f.x[k] - p.x[b], dz = f.z[k] - p.z[b];
        dx -= s.box.Lx * std::nearbyint(dx / s.box.Lx);
        dz -= s.box.Lz * std::nearbyint(dz / s.box.Lz);
        const double dy = f.y[k] - p.y[b], reach = f.radius[k] + p.radius[b];
        if (dx * dx + dy * dy + dz * dz >= reach * reach) continue;
        ++contacts;
        bool listed = false;
        for (const auto& e : f.neighbours[k]) listed = listed || e.bed == b;
        missing += !listed;
      }
  }
  std::printf("tracer lists: %llu fine contacts checked, %llu missing; %llu list builds, %llu in-step rebuilds, "
              "skin %.3g d\n",
              (unsigned long long)contacts, (unsigned long long)missing,
              (unsigned long long)run.tracer().stats().list_builds,
              (unsigned long long)run.tracer().stats().emergency_builds, run.tracer().skin() / d);
  EXPECT_GT(contacts, 1000u);
  EXPECT_EQ(missing, 0u);
  EXPECT_GT(run.tracer().stats().list_builds, 100u);
}

TEST(Tracer, OneAndTwoThreadsAreBitIdentical) {
  // Fines never meet each other, so the threads split them without changing any sum.
  const System bed = testing::sheared_bed(4.43, 0.05);
  std::vector<double> y[2], wz[2];
  for (int threads : {1, 2}) {
    ShearOptions o;
    o.size_ratio = 6;
    o.coupling = Coupling::Tracer;
    o.passes = 0;
    o.max_time = 0.01;
    o.active_fines = 8;
    o.seed = 5;
    o.threads = threads;
    ShearRun run(bed, o);
    run.run();
    y[threads - 1] = run.tracer().y;
    wz[threads - 1] = run.tracer().wz;
  }
  EXPECT_EQ(y[0], y[1]);
  EXPECT_EQ(wz[0], wz[1]);
}

}  // namespace
}  // namespace percola::percolation
