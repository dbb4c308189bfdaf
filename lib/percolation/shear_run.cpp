#include "percolation/shear_run.hpp"

#include <algorithm>
#include <array>
#include <limits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <unordered_set>

#include <sys/resource.h>

#include "analysis/measure.hpp"
#include "core/error.hpp"
#include "state/fields.hpp"
#include "io/json.hpp"
#include "scene/scene.hpp"
#include "stage/driver.hpp"
#include "state/checkpoint.hpp"

namespace percola::percolation {

void validate(const ShearOptions& o) {
  auto finite = [](double v) { return std::isfinite(v); };
  if (!finite(o.size_ratio) || o.size_ratio < 1.5 || o.size_ratio > 50)
    throw Error("--R must be a size ratio d/d_f from 1.5 to 50");
  if (o.passes < 0) throw Error("--passes must be >= 0");
  if (!finite(o.max_time) || !(o.max_time > 0)) throw Error("--max-time must be positive and finite (simulated s)");
  if (o.active_fines < 1 || o.active_fines > 100000) throw Error("--active-fines must be from 1 to 100000");
  if (!finite(o.band_low) || !finite(o.band_high) || o.band_low < 0 || o.band_high > 1 ||
      !(o.band_low < o.band_high))
    throw Error("the band needs 0 <= --band-low < --band-high <= 1 (fractions of h)");
  auto check = [&](const std::optional<double>& v, const char* name, bool strictly_positive) {
    if (!v) return;
    if (!finite(*v) || *v < 0 || (strictly_positive && *v == 0))
      throw Error(std::string(name) + (strictly_positive ? " must be positive and finite" : " must be >= 0 and finite"));
  };
  check(o.gamma_dot, "--gamma-dot", false);
  check(o.overburden_pressure, "--P0", true);
  check(o.kappa, "--kappa", false);
  check(o.fine_density, "--fine-density", true);
  check(o.friction_bed_fine, "--friction-bed-fine", false);
  if (o.dt_fraction && (!finite(*o.dt_fraction) || !(*o.dt_fraction > 0 && *o.dt_fraction <= 1)))
    throw Error("--dt-fraction must be in (0, 1] (of the Rayleigh time)");
  if (o.restitution_bed_fine &&
      (!finite(*o.restitution_bed_fine) || !(*o.restitution_bed_fine > 0 && *o.restitution_bed_fine <= 1)))
    throw Error("--restitution-bed-fine must be in (0, 1]");
  if (!finite(o.sample_interval) || o.sample_interval < 0) throw Error("--sample-interval must be >= 0 (s)");
  if (!finite(o.trap_window) || !(o.trap_window > 0)) throw Error("--trap-window must be positive");
  if (!finite(o.trap_fraction) || !(o.trap_fraction > 0)) throw Error("--trap-fraction must be positive");
  if (!finite(o.trap_exit) || !(o.trap_exit >= o.trap_fraction))
    throw Error("--trap-exit must be at least --trap-fraction");
  if (!finite(o.trap_cutoff) || !(o.trap_cutoff >= 1) || o.trap_cutoff > 1e4)
    throw Error("--trap-cutoff must be from 1 to 1e4 trap windows");
  if (!finite(o.hold_after) || o.hold_after < 0 || o.hold_after > 1e6)
    throw Error("--hold-after must be from 0 (never) to 1e6 s");
  if (!finite(o.fine_skin) || !(o.fine_skin > 0)) throw Error("--fine-skin must be positive");
  if (!finite(o.drift_lag) || !(o.drift_lag > 0) || o.drift_lag > 1e4)
    throw Error("--drift-lag must be in (0, 1e4] fine collision times");
  if (o.batches < 2 || o.batches > 100000) throw Error("--batches must be from 2 to 100000");
  if (o.max_time > 1e6) throw Error("--max-time must be at most 1e6 s");
  if (o.sample_interval > 0 && o.max_time / o.sample_interval > 1e7)
    throw Error("--sample-interval " + stage::number(o.sample_interval) + " s asks for more than 1e7 samples over --max-time " +
                stage::number(o.max_time) + " s; choose a longer interval");
  if (o.passes > 100000000) throw Error("--passes must be at most 1e8");
  if (!finite(o.target_stderr) || o.target_stderr < 0 || o.target_stderr >= 1)
    throw Error("--target-stderr must be from 0 (none) to below 1 (a fraction of each value)");
  if (o.target_stderr > 0 && o.batches < kPrecisionMinBatches)
    throw Error("--target-stderr needs at least " + std::to_string(kPrecisionMinBatches) + " --batches");
  if (o.threads < 1) throw Error("--threads must be at least 1");
  validate(o.trajectory, o.active_fines);
}

namespace {

double process_cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  auto seconds = [](const timeval& t) { return double(t.tv_sec) + 1e-6 * double(t.tv_usec); };
  return seconds(u.ru_utime) + seconds(u.ru_stime);
}

// The options that define a run (everything but its length and the threads), as text, for
// the resume check.
std::vector<std::pair<std::string, std::string>> defining_options(const ShearOptions& o) {
  auto num = [](double v) {
    char b[40];
    std::snprintf(b, sizeof b, "%.17g", v);
    return std::string(b);
  };
  auto opt = [&](const std::optional<double>& v) { return v ? num(*v) : std::string("input's"); };
  return {{"--R", num(o.size_ratio)},
          {"--coupling", coupling_name(o.coupling)},
          {"--active-fines", std::to_string(o.active_fines)},
          {"--band-low", num(o.band_low)},
          {"--band-high", num(o.band_high)},
          {"--gamma-dot", opt(o.gamma_dot)},
          {"--P0", opt(o.overburden_pressure)},
          {"--kappa", opt(o.kappa)},
          {"--dt-fraction", opt(o.dt_fraction)},
          {"--fine-density", opt(o.fine_density)},
          {"--restitution-bed-fine", opt(o.restitution_bed_fine)},
          {"--friction-bed-fine", opt(o.friction_bed_fine)},
          {"--integrator", o.integrator ? integrator_name(*o.integrator) : std::string("input's")},
          {"--seed", o.seed ? std::to_string(*o.seed) : std::string("input's")},
          {"--sample-interval", num(o.sample_interval)},
          {"--trap-window", num(o.trap_window)},
          {"--trap-fraction", num(o.trap_fraction)},
          {"--trap-exit", num(o.trap_exit)},
          {"--trap-cutoff", num(o.trap_cutoff)},
          {"--trap-frame", trap_frame_name(o.trap_frame)},
          {"--fine-skin", num(o.fine_skin)},
          {"--drift-lag", num(o.drift_lag)},
          {"--batches", std::to_string(o.batches)},
          {"interpolation", interpolation_name(o.interpolation)},
          {"--hold-after", num(o.hold_after)}};
}


}  // namespace

