// percola-hardcases: the programmatic rows of the hard-case catalogue (README, "Hard cases"), each a
// scene that must run to completion with the invariants holding, or (row 6) stop through
// them with the clear message. One JSON line per row on stdout, with the measured numbers,
// a verdict ("pass": true/false) and the reason.
//
//   percola-hardcases --row 4                       fine in a throat 5 % narrower than itself
//   percola-hardcases --row 5                       the saddle at R = 20, both schemes
//   percola-hardcases --row 6 --bin DIR --in EQ.h5 --workdir DIR   too large a timestep
//   percola-hardcases --row 7                       particles on the periodic boundaries and planes
//   percola-hardcases --row 8 --in BED.h5 --steps 1000000          a long static bed
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>
#include <sys/wait.h>

#include "analysis/invariants.hpp"
#include "hard_scenes.hpp"
#include "io/json.hpp"
#include "io/shell.hpp"
#include "state/checkpoint.hpp"

namespace {

using namespace percola;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}


std::string last_line(const std::string& text) {
  std::istringstream in(text);
  std::string line, last;
  while (std::getline(in, line))
    if (!line.empty()) last = line;
  return last;
}

// ---- row 4: a fine in a throat narrower than itself under slow opening ----------------
// The throat's spheres move radially outward at `speed` (as in a slowly sheared bed) after
// the fine has settled into the pocket. Returns {t_open, t_pass, max overlap ratio}.
struct ThroatResult {
  double t_open = 0, t_pass = -1, max_overlap = 0;
  std::uint64_t steps = 0;
};
ThroatResult throat_run(double speed, double R, double narrowing) {
  auto t = hard::throat_scene(R, narrowing);
  System& s = t.s;
  ThroatResult out;
  out.t_open = (t.rb + t.rf - t.radial0) / speed;  // constriction = d_f
  InvariantGuard guard(s, {0, false, 0, 50});
  const double t_settle = 0.002;
  while (s.time < t_settle + 2 * out.t_open) {
    const bool opening = s.time >= t_settle;
    for (int k = 0; k < 3; ++k) {
      const double a = 2 * M_PI * k / 3, v = opening ? speed : 0;
      s.particles.vx[k] = v * std::cos(a), s.particles.vz[k] = v * std::sin(a);
      s.particles.x[k] += s.particles.vx[k] * s.params.dt, s.particles.z[k] += s.particles.vz[k] * s.params.dt;
    }
    s.step();
    guard.check(s);
    if (s.particles.y[3] < t.y0) {
      out.t_pass = s.time - t_settle;
      break;
    }
  }
  out.max_overlap = s.stats.max_overlap_ratio;
  out.steps = s.step_count;
  return out;
}

io::JsonLine row4() {
  const auto t0 = Clock::now();
  const double R = 10, narrowing = 0.95;
  io::JsonLine j;
  j.add("row", 4).add("scene", "fine d/10 in a three-sphere throat 5 % narrower than itself, opening at 1e-3, 3e-4 and 1e-4 m/s");
  bool pass = true;
  double worst_overlap = 0, min_ratio = INFINITY, max_ratio = 0;
  std::string why;
  for (double speed : {1e-3, 3e-4, 1e-4}) {
    const auto r = throat_run(speed, R, narrowing);
    const double ratio = r.t_pass > 0 ? r.t_pass / r.t_open : NAN;
    const std::string tag = fmt("%.0e", speed);
    j.add("t_open_" + tag, r.t_open).add("t_pass_" + tag, r.t_pass).add("pass_over_open_" + tag, ratio);
    worst_overlap = std::max(worst_overlap, r.max_overlap);
    if (r.t_pass > 0) min_ratio = std::min(min_ratio, ratio), max_ratio = std::max(max_ratio, ratio);
    if (!(r.t_pass > 0)) pass = false, why += "speed " + tag + ": never passed; ";
    else if (ratio < 0.99) pass = false, why += "speed " + tag + ": passed at " + fmt("%.4f", ratio) + " of the opening time; ";
    else if (ratio > 1.5) pass = false, why += "speed " + tag + ": stayed until " + fmt("%.3f", ratio) + " of the opening time; ";
  }
  if (pass)
    why = "the fine waits: it passes at " + fmt("%.4f", min_ratio) + " to " + fmt("%.4f", max_ratio) +
          " of the time at which the constriction reaches d_f (bound: never before 0.99, the Hertz indentation under its weight)";
  j.add("R", R).add("narrowing", narrowing).add("max_overlap_ratio", worst_overlap).add("overlap_bound", 0.1)
      .add("min_pass_over_open", min_ratio).add("max_pass_over_open", max_ratio)
      .add("wall_seconds", seconds_since(t0)).add("pass", pass).add("why", why);
  return j;
}

