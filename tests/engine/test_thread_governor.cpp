// The thread governor (lib/stage/thread_governor.hpp) on a clock the test drives: a step
// takes a given time at each thread count, and the governor must end on the faster count,
// keep trying the other, and follow a change of the machine's load.
#include <gtest/gtest.h>

#include "stage/thread_governor.hpp"

namespace percola::stage {
namespace {

struct FakeMachine {
  double now = 0;
  double step_1 = 1e-3, step_2 = 1e-3;  // seconds per step at 1 and 2 threads
  int threads = 2;
  // Runs `steps` steps through the governor; returns the fraction run at 1 thread.
  double run(ThreadGovernor& g, int steps) {
    int single = 0;
    for (int i = 0; i < steps; ++i) {
      now += threads == 1 ? step_1 : step_2;
      single += threads == 1;
      if (const auto t = g.after_step()) threads = *t;
    }
    return double(single) / steps;
  }
};

ThreadGovernor governor(FakeMachine& m) { return ThreadGovernor(2, "", [&m] { return m.now; }); }

TEST(ThreadGovernor, OneThreadRequestedIsLeftAlone) {
  FakeMachine m;
  m.threads = 1;
  ThreadGovernor g(1, "", [&m] { return m.now; });
  EXPECT_EQ(m.run(g, 10000), 1.0);
  EXPECT_EQ(g.switches(), 0);
}

TEST(ThreadGovernor, KeepsTwoThreadsWhenTheyAreFaster) {
  FakeMachine m;
  m.step_1 = 1e-3, m.step_2 = 0.6e-3;
  ThreadGovernor g = governor(m);
  // Trials of one thread: one window in every 8, then fewer and fewer.
  const double single = m.run(g, 200000);
  EXPECT_EQ(m.threads, 2);
  EXPECT_EQ(g.switches(), 0);
  EXPECT_LT(single, 0.05) << "the trials of one thread should cost little";
  EXPECT_GT(single, 0.0) << "one thread is tried";
}

TEST(ThreadGovernor, DropsToOneThreadWhenTwoRunSlower) {
  FakeMachine m;
  m.step_1 = 1e-3, m.step_2 = 3.5e-3;  // the loaded machine: 3.5x slower with two threads
  ThreadGovernor g = governor(m);
  m.run(g, 2000);
  EXPECT_EQ(m.threads, 1);
  EXPECT_EQ(g.switches(), 1);
  // Over a long run, at one thread nearly all the time: its rate within 5 % of one thread's.
  const double before = m.now;
  m.run(g, 200000);
  const double rate = 200000 / (m.now - before);
  EXPECT_GT(rate, 0.95 / m.step_1);
}

TEST(ThreadGovernor, KeepsTheRequestedCountWithinItsMargin) {
  FakeMachine m;
  m.step_1 = 1e-3, m.step_2 = 1.03e-3;  // one thread 3 % faster: within the window's scatter
  ThreadGovernor g = governor(m);
  m.run(g, 100000);
  EXPECT_EQ(m.threads, 2);
  EXPECT_EQ(g.switches(), 0);
  m.step_2 = 1.1e-3;  // 10 % faster: beyond the margin
  m.run(g, 100000);
  EXPECT_EQ(m.threads, 1);
  EXPECT_EQ(g.switches(), 1);
}

TEST(ThreadGovernor, FollowsTheLoadBackUp) {
  FakeMachine m;
  m.step_1 = 1e-3, m.step_2 = 3.5e-3;
  ThreadGovernor g = governor(m);
  m.run(g, 5000);
  ASSERT_EQ(m.threads, 1);
  m.step_2 = 0.6e-3;  // the other load ended
  m.run(g, 100000);
  EXPECT_EQ(m.threads, 2);
  EXPECT_EQ(g.switches(), 2);
}

}  // namespace
}  // namespace percola::stage