InsertionPoint find_insertion_point(const System& s, double r, std::mt19937_64& rng) {
  const auto& p = s.particles;
  const double Lx = s.box.Lx, Lz = s.box.Lz;
  // Just below the top plane (a 1 % gap so that the fine does not touch it).
  const double y = s.top.y - 1.01 * r;
  if (y - r <= s.box.y_bottom) throw Error("the gap is too narrow to insert a fine");
  for (int trial = 0; trial < 100000; ++trial) {
    const double x = uniform01(rng) * Lx, z = uniform01(rng) * Lz;
    bool free = true;
    for (std::size_t b = 0; b < p.size() && free; ++b) {
      if (p.kind_of(b) == Kind::Fine) continue;  // fines never interact
      const double reach = r + p.radius[b], dy = y - p.y[b];
      if (std::abs(dy) >= reach) continue;
      double dx = x - p.x[b], dz = z - p.z[b];
      dx -= Lx * std::nearbyint(dx / Lx);
      dz -= Lz * std::nearbyint(dz / Lz);
      free = dx * dx + dy * dy + dz * dz >= reach * reach;
    }
    if (free) return {x, y, z};
  }
  throw Error("found no place below the top wall where a fine overlaps nothing (100000 tries)");
}

void remove_fines(System& s) {
  const auto& p = s.particles;
  std::unordered_set<std::uint64_t> fine_ids;
  for (std::size_t k = 0; k < p.size(); ++k)
    if (p.kind_of(k) == Kind::Fine) fine_ids.insert(p.id[k]);
  if (fine_ids.empty()) return;
  std::vector<HistoryEntry> kept_histories;
  for (const auto& e : s.contact_histories())
    if (!fine_ids.count(e.id_i) && !fine_ids.count(e.id_j)) kept_histories.push_back(e);
  Particles kept;
  std::vector<double> bx, by, bz;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.kind_of(k) == Kind::Fine) continue;
    const std::size_t i = kept.add(p.id[k], p.kind_of(k), p.radius[k], p.mass[k], p.x[k], p.y[k],
                                   p.z[k], p.vx[k], p.vy[k], p.vz[k]);
    kept.wx[i] = p.wx[k], kept.wy[i] = p.wy[k], kept.wz[i] = p.wz[k];
    kept.fx[i] = p.fx[k], kept.fy[i] = p.fy[k], kept.fz[i] = p.fz[k];
    kept.tx[i] = p.tx[k], kept.ty[i] = p.ty[k], kept.tz[i] = p.tz[k];
    kept.image_x[i] = p.image_x[k], kept.image_z[i] = p.image_z[k];
    bx.push_back(s.build_x()[k]), by.push_back(s.build_y()[k]), bz.push_back(s.build_z()[k]);
  }
  s.particles = std::move(kept);
  s.planes_mut() = PlaneContacts{};
  s.restore_neighbour_state(std::move(bx), std::move(by), std::move(bz), kept_histories, s.affine_strain());
}