// ---- row 5: the saddle at R = 20 ------------------------------------------------------
struct SaddleResult {
  double t_leave = -1, max_overlap = 0;
};
SaddleResult saddle_run(double R, Integrator scheme, double duration) {
  System s = hard::saddle_scene(R, scheme);
  InvariantGuard guard(s, {0, false, 0, 50});
  const double y0 = 5 * 0.005, r = 0.0025;
  SaddleResult out;
  const auto steps = std::uint64_t(duration / s.params.dt);
  for (std::uint64_t k = 0; k < steps; ++k) {
    s.step();
    guard.check(s);
    if (s.particles.y[2] < y0 - r) {
      out.t_leave = s.time;
      break;
    }
  }
  out.max_overlap = s.stats.max_overlap_ratio;
  return out;
}

io::JsonLine row5() {
  const auto t0 = Clock::now();
  const double R = 20, duration = 0.4;
  const auto improved = saddle_run(R, Integrator::Improved, duration);
  const auto classic = saddle_run(R, Integrator::Classic, duration);
  const double t_free = std::sqrt(2 * 0.0025 / 9.81);  // free fall over one big radius
  io::JsonLine j;
  j.add("row", 5).add("scene", "fine d/20 on the saddle of two touching frozen spheres (engine test Saddle), both schemes")
      .add("R", R).add("duration", duration).add("t_leave_improved", improved.t_leave)
      .add("t_leave_classic", classic.t_leave).add("classic_held", classic.t_leave < 0).add("t_free_fall", t_free)
      .add("max_overlap_ratio", std::max(improved.max_overlap, classic.max_overlap)).add("overlap_bound", 0.1);
  const bool pass = improved.t_leave > t_free;
  std::string why = pass ? "improved scheme: the fine rolls off and falls after " + fmt("%.4f", improved.t_leave) + " s" +
                               (classic.t_leave < 0 ? "; classic scheme holds it for the whole " + fmt("%.1f", duration) + " s"
                                                    : "; classic scheme leaves after " + fmt("%.4f", classic.t_leave) + " s")
                         : "the improved scheme held the fine on the saddle";
  j.add("wall_seconds", seconds_since(t0)).add("pass", pass).add("why", why);
  return j;
}

