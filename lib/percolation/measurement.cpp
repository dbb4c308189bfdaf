#include "percolation/measurement.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"

namespace percola::percolation {
namespace {

constexpr int kWindowSize = PercolationMeasurement::kWindowChecks + 1;
constexpr std::size_t kSlotFlags = 8;

// Next index of a schedule t_start + n * interval after a sample or check at time t.
std::int64_t next_index(std::int64_t current, double t, double t_start, double interval) {
  return std::max<std::int64_t>(current + 1, std::int64_t(std::floor((t - t_start) / interval)) + 1);
}

}  // namespace

void write_pass_records(h5::File& f, const std::string& g, const std::vector<PassRecord>& passes) {
  auto column = [&](auto member) {
    std::vector<double> v;
    for (const auto& p : passes) v.push_back(p.*member);
    return v;
  };
  std::vector<std::int64_t> index, left_upward, slot;
  std::vector<std::int32_t> status;
  for (const auto& p : passes) {
    index.push_back(p.index);
    slot.push_back(p.slot);
    left_upward.push_back(p.left_upward);
    status.push_back(std::int32_t(p.status));
  }
  f.write(g + "/index", index, "1 (insertion order)");
  f.write(g + "/slot", slot, "1 (active fine)");
  f.write(g + "/insert_time", column(&PassRecord::insert_time), "s");
  f.write(g + "/insert_height", column(&PassRecord::insert_height), "m (above the bottom plane)");
  f.write(g + "/entry_time", column(&PassRecord::entry_time), "s (NaN: never entered the band)");
  f.write(g + "/entry_height", column(&PassRecord::entry_height), "m (above the bottom plane)");
  f.write(g + "/exit_time", column(&PassRecord::exit_time), "s (NaN: did not reach the bottom of the band)");
  f.write(g + "/exit_height", column(&PassRecord::exit_height), "m (above the bottom plane)");
  f.write(g + "/band_displacement", column(&PassRecord::band_displacement), "m (vertical, inside the band)");
  f.write(g + "/band_time", column(&PassRecord::band_time), "s (residence inside the band)");
  f.write(g + "/end_time", column(&PassRecord::end_time), "s");
  f.write(g + "/end_depth", column(&PassRecord::end_depth), "m (below the insertion height)");
  f.write(g + "/left_upward", left_upward, "1 (exits through the top of the band)");
  f.write(g + "/vy_samples", column(&PassRecord::vy_samples), "1 (velocity samples inside the band)");
  f.write(g + "/vy_sum", column(&PassRecord::vy_sum), "m/s (sum of the sampled vertical velocities)");
  f.write(g + "/vy2_sum", column(&PassRecord::vy2_sum), "m^2/s^2 (sum of their squares)");
  f.write(g + "/status", status, "1");
  f.set_attr(g + "/status", "mapping", kPassStatusMapping);
}

namespace {

std::vector<PassRecord> read_passes(const h5::File& f, const std::string& g) {
  const auto index = f.read_int64(g + "/index");
  const std::size_t n = index.size();
  std::vector<PassRecord> passes(n);
  auto column = [&](const std::string& name, auto member) {
    const auto v = f.read_doubles(g + "/" + name);
    if (v.size() != n) throw Error(f.path() + ": " + g + "/" + name + " has the wrong length");
    for (std::size_t i = 0; i < n; ++i) passes[i].*member = v[i];
  };
  column("insert_time", &PassRecord::insert_time);
  column("insert_height", &PassRecord::insert_height);
  column("entry_time", &PassRecord::entry_time);
  column("entry_height", &PassRecord::entry_height);
  column("exit_time", &PassRecord::exit_time);
  column("exit_height", &PassRecord::exit_height);
  column("band_displacement", &PassRecord::band_displacement);
  column("band_time", &PassRecord::band_time);
  column("end_time", &PassRecord::end_time);
  column("end_depth", &PassRecord::end_depth);
  column("vy_samples", &PassRecord::vy_samples);
  column("vy_sum", &PassRecord::vy_sum);
  column("vy2_sum", &PassRecord::vy2_sum);
  const auto slot = f.read_int64(g + "/slot");
  const auto left = f.read_int64(g + "/left_upward");
  const auto status = f.read_int32(g + "/status");
  if (slot.size() != n || left.size() != n || status.size() != n)
    throw Error(f.path() + ": inconsistent pass datasets in " + g);
  for (std::size_t i = 0; i < n; ++i) {
    passes[i].index = index[i];
    passes[i].slot = std::int32_t(slot[i]);
    passes[i].left_upward = std::int32_t(left[i]);
    if (status[i] < 0 || status[i] > 5) throw Error(f.path() + ": invalid pass status");
    passes[i].status = PassStatus(status[i]);
  }
  return passes;
}

}  // namespace

PercolationMeasurement::PercolationMeasurement(const MeasurementSettings& settings, std::size_t slots,
                                               double start_time, double y_bottom)
    : settings_(settings), start_time_(start_time), y_bottom_(y_bottom), slots_(slots),
      drift_(settings.drift, slots, settings.sample_interval) {
  if (!(settings.sample_interval > 0) || !(settings.trap_window > 0))
    throw Error("sample interval and trap window must be positive");
}

void PercolationMeasurement::open(std::size_t k, double t, double y, double lo, double hi) {
  Slot& sl = slots_[k];
  sl = Slot{};
  sl.window_t.assign(kWindowSize, 0.0);
  sl.window_y.assign(kWindowSize, 0.0);
  sl.window_frame.assign(kWindowSize, 0.0);
  sl.pass.index = inserted_++;
  sl.pass.slot = std::int32_t(k);
  sl.pass.insert_time = t;
  sl.pass.insert_height = y - y_bottom_;
  drift_.reset(k);
  sl.last_height = y - y_bottom_;
  sl.progress_height = sl.last_height, sl.progress_time = t;
  if (y >= lo && y <= hi) {  // a band reaching the insertion height
    sl.entered = sl.inside = true;
    sl.pass.entry_time = t;
    sl.pass.entry_height = y - y_bottom_;
  }
}

StepEvent PercolationMeasurement::track(std::size_t k, double t0, double y0, double t1, double y1,
                                        double lo, double hi) {
  Slot& sl = slots_[k];
  if (sl.extension) return StepEvent::None;
  PassRecord& p = sl.pass;
  sl.last_height = y1 - y_bottom_;
  if (sl.last_height < sl.progress_height - settings_.trap_exit) sl.progress_height = sl.last_height, sl.progress_time = t1;
  // The step's segment clipped to the band (linear in time inside the step).
  if (y1 != y0) {
    const double a = std::clamp(y0, lo, hi), b = std::clamp(y1, lo, hi);
    p.band_displacement += b - a;
    p.band_time += (t1 - t0) * (b - a) / (y1 - y0);
  } else if (y0 >= lo && y0 <= hi) {
    p.band_time += t1 - t0;
  }
  auto crossing = [&](double level) { return y0 == y1 ? t1 : t0 + (t1 - t0) * (y0 - level) / (y0 - y1); };
  if (!sl.entered && y1 <= hi) {
    sl.entered = true;
    p.entry_time = y0 > hi ? crossing(hi) : t0;
    p.entry_height = std::min(y0, hi) - y_bottom_;
  }
  if (sl.inside && y1 > hi) ++p.left_upward;
  sl.inside = y1 >= lo && y1 <= hi;
  if (sl.entered && y1 < lo) {
    p.exit_time = y0 >= lo ? crossing(lo) : t0;
    p.exit_height = lo - y_bottom_;
    return StepEvent::ReachedBandBottom;
  }
  return StepEvent::None;
}

void PercolationMeasurement::end_trap(std::size_t k, bool released) {
  Slot& sl = slots_[k];
  if (!sl.trapped) return;
  TrapEvent e;
  e.start_time = sl.trap_start;
  e.duration = sl.trap_last - sl.trap_start;
  e.height = sl.trap_height;
  e.released = released;
  e.in_band = sl.trap_in_band;
  e.pass = sl.pass.index;
  traps_.push_back(e);
  sl.trapped = false;
}

void PercolationMeasurement::close(std::size_t k, PassStatus status, double t, double y) {
  Slot& sl = slots_[k];
  end_trap(k, false);
  sl.pass.status = status;
  sl.pass.end_time = t;
  sl.pass.end_depth = sl.pass.insert_height - (y - y_bottom_);
  if (status == PassStatus::Completed) ++completed_;
  finished_.push_back(sl.pass);
  sl.extension = status == PassStatus::Completed;
  sl.extension_samples = 0;
  sl.inside = false;
}

bool PercolationMeasurement::sample_due(double t) const {
  return t - start_time_ >= double(next_sample_) * settings_.sample_interval;
}

bool PercolationMeasurement::trap_check_due(double t) const {
  return t - start_time_ >= double(next_trap_check_) * settings_.trap_window / kWindowChecks;
}

void PercolationMeasurement::trap_check(std::size_t k, double t, double y, double y_frame, double lo,
                                        double hi) {
  Slot& sl = slots_[k];
  if (sl.extension) return;
  sl.window_t[sl.window_head] = t;
  sl.window_y[sl.window_head] = y;
  sl.window_frame[sl.window_head] = y_frame;
  sl.window_head = (sl.window_head + 1) % kWindowSize;
  sl.window_count = std::min(sl.window_count + 1, kWindowSize);
  if (sl.window_count < kWindowSize) return;
  // Full: the entry at the head is the oldest, one window back.
  const double t_old = sl.window_t[sl.window_head], y_old = sl.window_y[sl.window_head];
  const double frame_old = sl.window_frame[sl.window_head];
  // Hysteresis: an event starts on a still window and lasts while the fine stays within the
  // exit distance of where it started, so its end is not set by the window.
  if (sl.trapped && std::abs(y_frame - sl.trap_frame) < settings_.trap_exit) {
    sl.trap_last = t;
    return;
  }
  if (sl.trapped) end_trap(k, true);
  if (std::abs(y_frame - frame_old) < settings_.trap_threshold) {
    sl.trapped = true;
    sl.trap_start = t_old;
    sl.trap_height = y_old - y_bottom_;
    sl.trap_in_band = y_old >= lo && y_old <= hi;
    sl.trap_frame = frame_old;
    sl.trap_last = t;
  }
}

void PercolationMeasurement::finish_trap_checks(double t) {
  next_trap_check_ = next_index(next_trap_check_, t, start_time_, settings_.trap_window / kWindowChecks);
}

void PercolationMeasurement::add_sample(double t, const std::vector<std::uint8_t>& fine_in_band,
                                        const std::vector<double>& fine_vy, double n_bed,
                                        double sum_bed, double sum2_bed, double phi) {
  double n_fine = 0, sum_fine = 0, sum2_fine = 0;
  for (std::size_t k = 0; k < slots_.size(); ++k) {
    if (!fine_in_band[k] || slots_[k].extension) continue;
    const double v = fine_vy[k];
    PassRecord& p = slots_[k].pass;
    p.vy_samples += 1, p.vy_sum += v, p.vy2_sum += v * v;
    n_fine += 1, sum_fine += v, sum2_fine += v * v;
  }
  sample_time_.push_back(t);
  n_fine_.push_back(n_fine);
  sum_fine_.push_back(sum_fine);
  sum2_fine_.push_back(sum2_fine);
  n_bed_.push_back(n_bed);
  sum_bed_.push_back(sum_bed);
  sum2_bed_.push_back(sum2_bed);
  phi_.push_back(phi);
  next_sample_ = next_index(next_sample_, t, start_time_, settings_.sample_interval);
  drift_.next_sample();
}

void PercolationMeasurement::add_height(std::size_t k, double t, double y, double lo, double hi, double h) {
  Slot& sl = slots_[k];
  drift_.add(k, y - y_bottom_, h, !sl.extension, y >= lo && y <= hi);
  if (sl.extension) {
    ++sl.extension_samples;
    return;
  }
  const double age = t - sl.pass.insert_time;
  const auto bin = std::size_t(std::max(0.0, std::floor(age / settings_.sample_interval)));
  if (bin >= depth_sum_.size()) depth_sum_.resize(bin + 1, 0.0), depth_count_.resize(bin + 1, 0.0);
  depth_sum_[bin] += sl.pass.insert_height - (y - y_bottom_);
  depth_count_[bin] += 1;
  const std::size_t groups = settings_.batches;
  const std::size_t cell = (bin / kDepthSlopeBin) * groups + std::size_t(sl.pass.index) % groups;
  if (cell >= slope_sum_.size()) slope_sum_.resize((cell / groups + 1) * groups, 0.0), slope_count_.resize(slope_sum_.size(), 0.0);
  slope_sum_[cell] += sl.pass.insert_height - (y - y_bottom_);
  slope_count_[cell] += 1;
}

void PercolationMeasurement::depth_slope(Results& r) const {
  r.v_depth.value = r.v_depth.standard_error = kNaN;
  const std::size_t G = settings_.batches, bins = slope_sum_.size() / G;
  if (bins < 4) return;
  std::vector<double> total(bins, 0.0);
  for (std::size_t b = 0; b < bins; ++b)
    for (std::size_t g = 0; g < G; ++g) total[b] += slope_count_[b * G + g];
  const double most = *std::max_element(total.begin(), total.end());
  std::size_t last = 0;
  for (std::size_t b = 0; b < bins; ++b)
    if (total[b] >= 0.5 * most) last = b;
  const std::size_t first = (last + 1) / 4;
  if (last < first + 3) return;  // fewer than 4 ages
  const double width = kDepthSlopeBin * settings_.sample_interval;
  // The count-weighted least-squares slope of the mean depth against the bin's mid age,
  // without group `skip` (-1: all).
  auto slope = [&](int skip) {
    double sw = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (std::size_t b = first; b <= last; ++b) {
      double n = 0, d = 0;
      for (std::size_t g = 0; g < G; ++g)
        if (int(g) != skip) n += slope_count_[b * G + g], d += slope_sum_[b * G + g];
      if (n <= 0) continue;
      const double x = (double(b) + 0.5) * width, y = d / n;
      sw += n, sx += n * x, sy += n * y, sxx += n * x * x, sxy += n * x * y;
    }
    const double den = sw * sxx - sx * sx;
    return sw > 0 && den > 0 ? (sw * sxy - sx * sy) / den : kNaN;
  };
  // Groups with no depth sample in the fit carry nothing to leave out.
  std::vector<int> used;
  for (std::size_t g = 0; g < G; ++g) {
    double n = 0;
    for (std::size_t b = first; b <= last; ++b) n += slope_count_[b * G + g];
    if (n > 0) used.push_back(int(g));
  }
  r.v_depth = jackknife(used.size(), [&](int i) { return -slope(i < 0 ? -1 : used[std::size_t(i)]); });
  r.depth_fit_from = double(first) * width;
  r.depth_fit_to = double(last + 1) * width;
}

void PercolationMeasurement::clear_samples() {
  for (auto* v : {&sample_time_, &n_fine_, &sum_fine_, &sum2_fine_, &n_bed_, &sum_bed_, &sum2_bed_, &phi_})
    v->clear();
  for (auto& p : finished_) p.vy_samples = p.vy_sum = p.vy2_sum = 0;
  for (auto& sl : slots_) sl.pass.vy_samples = sl.pass.vy_sum = sl.pass.vy2_sum = 0;
}

double PercolationMeasurement::running_v_p() const {
  double disp = 0, time = 0;
  for (const auto& p : finished_) disp += p.band_displacement, time += p.band_time;
  for (const auto& sl : slots_)
    if (!sl.extension) disp += sl.pass.band_displacement, time += sl.pass.band_time;
  return time > 0 ? disp / time : kNaN;
}

Results PercolationMeasurement::results(double t_end) const {
  Results r;
  r.passes = finished_;
  for (const auto& sl : slots_) {
    if (sl.extension) continue;  // its pass is among the finished ones
    PassRecord p = sl.pass;
    p.status = sl.inside    ? PassStatus::InsideAtEnd
               : sl.entered ? PassStatus::AboveBandAtEnd
                            : PassStatus::NeverReachedBand;
    p.end_time = t_end;
    p.end_depth = p.insert_height - sl.last_height;
    r.passes.push_back(p);
  }
  std::sort(r.passes.begin(), r.passes.end(),
            [](const PassRecord& a, const PassRecord& b) { return a.index < b.index; });

  // v_p over passes with band time, held ones left out, in order of band entry.
  std::vector<const PassRecord*> in_band;
  for (const auto& p : r.passes)
    if (p.band_time > 0 && p.status != PassStatus::Held) in_band.push_back(&p);
  std::stable_sort(in_band.begin(), in_band.end(),
                   [](const PassRecord* a, const PassRecord* b) { return a->entry_time < b->entry_time; });
  std::vector<double> disp, time;
  for (const auto* p : in_band) disp.push_back(p->band_displacement), time.push_back(p->band_time);
  r.v_p = ratio_of_sums(disp, time, settings_.batches);

  for (const auto& p : r.passes) {
    ++r.n_inserted;
    r.n_passes += p.status == PassStatus::Completed;
    r.n_never_reached_band += p.status == PassStatus::NeverReachedBand;
    r.n_escaped += p.status == PassStatus::Escaped;
    r.n_inside_at_end += p.status == PassStatus::InsideAtEnd;
    r.n_held += p.status == PassStatus::Held;
    r.n_left_upward += p.left_upward > 0;
  }

  r.traps = traps_;
  for (const auto& sl : slots_)
    if (sl.trapped && !sl.extension) {
      TrapEvent e;
      e.start_time = sl.trap_start;
      e.duration = sl.trap_last - sl.trap_start;
      e.height = sl.trap_height;
      e.released = false;
      e.in_band = sl.trap_in_band;
      e.pass = sl.pass.index;
      r.traps.push_back(e);
    }
  double trap_sum = 0;
  for (const auto& e : r.traps)
    if (e.released && e.in_band) trap_sum += e.duration, ++r.n_trap_events;
  r.mean_trap_time = r.n_trap_events > 0 ? trap_sum / double(r.n_trap_events) : kNaN;
  {
    // Durations lie on the check grid (spacing delta = window / 8), so the excess beyond the
    // cutoff is geometric, not exponential: the mean excess m of the events at or beyond
    // the cutoff gives the exponential's mean as delta / ln(1 + delta / m) (m itself for
    // delta -> 0); censored events add their exposure, not an event. The cutoff is raised
    // to the tail time itself where that is longer (a fixed point, reached in a few
    // rounds), so that a faster population of short stays has decayed by e before it.
    const double delta = settings_.trap_window / kWindowChecks;
    auto tail = [&](double cutoff, std::int64_t& events) {
      double exposure = 0;
      events = 0;
      for (const auto& e : r.traps)
        if (e.in_band && e.duration > cutoff - 0.5 * delta) {
          exposure += std::max(0.0, e.duration - cutoff);
          events += e.released;
        }
      if (events < kMinTailEvents) return kNaN;
      const double m = exposure / double(events);
      return m > 0 ? delta / std::log1p(delta / m) : 0.0;
    };
    double cutoff = std::max(settings_.trap_cutoff, settings_.trap_window);
    double value = tail(cutoff, r.n_trap_tail);
    r.trap_beyond_window = r.n_trap_tail >= kMinTailEvents;  // at the cutoff asked for
    for (int round = 0; round < 50 && std::isfinite(value) && value > cutoff; ++round) {
      cutoff = value;
      value = tail(cutoff, r.n_trap_tail);
    }
    r.trap_tail_cutoff = cutoff;
    r.trap_tail.samples = std::size_t(r.n_trap_tail);
    r.trap_tail.value = value;
    r.trap_tail.standard_error = std::isfinite(value) ? value / std::sqrt(double(r.n_trap_tail)) : kNaN;
  }

  // v_rms over passes (their sample aggregates), in order of band entry.
  std::vector<const PassRecord*> sampled;
  for (const auto& p : r.passes)
    if (p.vy_samples > 0) sampled.push_back(&p);
  std::stable_sort(sampled.begin(), sampled.end(),
                   [](const PassRecord* a, const PassRecord* b) { return a->entry_time < b->entry_time; });
  std::vector<double> n_samples, sum1, sum2;
  for (const auto* p : sampled) n_samples.push_back(p->vy_samples), sum1.push_back(p->vy_sum), sum2.push_back(p->vy2_sum);
  r.v_rms = rms_about_mean(n_samples, sum1, sum2, settings_.batches);
  r.v_rms_bed = rms_about_mean(n_bed_, sum_bed_, sum2_bed_, settings_.batches);
  if (!phi_.empty()) {
    double sum = 0;
    for (double v : phi_) sum += v;
    r.phi = sum / double(phi_.size());
  }

  // Depth against age; passes that ended early keep their last depth at the later samples:
  // a run of consecutive age bins per pass, added through difference arrays (linear in
  // passes plus bins, not their product).
  std::vector<double> sum = depth_sum_, count = depth_count_;
  const double dt = settings_.sample_interval;
  const std::int64_t last_sample = next_sample_ - 1;
  // The curve runs to the age of the longest pass: beyond it every pass has ended and the
  // curve only repeats final depths.
  const std::size_t longest = depth_sum_.size();
  std::vector<double> add_sum, add_count;
  for (const auto& p : finished_) {
    if (p.status != PassStatus::Completed && p.status != PassStatus::Escaped) continue;
    const std::int64_t n0 = std::int64_t(std::floor((p.end_time - start_time_) / dt)) + 1;
    if (n0 > last_sample) continue;
    auto bin_at = [&](std::int64_t n) {
      return std::size_t(std::max(0.0, std::floor((start_time_ + double(n) * dt - p.insert_time) / dt)));
    };
    const std::size_t b0 = bin_at(n0);
    if (b0 >= longest) continue;
    const std::size_t b1 = std::min(longest - 1, b0 + std::size_t(last_sample - n0));
    if (b1 + 2 > add_sum.size()) add_sum.resize(b1 + 2, 0.0), add_count.resize(b1 + 2, 0.0);
    add_sum[b0] += p.end_depth, add_sum[b1 + 1] -= p.end_depth;
    add_count[b0] += 1, add_count[b1 + 1] -= 1;
  }
  if (add_sum.size() > sum.size()) sum.resize(add_sum.size(), 0.0), count.resize(add_sum.size(), 0.0);
  double run_sum = 0, run_count = 0;
  for (std::size_t b = 0; b < add_sum.size(); ++b) {
    run_sum += add_sum[b], run_count += add_count[b];
    sum[b] += run_sum, count[b] += std::round(run_count);
  }
  for (std::size_t b = 0; b < sum.size(); ++b) {
    if (count[b] == 0) continue;
    r.depth_time.push_back((double(b) + 0.5) * dt);
    r.depth_mean.push_back(sum[b] / count[b]);
    r.depth_count.push_back(count[b]);
  }
  depth_slope(r);
  r.drift = drift_.results(settings_.batches);
  return r;
}

void PercolationMeasurement::write_samples(h5::File& f, const std::string& g) const {
  f.write(g + "/time", sample_time_, "s");
  f.write(g + "/n_fine", n_fine_, "1 (fines inside the band)");
  f.write(g + "/sum_vy_fine", sum_fine_, "m/s (sum of the fines' vertical velocities)");
  f.write(g + "/sum_vy2_fine", sum2_fine_, "m^2/s^2 (sum of their squares)");
  f.write(g + "/n_bed", n_bed_, "1 (bed particles inside the band)");
  f.write(g + "/sum_vy_bed", sum_bed_, "m/s");
  f.write(g + "/sum_vy2_bed", sum2_bed_, "m^2/s^2");
  f.write(g + "/phi", phi_, "1 (bed volume fraction of the band)");
}

void PercolationMeasurement::write(h5::File& f, const std::string& g) const {
  f.set_attr(g, "band_low", settings_.band_low);
  f.set_attr(g, "band_high", settings_.band_high);
  f.set_attr(g, "sample_interval", settings_.sample_interval);
  f.set_attr(g, "trap_window", settings_.trap_window);
  f.set_attr(g, "trap_threshold", settings_.trap_threshold);
  f.set_attr(g, "trap_exit", settings_.trap_exit);
  f.set_attr(g, "trap_cutoff", settings_.trap_cutoff);
  if (settings_.hold_after > 0) f.set_attr(g, "hold_after", settings_.hold_after);  // absent: never (older files)
  f.set_attr(g, "batches", std::int64_t(settings_.batches));
  f.set_attr(g, "start_time", start_time_);
  f.set_attr(g, "y_bottom", y_bottom_);
  f.set_attr(g, "completed", completed_);
  f.set_attr(g, "inserted", inserted_);
  f.set_attr(g, "next_sample", next_sample_);
  f.set_attr(g, "next_trap_check", next_trap_check_);
  f.set_attr(g, "units", "band fractions of h; intervals, windows and times s; threshold m");
  write_pass_records(f, g + "/finished", finished_);

  std::vector<PassRecord> open;
  std::vector<std::int32_t> flags;  // entered, inside, trapped, trap_in_band, head, count, extension, its samples
  std::vector<double> trap_state;   // last_height, trap_start, trap_last, trap_height, trap_frame
  std::vector<double> window;       // t, y, then the frame's y, kWindowSize each
  for (const auto& sl : slots_) {
    open.push_back(sl.pass);
    for (int v : {int(sl.entered), int(sl.inside), int(sl.trapped), int(sl.trap_in_band),
                  int(sl.window_head), int(sl.window_count), int(sl.extension), int(sl.extension_samples)})
      flags.push_back(v);
    for (double v : {sl.last_height, sl.trap_start, sl.trap_last, sl.trap_height, sl.trap_frame}) trap_state.push_back(v);
    for (int i = 0; i < kWindowSize; ++i) window.push_back(sl.window_t.empty() ? 0 : sl.window_t[i]);
    for (int i = 0; i < kWindowSize; ++i) window.push_back(sl.window_y.empty() ? 0 : sl.window_y[i]);
    for (int i = 0; i < kWindowSize; ++i) window.push_back(sl.window_frame.empty() ? 0 : sl.window_frame[i]);
  }
  const std::size_t n = slots_.size();
  write_pass_records(f, g + "/open", open);
  f.write(g + "/slot_flags", flags,
          "1 (entered, inside, trapped, trap_in_band, window head, count, extension, extension samples)",
          {n, std::size_t(kSlotFlags)});
  f.write(g + "/slot_state", trap_state,
          "m, s, s, m, m (last height, trap start, last trapped check, trap height, its detector-frame height)", {n, 5});
  f.write(g + "/slot_window", window, "s, m, m (trap-check times, heights, heights in the detector's frame)",
          {n, 3 * std::size_t(kWindowSize)});
  std::vector<double> progress;
  for (const auto& sl : slots_) progress.push_back(sl.progress_height), progress.push_back(sl.progress_time);
  f.write(g + "/slot_progress", progress, "m, s (height when the pass last went lower by the trap exit distance, and when)",
          {n, 2});

  std::vector<double> start, duration, height;
  std::vector<std::int32_t> released, in_band;
  std::vector<std::int64_t> pass;
  for (const auto& e : traps_) {
    start.push_back(e.start_time), duration.push_back(e.duration), height.push_back(e.height);
    released.push_back(e.released), in_band.push_back(e.in_band), pass.push_back(e.pass);
  }
  f.write(g + "/traps/start_time", start, "s");
  f.write(g + "/traps/duration", duration, "s");
  f.write(g + "/traps/height", height, "m");
  f.write(g + "/traps/released", released, "1");
  f.write(g + "/traps/in_band", in_band, "1");
  f.write(g + "/traps/pass", pass, "1");
  write_samples(f, g + "/samples");
  f.write(g + "/depth_sum", depth_sum_, "m");
  f.write(g + "/depth_count", depth_count_, "1");
  f.write(g + "/depth_slope_sum", slope_sum_, "m (per age bin of the depth slope and group of passes)");
  f.write(g + "/depth_slope_count", slope_count_, "1");
  drift_.write(f, g + "/drift");
}

void PercolationMeasurement::read(const h5::File& f, const std::string& g) {
  settings_.band_low = f.attr_double(g, "band_low");
  settings_.band_high = f.attr_double(g, "band_high");
  settings_.sample_interval = f.attr_double(g, "sample_interval");
  settings_.trap_window = f.attr_double(g, "trap_window");
  settings_.trap_threshold = f.attr_double(g, "trap_threshold");
  settings_.trap_exit = f.attr_double(g, "trap_exit");
  settings_.trap_cutoff = f.attr_double(g, "trap_cutoff");
  settings_.hold_after = f.has_attr(g, "hold_after") ? f.attr_double(g, "hold_after") : 0.0;
  settings_.batches = std::size_t(f.attr_int(g, "batches"));
  start_time_ = f.attr_double(g, "start_time");
  y_bottom_ = f.attr_double(g, "y_bottom");
  completed_ = f.attr_int(g, "completed");
  inserted_ = f.attr_int(g, "inserted");
  next_sample_ = f.attr_int(g, "next_sample");
  next_trap_check_ = f.attr_int(g, "next_trap_check");
  finished_ = read_passes(f, g + "/finished");

  const auto open = read_passes(f, g + "/open");
  const std::size_t n = open.size();
  const auto flags = f.read_int32(g + "/slot_flags");
  const auto state = f.read_doubles(g + "/slot_state");
  const auto window = f.read_doubles(g + "/slot_window");
  if (flags.size() != kSlotFlags * n || state.size() != 5 * n || window.size() != 3 * kWindowSize * n)
    throw Error(f.path() + ": inconsistent fine slot datasets");
  slots_.assign(n, {});
  for (std::size_t k = 0; k < n; ++k) {
    Slot& sl = slots_[k];
    sl.pass = open[k];
    const std::int32_t* fl = flags.data() + kSlotFlags * k;
    sl.entered = fl[0] != 0, sl.inside = fl[1] != 0;
    sl.trapped = fl[2] != 0, sl.trap_in_band = fl[3] != 0;
    sl.window_head = fl[4], sl.window_count = fl[5];
    sl.extension = fl[6] != 0, sl.extension_samples = fl[7];
    sl.last_height = state[5 * k], sl.trap_start = state[5 * k + 1];
    sl.trap_last = state[5 * k + 2], sl.trap_height = state[5 * k + 3], sl.trap_frame = state[5 * k + 4];
    const double* w = window.data() + 3 * kWindowSize * k;
    sl.window_t.assign(w, w + kWindowSize);
    sl.window_y.assign(w + kWindowSize, w + 2 * kWindowSize);
    sl.window_frame.assign(w + 2 * kWindowSize, w + 3 * kWindowSize);
    if (sl.window_head < 0 || sl.window_head >= kWindowSize) throw Error(f.path() + ": damaged trap window");
    // Absent from older checkpoints (no run held fines then): progress counted from the resume on.
    sl.progress_height = sl.last_height, sl.progress_time = kNaN;
  }
  if (f.exists(g + "/slot_progress")) {
    const auto progress = f.read_doubles(g + "/slot_progress");
    if (progress.size() != 2 * n) throw Error(f.path() + ": inconsistent fine slot datasets");
    for (std::size_t k = 0; k < n; ++k) slots_[k].progress_height = progress[2 * k], slots_[k].progress_time = progress[2 * k + 1];
  }

  const auto start = f.read_doubles(g + "/traps/start_time");
  const auto duration = f.read_doubles(g + "/traps/duration");
  const auto height = f.read_doubles(g + "/traps/height");
  const auto released = f.read_int32(g + "/traps/released");
  const auto in_band = f.read_int32(g + "/traps/in_band");
  const auto pass = f.read_int64(g + "/traps/pass");
  const std::size_t m = start.size();
  if (duration.size() != m || height.size() != m || released.size() != m || in_band.size() != m || pass.size() != m)
    throw Error(f.path() + ": inconsistent trap datasets");
  traps_.resize(m);
  for (std::size_t i = 0; i < m; ++i)
    traps_[i] = {start[i], duration[i], height[i], released[i] != 0, in_band[i] != 0, pass[i]};

  const std::string s = g + "/samples";
  sample_time_ = f.read_doubles(s + "/time");
  n_fine_ = f.read_doubles(s + "/n_fine");
  sum_fine_ = f.read_doubles(s + "/sum_vy_fine");
  sum2_fine_ = f.read_doubles(s + "/sum_vy2_fine");
  n_bed_ = f.read_doubles(s + "/n_bed");
  sum_bed_ = f.read_doubles(s + "/sum_vy_bed");
  sum2_bed_ = f.read_doubles(s + "/sum_vy2_bed");
  phi_ = f.read_doubles(s + "/phi");
  for (const auto* v : {&n_fine_, &sum_fine_, &sum2_fine_, &n_bed_, &sum_bed_, &sum2_bed_, &phi_})
    if (v->size() != sample_time_.size()) throw Error(f.path() + ": inconsistent sample datasets");
  depth_sum_ = f.read_doubles(g + "/depth_sum");
  depth_count_ = f.read_doubles(g + "/depth_count");
  if (depth_sum_.size() != depth_count_.size()) throw Error(f.path() + ": inconsistent depth datasets");
  slope_sum_.clear(), slope_count_.clear();  // absent from older checkpoints: counted from the resume
  if (f.exists(g + "/depth_slope_sum")) {
    slope_sum_ = f.read_doubles(g + "/depth_slope_sum");
    slope_count_ = f.read_doubles(g + "/depth_slope_count");
    if (slope_sum_.size() != slope_count_.size() || slope_sum_.size() % settings_.batches != 0)
      throw Error(f.path() + ": inconsistent depth-slope datasets");
  }
  drift_.read(f, g + "/drift");
  if (drift_.slots() != n) throw Error(f.path() + ": inconsistent drift slots");
}

bool precision_check_due(std::int64_t passes_before, std::int64_t passes_after) {
  // The checks: c_0 = kPrecisionMinPasses, c_{k+1} = c_k + max(1, floor(c_k / 20)).
  if (passes_after < kPrecisionMinPasses || passes_after <= passes_before) return false;
  std::int64_t c = kPrecisionMinPasses;
  while (c <= passes_before) c += std::max<std::int64_t>(1, c / 20);
  return c <= passes_after;
}

PrecisionVerdict precision_verdict(const Results& r, double target) {
  PrecisionVerdict v;
  if (r.n_passes < kPrecisionMinPasses) return v;
  const std::pair<const char*, const Estimate*> quantities[] = {
      {"v_d", &r.drift.v_d}, {"v_p", &r.v_p}, {"v_rms", &r.v_rms}};
  double worst = 0;
  for (const auto& [name, e] : quantities) {
    const double rel = e->standard_error / std::fabs(e->value);
    if (!std::isfinite(rel) || e->batches < kPrecisionMinBatches) {
      v.worst_relative_error = kNaN, v.worst = name;
      return v;
    }
    if (rel >= worst) worst = rel, v.worst = name;
  }
  v.worst_relative_error = worst;
  v.reached = worst <= target;
  return v;
}

void PrecisionStop::update(std::int64_t before, std::int64_t after, const PercolationMeasurement& m, double t) {
  if (!(target > 0) || stop_at > 0 || !precision_check_due(before, after)) return;
  const PrecisionVerdict v = precision_verdict(m.results(t), target);
  last_relative_error = v.worst_relative_error;
  if (v.reached) stop_at = after + std::int64_t(std::ceil(kPrecisionConfirm * double(after)));
}

}  // namespace percola::percolation