ShearRun::ShearRun(System bed, const ShearOptions& o) : s_(std::move(bed)), options_(o) {
  validate(o);
  remove_fines(s_);
  auto& q = s_.params;
  if (o.seed) s_.rng.seed(*o.seed);
  if (o.gamma_dot) q.gamma_dot = *o.gamma_dot;
  if (o.kappa) q.kappa = *o.kappa;
  if (o.integrator) q.integrator = *o.integrator;
  if (o.overburden_pressure) s_.set_overburden_pressure(*o.overburden_pressure);
  q.threads = o.threads;
  if (!(q.gamma_dot >= 0) || !std::isfinite(q.gamma_dot)) throw Error("the input's gamma_dot is invalid");
  s_.top.drive = q.gamma_dot > 0 ? WallDrive::Shear : WallDrive::Fixed;

  // The fine's material: density (default the bed's), bed-fine restitution and friction.
  auto& mat = s_.material;
  fine_density_ = o.fine_density ? *o.fine_density : mat.kind[int(Kind::Bed)].density;
  mat.kind[int(Kind::Fine)].density = fine_density_;
  if (o.restitution_bed_fine) mat.pair[int(PairClass::BedFine)].restitution = *o.restitution_bed_fine;
  if (o.friction_bed_fine) mat.pair[int(PairClass::BedFine)].friction = *o.friction_bed_fine;
  const double d = s_.box.d, g = q.gravity;
  if (!(d > 0) || !(g > 0)) throw Error("the input needs a positive bed diameter and gravity");
  fine_radius_ = 0.5 * d / o.size_ratio;
  fine_mass_ = fine_density_ * 4.0 / 3.0 * M_PI * fine_radius_ * fine_radius_ * fine_radius_;
  const double fraction = o.dt_fraction ? *o.dt_fraction : q.dt_fraction;
  s_.stats.max_overlap_ratio = 0;  // the largest overlap of this run
  first_step_ = s_.step_count;
  precision_.target = o.target_stderr;
  cpu_at_start_ = process_cpu_seconds();

  const std::size_t n = std::size_t(o.active_fines);
  std::vector<InsertionPoint> first(n);
  for (auto& point : first) point = find_insertion_point(s_, fine_radius_, s_.rng);
  const double vx0 = wall_x_velocity();

  FineSetup setup;
  setup.radius = fine_radius_, setup.mass = fine_mass_, setup.density = fine_density_;
  setup.skin = o.fine_skin, setup.interpolation = o.interpolation;
  std::vector<Vec3d> at;
  for (const auto& point : first) at.push_back({point.x, point.y, point.z});
  fines_ = make_fines(o.coupling);
  fines_->start(s_, at, vx0, fraction, setup);

  MeasurementSettings m;
  m.band_low = o.band_low;
  m.band_high = o.band_high;
  m.sample_interval = o.sample_interval > 0 ? o.sample_interval : 0.1 * std::sqrt(d / g);
  // The fine's collision time sqrt(d_f / g): gravity moves it by about its own diameter in
  // that time, the interval between successive collisions of a fine sifting through pores.
  m.trap_window = o.trap_window * std::sqrt(2 * fine_radius_ / g);
  m.trap_threshold = o.trap_fraction * 2 * fine_radius_;
  m.trap_exit = o.trap_exit * 2 * fine_radius_;
  m.trap_cutoff = o.trap_cutoff * m.trap_window;
  m.hold_after = o.hold_after;
  m.batches = o.batches;
  // The drift's lags: up to drift_lag fine collision times, in `lags` steps of whole
  // sample intervals.
  m.drift.stride = std::max(1, int(std::lround(o.drift_lag * std::sqrt(2 * fine_radius_ / g) /
                                              (m.drift.lags * m.sample_interval))));
  measurement_ = PercolationMeasurement(m, n, s_.time, s_.box.y_bottom);
  double lo, hi;
  band_limits(lo, hi);
  for (std::size_t k = 0; k < n; ++k) measurement_.open(k, s_.time, first[k].y, lo, hi);
  y_before_.assign(n, 0.0);
  cage_.assign(n * kCageSize, -1);
  cage_height_.assign(n, 0.0);
  cage_offset_.assign(n, 0.0);
  trajectory_ = Trajectory(o.trajectory, n, s_.particles);
  record_frame();  // frame 0: the fines where they were placed
}

void ShearRun::record_frame() {
  trajectory_.record(
      s_.time, [&](std::size_t k) { return fine_position(k); },
      [&](std::size_t k) { return measurement_.pass_index(k); }, s_.particles);
}

double ShearRun::wall_x_velocity() const {
  switch (s_.top.drive) {
    case WallDrive::Shear: return s_.params.gamma_dot * s_.gap();
    case WallDrive::ConstantSpeed: return s_.top.drive_speed;
    case WallDrive::Fixed: return 0;
  }
  return 0;
}

void ShearRun::band_limits(double& lo, double& hi) const {
  const double h = s_.gap();
  lo = s_.box.y_bottom + options_.band_low * h;
  hi = s_.box.y_bottom + options_.band_high * h;
}

double ShearRun::fine_y(std::size_t k) const { return fines_->position(s_, k).y; }

double ShearRun::fine_vy(std::size_t k) const { return fines_->vy(s_, k); }

Vec3d ShearRun::fine_position(std::size_t k) const { return fines_->position(s_, k); }

double ShearRun::dt_fine() const { return fines_->dt(s_); }

const TracerFines& ShearRun::tracer() const {
  const TracerFines* t = fines_->tracer();
  if (!t) throw Error("internal: a two-way run has no tracer fines");
  return *t;
}

void ShearRun::insert(std::size_t k) {
  std::fill_n(cage_.begin() + std::ptrdiff_t(k * kCageSize), kCageSize, -1);  // a new place: the next check chooses its cage
  const InsertionPoint point = find_insertion_point(s_, fine_radius_, s_.rng);
  const double vx0 = wall_x_velocity();
  fines_->place(s_, k, {point.x, point.y, point.z}, vx0);
  double lo, hi;
  band_limits(lo, hi);
  measurement_.open(k, s_.time, point.y, lo, hi);
}

std::array<std::int32_t, kCageSize> nearest_cage(const Particles& p, const Box& box, const Vec3d& at) {
  std::array<std::pair<double, std::int32_t>, kCageSize> best;
  best.fill({std::numeric_limits<double>::infinity(), -1});
  for (std::size_t b = 0; b < p.size(); ++b) {
    if (p.kind_of(b) != Kind::Bed) continue;
    double dx = p.x[b] - at.x, dz = p.z[b] - at.z;
    dx -= box.Lx * std::round(dx / box.Lx);
    dz -= box.Lz * std::round(dz / box.Lz);
    const double dy = p.y[b] - at.y;
    const double gap = std::sqrt(dx * dx + dy * dy + dz * dz) - p.radius[b];
    if (gap >= best[kCageSize - 1].first) continue;
    std::size_t i = kCageSize - 1;
    for (; i > 0 && best[i - 1].first > gap; --i) best[i] = best[i - 1];
    best[i] = {gap, std::int32_t(b)};
  }
  std::array<std::int32_t, kCageSize> cage;
  for (std::size_t j = 0; j < kCageSize; ++j) cage[j] = best[j].second;
  return cage;
}

double ShearRun::fine_overlap_ratio(std::size_t k) const {
  // Brute force over the spheres, as for the cages: once per sample per fine.
  const auto& p = s_.particles;
  const Vec3d at = fine_position(k);
  const double r = fine_radius_;
  double worst = std::max(r - (at.y - s_.box.y_bottom), r - (s_.top.y - at.y));
  for (std::size_t b = 0; b < p.size(); ++b) {
    if (p.kind_of(b) == Kind::Fine) continue;  // fines never touch each other
    const double reach = r + p.radius[b], dy = p.y[b] - at.y;
    if (std::fabs(dy) >= reach) continue;
    double dx = p.x[b] - at.x, dz = p.z[b] - at.z;
    dx -= s_.box.Lx * std::round(dx / s_.box.Lx);
    dz -= s_.box.Lz * std::round(dz / s_.box.Lz);
    const double d2 = dx * dx + dy * dy + dz * dz;
    if (d2 < reach * reach) worst = std::max(worst, reach - std::sqrt(d2));
  }
  return worst > 0 ? worst / r : 0.0;
}