// ---- row 6: a timestep too large for the scene ----------------------------------------
// Shears the equilibrated bed (gd* = 1.5 at its P0) with percola-shear at each fraction:
// the fractions below the unstable one must finish, the unstable one must stop through
// the invariants (non-zero exit, the message naming the cause, the step and the timestep,
// a diagnostic checkpoint, no output).
io::JsonLine row6(const std::string& bin, const std::string& in, const std::string& workdir,
                  const std::vector<double>& fractions, double unstable, double max_time, double R) {
  const auto t0 = Clock::now();
  fs::create_directories(workdir);
  io::JsonLine j;
  j.add("row", 6).add("scene", "equilibrated bed at gd* = 1.5 and its P0, sheared (one tracer fine) at a range of dt fractions")
      .add("input", in).add("R", R).add("unstable_fraction", unstable).add("max_time", max_time);
  bool pass = true;
  std::string why, message;
  double stable_overlap = 0;
  for (double f : fractions) {
    const std::string tag = fmt("%.2f", f);
    const std::string stem = workdir + "/dt" + tag;
    for (const char* ext : {".h5", ".diagnostic.h5", ".log", ".json"}) fs::remove(stem + ext);
    const std::string cmd = bin + "/percola-shear --quiet --threads 1 --in " + in + " --out " + stem + ".h5 --R " + fmt("%.6g", R) + " --coupling tracer "
                            "--passes 0 --active-fines 1 --seed 1 --max-time " + fmt("%.6g", max_time) +
                            " --dt-fraction " + tag + " > " + stem + ".json 2> " + stem + ".log";
    const auto t1 = Clock::now();
    const int rc = run_command(cmd);
    const double wall = seconds_since(t1);
    const std::string log = slurp(stem + ".log");
    const bool out_exists = fs::exists(stem + ".h5"), diag = fs::exists(stem + ".diagnostic.h5");
    const bool clear = (log.find("exceeds the bound") != std::string::npos || log.find("non-finite") != std::string::npos) &&
                       log.find("timestep") != std::string::npos && log.find("at step") != std::string::npos;
    j.add("rc_" + tag, rc).add("wall_seconds_" + tag, wall);
    if (f < unstable) {
      // Must finish. The bed's largest overlap is the output's /stats (the summary's
      // max_overlap_ratio also counts the tracer fine's, which the invariants do not bound).
      const std::string summary = last_line(slurp(stem + ".json"));
      const auto at = summary.find("\"max_fine_overlap_ratio\": ");
      const double fine = at == std::string::npos ? NAN : std::atof(summary.c_str() + at + 26);
      const double ov = out_exists ? read_checkpoint(stem + ".h5").stats.max_overlap_ratio : NAN;
      j.add("max_overlap_ratio_" + tag, ov).add("max_fine_overlap_ratio_" + tag, fine);
      stable_overlap = std::max(stable_overlap, ov);
      if (rc != 0 || !out_exists) pass = false, why += "fraction " + tag + " did not finish: " + last_line(log) + "; ";
    } else {
      if (rc == 0) pass = false, why += "fraction " + tag + " finished instead of stopping (quiet garbage); ";
      if (out_exists) pass = false, why += "fraction " + tag + " left an output; ";
      if (!diag) pass = false, why += "fraction " + tag + " left no diagnostic checkpoint; ";
      if (!clear) pass = false, why += "fraction " + tag + " stopped without the clear message: " + last_line(log) + "; ";
      j.add("diagnostic_" + tag, diag);
      if (message.empty()) message = last_line(log);
    }
    fs::remove(stem + ".h5");  // the catalogue keeps only the numbers
  }
  // The stop is the physics, not the bound: at the unstable fraction with the overlap bound
  // lifted, the run must still fail (it blows up: the bed's motion outruns its neighbour
  // skins, or the state goes non-finite), or end with overlaps far above the bound.
  {
    const std::string stem = workdir + "/lifted" + fmt("%.2f", unstable);
    for (const char* ext : {".h5", ".diagnostic.h5", ".log", ".json"}) fs::remove(stem + ext);
    const std::string cmd = bin + "/percola-shear --quiet --threads 1 --in " + in + " --out " + stem + ".h5 --R " + fmt("%.6g", R) +
                            " --coupling tracer --passes 0 --active-fines 1 --seed 1 --max-time " + fmt("%.6g", max_time) +
                            " --dt-fraction " + fmt("%.2f", unstable) + " --overlap-bound 50 > " + stem + ".json 2> " + stem + ".log";
    const int rc = run_command(cmd);
    const double ov = fs::exists(stem + ".h5") ? read_checkpoint(stem + ".h5").stats.max_overlap_ratio : NAN;
    const bool blew_up = rc != 0 || ov > 2 * stable_overlap;
    j.add("lifted_bound_rc", rc).add("lifted_bound_max_overlap_ratio", ov).add("lifted_bound_message", last_line(slurp(stem + ".log")));
    if (!blew_up) pass = false, why += "with the bound lifted the unstable fraction runs normally (the stop was the bound's, not the physics'); ";
    fs::remove(stem + ".h5");
  }
  if (pass)
    why = "fractions below " + fmt("%.2f", unstable) + " finish (largest overlap " + fmt("%.3f", stable_overlap) +
          " of the radius, the bed's); " + fmt("%.2f", unstable) + " and above stop through the invariants with a diagnostic checkpoint";
  j.add("max_overlap_ratio", stable_overlap).add("message", message).add("wall_seconds", seconds_since(t0))
      .add("pass", pass).add("why", why);
  return j;
}

