#include "stage/thread_governor.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>

namespace percola::stage {

ThreadGovernor::ThreadGovernor(int requested, std::string program, std::function<double()> clock)
    : requested_(std::max(1, requested)), current_(requested_), best_(requested_),
      program_(std::move(program)), clock_(std::move(clock)) {
  if (!clock_)
    clock_ = [] { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); };
  window_start_ = clock_();
}

std::optional<int> ThreadGovernor::start(Phase p, int threads) {
  phase_ = p;
  window_steps_ = 0;
  window_start_ = clock_();
  if (threads == current_) return std::nullopt;
  current_ = threads;
  return threads;
}

void ThreadGovernor::decide(double rate_requested, double rate_single) {
  // The other count must be faster by kMargin to take over (window rates scatter by a few
  // per cent, and two threads on a quiet machine gain only 10-20 %).
  const int best = best_ == requested_ ? (rate_single > (1 + kMargin) * rate_requested ? 1 : requested_)
                                       : (rate_requested > (1 + kMargin) * rate_single ? requested_ : 1);
  if (best != best_ && !program_.empty())
    std::fprintf(stderr,
                 best == 1 ? "%s: %d threads ran at %.4g steps/s, 1 thread at %.4g: going on with 1 thread (the cores are "
                             "busy with other work?); trying %d again from time to time\n"
                           : "%s: %d threads ran at %.4g steps/s, 1 thread at %.4g: going back to %d threads\n",
                 program_.c_str(), requested_, rate_requested, rate_single, requested_);
  if (best != best_) ++switches_, hold_ = kFirstHold;
  else hold_ = std::min(2 * hold_, kLongestHold);
  best_ = best;
  held_ = 0;
}

std::optional<int> ThreadGovernor::after_step() {
  if (requested_ == 1) return std::nullopt;
  if (!started_) {  // from the second step on, the warm-up window at one thread
    started_ = true;
    return start(Phase::Warmup, 1);
  }
  ++window_steps_;
  const double now = clock_();
  const double elapsed = now - window_start_;
  if (window_steps_ < kWindowSteps || elapsed < kWindowSeconds) return std::nullopt;
  const double rate = double(window_steps_) / elapsed;
  switch (phase_) {
    case Phase::Warmup:  // the first window (list builds, cold caches), at one thread, is not counted
      return start(Phase::Single, 1);
    case Phase::Single:
      rate_single_ = rate;
      return start(Phase::Requested, requested_);
    case Phase::Requested:
      rate_requested_ = rate;
      decide(rate_requested_, rate_single_);
      return start(Phase::Hold, best_);
    case Phase::Hold:
      last_hold_rate_ = rate;
      if (++held_ < hold_) return start(Phase::Hold, best_);
      return start(Phase::Trial, best_ == 1 ? requested_ : 1);
    case Phase::Trial:
      if (best_ == 1) decide(rate, last_hold_rate_);
      else decide(last_hold_rate_, rate);
      return start(Phase::Hold, best_);
  }
  return std::nullopt;
}

}  // namespace percola::stage