void ShearRun::update_cages() {
  // Brute force over the bed: a check falls every window/8, hundreds of steps apart, so
  // this costs a few per cent of a step's work at most.
  const auto& p = s_.particles;
  auto mean_height = [&](const std::int32_t* c, double& mean) {
    int n = 0;
    mean = 0;
    for (std::size_t j = 0; j < kCageSize; ++j)
      if (c[j] >= 0) mean += p.y[std::size_t(c[j])], ++n;
    if (n > 0) mean /= n;
    return n > 0;
  };
  for (std::size_t k = 0; k < fine_count(); ++k) {
    std::int32_t* c = &cage_[k * kCageSize];
    double mean = 0;
    if (mean_height(c, mean)) cage_offset_[k] += mean - cage_height_[k];
    const auto cage = nearest_cage(p, s_.box, fine_position(k));
    std::copy(cage.begin(), cage.end(), c);
    mean_height(c, mean);  // no bed (a test scene): no cage, the box frame
    cage_height_[k] = mean;
  }
}

void ShearRun::advance() {
  const double t0 = s_.time;
  const std::int64_t passes_before = measurement_.completed_passes();
  for (std::size_t k = 0; k < fine_count(); ++k) y_before_[k] = fine_y(k);
  fines_->advance(s_);
  fine_steps_ += fines_->substeps();
  after_step(t0);
  precision_.update(passes_before, measurement_.completed_passes(), measurement_, s_.time);
}

void ShearRun::after_step(double t0) {
  const double t1 = s_.time;
  double lo, hi;
  band_limits(lo, hi);
  for (std::size_t k = 0; k < fine_count(); ++k) {
    const double y1 = fine_y(k);
    if (!std::isfinite(y1)) throw Error("a fine's position became non-finite (timestep too large?)");
    const bool outside = y1 < s_.box.y_bottom || y1 > s_.top.y;
    if (measurement_.in_extension(k)) {
      // A completed pass's fine, followed for the drift's lags; one that leaves the gap
      // meanwhile is re-inserted at once.
      if (outside) insert(k);
    } else if (outside) {
      measurement_.close(k, PassStatus::Escaped, t1, y1);
      insert(k);
    } else if (measurement_.track(k, t0, y_before_[k], t1, y1, lo, hi) == StepEvent::ReachedBandBottom) {
      measurement_.close(k, PassStatus::Completed, t1, y1);
      if (measurement_.ready_for_insertion(k)) insert(k);
    }
  }
  if (measurement_.trap_check_due(t1)) {
    if (options_.trap_frame == TrapFrame::Cage) update_cages();
    for (std::size_t k = 0; k < fine_count(); ++k) {
      measurement_.trap_check(k, t1, fine_y(k), fine_y(k) - cage_offset_[k], lo, hi);
      if (measurement_.hold_due(k, t1)) {  // docs/model.md, "Held fines"
        measurement_.close(k, PassStatus::Held, t1, fine_y(k));
        insert(k);
      }
    }
    measurement_.finish_trap_checks(t1);
  }
  if (measurement_.sample_due(t1)) {
    const std::size_t n = fine_count();
    std::vector<std::uint8_t> in_band(n);
    std::vector<double> vy(n);
    for (std::size_t k = 0; k < n; ++k) {
      const double y = fine_y(k);
      in_band[k] = y >= lo && y <= hi;
      vy[k] = fine_vy(k);
      measurement_.add_height(k, t1, y, lo, hi, s_.gap());
      fine_overlaps_.add(fine_overlap_ratio(k));
      ++fine_overlap_samples_;
    }
    double nb = 0, sb = 0, s2b = 0;
    const auto& p = s_.particles;
    for (std::size_t b = 0; b < p.size(); ++b)
      if (p.kind_of(b) == Kind::Bed && p.y[b] >= lo && p.y[b] <= hi) nb += 1, sb += p.vy[b], s2b += p.vy[b] * p.vy[b];
    measurement_.add_sample(t1, in_band, vy, nb, sb, s2b,
                            band_volume_fraction(s_, options_.band_low, options_.band_high));
    const ForceRms f = bed_force_rms(s_);
    control_rms_sum_ += f.stabilising, contact_rms_sum_ += f.contact;
    for (std::size_t k = 0; k < n; ++k)
      if (measurement_.in_extension(k) && measurement_.ready_for_insertion(k)) insert(k);
  }
  if (trajectory_.due(elapsed(), s_.params.dt)) record_frame();
}

bool ShearRun::finished() const {
  if (precision_.done(measurement_.completed_passes())) return true;
  if (options_.passes > 0 && measurement_.completed_passes() >= options_.passes) return true;
  return elapsed() + 0.5 * s_.params.dt >= options_.max_time;
}

void ShearRun::run() {
  while (!finished()) advance();
}

double ShearRun::progress() const {
  const double by_time = std::min(1.0, elapsed() / options_.max_time);
  const double by_passes =
      options_.passes > 0 ? std::min(1.0, double(measurement_.completed_passes()) / double(options_.passes)) : 0.0;
  // The error falls as 1 / sqrt(passes): the fraction of the passes needed, by the last check.
  const double e = precision_.last_relative_error;
  const double by_precision =
      precision_.stop_at > 0 ? double(measurement_.completed_passes()) / double(precision_.stop_at)
      : precision_.target > 0 && std::isfinite(e) && e > 0
          ? std::min(1.0, std::pow(precision_.target / e, 2) / (1 + kPrecisionConfirm))
          : 0.0;
  return std::max({by_time, by_passes, by_precision});
}

