#include "equilibrate/equilibrate.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "analysis/measure.hpp"
#include "core/error.hpp"
#include "io/hdf5_file.hpp"
#include "io/format.hpp"
#include "state/fields.hpp"

namespace percola {

double default_P0_floor(const System& s) {
  return s.top.mass * s.params.gravity / (s.box.Lx * s.box.Lz);
}

double default_P0_initial(const System& s, const EquilibrateOptions& o) {
  // From the inertial number I = gamma_dot d / sqrt(P0 / rho) near 0.075, where dense
  // sheared beds sit around phi = 0.575.
  const double floor = o.P0_floor > 0 ? o.P0_floor : default_P0_floor(s);
  const double rho = s.material.kind[int(Kind::Bed)].density;
  const double v = o.gamma_dot * s.box.d / 0.075;
  return std::max(floor, rho * v * v);
}

void validate(const EquilibrateOptions& o) {
  auto finite = [](double v) { return std::isfinite(v); };
  if (!(o.gamma_dot > 0) || !finite(o.gamma_dot)) throw Error("--gamma-dot must be positive and finite (1/s)");
  if (!(o.phi_min > 0 && o.phi_max < 0.74 && o.phi_min < o.phi_max) || !finite(o.phi_min) || !finite(o.phi_max))
    throw Error("the phi range must lie in (0, 0.74) with --phi-min < --phi-max");
  if (!(o.kappa >= 0) || !finite(o.kappa)) throw Error("--kappa must be >= 0");
  if (!(o.control_gain > 0) || !finite(o.control_gain)) throw Error("--control-gain must be positive");
  if (!(o.P0_initial >= 0) || !finite(o.P0_initial)) throw Error("--P0 must be >= 0 (Pa)");
  if (!(o.P0_floor >= 0) || !finite(o.P0_floor)) throw Error("--P0-floor must be >= 0 (Pa)");
  if (!(o.spinup_strain >= 0) || !finite(o.spinup_strain)) throw Error("--spinup-strain must be >= 0");
  if (!(o.window_strain > 0) || !finite(o.window_strain)) throw Error("--window-strain must be positive");
  if (!(o.verify_strain > 0) || !finite(o.verify_strain)) throw Error("--verify-strain must be positive");
  if (!(o.sample_strain > 0) || !(o.sample_strain <= o.window_strain))
    throw Error("the sample strain must be positive and at most --window-strain");
  if (o.max_windows < 1) throw Error("--max-windows must be at least 1");
  if (!(o.band_low >= 0 && o.band_high <= 1 && o.band_low < o.band_high))
    throw Error("the band needs 0 <= --band-low < --band-high <= 1 (fractions of h)");
}

void start_equilibration(System& s, const EquilibrateOptions& o, EquilibrateState& st) {
  validate(o);
  s.params.gamma_dot = o.gamma_dot;
  s.params.control = o.control;
  s.params.kappa = o.control == ProfileControl::Drag ? o.kappa : 0.0;
  s.params.control_gain = o.control_gain;
  s.restore_control_state({}, {});  // a fresh control (the input's may be another shear rate's)
  s.top.drive = WallDrive::Shear;
  s.top.free_y = s.top.free_z = true;
  st = EquilibrateState{};
  st.P0 = o.P0_initial > 0 ? o.P0_initial : default_P0_initial(s, o);
  const double floor = o.P0_floor > 0 ? o.P0_floor : default_P0_floor(s);
  st.P0 = std::max(st.P0, floor);
  st.max_P0 = st.P0;
  s.set_overburden_pressure(st.P0);
}

namespace {

double mean(const std::vector<double>& v, std::size_t a, std::size_t b) {
  double sum = 0;
  for (std::size_t k = a; k < b; ++k) sum += v[k];
  return b > a ? sum / double(b - a) : 0;
}

// Standard error of the mean of window means (windows much longer than the correlation
// time of phi, so treated as independent batches).
double batch_stderr(const std::vector<double>& w) {
  const std::size_t n = w.size();
  if (n < 2) return INFINITY;
  const double m = mean(w, 0, n);
  double ss = 0;
  for (double x : w) ss += (x - m) * (x - m);
  return std::sqrt(ss / double(n - 1) / double(n));
}

void reset_verification(EquilibrateState& st) {
  st.verify_window_phi.clear();
  st.verify_samples = 0;
  st.sum_v_rms_bed = st.sum_stabilising_rms = st.sum_contact_rms = 0;
  st.sum_profile_phi.assign(kProfileBins, 0.0);
  st.sum_profile_vx.assign(kProfileBins, 0.0);
}

}  // namespace

EquilibrateResult run_equilibration(System& s, const EquilibrateOptions& o, EquilibrateState& st,
                                    const std::function<void(const System&, const EquilibrateState&)>& on_step,
                                    const std::function<void(const System&)>& after_step) {
  const double floor = o.P0_floor > 0 ? o.P0_floor : default_P0_floor(s);
  const double target = 0.5 * (o.phi_min + o.phi_max);
  const auto sample_steps = std::max<std::int64_t>(1, std::llround(o.sample_strain / (o.gamma_dot * s.params.dt)));
  EquilibrateResult r;
  auto set_p0 = [&](double p) {
    st.P0 = std::max(floor, p);
    st.max_P0 = std::max(st.max_P0, st.P0);
    s.set_overburden_pressure(st.P0);
  };

  while (st.phase != EquilibratePhase::Done) {
    s.step();
    if (after_step) after_step(s);
    st.strain += o.gamma_dot * s.params.dt;
    if (++st.steps_since_sample >= sample_steps) {
      st.steps_since_sample = 0;
      const double phi = band_volume_fraction(s, o.band_low, o.band_high);
      st.window_phi_sum += phi;
      ++st.window_samples;
      st.t.push_back(s.time), st.h.push_back(s.gap()), st.phi.push_back(phi), st.p0.push_back(st.P0);
      if (st.phase == EquilibratePhase::Verify) {
        ++st.verify_samples;
        st.sum_v_rms_bed += bed_vertical_rms(s, o.band_low, o.band_high);
        const auto f = bed_force_rms(s);
        st.sum_stabilising_rms += f.stabilising, st.sum_contact_rms += f.contact;
        const auto prof = gap_profiles(s, kProfileBins);
        st.sum_profile_phi.resize(kProfileBins, 0.0), st.sum_profile_vx.resize(kProfileBins, 0.0);
        for (int b = 0; b < kProfileBins; ++b)
          st.sum_profile_phi[b] += prof.phi[b], st.sum_profile_vx[b] += prof.vx[b];
      }
    }
    if (st.strain - st.window_start_strain < o.window_strain) {
      if (on_step) on_step(s, st);
      continue;
    }

    // A window is complete.
    const double wphi = st.window_samples ? st.window_phi_sum / double(st.window_samples) : 0;
    st.window_phi_sum = 0, st.window_samples = 0, st.window_start_strain = st.strain, ++st.windows;
    const bool in_range = wphi >= o.phi_min && wphi <= o.phi_max;
    if (st.phase != EquilibratePhase::Spinup && st.phase != EquilibratePhase::Settle &&
        (st.best_P0 == 0 || std::fabs(wphi - target) < std::fabs(st.best_phi - target)))
      st.best_phi = wphi, st.best_P0 = st.P0;

    switch (st.phase) {
      case EquilibratePhase::Spinup:
        if (st.strain >= o.spinup_strain) st.phase = EquilibratePhase::Search;
        break;
      case EquilibratePhase::Settle:
        st.phase = EquilibratePhase::Search;
        break;
      case EquilibratePhase::Search: {
        if (in_range) {
          st.phase = EquilibratePhase::Verify;
          reset_verification(st);
          break;
        }
        if (wphi > o.phi_max && st.P0 <= floor * (1 + 1e-12)) {
          // Too dense even at the floor: phi is not P0-controlled here.
          st.controlled = false;
          st.phase = EquilibratePhase::Verify;
          reset_verification(st);
          break;
        }
        st.search_log_p.push_back(std::log(st.P0));
        st.search_phi.push_back(wphi);
        const std::size_t n = st.search_phi.size();
        double next = std::log(st.P0) + (wphi < target ? std::log(1.5) : -std::log(1.5));
        if (n >= 2) {
          const double dphi = st.search_phi[n - 1] - st.search_phi[n - 2];
          const double dlp = st.search_log_p[n - 1] - st.search_log_p[n - 2];
          // phi rises with P0: use the secant only where it has the physical sign, and
          // never move by more than a factor 3 at once.
          if (dlp != 0 && dphi / dlp > 1e-4) {
            const double step = (target - wphi) * dlp / dphi;
            next = std::log(st.P0) + std::clamp(step, -std::log(3.0), std::log(3.0));
          }
        }
        set_p0(std::exp(next));
        st.phase = EquilibratePhase::Settle;
        break;
      }
      case EquilibratePhase::Verify: {
        st.verify_window_phi.push_back(wphi);
        const double verified = double(st.verify_window_phi.size()) * o.window_strain;
        if (verified + 1e-9 < o.verify_strain) break;
        const auto& w = st.verify_window_phi;
        const std::size_t n = w.size(), half = n / 2;
        const double m = mean(w, 0, n), se = batch_stderr(w);
        const double drift = std::fabs(mean(w, 0, half) - mean(w, half, n));
        const bool steady = drift <= std::max(3 * se * std::sqrt(2.0), 0.002);
        const bool ok = st.controlled ? (m >= o.phi_min && m <= o.phi_max && steady) : steady;
        ++st.verifications;
        if (ok) {
          st.converged = true;
          st.phase = EquilibratePhase::Done;
          st.result_phi = m;
          st.result_phi_stderr = se;
        } else if (st.verifications >= 4) {
          st.phase = EquilibratePhase::Done;
          st.result_phi = m;
          st.result_phi_stderr = se;
        } else {
          // Back to searching, from this verified point.
          st.controlled = true;
          st.search_log_p.push_back(std::log(st.P0));
          st.search_phi.push_back(m);
          st.phase = EquilibratePhase::Search;
        }
        break;
      }
      case EquilibratePhase::Done: break;
    }
    if (st.windows >= o.max_windows && st.phase != EquilibratePhase::Done) {
      st.phase = EquilibratePhase::Done;
      st.result_phi = wphi;
      st.result_phi_stderr = INFINITY;
    }
    if (on_step) on_step(s, st);
  }
  r.phi = st.result_phi;
  r.phi_stderr = st.result_phi_stderr;
  r.converged = st.converged;
  r.controlled = st.controlled;
  r.P0 = st.P0;
  if (r.converged && r.controlled)
    r.message = "phi held in range at fixed P0 for the verification period";
  else if (r.converged)
    r.message = "phi lies above the range at the P0 floor: not P0-controlled at this shear rate";
  else
    r.message = "the phi range was not reached; closest window phi " + io::number(st.best_phi) +
                " at P0 " + io::number(st.best_P0) + " Pa";
  return r;
}

}  // namespace percola