// ---- row 7: particles exactly on the periodic boundaries and the wall planes ----------
io::JsonLine row7(std::uint64_t steps) {
  const auto t0 = Clock::now();
  auto b = hard::boundary_scene();
  System& s = b.s;
  const auto& p = s.particles;
  const double Lx = s.box.Lx, Lz = s.box.Lz;
  bool pass = true;
  std::string why;
  // The pairs across the boundaries repel from the first force evaluation.
  if (!(p.fx[0] > 0 && p.fx[1] < 0 && p.fz[2] < 0 && p.fz[3] > 0 && p.fx[4] > 0 && p.fx[5] < 0 && p.fx[6] > 0 && p.fz[6] > 0))
    pass = false, why += "a pair across a periodic boundary did not repel at the first force evaluation; ";
  InvariantGuard guard(s, {0, true, 1e-4, 1});
  auto momentum = [&](double& px, double& pz, double& scale) {
    px = pz = scale = 0;
    for (std::size_t k = 0; k < p.size(); ++k)
      px += p.mass[k] * p.vx[k], pz += p.mass[k] * p.vz[k], scale += p.mass[k] * std::hypot(p.vx[k], p.vz[k]);
  };
  double px0, pz0, scale0;
  momentum(px0, pz0, scale0);
  const double e0 = s.total_energy();
  bool bounced = false;
  try {
    for (std::uint64_t n = 0; n < steps; ++n) {
      s.step();
      guard.check(s);
      // The plane-touching spheres are back in the gap well before anything else reaches them.
      if (n == 499) bounced = p.vy[8] > 0 && p.vy[9] < 0 && p.vy[10] > 0;
    }
  } catch (const InvariantViolation& e) {
    pass = false, why += std::string("invariant: ") + e.what() + "; ";
  }
  s.rebuild_now();
  double px, pz, scale;
  momentum(px, pz, scale);
  bool inside = true;
  for (std::size_t k = 0; k < p.size(); ++k)
    inside = inside && p.x[k] >= 0 && p.x[k] < Lx && p.z[k] >= 0 && p.z[k] < Lz && p.y[k] > 0 && p.y[k] < s.top.y;
  if (!inside) pass = false, why += "a particle is outside the box after wrapping; ";
  const double dp = std::hypot(px - px0, pz - pz0), dp_rel = scale > 0 ? dp / scale : 0;
  if (dp_rel > 1e-12) pass = false, why += "x/z momentum not conserved across the boundaries; ";
  if (!bounced) pass = false, why += "a plane-touching sphere did not bounce back; ";
  const double e1 = s.total_energy();
  if (e1 > e0 * (1 + 1e-9)) pass = false, why += "the energy grew; ";
  if (pass)
    why = "contacts across x = 0 / Lx, z = 0 / Lz and the corner act from step 0, positions wrap into [0, L), x/z momentum "
          "conserved to " + fmt("%.1e", dp_rel) + " of its scale, energy falls (e = 0.9), plane-touching spheres bounce back";
  io::JsonLine j;
  j.add("row", 7).add("scene", "11 spheres on x = 0, x = Lx, z = 0, z = Lz, the corner and the wall planes (frictionless, e = 0.9)")
      .add("steps", steps).add("max_overlap_ratio", s.stats.max_overlap_ratio).add("overlap_bound", guard.overlap_bound())
      .add("momentum_drift_rel", dp_rel).add("momentum_scale", scale).add("energy_start", e0).add("energy_end", e1)
      .add("energy_change_rel", e0 > 0 ? (e1 - e0) / e0 : 0.0).add("wall_seconds", seconds_since(t0)).add("pass", pass)
      .add("why", why);
  return j;
}