void ShearRun::set_run_length(std::int64_t passes, double max_time, double target_stderr) {
  ShearOptions o = options_;
  o.passes = passes;
  o.max_time = max_time;
  // Another precision is looked for afresh from the next check on.
  if (target_stderr != o.target_stderr) precision_ = PrecisionStop{target_stderr};
  o.target_stderr = target_stderr;
  validate(o);
  options_ = o;
}

void ShearRun::check_resume_compatible(const ShearOptions& o) const {
  const auto mine = defining_options(options_), theirs = defining_options(o);
  for (std::size_t i = 0; i < mine.size(); ++i)
    if (mine[i].second != theirs[i].second)
      throw Error("--resume: " + mine[i].first + " is " + theirs[i].second + " but the checkpoint's run has " +
                  mine[i].second + "; resume with the options of the interrupted run");
}

double ShearRun::cpu_seconds() const { return cpu_seconds_before_ + process_cpu_seconds() - cpu_at_start_; }

ShearSummary ShearRun::summary(double wall_seconds_this_process) const {
  const Results r = results();
  ShearSummary m;
  m.R = options_.size_ratio;
  m.d = s_.box.d;
  m.g = s_.params.gravity;
  m.gamma_dot = s_.params.gamma_dot;
  m.gamma_dot_star = m.gamma_dot * std::sqrt(m.d / m.g);
  const double speed = std::sqrt(m.g * m.d);
  m.v_p = r.v_p.value;
  m.v_p_star = -m.v_p / speed;
  m.v_p_stderr = r.v_p.standard_error;
  m.v_p_star_stderr = m.v_p_stderr / speed;
  m.v_d = r.drift.v_d.value;
  m.v_d_star = -m.v_d / speed;
  m.v_d_stderr = r.drift.v_d.standard_error;
  m.v_d_star_stderr = m.v_d_stderr / speed;
  m.D_y = r.drift.D_y.value;
  m.D_y_stderr = r.drift.D_y.standard_error;
  m.D_y_star = m.D_y / (m.d * speed);
  m.Pe = std::fabs(m.v_d) * (options_.band_high - options_.band_low) * s_.gap() / m.D_y;
  m.drift_lag_max = r.drift.lag.empty() ? kNaN : r.drift.lag.back();
  m.v_rms = r.v_rms.value;
  m.v_rms_star = m.v_rms / speed;
  m.v_rms_star_stderr = r.v_rms.standard_error / speed;
  m.v_rms_bed = r.v_rms_bed.value;
  m.v_rms_bed_star = m.v_rms_bed / speed;
  m.v_depth = r.v_depth.value;
  m.v_depth_star = -m.v_depth / speed;
  m.v_depth_stderr = r.v_depth.standard_error;
  m.v_depth_star_stderr = m.v_depth_stderr / speed;
  m.depth_fit_from = r.depth_fit_from;
  m.depth_fit_to = r.depth_fit_to;
  m.n_passes = r.n_passes;
  m.mean_trap_time = r.mean_trap_time;
  m.trap_time = r.trap_tail.value;
  m.trap_time_stderr = r.trap_tail.standard_error;
  m.trap_time_star = m.trap_time / std::sqrt(m.d / m.g);
  m.trap_cutoff = r.trap_tail_cutoff;
  m.n_trap_tail = r.n_trap_tail;
  m.trapping = std::isfinite(m.trap_time) ? "tail beyond the cutoff"
               : r.trap_beyond_window   ? "too few events beyond the cutoff"
                                        : "none beyond the window";
  m.phi = r.phi;
  m.P0 = s_.overburden_pressure();
  m.restitution_bed_fine = s_.material.pair[int(PairClass::BedFine)].restitution;
  m.fine_density = fine_density_;
  m.coupling = coupling_name(options_.coupling);
  const double fine_ratio = fines_->max_overlap_ratio();  // NaN: in the System's
  m.max_overlap_ratio = std::isnan(fine_ratio) ? s_.stats.max_overlap_ratio : std::max(s_.stats.max_overlap_ratio, fine_ratio);
  m.dt_bed = s_.params.dt;
  m.dt_fine = dt_fine();
  m.dt_fraction = s_.params.dt_fraction;
  m.kappa = s_.params.kappa;
  m.control = profile_control_name(s_.params.control);
  m.control_gain = s_.params.control == ProfileControl::Layer ? s_.params.control_gain : 0.0;
  m.control_force_ratio = contact_rms_sum_ > 0 ? control_rms_sum_ / contact_rms_sum_ : 0.0;
  m.wall_seconds = wall_seconds_before_ + wall_seconds_this_process;
  m.cpu_seconds = cpu_seconds();
  const char* job = std::getenv("SLURM_JOB_ID");
  m.slurm_job_id = job ? job : "";
  m.n_inserted = r.n_inserted;
  m.n_never_reached_band = r.n_never_reached_band;
  m.n_left_upward = r.n_left_upward;
  m.n_escaped = r.n_escaped;
  m.n_inside_at_end = r.n_inside_at_end;
  m.n_held = r.n_held;
  m.hold_after = options_.hold_after;
  m.n_trap_events = r.n_trap_events;
  m.simulated_time = elapsed();
  m.target_stderr = options_.target_stderr;
  m.worst_relative_stderr = precision_verdict(r, 0).worst_relative_error;
  m.stopped_by = precision_.done(measurement_.completed_passes())                                ? "target-stderr"
                 : options_.passes > 0 && measurement_.completed_passes() >= options_.passes ? "passes"
                 : elapsed() + 0.5 * s_.params.dt >= options_.max_time                        ? "max-time"
                                                                                               : "not finished";
  m.n_bed_steps = std::int64_t(s_.step_count - first_step_);
  m.n_fine_steps = fine_steps_;
  m.max_fine_overlap_ratio = fine_ratio;
  m.fine_overlap_q999 = fine_overlaps_.quantile(0.999);
  m.fine_overlap_samples = fine_overlaps_.total();
  m.fine_overlap_touching =
      fine_overlap_samples_ > 0 ? double(m.fine_overlap_samples) / double(fine_overlap_samples_) : kNaN;
  return m;
}

