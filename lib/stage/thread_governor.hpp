#pragma once
// Never slower than one thread (docs/model.md, "Threads"). A stage asked for N > 1 threads
// measures its own step rate: after a first window at one thread (not counted), a window at
// one thread and one at N, then it goes on with the faster (N unless one thread is faster by
// kMargin) and, from time to time, tries the other for one window again. On a machine
// whose other cores are busy, N threads can run several times slower than one (a thread
// that waits at every barrier for a descheduled one); the governor then drops to one thread
// and says so on stderr. The engine's results do not depend on the number of threads, so
// neither do they on the governor's choices.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>

namespace percola::stage {

class ThreadGovernor {
 public:
  // `requested`: the --threads value; `program`: the name in its messages (empty: none);
  // `clock`: seconds (steady wall clock by default; tests give their own).
  ThreadGovernor(int requested, std::string program, std::function<double()> clock = {});
  // After every step: the threads for the next step where they change, otherwise nullopt.
  std::optional<int> after_step();
  int threads() const { return current_; }
  std::int64_t switches() const { return switches_; }

  // A window lasts at least this many steps and this much wall time.
  static constexpr std::int64_t kWindowSteps = 32;
  static constexpr double kWindowSeconds = 0.25;
  // Windows at the chosen count between two trials of the other, doubling from the first
  // to the largest while the choice stands.
  static constexpr int kFirstHold = 8, kLongestHold = 128;
  static constexpr double kMargin = 0.05;

 private:
  enum class Phase { Warmup, Requested, Single, Hold, Trial };
  std::optional<int> start(Phase p, int threads);
  void decide(double rate_requested, double rate_single);

  int requested_ = 1, current_ = 1, best_ = 1;
  std::string program_;
  std::function<double()> clock_;
  Phase phase_ = Phase::Warmup;
  double window_start_ = 0, rate_requested_ = 0, rate_single_ = 0, last_hold_rate_ = 0;
  std::int64_t window_steps_ = 0, switches_ = 0;
  int hold_ = kFirstHold, held_ = 0;
  bool started_ = false;
};

}  // namespace percola::stage