namespace percola {

namespace {
// The loop state's fields, once (lib/state/fields.hpp), for the checkpoint's /stage_state.
template <class State, class V>
void state_fields(State& st, V& v) {
  v.number("phase", st.phase);
  v.number("P0", st.P0);
  v.number("windows", st.windows);
  v.number("window_samples", st.window_samples);
  v.number("window_phi_sum", st.window_phi_sum);
  v.number("window_start_strain", st.window_start_strain);
  v.number("strain", st.strain);
  v.number("steps_since_sample", st.steps_since_sample);
  v.number("controlled", st.controlled);
  v.number("converged", st.converged);
  v.number("verifications", st.verifications);
  v.number("result_phi", st.result_phi);
  v.number("max_P0", st.max_P0);
  v.number("result_phi_stderr", st.result_phi_stderr);
  v.number("best_phi", st.best_phi);
  v.number("best_P0", st.best_P0);
  v.number("verify_samples", st.verify_samples);
  v.number("sum_v_rms_bed", st.sum_v_rms_bed);
  v.number("sum_stabilising_rms", st.sum_stabilising_rms);
  v.number("sum_contact_rms", st.sum_contact_rms);
  v.array("search_log_p", st.search_log_p, "ln(Pa)");
  v.array("search_phi", st.search_phi, "1");
  v.array("verify_window_phi", st.verify_window_phi, "1");
  v.array("t", st.t, "s");
  v.array("h", st.h, "m");
  v.array("phi", st.phi, "1");
  v.array("p0", st.p0, "Pa");
  v.array("sum_profile_phi", st.sum_profile_phi, "1");
  v.array("sum_profile_vx", st.sum_profile_vx, "m/s");
}
}  // namespace

void write_equilibrate_state(h5::File& f, const EquilibrateState& st) {
  fields::Writer w(f, "/stage_state");
  state_fields(st, w);
}

EquilibrateState read_equilibrate_state(const h5::File& f) {
  EquilibrateState st;
  fields::Reader r(f, "/stage_state");
  state_fields(st, r);
  return st;
}

EquilibrateAverages verification_averages(const System& s, const EquilibrateOptions& o, const EquilibrateState& st,
                                          double P0) {
  EquilibrateAverages a;
  const double nv = st.verify_samples > 0 ? double(st.verify_samples) : 1.0;
  GapProfiles& prof = a.profile;
  prof.y.resize(kProfileBins), prof.phi.assign(kProfileBins, 0), prof.vx.assign(kProfileBins, 0), prof.count.assign(kProfileBins, 1);
  const double h = s.gap();
  for (int b = 0; b < kProfileBins; ++b) {
    prof.y[b] = (b + 0.5) * h / kProfileBins;
    if (b < int(st.sum_profile_phi.size())) prof.phi[b] = st.sum_profile_phi[b] / nv, prof.vx[b] = st.sum_profile_vx[b] / nv;
  }
  a.vx_affine.resize(kProfileBins);
  for (int b = 0; b < kProfileBins; ++b) a.vx_affine[b] = o.gamma_dot * prof.y[b];
  a.linearity_error = profile_linearity_error(prof, o.gamma_dot, h, o.band_low, o.band_high);
  a.v_rms_bed = st.sum_v_rms_bed / nv;
  a.control_force_ratio = st.sum_contact_rms > 0 ? st.sum_stabilising_rms / st.sum_contact_rms : 0;
  const double rho = s.material.kind[int(Kind::Bed)].density;
  a.inertial_number = o.gamma_dot * s.box.d / std::sqrt(P0 / rho);
  a.P0_over_Y = P0 / s.material.kind[int(Kind::Bed)].youngs_modulus;
  return a;
}

}  // namespace percola