// One record, written both as /summary and as the JSON line. Units: v_p < 0 is downward;
// *_star are scaled by sqrt(d/g) or sqrt(g d) (v_p_star = -v_p/sqrt(g d)); overlap ratios
// are of the smaller radius (max_fine_overlap_ratio: tracer fines, NaN in two-way, where
// fines are in max_overlap_ratio).
stage::Summary summary_record(const ShearSummary& m) {
  stage::Summary r;
  r.add("R", m.R).add("d", m.d, "m").add("g", m.g, "m/s^2").add("gamma_dot", m.gamma_dot, "1/s")
      .add("gamma_dot_star", m.gamma_dot_star).add("v_p", m.v_p, "m/s").add("v_p_star", m.v_p_star)
      .add("v_p_stderr", m.v_p_stderr, "m/s").add("v_p_star_stderr", m.v_p_star_stderr)
      .add("v_p_estimator", "band transit (Letter-comparable)")
      .add("v_d", m.v_d, "m/s").add("v_d_star", m.v_d_star).add("v_d_stderr", m.v_d_stderr, "m/s")
      .add("v_d_star_stderr", m.v_d_star_stderr).add("D_y", m.D_y, "m^2/s").add("D_y_stderr", m.D_y_stderr, "m^2/s")
      .add("D_y_star", m.D_y_star).add("Pe", m.Pe).add("drift_lag_max", m.drift_lag_max, "s")
      .add("v_rms", m.v_rms, "m/s").add("v_rms_star", m.v_rms_star).add("v_rms_star_stderr", m.v_rms_star_stderr)
      .add("v_rms_bed", m.v_rms_bed, "m/s").add("v_rms_bed_star", m.v_rms_bed_star)
      .add("v_depth", m.v_depth, "m/s").add("v_depth_star", m.v_depth_star).add("v_depth_stderr", m.v_depth_stderr, "m/s")
      .add("v_depth_star_stderr", m.v_depth_star_stderr).add("depth_fit_from", m.depth_fit_from, "s")
      .add("depth_fit_to", m.depth_fit_to, "s").add("n_passes", m.n_passes)
      .add("mean_trap_time", m.mean_trap_time, "s").add("trap_time", m.trap_time, "s")
      .add("trap_time_stderr", m.trap_time_stderr, "s").add("trap_time_star", m.trap_time_star)
      .add("trap_cutoff", m.trap_cutoff, "s").add("n_trap_tail", m.n_trap_tail).add("trapping", m.trapping).add("phi", m.phi).add("P0", m.P0, "Pa")
      .add("restitution_bed_fine", m.restitution_bed_fine).add("fine_density", m.fine_density, "kg/m^3")
      .add("coupling", m.coupling).add("max_overlap_ratio", m.max_overlap_ratio).add("dt_bed", m.dt_bed, "s")
      .add("dt_fine", m.dt_fine, "s").add("dt_fraction", m.dt_fraction).add("kappa", m.kappa)
      .add("control", m.control).add("control_gain", m.control_gain).add("control_force_ratio", m.control_force_ratio)
      .add("wall_seconds", m.wall_seconds, "s").add("cpu_seconds", m.cpu_seconds, "s").add("SLURM_JOB_ID", m.slurm_job_id)
      .add("n_inserted", m.n_inserted).add("n_never_reached_band", m.n_never_reached_band)
      .add("n_left_upward", m.n_left_upward).add("n_escaped", m.n_escaped).add("n_inside_at_end", m.n_inside_at_end)
      .add("n_held", m.n_held).add("hold_after", m.hold_after, "s")
      .add("n_trap_events", m.n_trap_events).add("simulated_time", m.simulated_time, "s")
      .add("stopped_by", m.stopped_by).add("target_stderr", m.target_stderr)
      .add("worst_relative_stderr", m.worst_relative_stderr).add("n_bed_steps", m.n_bed_steps)
      .add("n_fine_steps", m.n_fine_steps)
      .add("max_fine_overlap_ratio", m.max_fine_overlap_ratio).add("overlap_bound", m.overlap_bound)
      .add("fine_overlap_q999", m.fine_overlap_q999).add("fine_overlap_samples", m.fine_overlap_samples)
      .add("fine_overlap_touching", m.fine_overlap_touching);
  return r;
}

void write_summary(h5::File& f, const ShearSummary& m) { summary_record(m).write(f); }

std::string summary_json(const ShearSummary& m) { return summary_record(m).json({{"stage", "shear"}}); }

namespace {
// The run's options as the checkpoint's /shear_state holds them, once (lib/state/fields.hpp).
// The physics overrides (--gamma-dot, --P0, ...) are stored as given, "option--NAME" (below).
template <class Options, class V>
void option_fields(Options& o, V& v) {
  v.number("size_ratio", o.size_ratio);
  v.named("coupling", o.coupling, kCouplingNames);
  v.number("passes", o.passes);
  v.number("max_time", o.max_time);
  if (v.has("target_stderr")) v.number("target_stderr", o.target_stderr);
  v.number("active_fines", o.active_fines);
  v.number("band_low", o.band_low);
  v.number("band_high", o.band_high);
  v.number("sample_interval_option", o.sample_interval);
  v.number("trap_window_option", o.trap_window);
  v.number("trap_fraction", o.trap_fraction);
  v.number("trap_exit_option", o.trap_exit);
  v.number("trap_cutoff_option", o.trap_cutoff);
  if (v.has("hold_after")) v.number("hold_after", o.hold_after);  // absent in older checkpoints: 0
  v.named("trap_frame", o.trap_frame, kTrapFrameNames);
  v.number("fine_skin_option", o.fine_skin);
  v.number("drift_lag_option", o.drift_lag);
  v.number("batches", o.batches);
  v.named("interpolation", o.interpolation, kInterpolationNames);
}
}  // namespace