// ---- row 8: a long static bed ---------------------------------------------------------
// Bounds: the bulk (99 % of the bed particles) moves less than `drift_bound_d`, every
// particle less than `max_drift_bound_d` (no particle leaves its cage: the loosest ones,
// held by three contacts, still settle a little after the prepare stage's kinetic-energy
// criterion), and the energy never rises by more than `energy_tol` N m g d.
io::JsonLine row8(const std::string& in, std::uint64_t steps, double drift_bound_d, double max_drift_bound_d,
                  double energy_tol) {
  const auto t0 = Clock::now();
  System s = read_checkpoint(in);
  s.params.threads = 1;
  s.params.gamma_dot = 0;
  s.params.kappa = 0;
  s.top.drive = WallDrive::Fixed;
  s.top.vx = 0;
  const auto& p = s.particles;
  const double d = s.box.d, Lx = s.box.Lx, Lz = s.box.Lz;
  std::vector<double> x0(p.size()), y0(p.size()), z0(p.size());
  for (std::size_t k = 0; k < p.size(); ++k)
    x0[k] = p.x[k] + p.image_x[k] * Lx, y0[k] = p.y[k], z0[k] = p.z[k] + p.image_z[k] * Lz;
  const double top0 = s.top.y;
  std::vector<double> xh, yh, zh;
  auto snapshot = [&](std::vector<double>& X, std::vector<double>& Y, std::vector<double>& Z) {
    X.resize(p.size()), Y.resize(p.size()), Z.resize(p.size());
    for (std::size_t k = 0; k < p.size(); ++k) X[k] = p.x[k] + p.image_x[k] * Lx, Y[k] = p.y[k], Z[k] = p.z[k] + p.image_z[k] * Lz;
  };
  snapshot(x0, y0, z0);
  InvariantGuard guard(s, {0, true, energy_tol, 1000});
  auto energy = [&] {
    const auto& t = s.top;
    return s.total_energy() + t.mass * (0.5 * (t.vx * t.vx + t.vy * t.vy + t.vz * t.vz) + s.params.gravity * t.y) +
           t.applied_force * t.y;
  };
  double m = 0;
  std::size_t n_bed = 0;
  for (std::size_t k = 0; k < p.size(); ++k)
    if (p.kind_of(k) == Kind::Bed) m += p.mass[k], ++n_bed;
  const double scale = m * s.params.gravity * d;  // N m g d
  const double e0 = energy();
  double e_min = e0, max_rise = 0, ke_max = 0;
  bool pass = true;
  std::string why;
  std::uint64_t done = 0;
  try {
    for (; done < steps; ++done) {
      s.step();
      guard.check(s);
      if (done + 1 == steps / 2) snapshot(xh, yh, zh);
      if (done % 1000 == 999) {
        const double e = energy();
        e_min = std::min(e_min, e);
        max_rise = std::max(max_rise, (e - e_min) / scale);
        ke_max = std::max(ke_max, s.kinetic_energy(Kind::Bed) / scale);
      }
    }
  } catch (const InvariantViolation& e) {
    pass = false, why += std::string("invariant: ") + e.what() + "; ";
  }
  // Bed displacements (unwrapped) from the start and from the half-way snapshot, in d.
  auto displacements = [&](const std::vector<double>& X, const std::vector<double>& Y, const std::vector<double>& Z) {
    std::vector<double> out;
    for (std::size_t k = 0; k < p.size() && k < X.size(); ++k) {
      if (p.kind_of(k) != Kind::Bed) continue;
      const double dx = p.x[k] + p.image_x[k] * Lx - X[k], dy = p.y[k] - Y[k], dz = p.z[k] + p.image_z[k] * Lz - Z[k];
      out.push_back(std::sqrt(dx * dx + dy * dy + dz * dz) / d);
    }
    std::sort(out.begin(), out.end());
    if (out.empty()) out.push_back(NAN);
    return out;
  };
  const auto full = displacements(x0, y0, z0), half = displacements(xh, yh, zh);
  // The particle that moved most: where it is and how many contacts hold it.
  std::size_t worst = 0;
  double worst_disp = -1;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.kind_of(k) != Kind::Bed) continue;
    const double dx = p.x[k] + p.image_x[k] * Lx - x0[k], dy = p.y[k] - y0[k], dz = p.z[k] + p.image_z[k] * Lz - z0[k];
    const double v = dx * dx + dy * dy + dz * dz;
    if (v > worst_disp) worst_disp = v, worst = k;
  }
  int worst_contacts = 0;
  {
    const auto& P = s.pairs();
    for (std::size_t q = 0; q < P.size(); ++q) {
      const auto i = P.i[q], jj = P.j[q];
      if (i != worst && jj != worst) continue;
      const double dx = p.x[i] - p.x[jj] + P.shift_x[q], dy = p.y[i] - p.y[jj], dz = p.z[i] - p.z[jj] + P.shift_z[q];
      if (std::sqrt(dx * dx + dy * dy + dz * dz) < p.radius[i] + p.radius[jj]) ++worst_contacts;
    }
    if (p.y[worst] - p.radius[worst] < s.box.y_bottom) ++worst_contacts;
    if (p.y[worst] + p.radius[worst] > s.top.y) ++worst_contacts;
  }
  auto quantile = [](const std::vector<double>& v, double q) { return v[std::size_t(q * double(v.size() - 1))]; };
  const double max_disp = full.back() * d;
  const double e1 = energy();
  const double drift_d = max_disp / d, p99 = quantile(full, 0.99);
  if (p99 > drift_bound_d) pass = false, why += "1 % of the bed particles moved more than " + fmt("%.3g", p99) + " d; ";
  if (drift_d > max_drift_bound_d) pass = false, why += "a bed particle moved " + fmt("%.3g", drift_d) + " d; ";
  if ((e1 - e0) / scale > energy_tol || max_rise > energy_tol) pass = false, why += "the energy grew; ";
  if (pass)
    why = "99 % of the bed moved less than " + fmt("%.2g", p99) + " d over " + std::to_string(done) + " steps (bound " +
          fmt("%.0e", drift_bound_d) + " d), median " + fmt("%.2g", quantile(full, 0.5)) + " d, " + fmt("%.2g", quantile(half, 0.5)) +
          " d in the second half; the loosest particle " + fmt("%.2g", drift_d) + " d (bound " + fmt("%.2g", max_drift_bound_d) +
          " d); energy change " + fmt("%.2g", (e1 - e0) / scale) + " N m g d, largest rise above its running minimum " +
          fmt("%.2g", max_rise) + " N m g d (bound " + fmt("%.0e", energy_tol) + ")";
  io::JsonLine j;
  j.add("row", 8).add("scene", "settled bed, static (no shear, top wall at rest under its weight), integrated for " +
                                   std::to_string(steps) + " steps")
      .add("input", in).add("n_bed", std::uint64_t(n_bed)).add("steps", done).add("dt", s.params.dt)
      .add("dt_fraction", s.params.dt_fraction).add("simulated_time", double(done) * s.params.dt)
      .add("max_overlap_ratio", s.stats.max_overlap_ratio).add("overlap_bound", guard.overlap_bound())
      .add("max_displacement_d", drift_d).add("max_displacement_id", std::uint64_t(p.id[worst]))
      .add("max_displacement_height_over_h", (p.y[worst] - s.box.y_bottom) / s.gap())
      .add("max_displacement_contacts", worst_contacts).add("median_displacement_d", quantile(full, 0.5))
      .add("p999_displacement_d", quantile(full, 0.999))
      .add("p99_displacement_d", p99).add("max_displacement_bound_d", max_drift_bound_d).add("max_displacement_second_half_d", half.back())
      .add("median_displacement_second_half_d", quantile(half, 0.5)).add("displacement_bound_d", drift_bound_d).add("top_wall_drift_d", (s.top.y - top0) / d)
      .add("energy_change_mgd", (e1 - e0) / scale).add("energy_max_rise_mgd", max_rise).add("energy_tolerance_mgd", energy_tol)
      .add("max_kinetic_mgd", ke_max).add("wall_seconds", seconds_since(t0)).add("pass", pass).add("why", why);
  return j;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"percola-hardcases: the programmatic rows (4-8) of the hard-case catalogue; one JSON line per row"};
  int row = 0;
  std::string bin = "build/bin", in, workdir = "/tmp/percola-hard6";
  std::uint64_t steps = 0;
  std::vector<double> fractions{0.2, 0.4, 0.5, 0.55, 0.6, 0.8};
  double unstable = 0.6, max_time = 0.3, R6 = 50, drift_bound = 1e-3, max_drift_bound = 0.05, energy_tol = 1e-4;
  app.add_option("--row", row, "catalogue row: 4, 5, 6, 7 or 8")->required()->check(CLI::IsMember({4, 5, 6, 7, 8}));
  app.add_option("--bin", bin, "row 6: directory of the stage executables");
  app.add_option("--in", in, "row 6: equilibrated checkpoint; row 8: settled bed checkpoint");
  app.add_option("--workdir", workdir, "row 6: directory for the runs' logs and diagnostic files");
  app.add_option("--fractions", fractions, "row 6: dt fractions to run")->delimiter(',');
  app.add_option("--unstable", unstable, "row 6: the fraction from which the run must stop");
  app.add_option("--max-time", max_time, "row 6: simulated time of each run (s)");
  app.add_option("--R", R6, "row 6: size ratio of the one tracer fine (large, so that the largest overlap is the bed's)");
  app.add_option("--steps", steps, "row 7: steps (default 20000); row 8: steps (default 1000000)");
  app.add_option("--drift-bound", drift_bound, "row 8: displacement 99 % of the bed particles stay below, in d");
  app.add_option("--max-drift-bound", max_drift_bound, "row 8: displacement every bed particle stays below, in d");
  app.add_option("--energy-tolerance", energy_tol, "row 8: energy growth allowed, in N m g d");
  CLI11_PARSE(app, argc, argv);
  try {
    io::JsonLine j;
    switch (row) {
      case 4: j = row4(); break;
      case 5: j = row5(); break;
      case 6:
        if (in.empty()) throw Error("row 6 needs --in (an equilibrated checkpoint)");
        j = row6(bin, in, workdir, fractions, unstable, max_time, R6);
        break;
      case 7: j = row7(steps ? steps : 20000); break;
      case 8:
        if (in.empty()) throw Error("row 8 needs --in (a settled bed)");
        j = row8(in, steps ? steps : 1000000, drift_bound, max_drift_bound, energy_tol);
        break;
    }
    std::printf("%s\n", j.str().c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "percola-hardcases: error: %s\n", e.what());
    return 1;
  }
}
