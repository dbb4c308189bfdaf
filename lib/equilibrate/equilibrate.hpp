#pragma once
// Finding the overburden pressure P0 that holds the band's volume fraction in a target
// range under steady shear (docs/model.md, "Scene and walls" and "Measurements").
//
// The run is cut into windows of equal strain. After a spin-up, each window's mean phi
// drives a search on log P0 (a secant step once two measured windows bracket or lean on
// the target, a factor-1.5 step before that); every change of P0 is followed by a
// discarded settling window, so that no transient is measured. Once a window lands in the
// range, P0 is held fixed for a verification period of at least `verify_strain` strain
// units; it is accepted only if the verification mean lies in the range and its first and
// second halves agree. At low shear rates phi barely responds to P0 (the bed's weight
// dominates): when phi lies above the range at the P0 floor, the floor is kept, the run is
// verified there and reported as not P0-controlled.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "analysis/measure.hpp"
#include "integrate/system.hpp"

namespace percola {

struct EquilibrateOptions {
  double gamma_dot = 0;          // 1/s
  double phi_min = 0.57, phi_max = 0.58;
  // The profile control (docs/model.md, "Profile control"): by default the layer law at
  // its scheduled gain (times control_gain); with the drag, its gain kappa, about the
  // smallest that keeps the streamwise profile linear within 5 % at gd* = 0.1 with a
  // margin (measured on 8 d x 6 d x 12 d beds: 13 % at 30, 10.5 % at 50, 4.5-4.8 % at
  // 100, 3.0 % at 200, 3.3 % at 300).
  ProfileControl control = ProfileControl::Layer;
  double control_gain = 1.0;
  double kappa = kDragKappa;
  double P0_initial = 0;         // Pa; 0: rho (gamma_dot d / 0.075)^2, at least the floor
  double P0_floor = 0;           // Pa; 0: the top wall's weight alone (no applied force)
  double spinup_strain = 1.0;
  double window_strain = 0.5;
  double verify_strain = 3.0;
  double sample_strain = 0.02;   // strain between phi samples
  int max_windows = 60;          // give up (and report the closest state) after this many
  double band_low = 0.2, band_high = 0.8;
};

enum class EquilibratePhase : std::int64_t { Spinup = 0, Settle = 1, Search = 2, Verify = 3, Done = 4 };

// Everything the loop needs to continue after a checkpoint.
struct EquilibrateState {
  EquilibratePhase phase = EquilibratePhase::Spinup;
  double P0 = 0;
  std::int64_t windows = 0;          // windows completed
  std::int64_t window_samples = 0;
  double window_phi_sum = 0;
  double window_start_strain = 0;
  double strain = 0;                 // gamma_dot * time since the start of equilibration
  std::int64_t steps_since_sample = 0;
  // The last two measured (log P0, phi) points of the search.
  std::vector<double> search_log_p, search_phi;
  // Verification: one mean phi per window.
  std::vector<double> verify_window_phi;
  bool controlled = true;
  bool converged = false;
  int verifications = 0;
  // The result once the phase is Done (part of the state, so that a run resumed from a
  // checkpoint written at its last step reports the same).
  double result_phi = 0, result_phi_stderr = 0;
  double max_P0 = 0;  // the largest P0 set so far (the invariant guard's overlap bound follows it)
  // Closest measured window to the target, for reporting when the range is not reached.
  double best_phi = 0, best_P0 = 0;
  // History, one entry per phi sample: time (s), h (m), phi, P0 (Pa).
  std::vector<double> t, h, phi, p0;
  // Averages over the samples of the last verification period.
  std::int64_t verify_samples = 0;
  double sum_v_rms_bed = 0, sum_stabilising_rms = 0, sum_contact_rms = 0;  // stabilising: the control's
  std::vector<double> sum_profile_phi, sum_profile_vx;  // per slab
};

inline constexpr int kProfileBins = 20;

struct EquilibrateResult {
  bool converged = false, controlled = true;
  double P0 = 0, phi = 0, phi_stderr = 0;
  std::string message;  // why it stopped, in a line
};

double default_P0_floor(const System& s);


double default_P0_initial(const System& s, const EquilibrateOptions& o);

// Prepares the System for shearing (drive, gamma_dot, the profile control) and the state for a fresh run.
void start_equilibration(System& s, const EquilibrateOptions& o, EquilibrateState& st);

// Saving and restoring the loop state with a checkpoint (group /stage_state).
namespace h5 { class File; }
void write_equilibrate_state(h5::File& f, const EquilibrateState& st);
EquilibrateState read_equilibrate_state(const h5::File& f);

// Runs until done; `on_step` is called at the end of every step, once its samples and any
// window it completes are accounted for (progress, checkpoints: the state is complete
// there). `after_step` runs right after every integration step (the invariant checks).
EquilibrateResult run_equilibration(System& s, const EquilibrateOptions& o, EquilibrateState& st,
                                    const std::function<void(const System&, const EquilibrateState&)>& on_step = {},
                                    const std::function<void(const System&)>& after_step = {});

// Throws a one-line Error naming the first option out of its range.
void validate(const EquilibrateOptions& o);

// The verified state's averages over the verification period (docs/model.md,
// "Equilibration"): the mean profiles of phi and v_x in kProfileBins bins of the gap, the
// profile's linearity error over the band, the bed's v_rms, the control's force ratio (RMS
// control force / RMS contact force), and the inertial number and P0 / Y at the final P0.
struct EquilibrateAverages {
  GapProfiles profile;
  std::vector<double> vx_affine;  // gamma_dot y at the bins' heights (m/s)
  double linearity_error = 0, v_rms_bed = 0, control_force_ratio = 0, inertial_number = 0, P0_over_Y = 0;
};
EquilibrateAverages verification_averages(const System& s, const EquilibrateOptions& o, const EquilibrateState& st,
                                          double P0);

}  // namespace percola