void ShearRun::write_checkpoint(h5::File& f, double wall_seconds_this_process) const {
  write_state(f, s_);
  const std::string g = "/shear_state";
  for (const auto& [name, value] : defining_options(options_)) f.set_attr(g, "option" + name, value);
  fields::Writer w(f, g);
  option_fields(options_, w);
  f.write(g + "/cage_members", cage_, "1 (System indices of each fine's trap-detector cage; -1: none yet)",
          {cage_height_.size(), kCageSize});
  std::vector<double> cage_state;
  for (std::size_t k = 0; k < cage_height_.size(); ++k) cage_state.push_back(cage_height_[k]), cage_state.push_back(cage_offset_[k]);
  f.write(g + "/cage_state", cage_state, "m (each cage's mean height when chosen, accumulated cage displacement)",
          {cage_height_.size(), 2});
  f.set_attr(g, "fine_radius", fine_radius_);
  f.set_attr(g, "fine_mass", fine_mass_);
  f.set_attr(g, "fine_density", fine_density_);
  f.set_attr(g, "wall_seconds", wall_seconds_before_ + wall_seconds_this_process);
  f.set_attr(g, "cpu_seconds", cpu_seconds());
  f.set_attr(g, "control_rms_sum", control_rms_sum_);
  f.set_attr(g, "contact_rms_sum", contact_rms_sum_);
  f.set_attr(g, "precision_stop_at", precision_.stop_at);
  f.set_attr(g, "precision_last_relative_error", precision_.last_relative_error);
  f.set_attr(g, "first_step", std::int64_t(first_step_));
  f.set_attr(g, "fine_steps", fine_steps_);
  f.set_attr(g, "units", "max_time s, fine_radius m, fine_mass kg, fine_density kg/m^3, wall_seconds s");
  measurement_.write(f, g + "/measurement");
  f.write(g + "/fine_overlap_counts", fine_overlaps_.counts(), "1 (touching fine samples per bin, LogHistogram)");
  f.set_attr(g, "fine_overlap_samples", fine_overlap_samples_);
  fines_->write(f, s_);
  if (trajectory_.enabled()) trajectory_.write_state(f, g + "/trajectory");
}

ShearRun ShearRun::from_checkpoint(const h5::File& f) {
  ShearRun r;
  r.s_ = read_state(f, {"shear-checkpoint"});
  const std::string g = "/shear_state";
  if (!f.exists(g)) throw Error(f.path() + " holds no shear-stage state");
  ShearOptions& o = r.options_;
  fields::Reader rd(f, g);
  option_fields(o, rd);
  o.threads = r.s_.params.threads;
  // The overrides as they were given, for the resume check.
  auto given = [&](const std::string& name) -> std::optional<double> {
    const std::string v = f.attr_string(g, "option" + name);
    if (v == "input's") return std::nullopt;
    return std::stod(v);
  };
  o.gamma_dot = given("--gamma-dot");
  o.overburden_pressure = given("--P0");
  o.kappa = given("--kappa");
  o.dt_fraction = given("--dt-fraction");
  o.fine_density = given("--fine-density");
  o.restitution_bed_fine = given("--restitution-bed-fine");
  o.friction_bed_fine = given("--friction-bed-fine");
  const std::string integrator = f.attr_string(g, "option--integrator");
  if (integrator != "input's") o.integrator = parse_integrator(integrator);
  const std::string seed = f.attr_string(g, "option--seed");
  if (seed != "input's") o.seed = std::stoull(seed);
  validate(o);
  r.fine_radius_ = f.attr_double(g, "fine_radius");
  r.fine_mass_ = f.attr_double(g, "fine_mass");
  r.fine_density_ = f.attr_double(g, "fine_density");
  r.wall_seconds_before_ = f.attr_double(g, "wall_seconds");
  if (f.has_attr(g, "cpu_seconds")) r.cpu_seconds_before_ = f.attr_double(g, "cpu_seconds");
  r.cpu_at_start_ = process_cpu_seconds();
  r.control_rms_sum_ = f.attr_double(g, "control_rms_sum");
  r.contact_rms_sum_ = f.attr_double(g, "contact_rms_sum");
  // Absent from older checkpoints: no precision reached, steps counted from the resume.
  r.precision_.target = o.target_stderr;
  if (f.has_attr(g, "precision_stop_at")) {
    r.precision_.stop_at = f.attr_int(g, "precision_stop_at");
    r.precision_.last_relative_error = f.attr_double(g, "precision_last_relative_error");
    r.first_step_ = std::uint64_t(f.attr_int(g, "first_step"));
    r.fine_steps_ = f.attr_int(g, "fine_steps");
  } else {
    r.first_step_ = r.s_.step_count;
  }
  r.measurement_.read(f, g + "/measurement");
  if (f.exists(g + "/fine_overlap_counts")) {  // absent from older checkpoints: counted from the resume
    r.fine_overlaps_.set_counts(f.read_int64(g + "/fine_overlap_counts"));
    r.fine_overlap_samples_ = f.attr_int(g, "fine_overlap_samples");
  }
  const std::size_t n = std::size_t(o.active_fines);
  r.fines_ = make_fines(o.coupling);
  r.fines_->read(f, r.s_, n);
  if (r.measurement_.slots() != n) throw Error(f.path() + ": inconsistent number of fine slots");
  r.y_before_.assign(n, 0.0);
  r.cage_ = f.read_int32(g + "/cage_members");
  const auto cage_state = f.read_doubles(g + "/cage_state");
  if (r.cage_.size() != n * kCageSize || cage_state.size() != 2 * n)
    throw Error(f.path() + ": inconsistent trap-detector cages");
  for (std::int32_t c : r.cage_)
    if (c < -1 || c >= std::int32_t(r.s_.particles.size())) throw Error(f.path() + ": damaged trap-detector cage");
  for (std::size_t k = 0; k < n; ++k) r.cage_height_.push_back(cage_state[2 * k]), r.cage_offset_.push_back(cage_state[2 * k + 1]);
  if (f.exists(g + "/trajectory")) {
    r.trajectory_.read_state(f, g + "/trajectory", r.s_.particles);
    o.trajectory = r.trajectory_.options();
  }
  return r;
}

void ShearRun::write_output(h5::File& f, const ShearSummary& summary) const {
  write_state(f, s_);
  fines_->write(f, s_);
  const Results r = results();
  write_pass_records(f, "/passes", r.passes);
  // /trapping/duration: the events mean_trap_time averages (released, started inside the
  // band); /trapping/all: every event, censored and outside the band included.
  std::vector<double> counted;
  for (const auto& e : r.traps)
    if (e.released && e.in_band) counted.push_back(e.duration);
  f.write("/trapping/duration", counted, "s (released trapping events that started inside the band)");
  std::vector<double> start, duration, height;
  std::vector<std::int32_t> released, in_band;
  std::vector<std::int64_t> pass;
  for (const auto& e : r.traps) {
    start.push_back(e.start_time), duration.push_back(e.duration), height.push_back(e.height);
    released.push_back(e.released), in_band.push_back(e.in_band), pass.push_back(e.pass);
  }
  f.write("/trapping/all/duration", duration, "s");
  f.write("/trapping/all/start_time", start, "s");
  f.write("/trapping/all/height", height, "m (above the bottom plane, where the trap started)");
  f.write("/trapping/all/released", released, "1 (0: still trapped when its pass ended)");
  f.write("/trapping/all/in_band", in_band, "1 (started inside the band)");
  f.write("/trapping/all/pass", pass, "1 (index into /passes)");
  const auto& ms = measurement_.settings();
  f.set_attr("/trapping", "window", ms.trap_window);
  f.set_attr("/trapping", "threshold", ms.trap_threshold);
  f.set_attr("/trapping", "units", "window s, threshold m");
  f.set_attr("/trapping", "frame", trap_frame_name(options_.trap_frame));
  f.set_attr("/trapping", "rule",
             "trapped while |y(t) - y(t - window)| < threshold at checks every window/8, y the fine's height "
             "less its cage's accumulated vertical displacement (frame cage: the 4 bed particles nearest "
             "to its surface, chosen anew at every check) or its height (frame box); an event "
             "runs from the start of its first trapped window to its last trapped check");
  f.write("/depth/time", r.depth_time, "s (since insertion, bin centre)");
  f.write("/depth/mean_depth", r.depth_mean, "m (below the insertion height)");
  f.write("/depth/count", r.depth_count, "1 (pass samples in the bin)");
  const auto& dr = r.drift;
  f.write("/drift/lag", dr.lag, "s");
  f.write("/drift/mean_displacement", dr.mean, "m (band origins, negative downward)");
  f.write("/drift/variance", dr.variance, "m^2 (of the band origins' displacements)");
  f.write("/drift/origins", dr.count, "1 (band origins with that lag)");
  f.write("/drift/profile/low", dr.profile_low, "1 (bin's lower edge, fraction of h)");
  f.write("/drift/profile/high", dr.profile_high, "1 (bin's upper edge, fraction of h)");
  f.write("/drift/profile/v_d", dr.profile_v, "m/s (drift of the origins in the bin)");
  f.write("/drift/profile/v_d_stderr", dr.profile_se, "m/s");
  f.write("/drift/profile/origins", dr.profile_count, "1 (at the largest lag)");
  f.set_attr("/drift", "fit_lags_from", dr.lag[std::size_t(ms.drift.fit_from - 1)]);
  f.set_attr("/drift", "rule",
             "v_d: least-squares slope of the mean displacement of origins inside the band against the lag, "
             "over the lags from fit_lags_from; D_y: half the slope of their variance; origins are the "
             "samples of open passes, each completed pass's fine followed for the largest lag");
  f.set_attr("/drift", "units", "fit_lags_from s");
  measurement_.drift().write(f, "/drift/sums");
  measurement_.write_samples(f, "/samples");
  {
    std::vector<double> edges;
    for (std::size_t b = 0; b <= LogHistogram::kBins; ++b) edges.push_back(LogHistogram::lower_edge(b));
    f.write("/overlap/fine_counts", fine_overlaps_.counts(), "1 (fine samples touching something, per bin)");
    f.write("/overlap/edges", edges, "1 (bin edges, overlap over the fine's radius)");
    f.set_attr("/overlap", "samples", fine_overlap_samples_);
    f.set_attr("/overlap", "rule",
               "at every sample, each fine's largest overlap with a bed or wall sphere or a wall plane over its "
               "radius; samples touching nothing are counted in `samples` only");
  }
  f.set_attr("/samples", "interval", ms.sample_interval);
  f.set_attr("/samples", "units", "interval s");
  f.set_attr("/statistics", "v_p", "total band displacement / total band residence time over all passes");
  f.set_attr("/statistics", "standard_error",
             "delete-one-batch jackknife over contiguous batches: passes in order of band entry for "
             "v_p and v_rms, samples in time order for v_rms_bed");
  f.set_attr("/statistics", "batches", std::int64_t(ms.batches));
  f.set_attr("/statistics", "v_p_passes_used", std::int64_t(r.v_p.samples));
  f.set_attr("/statistics", "v_rms_stderr", r.v_rms.standard_error);
  f.set_attr("/statistics", "v_rms_bed_stderr", r.v_rms_bed.standard_error);
  f.set_attr("/statistics", "band_low", ms.band_low);
  f.set_attr("/statistics", "band_high", ms.band_high);
  f.set_attr("/statistics", "units", "v_rms_stderr m/s; band fractions of h");
  trajectory_.write_output(f, s_.particles, fine_radius_);
  write_summary(f, summary);
}

}  // namespace percola::percolation
