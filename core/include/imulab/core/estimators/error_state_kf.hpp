// ErrorStateKf: the thesis' outlook made real — a multiplicative error-state Kalman filter with the
// gyro bias in its state, rest detection, and accelerations that are not gravity handled by what they
// are: accelerations, which integrate to a velocity that stays bounded for a hand-held sensor.
//
// Nominal state: q = q_earth_sensor, v (earth frame, m/s: the velocity the specific force integrates
// to after gravity is removed), b (gyro bias, sensor frame, rad/s), k (gyro scale correction per
// sensor axis, 1 = none: ω = k∘(ω_m − b)). Error state x = [δθ, δv, δb, δk] (12),
// with the global attitude error q_true = Exp(δθ) ⊗ q (δθ in the earth frame, so gravity couples to
// the horizontal components only; J. Solà, "Quaternion kinematics for the error-state Kalman
// filter", 2017, sec. 7.2 and 7.4 with global error).
//
//   predict   u = ω_m − b;  ω = k∘u;  q ← q ⊗ Exp(ω·dt);  f = R(q)·a_m;  v ← (v + (f − g·e_z)·dt)
//             Φ = I + F·dt,  F = [[0, 0, −R, R·diag(u)], [−[f]×·Π, 0, 0, 0], 0, 0]
//             Q = diag(σ_g²·dt·I, σ_a²·dt·I, σ_b²·dt·I, σ_k²·dt·I)
//   scale     a gyro scale error s turns a rotation at ω into an attitude error growing at s·ω; with
//             the accelerometer holding the tilt it settles at s·|ω_h|·T (T the correction's time
//             constant), which the bounded-motion measurement then sees. The MPU6050's gyro
//             sensitivity is specified to ±3 % (product specification rev. 3.4, 6.1); on BROAD a
//             0.2 % error already moves the mean inclination error by 0.1°. k starts at 1 with
//             variance gyr_scale_p0 (0 switches the estimate off) and is held within ±10 %.
//   heading   Π = I while the heading error's variance is below 0.1 rad² (σ ≈ 18°, where sin ψ is
//             still ψ to 2 %), diag(1, 1, 0) beyond: −[f]× lets the bounded-motion measurement read a
//             linear acceleration turned by a heading error as information about that heading, a
//             small-angle model. Without a magnetometer the heading error is unobservable and soon
//             far outside that range (an unlearnt 15 °/s bias about a vertical axis turns it by 90° in
//             6 s); the false information would then, through the heading's correlation with the
//             vertical bias, settle the bias at a wrong value with a small variance. The tilt
//             columns, which carry gravity, always stay.
//   bounded   a hand-held sensor does not fly away: z = 0 as a measurement of v with std σ_v (the
//   motion   velocity a hand moves a sensor at). A tilt error θ leaks g·θ into the horizontal
//             acceleration, the integrated velocity drifts, and this pseudo-measurement turns the
//             drift back into a tilt (and, through the correlations, into the horizontal gyro bias).
//             Linear accelerations are not rejected by a threshold: they integrate to a velocity the
//             measurement expects. This is the Kalman form of what VQF does with a low-pass filter of
//             the accelerometer in an almost-inertial frame (D. Laidig, T. Seel, "VQF: Highly accurate
//             IMU orientation estimation with bias estimation and magnetic disturbance rejection",
//             Information Fusion 91, 2023, sec. 3.2).
//   rest      steady: |ω_m − ω̄| < th_gyr and |a_m − ā| < th_acc (ω̄, ā first-order low-passed with
//             rest_tau_s); not turning about the horizontal: ā has moved by less than
//             th_gyr·|ā|·max(t, rest_tau_s) since the still period began t ago (gravity seen turning
//             slower than th_gyr, a test with no gyro bias in it); not turning about the vertical:
//             the bias-corrected rate about ā, ĝ·(ω̄ − b), below th_gyr widened by three standard
//             deviations of the bias about ĝ. Held for rest_min_s: then v = 0 with std σ_zupt and
//             ω_m = b with std σ_rest, which observes all three bias components, heading too.
//             An uncalibrated MPU6050's zero-rate output reaches ±20 °/s (product specification
//             rev. 3.4, 6.1): a test of the raw rate against th_gyr would never find the rest that
//             measures it. Once the bias is known the vertical test narrows to th_gyr, so that a
//             slow constant turn about the vertical is not taken for a bias.
//   update    K = P Hᵀ S⁻¹, δx = K·ν, q ← Exp(δθ) ⊗ q, v += δv, b += δb, P ← P − P Hᵀ S⁻¹ H P,
//             symmetrised; all of it in 3×3 blocks (the dense 9×9 form is the tests' reference).
//   magnet-   9-D, on samples with a reading (NaN: none, and nothing of this runs: 6-D bit for bit):
//   ometer    the field turned into the earth frame, m = R·m_s, summed over the filter step; a heading
//             measurement ψ = atan2(m_E, m_N) of δθ_z + tan(dip)·(n·δθ) with the tilt as consider
//             states, so the field never tilts the estimate (correct_heading()). Disturbances as
//             VQF's (Laidig & Seel 2023, sec. 3.4): norm and dip learnt, a reading off them beyond
//             mag_norm_th / mag_dip_th rejected for at most mag_max_reject, a new steady field learnt
//             after mag_new of turning (magnetometer()). The first reading sets the heading.
//   hard     a magnet carried with the sensor adds a constant h in the sensor frame: m = Rᵀ·b + h,
//   iron     readings on a sphere of radius |b| about h. A least-squares sphere fit, linear in
//             [h, ρ² − |h|²] (|m − h|² = ρ²: 2m·h + (ρ² − |h|²) = |m|²; the four-parameter
//             calibration of T. Ozyagcilar, "Calibrating an eCompass in the Presence of Hard- and
//             Soft-Iron Interference", Freescale AN4246 rev. 4, 2015, sec. 6), over a sliding window of
//             mag_hi_window, holds when the readings lie on the sphere (mag_hi_misfit) and spread in
//             every direction (mag_hi_spread); its h, when larger than the norm change the
//             disturbance test tolerates, is subtracted from every reading before all of the above,
//             until the readings leave the sphere (update_hard_iron()). The field's norm and dip
//             are tested on the corrected readings, so an h that is wrong is a disturbance.
//   caps      the variance about the vertical (heading, unobservable from gravity) is capped at
//             yaw_var_max, so P stays well conditioned over a 24-hour run.
//   rates     the nominal state (q, v) is propagated at every sample; the covariance prediction and
//             the corrections run once per update_s (20 ms: 50 Hz; PX4's EKF2 runs its filter at
//             100 Hz below the IMU rate in the same way),
//             with Φ built from the accumulated ΣR·dt and Σf·dt and each correction carrying the
//             information of the n samples it stands for (variance r/n). update_s = 0 runs the
//             filter at every sample, the form the dense reference in the tests checks.
//
// Saturated or non-finite accelerometer samples only predict the attitude; the velocity is not
// integrated over them and its variance grows by (g·dt)². Diagnostics.innovation: −v (m/s).
// Header only, Scalar = float or double, no heap, no exceptions.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string_view>

#include "imulab/core/earth.hpp"
#include "imulab/core/estimators/estimator.hpp"
#include "imulab/core/estimators/gyro_integration.hpp"
#include "imulab/core/rotation.hpp"

namespace imulab::est {

template <typename Scalar>
class ErrorStateKf {
 public:
  using ScalarType = Scalar;
  static constexpr int kN = 12;  // [δθ, δv, δb, δk]
  using MatN = Eigen::Matrix<Scalar, kN, kN>;
  static constexpr std::string_view kName = "eskf";
  static constexpr std::string_view kSummary =
      "error-state KF: attitude, velocity, gyro bias; bounded-motion pseudo-measurement, rest detection";

  struct Params {
    Scalar gyr_noise = Scalar(0.003);    // rad/s/√Hz, σ_g: gyro noise density
    Scalar gyr_rate_noise = Scalar(0);   // 1/√Hz, k: gyro error growing with the rate, σ = σ_g + k·|ω|
    Scalar acc_noise = Scalar(0.01);     // m/s²/√Hz, σ_a: accel noise and model error (velocity walk)
    Scalar bias_walk = Scalar(1e-4);     // rad/s/√s, σ_b: gyro bias random walk
    Scalar motion_vel = Scalar(2);       // m/s, σ_v: std of the velocity of the motion (bounded motion)
    Scalar rest_th_gyr = Scalar(0.035);  // rad/s, rest: gyro deviation and turn rates below
    Scalar rest_th_acc = Scalar(0.5);    // m/s², rest: accel deviation from its low-pass below
    Scalar rest_min_s = Scalar(1.5);     // s, rest: conditions held this long
    Scalar rest_tau_s = Scalar(0.5);     // s, time constant of the rest detector's low-passes
    Scalar rest_vel = Scalar(0.01);      // m/s, σ_zupt: velocity std at rest
    Scalar rest_gyr = Scalar(0.05);      // rad/s, σ_rest: per-sample gyro std at rest (bias measurement)
    Scalar p0_tilt = Scalar(0.01);       // rad², initial attitude error variance per axis
    // (rad/s)², initial bias variance per axis: (11.5 °/s)², a uniform spread over the ±20 °/s
    // zero-rate output of an uncalibrated MPU6050 (product specification rev. 3.4, 6.1).
    Scalar p0_bias = Scalar(0.04);
    Scalar gyr_scale_p0 = Scalar(3e-6);   // 1, initial variance of the gyro scale correction per axis
    Scalar gyr_scale_walk = Scalar(0);    // 1/√s, random walk of the gyro scale correction
    Scalar gyr_scale_rate = Scalar(0.5);  // rad/s, an axis' scale is corrected only above this rms rate
    Scalar yaw_var_max = Scalar(1);       // rad², cap of the heading error variance
    Scalar gravity_mps2 = Scalar(earth::kStandardGravity_mps2);  // m/s², g removed from the specific force
    Scalar acc_sat_mps2 = Scalar(0);  // m/s², full scale: samples at it do not integrate v (0 = off)
    Scalar latency_s = Scalar(0);     // s, the output is extrapolated this far with the last rate
    Scalar update_s =
        Scalar(0.02);  // s, interval of the covariance prediction and corrections (0: every sample)
    // Magnetometer (9-D; samples without a reading leave all of it out, see the header).
    Scalar mag_noise = Scalar(0.1);    // rad·√s, σ_m: noise density of the heading the field gives
    Scalar mag_norm_th = Scalar(0.1);  // 1, disturbed: | |m| − learnt norm | above this share of it
    Scalar mag_dip_th = deg_to_rad(Scalar(10));       // rad, disturbed: |dip − learnt dip| above this
    Scalar mag_ref_tau_s = Scalar(20);                // s, time constant of learning the norm and dip
    Scalar mag_current_tau_s = Scalar(0.05);          // s, low-pass of the current norm and dip
    Scalar mag_min_undisturbed_s = Scalar(0.5);       // s, undisturbed this long before readings are used
    Scalar mag_max_reject_s = Scalar(60);             // s, longest rejection; then used with σ_m²·factor
    Scalar mag_reject_factor = Scalar(2);             // 1, σ_m² factor after the longest rejection
    Scalar mag_new_s = Scalar(20);                    // s, a new steady field is learnt after this long
    Scalar mag_new_min_gyr = deg_to_rad(Scalar(20));  // rad/s, … counted only while turning this fast
    // rad, east positive: magnetic north's angle from the earth frame's north (ENU y), so that the
    // heading is geographic; 0 heads to magnetic north (BROAD's reference frame is aligned to it).
    Scalar mag_declination = Scalar(0);
    // Hard iron (a magnet or magnetised part carried with the sensor: a constant offset in the sensor
    // frame), found by a sphere fit of the readings over a sliding window (header).
    Scalar mag_hi_window_s = Scalar(20);    // s, the fit's window (0: no hard-iron estimate)
    Scalar mag_hi_misfit_uT = Scalar(1.5);  // µT, the fit holds: rms of |m − c| − ρ at most this, and
    Scalar mag_hi_spread = Scalar(0.2);     // 1, the readings' smallest std at least this × learnt norm
    InputLimits<Scalar> limits{};           // dt and physical ranges (host-set, not by name)
  };
  static constexpr std::array<ParamInfo<Params, Scalar>, 35> kParams{{
      {"gyr_noise", "rad/s/sqrt(Hz)", "gyro noise density", &Params::gyr_noise, Scalar(1e-7), Scalar(10)},
      {"gyr_rate_noise", "1/sqrt(Hz)", "gyro error proportional to the rate (scale, misalignment)",
       &Params::gyr_rate_noise, Scalar(0), Scalar(10)},
      {"acc_noise", "m/s^2/sqrt(Hz)", "accel noise density and model error (velocity random walk)",
       &Params::acc_noise, Scalar(1e-6), Scalar(100)},
      {"bias_walk", "rad/s/sqrt(s)", "gyro bias random walk", &Params::bias_walk, Scalar(0), Scalar(1)},
      {"motion_vel", "m/s", "std of the velocity of the motion (bounded-motion pseudo-measurement)",
       &Params::motion_vel, Scalar(1e-4), Scalar(1e4)},
      {"rest_th_gyr", "rad/s",
       "rest detection: gyro deviation, gravity's turn rate and the bias-corrected vertical rate below",
       &Params::rest_th_gyr, Scalar(0), Scalar(10)},
      {"rest_th_acc", "m/s^2", "rest detection: accel deviation from its low-pass below",
       &Params::rest_th_acc, Scalar(0), Scalar(100)},
      {"rest_min", "s", "rest detection: conditions held this long", &Params::rest_min_s, Scalar(0),
       Scalar(1e4)},
      {"rest_tau", "s", "time constant of the rest detector's low-passes", &Params::rest_tau_s, Scalar(1e-3),
       Scalar(100)},
      {"rest_vel", "m/s", "velocity std at rest (zero-velocity update)", &Params::rest_vel, Scalar(1e-6),
       Scalar(100)},
      {"rest_gyr", "rad/s", "gyro std per sample at rest (bias measurement)", &Params::rest_gyr, Scalar(1e-6),
       Scalar(10)},
      {"p0_tilt", "rad^2", "initial attitude error variance per axis", &Params::p0_tilt, Scalar(1e-12),
       Scalar(10)},
      {"p0_bias", "(rad/s)^2", "initial gyro bias variance per axis", &Params::p0_bias, Scalar(0), Scalar(1)},
      {"gyr_scale_p0", "1", "initial variance of the gyro scale correction per axis (0: not estimated)",
       &Params::gyr_scale_p0, Scalar(0), Scalar(0.01)},
      {"gyr_scale_walk", "1/sqrt(s)", "random walk of the gyro scale correction", &Params::gyr_scale_walk,
       Scalar(0), Scalar(1)},
      {"gyr_scale_rate", "rad/s",
       "an axis' scale correction is updated only while its rms rate over the filter step exceeds this",
       &Params::gyr_scale_rate, Scalar(0), Scalar(100)},
      {"yaw_var_max", "rad^2", "cap of the heading error variance", &Params::yaw_var_max, Scalar(1e-9),
       Scalar(10)},
      {"gravity", "m/s^2", "gravity magnitude removed from the specific force", &Params::gravity_mps2,
       Scalar(1), Scalar(100)},
      {"acc_sat_mps2", "m/s^2", "accelerometer full scale; samples reaching it only predict (0 = off)",
       &Params::acc_sat_mps2, Scalar(0), Scalar(1000)},
      {"latency", "s", "output extrapolated by the last rate over this time (the sensor's own delay)",
       &Params::latency_s, Scalar(0), Scalar(0.1)},
      {"update_s", "s",
       "filter step: covariance prediction and corrections at this interval (0: every sample)",
       &Params::update_s, Scalar(0), Scalar(0.1)},
      {"mag_noise", "rad*sqrt(s)", "noise density of the heading the magnetometer gives (9-D)",
       &Params::mag_noise, Scalar(1e-4), Scalar(100)},
      {"mag_norm_th", "1", "magnetic disturbance: field norm off the learnt one by more than this share",
       &Params::mag_norm_th, Scalar(0), Scalar(10)},
      {"mag_dip_th", "rad", "magnetic disturbance: dip off the learnt one by more than this",
       &Params::mag_dip_th, Scalar(0), Scalar(3.2)},
      {"mag_ref_tau", "s", "time constant of learning the field's norm and dip", &Params::mag_ref_tau_s,
       Scalar(1e-3), Scalar(1e4)},
      {"mag_current_tau", "s", "low-pass time constant of the current field norm and dip",
       &Params::mag_current_tau_s, Scalar(0), Scalar(10)},
      {"mag_min_undisturbed", "s", "undisturbed this long before the readings are used again",
       &Params::mag_min_undisturbed_s, Scalar(0), Scalar(100)},
      {"mag_max_reject", "s",
       "longest rejection of a disturbed field; then used with a variance times factor",
       &Params::mag_max_reject_s, Scalar(0), Scalar(1e4)},
      {"mag_reject_factor", "1",
       "variance factor for a disturbed field used after the longest rejection (and its decay rate)",
       &Params::mag_reject_factor, Scalar(1), Scalar(1e3)},
      {"mag_new", "s", "a new steady field (norm and dip) is learnt after this long while turning",
       &Params::mag_new_s, Scalar(0), Scalar(1e4)},
      {"mag_new_min_gyr", "rad/s", "the new field's time counts only while turning faster than this",
       &Params::mag_new_min_gyr, Scalar(0), Scalar(100)},
      {"mag_declination", "rad",
       "magnetic north's angle east of the earth frame's north (0: headings to magnetic north)",
       &Params::mag_declination, Scalar(-3.2), Scalar(3.2)},
      {"mag_hi_window", "s", "hard iron: window of the readings' sphere fit (0: no hard-iron estimate)",
       &Params::mag_hi_window_s, Scalar(0), Scalar(1e4)},
      {"mag_hi_misfit", "uT",
       "hard iron: the fit holds when the readings lie within this (rms) of the fitted sphere",
       &Params::mag_hi_misfit_uT, Scalar(0), Scalar(100)},
      {"mag_hi_spread", "1",
       "hard iron: ... and their smallest std about their mean is at least this share of the learnt norm",
       &Params::mag_hi_spread, Scalar(0), Scalar(1)},
  }};

  // P in 3×3 blocks, [[a, b, c, g], [bᵀ, d, e, h], [cᵀ, eᵀ, f, k], [gᵀ, hᵀ, kᵀ, m]] for
  // [δθ, δv, δb, δk]; a, d, f, m symmetric.
  struct Cov {
    Mat3<Scalar> a = Mat3<Scalar>::Identity(), b = Mat3<Scalar>::Zero(), c = Mat3<Scalar>::Zero();
    Mat3<Scalar> d = Mat3<Scalar>::Identity(), e = Mat3<Scalar>::Zero(), f = Mat3<Scalar>::Identity();
    Mat3<Scalar> g = Mat3<Scalar>::Zero(), h = Mat3<Scalar>::Zero(), k = Mat3<Scalar>::Zero();
    Mat3<Scalar> m = Mat3<Scalar>::Zero();
  };

  // The sums of a least-squares sphere fit |u − c|² = ρ² of scaled readings u = m/kFitScale_uT:
  // linear in θ = [c, ρ² − |c|²] with φ = [2u, 1], y = |u|²: a = Σφφᵀ, g = Σφ·y, yy = Σy².
  struct SphereSums {
    Eigen::Matrix<Scalar, 4, 4> a = Eigen::Matrix<Scalar, 4, 4>::Zero();
    Eigen::Matrix<Scalar, 4, 1> g = Eigen::Matrix<Scalar, 4, 1>::Zero();
    Scalar yy = Scalar(0);
    Scalar age_s = Scalar(0);  // s, since the last restart
  };

  struct State {
    Quaternion<Scalar> q_earth_sensor = Quaternion<Scalar>::identity();
    Vec3<Scalar> vel_mps = Vec3<Scalar>::Zero();     // earth frame
    Vec3<Scalar> bias_radps = Vec3<Scalar>::Zero();  // sensor frame
    Vec3<Scalar> gyr_scale = Vec3<Scalar>::Ones();   // 1, ω = gyr_scale∘(ω_m − b)
    Cov p{};                                         // covariance of [δθ, δv, δb, δk], in blocks
    Vec3<Scalar> gyr_lp = Vec3<Scalar>::Zero();      // rest detector low-passes
    Vec3<Scalar> acc_lp = Vec3<Scalar>::Zero();
    Vec3<Scalar> acc_rest0 = Vec3<Scalar>::Zero();   // m/s², acc_lp when the still period began
    Vec3<Scalar> rate_radps = Vec3<Scalar>::Zero();  // last corrected rate k∘(ω_m − b) (for latency)
    Scalar rest_s = Scalar(0);                       // s, how long the rest conditions have held
    // Accumulated since the last filter step (update_s).
    Mat3<Scalar> rdt_sum = Mat3<Scalar>::Zero();   // s, Σ R·dt
    Mat3<Scalar> rudt_sum = Mat3<Scalar>::Zero();  // rad, Σ R·diag(u)·dt
    Vec3<Scalar> fdt_sum = Vec3<Scalar>::Zero();   // m/s, Σ f·dt over the samples that integrated v
    Vec3<Scalar> gyr_sum = Vec3<Scalar>::Zero();   // rad/s, Σ ω_m
    Vec3<Scalar> u2_sum = Vec3<Scalar>::Zero();    // (rad/s)², Σ u² per axis
    Scalar qa_sum = Scalar(0);                     // rad², attitude process noise
    Scalar qv_sum = Scalar(0);                     // (m/s)², velocity process noise
    Scalar dt_sum = Scalar(0);                     // s
    int n_sum = 0;                                 // samples
    bool started = false;                          // the first usable accelerometer sample has set the tilt
    bool lp_started = false;                       // the rest detector's low-passes have their first sample
    // Magnetometer (9-D): the readings used since the last filter step, and the disturbance detector.
    Vec3<Scalar> mag_sum = Vec3<Scalar>::Zero();  // µT, Σ R·m (earth frame) of the readings used
    int mag_used = 0;                             // readings used since the last filter step
    int mag_seen = 0;                             // readings seen since the last filter step
    bool mag_relaxed = false;                     // one was used after the longest rejection (σ_m·factor)
    Scalar mag_norm_uT = Scalar(0), mag_dip_rad = Scalar(0);            // µT, rad: current, low-passed
    Scalar mag_ref_norm_uT = Scalar(0), mag_ref_dip_rad = Scalar(0);    // µT, rad: learnt (0: none yet)
    Scalar mag_cand_norm_uT = Scalar(0), mag_cand_dip_rad = Scalar(0);  // µT, rad: a new field's
    Scalar mag_undisturbed_s = Scalar(0);  // s, how long the field has matched the learnt one
    Scalar mag_cand_s = Scalar(0);         // s, how long (turning) the field has matched the candidate
    Scalar mag_reject_s = Scalar(0);       // s, rejection time spent (decays while undisturbed)
    bool mag_disturbed = false;            // the field differs from the learnt one
    bool heading_set = false;              // the heading has been set from a first reading
    // Hard iron: two sums of the sphere fit, restarted in turn every half window, so that one of them
    // always holds between half a window and a window of readings; the offset in use (0: none).
    std::array<SphereSums, 2> mag_fit{};
    Vec3<Scalar> mag_hi_uT = Vec3<Scalar>::Zero();  // µT, sensor frame: subtracted from the readings
    Eigen::Matrix<Scalar, 4, 1> mag_hi_fit = Eigen::Matrix<Scalar, 4, 1>::Zero();  // θ of the sphere in use
    Scalar mag_hi_misfit2 = Scalar(0);  // µT², the recent readings' misfit² to it, low-passed
    bool mag_hi_check = false;          // an offset was just found: is the learnt field the corrected one?
  };

  // What one filter step leaves for a fixed-interval smoother (offline.hpp): the Φ and Q of the
  // prediction that led to it (from the previous step), the nominal state before the corrections (the
  // prediction) and after them, and the covariance after them (and after the heading cap).
  struct StepRecord {
    Mat3<Scalar> g = Mat3<Scalar>::Zero(), u = Mat3<Scalar>::Zero();  // Φ blocks G (s), U (rad)
    Vec3<Scalar> fdt = Vec3<Scalar>::Zero();                          // m/s, Σf·dt: H = −[fdt]×·Π
    bool heading_coupled = true;                                      // Π = I (else diag(1, 1, 0))
    Scalar qa = Scalar(0), qv = Scalar(0), qb = Scalar(0), qk = Scalar(0);  // Q per block: rad², (m/s)², …
    Quaternion<Scalar> q_pred = Quaternion<Scalar>::identity(), q = Quaternion<Scalar>::identity();
    Vec3<Scalar> v_pred = Vec3<Scalar>::Zero(), v = Vec3<Scalar>::Zero();  // m/s
    Vec3<Scalar> b_pred = Vec3<Scalar>::Zero(), b = Vec3<Scalar>::Zero();  // rad/s
    Vec3<Scalar> k_pred = Vec3<Scalar>::Ones(), k = Vec3<Scalar>::Ones();  // 1
    Cov p{};                                                               // filtered covariance
    bool restart =
        false;  // the tilt and P were (re)initialised since the previous step: Φ does not link them
    bool stepped = false;  // set by update() when a filter step ran
  };

  ErrorStateKf() : ErrorStateKf(Params{}) {}
  explicit ErrorStateKf(const Params& p) : params_(p) { reset(); }

  UpdateStatus update(const ImuSample<Scalar>& s, Scalar dt) { return update(s, dt, nullptr); }
  // The same, and when a filter step runs, its record in *rec (rec->stepped set; untouched otherwise).
  IMULAB_FLATTEN UpdateStatus update(const ImuSample<Scalar>& s, Scalar dt, StepRecord* rec) {
    ++diag_.samples;
    const UpdateStatus in = check_input(s, dt, params_.limits);
    if (in != UpdateStatus::Ok) {
      count(diag_, in);
      return in;
    }
    const detail::AccUse<Scalar> acc = detail::check_acc(s.acc_sensor_mps2, params_.acc_sat_mps2);
    diag_.acc_norm_rel_error = acc.rel_error;
    if (!st_.started && acc.usable) {
      st_.started = true;
      st_.q_earth_sensor = detail::tilt_from_acc(acc.dir);
      st_.p = initial_covariance();
      restarted_ = true;
    }
    if (!st_.lp_started && acc.usable) {
      st_.lp_started = true;
      st_.gyr_lp = s.gyr_sensor_radps;
      st_.acc_lp = s.acc_sensor_mps2;
    }
    const bool rest = detect_rest(s, dt, acc.usable);
    propagate(s, dt, acc.usable);
    if (s.has_mag() && st_.started) magnetometer(s, dt);
    if (step_due(st_.dt_sum, dt, params_.update_s)) filter_step(rest, rec);
    diag_.rest = rest;
    diag_.mag_disturbed = st_.mag_disturbed;
    diag_.mag_norm_uT = st_.mag_ref_norm_uT;
    diag_.mag_dip_deg = rad_to_deg(st_.mag_ref_dip_rad);
    diag_.gyr_bias_radps = st_.bias_radps;
    diag_.innovation = -st_.vel_mps;
    const UpdateStatus out = acc.usable ? UpdateStatus::Ok : UpdateStatus::AccRejected;
    count(diag_, out);
    return out;
  }

  // The estimate, extrapolated by Params::latency_s with the last bias-corrected rate.
  Quaternion<Scalar> orientation() const {
    if (!(params_.latency_s > Scalar(0))) return st_.q_earth_sensor;
    return detail::integrate_body_rate(st_.q_earth_sensor, st_.rate_radps, params_.latency_s);
  }
  // The filter's own estimate at the time of the last sample (no extrapolation).
  const Quaternion<Scalar>& filtered_orientation() const { return st_.q_earth_sensor; }
  // 3×3 covariance of the attitude error δθ (earth frame, rad²).
  Mat3<Scalar> attitude_covariance() const { return st_.p.a; }
  // The whole 12×12 covariance (for tests and logging; the filter keeps it in blocks).
  MatN covariance() const { return dense(st_.p); }
  const Vec3<Scalar>& bias() const { return st_.bias_radps; }
  const Vec3<Scalar>& gyr_scale() const { return st_.gyr_scale; }
  const Params& params() const { return params_; }
  void set_params(const Params& p) {  // state kept: no jump; new noise from the next step
    params_ = p;
    lp_dt_ = Scalar(-1);
  }
  const State& state() const { return st_; }
  // A state from outside (a saved one, a smoother's pass) cannot put NaN in: q is normalised (or the
  // identity), a non-finite velocity or bias becomes 0, a scale 1, and the scale is held within ±10 %.
  void set_state(const State& s) {
    st_ = s;
    st_.q_earth_sensor = detail::unit_or_identity(s.q_earth_sensor);
    if (!st_.vel_mps.allFinite()) st_.vel_mps.setZero();
    if (!st_.bias_radps.allFinite()) st_.bias_radps.setZero();
    if (!st_.gyr_scale.allFinite()) st_.gyr_scale.setOnes();
    st_.gyr_scale = held_scale(st_.gyr_scale);
  }
  void reset() {
    st_ = State{};
    st_.p = initial_covariance();
    diag_ = {};
  }
  void reset(const Quaternion<Scalar>& q) {
    reset();
    st_.q_earth_sensor = detail::unit_or_identity(q);
    st_.started = true;
    restarted_ = true;
  }
  // The covariance a start from the accelerometer tilt (or reset(q)) begins with; read from the
  // parameters at the first sample, so parameters set after construction count.
  Cov initial_covariance() const {
    const Scalar v0 = Scalar(0.01);  // (m/s)²: the sensor starts nearly still
    const Mat3<Scalar> z = Mat3<Scalar>::Zero(), i = Mat3<Scalar>::Identity();
    return {params_.p0_tilt * i, z, z, v0 * i, z, params_.p0_bias * i, z, z, z, params_.gyr_scale_p0 * i};
  }
  const Diagnostics<Scalar>& diagnostics() const { return diag_; }

  // The filter step runs when update_s has passed since the last one (to half a sample: 100 Hz input
  // steps at every sample); dt_sum includes the current sample's dt.
  static bool step_due(Scalar dt_sum, Scalar dt, Scalar update_s) {
    return dt_sum >= update_s - Scalar(0.5) * dt;
  }
  // The gyro scale held within ±10 %: a guard against a runaway estimate, far outside any sensor's
  // tolerance (the correction, set_state and the smoother apply it).
  static Vec3<Scalar> held_scale(const Vec3<Scalar>& k) {
    return k.cwiseMax(Scalar(0.9)).cwiseMin(Scalar(1.1));
  }
  // The blocks as one 12×12 matrix, [δθ, δv, δb, δk].
  static MatN dense(const Cov& k) {
    MatN m;
    m << k.a, k.b, k.c, k.g, k.b.transpose(), k.d, k.e, k.h, k.c.transpose(), k.e.transpose(), k.f, k.k,
        k.g.transpose(), k.h.transpose(), k.k.transpose(), k.m;
    return m;
  }
  // The blocks of a 12×12 matrix (the inverse of dense()).
  static Cov blocks(const MatN& m) {
    Cov k;
    k.a = m.template block<3, 3>(0, 0);
    k.b = m.template block<3, 3>(0, 3);
    k.c = m.template block<3, 3>(0, 6);
    k.g = m.template block<3, 3>(0, 9);
    k.d = m.template block<3, 3>(3, 3);
    k.e = m.template block<3, 3>(3, 6);
    k.h = m.template block<3, 3>(3, 9);
    k.f = m.template block<3, 3>(6, 6);
    k.k = m.template block<3, 3>(6, 9);
    k.m = m.template block<3, 3>(9, 9);
    return k;
  }
  // Φ·P·Φᵀ + Q with Φ = [[I, 0, G, U], [H, I, 0, 0], [0, 0, I, 0], [0, 0, 0, I]] (H with Π applied)
  // and Q = diag(qa·I, qv·I, qb·I, qk·I), written out in blocks (16 products of 3×3 instead of two of
  // 12×12; the dense form is tests/core/eskf_dense_reference.hpp). Not symmetrised.
  static Cov predicted(const Cov& k, const Mat3<Scalar>& g, const Mat3<Scalar>& u, const Mat3<Scalar>& h,
                       Scalar qa, Scalar qv, Scalar qb, Scalar qk) {
    const Mat3<Scalar> ht = h.transpose();
    // Row θ of Φ·P: [t1, t2, c1, g1].
    const Mat3<Scalar> t1 = k.a + g.lazyProduct(k.c.transpose()) + u.lazyProduct(k.g.transpose());
    const Mat3<Scalar> t2 = k.b + g.lazyProduct(k.e.transpose()) + u.lazyProduct(k.h.transpose());
    const Mat3<Scalar> c1 = k.c + g.lazyProduct(k.f) + u.lazyProduct(k.k.transpose());
    const Mat3<Scalar> g1 = k.g + g.lazyProduct(k.k) + u.lazyProduct(k.m);
    const Mat3<Scalar> hb = h.lazyProduct(k.b);
    const Mat3<Scalar> aht = k.a.lazyProduct(ht);
    Cov n;
    n.a = t1 + c1.lazyProduct(g.transpose()) + g1.lazyProduct(u.transpose());
    n.b = t1.lazyProduct(ht) + t2;
    n.c = c1;
    n.g = g1;
    n.d = h.lazyProduct(aht) + hb + hb.transpose() + k.d;
    n.e = h.lazyProduct(k.c) + k.e;
    n.h = h.lazyProduct(k.g) + k.h;
    n.f = k.f;
    n.k = k.k;
    n.m = k.m;
    n.a.diagonal().array() += qa;
    n.d.diagonal().array() += qv;
    n.f.diagonal().array() += qb;
    n.m.diagonal().array() += qk;
    return n;
  }
  // Whether the prediction from a covariance keeps the velocity's coupling to the heading (Π).
  static bool heading_small(const Cov& k) { return k.a(2, 2) < kHeadingSmallVar; }

 private:
  bool detect_rest(const ImuSample<Scalar>& s, Scalar dt, bool acc_usable) {
    // The low-pass coefficient, recomputed only when the step changes by more than rounding (time
    // stamps differenced give steps that differ in their last bits; exp() per sample costs ~20 ns).
    if (!(std::fabs(dt - lp_dt_) <= Scalar(1e-6) * dt)) {
      lp_dt_ = dt;
      lp_k_ = Scalar(1) - std::exp(-dt / params_.rest_tau_s);
    }
    st_.gyr_lp += lp_k_ * (s.gyr_sensor_radps - st_.gyr_lp);
    st_.acc_lp += lp_k_ * (s.acc_sensor_mps2 - st_.acc_lp);
    const Scalar tg2 = params_.rest_th_gyr * params_.rest_th_gyr;
    const Scalar ta2 = params_.rest_th_acc * params_.rest_th_acc;
    const Scalar an = st_.acc_lp.norm();
    bool still = acc_usable && an > Scalar(0) && (s.gyr_sensor_radps - st_.gyr_lp).squaredNorm() < tg2 &&
                 (s.acc_sensor_mps2 - st_.acc_lp).squaredNorm() < ta2;
    if (still) {
      if (!(st_.rest_s > Scalar(0))) st_.acc_rest0 = st_.acc_lp;
      const Scalar turned = params_.rest_th_gyr * an * std::max(st_.rest_s, params_.rest_tau_s);
      const Vec3<Scalar> up = st_.acc_lp / an;
      const Scalar vert = (st_.gyr_lp - st_.bias_radps).dot(up);
      still = (st_.acc_lp - st_.acc_rest0).squaredNorm() < turned * turned &&
              vert * vert < tg2 + Scalar(9) * up.dot(st_.p.f * up);
    }
    st_.rest_s = still ? st_.rest_s + dt : Scalar(0);
    return st_.rest_s >= params_.rest_min_s;
  }

  // The nominal state at every sample: q by the bias-corrected rate, v by the specific force; the
  // sums the next filter step's Φ and Q are built from.
  void propagate(const ImuSample<Scalar>& s, Scalar dt, bool acc_usable) {
    const Vec3<Scalar> u = s.gyr_sensor_radps - st_.bias_radps;
    const Vec3<Scalar> w = st_.gyr_scale.cwiseProduct(u);
    st_.rate_radps = w;
    st_.q_earth_sensor = detail::integrate_body_rate(st_.q_earth_sensor, w, dt);
    const Mat3<Scalar> r = to_rotation_matrix(st_.q_earth_sensor);
    st_.rdt_sum += r * dt;
    st_.rudt_sum += r * (u * dt).asDiagonal();
    Scalar qv = params_.acc_noise * params_.acc_noise * dt;
    if (acc_usable) {
      const Vec3<Scalar> fdt = r * s.acc_sensor_mps2 * dt;
      st_.vel_mps += fdt - Vec3<Scalar>(Scalar(0), Scalar(0), params_.gravity_mps2 * dt);
      st_.fdt_sum += fdt;
    } else {
      const Scalar gd = params_.gravity_mps2 * dt;
      qv += gd * gd;
    }
    const Scalar sg = params_.gyr_rate_noise > Scalar(0)
                          ? params_.gyr_noise + params_.gyr_rate_noise * w.norm()
                          : params_.gyr_noise;
    st_.qa_sum += sg * sg * dt;
    st_.qv_sum += qv;
    st_.gyr_sum += s.gyr_sensor_radps;
    st_.u2_sum += u.cwiseAbs2();
    st_.dt_sum += dt;
    ++st_.n_sum;
  }
  // Covariance prediction and corrections, once per update_s, out of line and flattened itself:
  // inlined into the flattened update() it measured no faster (it runs at a sixth of BROAD's samples
  // or fewer), and not flattened, its Eigen 3×3 products as calls, eskf measured 114 ns per sample
  // instead of 75. arm-none-eabi-g++ 12 inlines it into update() all the same (docs/firmware.md).
  [[gnu::noinline]] IMULAB_FLATTEN void filter_step(bool rest, StepRecord* rec) {
    const Scalar n = Scalar(st_.n_sum);
    predict_covariance(rec);
    const Scalar sv = rest ? params_.rest_vel : params_.motion_vel;
    const Scalar th2 = params_.gyr_scale_rate * params_.gyr_scale_rate * n;
    const Vec3<Scalar> excited = (st_.u2_sum.array() > th2).template cast<Scalar>();
    correct_velocity(sv * sv / n, excited);
    if (rest) correct_bias(st_.gyr_sum / n, params_.rest_gyr * params_.rest_gyr / n, Vec3<Scalar>::Zero());
    if (st_.mag_used > 0) correct_heading(excited);
    if (st_.mag_seen > 0) update_hard_iron();
    cap_yaw();
    restart_sums();
    if (rec) {
      rec->q = st_.q_earth_sensor;
      rec->v = st_.vel_mps;
      rec->b = st_.bias_radps;
      rec->k = st_.gyr_scale;
      rec->p = st_.p;
      rec->restart = restarted_;
      rec->stepped = true;
    }
    restarted_ = false;
  }
  void restart_sums() {
    st_.rdt_sum.setZero();
    st_.rudt_sum.setZero();
    st_.fdt_sum.setZero();
    st_.gyr_sum.setZero();
    st_.u2_sum.setZero();
    st_.qa_sum = st_.qv_sum = st_.dt_sum = Scalar(0);
    st_.n_sum = 0;
    st_.mag_sum.setZero();
    st_.mag_used = st_.mag_seen = 0;
    st_.mag_relaxed = false;
  }

  // One magnetometer reading (µT, sensor frame), after the sample's propagation: the field in the
  // earth frame by the current estimate, its norm and dip against the learnt ones (VQF's magnetic
  // disturbance rejection, Laidig & Seel 2023, sec. 3.4), and, when it is used, its share of the next
  // filter step's heading measurement.
  void magnetometer(const ImuSample<Scalar>& s, Scalar dt) {
    const Scalar raw = s.mag_sensor_uT.norm();
    if (!(raw > Scalar(0)) || !std::isfinite(raw)) return;  // a zero or broken reading says nothing
    fit_reading(s.mag_sensor_uT, dt);
    const Vec3<Scalar> m = to_rotation_matrix(st_.q_earth_sensor) * (s.mag_sensor_uT - st_.mag_hi_uT);
    const Scalar norm = m.norm();
    const Scalar horiz = std::hypot(m.x(), m.y());
    if (!(norm > Scalar(0)) || !std::isfinite(norm)) return;
    ++st_.mag_seen;
    const Scalar dip = std::atan2(-m.z(), horiz);  // down positive (north: the field points down)
    const Params& p = params_;
    if (st_.mag_hi_check) {
      // A hard-iron offset was just found. Corrected readings that are not the field learnt say that
      // it was learnt from readings with the offset in them (there from the first reading: an
      // uncalibrated chip): learn the field and the heading again from this one, as at the start. A
      // magnet that came after a clean start leaves the corrected field the learnt one.
      st_.mag_hi_check = false;
      if (!(std::fabs(norm - st_.mag_ref_norm_uT) < p.mag_norm_th * st_.mag_ref_norm_uT &&
            std::fabs(dip - st_.mag_ref_dip_rad) < p.mag_dip_th)) {
        st_.heading_set = false;
        st_.mag_cand_s = Scalar(0);
      }
    }
    if (!st_.heading_set) {
      // The first reading: the heading from it, the norm and dip learnt from it (there is nothing
      // else to compare it with; a start in a disturbed field is corrected by the new-field rule).
      st_.heading_set = true;
      st_.mag_norm_uT = st_.mag_ref_norm_uT = st_.mag_cand_norm_uT = norm;
      st_.mag_dip_rad = st_.mag_ref_dip_rad = st_.mag_cand_dip_rad = dip;
      st_.mag_undisturbed_s = p.mag_min_undisturbed_s;
      if (horiz > Scalar(0)) set_heading(wrap_pi(std::atan2(m.x(), m.y()) - p.mag_declination));
      return;
    }
    const Scalar kc =
        p.mag_current_tau_s > Scalar(0) ? Scalar(1) - std::exp(-dt / p.mag_current_tau_s) : Scalar(1);
    const Scalar kr = Scalar(1) - std::exp(-dt / p.mag_ref_tau_s);
    st_.mag_norm_uT += kc * (norm - st_.mag_norm_uT);
    st_.mag_dip_rad += kc * (dip - st_.mag_dip_rad);
    const auto matches = [&](Scalar n0, Scalar d0) {
      return std::fabs(st_.mag_norm_uT - n0) < p.mag_norm_th * n0 &&
             std::fabs(st_.mag_dip_rad - d0) < p.mag_dip_th;
    };
    if (matches(st_.mag_ref_norm_uT, st_.mag_ref_dip_rad)) {
      st_.mag_undisturbed_s += dt;
      if (st_.mag_undisturbed_s >= p.mag_min_undisturbed_s) {
        st_.mag_disturbed = false;
        st_.mag_ref_norm_uT += kr * (st_.mag_norm_uT - st_.mag_ref_norm_uT);
        st_.mag_ref_dip_rad += kr * (st_.mag_dip_rad - st_.mag_ref_dip_rad);
      }
    } else {
      st_.mag_undisturbed_s = Scalar(0);
      st_.mag_disturbed = true;
    }
    // A new homogeneous field (another room, a steel frame moved once): steady while the sensor turns,
    // which a disturbance near the sensor is not, for mag_new_s; then it is the field to learn.
    if (matches(st_.mag_cand_norm_uT, st_.mag_cand_dip_rad)) {
      if (st_.rate_radps.norm() >= p.mag_new_min_gyr) st_.mag_cand_s += dt;
      st_.mag_cand_norm_uT += kr * (st_.mag_norm_uT - st_.mag_cand_norm_uT);
      st_.mag_cand_dip_rad += kr * (st_.mag_dip_rad - st_.mag_cand_dip_rad);
      if (st_.mag_disturbed && st_.mag_cand_s >= p.mag_new_s) {
        st_.mag_ref_norm_uT = st_.mag_cand_norm_uT;
        st_.mag_ref_dip_rad = st_.mag_cand_dip_rad;
        st_.mag_disturbed = false;
        st_.mag_undisturbed_s = p.mag_min_undisturbed_s;
      }
    } else {
      st_.mag_cand_s = Scalar(0);
      st_.mag_cand_norm_uT = st_.mag_norm_uT;
      st_.mag_cand_dip_rad = st_.mag_dip_rad;
    }
    bool use = !st_.mag_disturbed;
    if (st_.mag_disturbed) {
      // Rejected for at most mag_max_reject_s (the time spent decays at the factor's rate while
      // undisturbed, as VQF's), then used with a larger noise: a heading is never held by the gyro alone
      // for ever.
      if (st_.mag_reject_s <= p.mag_max_reject_s) {
        st_.mag_reject_s += dt;
      } else {
        use = true;
        st_.mag_relaxed = true;
      }
    } else {
      st_.mag_reject_s = std::max(st_.mag_reject_s - dt * p.mag_reject_factor, Scalar(0));
    }
    if (!use) {
      ++diag_.mag_rejected;
      return;
    }
    st_.mag_sum += m;
    ++st_.mag_used;
  }

  // One reading into both sums of the sphere fit; a sum a window old restarts. The second sum starts
  // half a window late (its age starts at half a window, and it restarts at its first full window).
  void fit_reading(const Vec3<Scalar>& m_uT, Scalar dt) {
    const Scalar w = params_.mag_hi_window_s;
    if (!(w > Scalar(0))) return;
    const Vec3<Scalar> u = m_uT / kFitScale_uT;
    Eigen::Matrix<Scalar, 4, 1> phi;
    phi << Scalar(2) * u, Scalar(1);
    const Scalar y = u.squaredNorm();
    if (!st_.mag_hi_uT.isZero()) {
      const Eigen::Matrix<Scalar, 4, 1>& th = st_.mag_hi_fit;
      const Scalar rho = std::sqrt(std::max(th(3) + th.template head<3>().squaredNorm(), Scalar(0)));
      const Scalar e = ((u - th.template head<3>()).norm() - rho) * kFitScale_uT;
      const Scalar tau = params_.mag_min_undisturbed_s;
      const Scalar k = tau > Scalar(0) ? Scalar(1) - std::exp(-dt / tau) : Scalar(1);
      st_.mag_hi_misfit2 += k * (e * e - st_.mag_hi_misfit2);
    }
    if (st_.mag_fit[0].age_s == Scalar(0) && st_.mag_fit[1].age_s == Scalar(0)) st_.mag_fit[1].age_s = w / 2;
    for (SphereSums& f : st_.mag_fit) {
      if (f.age_s >= w) f = SphereSums{};
      f.a.noalias() += phi * phi.transpose();  // not rankUpdate: its product may take a heap buffer
      f.g += phi * y;
      f.yy += y * y;
      f.age_s += dt;
    }
  }
  // Once per filter step: the hard-iron offset from the sum with more readings whose fit holds, else
  // from the other. A fit holds when
  // the readings spread about their mean in every direction (smallest std ≥ mag_hi_spread·learnt
  // norm: rotations about more than one axis; one cluster or one circle fits many spheres), lie on the
  // sphere (rms misfit | |m − c| − ρ | ≤ mag_hi_misfit) and its centre c is larger than the norm
  // change the disturbance test tolerates (mag_norm_th·learnt norm: a smaller offset is a disturbance
  // the readings are used with as they are). The sphere in use stays while the readings of the last
  // mag_min_undisturbed (low-passed) lie on it, also when no sum's fit holds (at rest, or turning
  // about one axis, the readings say nothing new, and the magnet is still there). When they leave it
  // (the magnet taken off or moved), it is dropped and both sums restart: what they hold is of
  // another field.
  void update_hard_iron() {
    const Scalar w = params_.mag_hi_window_s;
    if (!(w > Scalar(0)) || !st_.heading_set) return;
    const Scalar th2 = params_.mag_hi_misfit_uT * params_.mag_hi_misfit_uT;
    if (!st_.mag_hi_uT.isZero() && !(st_.mag_hi_misfit2 <= th2)) {
      st_.mag_hi_uT.setZero();
      st_.mag_hi_fit.setZero();
      st_.mag_fit = {};  // the second restarts half a window late (fit_reading())
      return;
    }
    const int older = st_.mag_fit[0].a(3, 3) >= st_.mag_fit[1].a(3, 3) ? 0 : 1;  // more readings
    for (int i = 0; i < 2; ++i) {
      Eigen::Matrix<Scalar, 4, 1> th;
      if (sphere_fit(st_.mag_fit[(older + i) % 2], th)) {
        if (st_.mag_hi_uT.isZero()) {
          st_.mag_hi_misfit2 = Scalar(0);
          st_.mag_hi_check = true;  // the next reading compares the corrected field with the learnt one
        }
        st_.mag_hi_fit = th;
        st_.mag_hi_uT = th.template head<3>() * kFitScale_uT;
        return;
      }
    }
  }
  // The rms misfit | |m − c| − ρ | (µT) of a sum's readings to the sphere θ: Σ(y − φ·θ)² /n, divided
  // by 2ρ (|m − c|² − ρ² ≈ 2ρ·(|m − c| − ρ)).
  static Scalar misfit_uT(const SphereSums& f, const Eigen::Matrix<Scalar, 4, 1>& th) {
    const Scalar n = f.a(3, 3);
    const Scalar rho2 = th(3) + th.template head<3>().squaredNorm();
    if (!(n >= kFitMin) || !(rho2 > Scalar(0))) return std::numeric_limits<Scalar>::infinity();
    const Eigen::Matrix<Scalar, 4, 4>& a = f.a;
    const Scalar ssr = std::max(f.yy - Scalar(2) * th.dot(f.g) + th.dot(a * th), Scalar(0));
    return std::sqrt(ssr / n) / (Scalar(2) * std::sqrt(rho2)) * kFitScale_uT;
  }
  // The least-squares sphere of a sum, in θ, if it holds (update_hard_iron()).
  bool sphere_fit(const SphereSums& f, Eigen::Matrix<Scalar, 4, 1>& th_out) const {
    const Scalar n = f.a(3, 3);
    if (!(n >= kFitMin)) return false;
    const Eigen::Matrix<Scalar, 4, 4>& a = f.a;
    const Vec3<Scalar> mean = a.template block<3, 1>(0, 3) / (Scalar(2) * n);
    const Mat3<Scalar> cov = a.template block<3, 3>(0, 0) / (Scalar(4) * n) - mean * mean.transpose();
    Eigen::SelfAdjointEigenSolver<Mat3<Scalar>> es;
    es.computeDirect(cov, Eigen::EigenvaluesOnly);
    const Scalar ref = st_.mag_ref_norm_uT / kFitScale_uT;
    const Scalar sp = params_.mag_hi_spread * ref;
    if (!(es.eigenvalues()(0) >= sp * sp)) return false;
    const Eigen::LDLT<Eigen::Matrix<Scalar, 4, 4>> ldlt(a);
    if (ldlt.info() != Eigen::Success) return false;
    const Eigen::Matrix<Scalar, 4, 1> th = ldlt.solve(f.g);
    if (!th.allFinite()) return false;
    if (!(misfit_uT(f, th) <= params_.mag_hi_misfit_uT)) return false;
    if (!(th.template head<3>().norm() > params_.mag_norm_th * ref)) return false;
    th_out = th;
    return true;
  }

  // q turned about the vertical by ψ (rad), and the heading's variance restarted at p0_tilt without
  // correlations: the first reading's heading replaces whatever the start had.
  void set_heading(Scalar psi) {
    st_.q_earth_sensor = detail::renormalised_or(
        multiply(detail::exp_step(Vec3<Scalar>(Scalar(0), Scalar(0), psi)), st_.q_earth_sensor),
        st_.q_earth_sensor);
    Cov& k = st_.p;
    k.a.row(2).setZero();
    k.a.col(2).setZero();
    k.b.row(2).setZero();
    k.c.row(2).setZero();
    k.g.row(2).setZero();
    k.a(2, 2) = params_.p0_tilt;
    restarted_ = true;  // for a smoother: the heading before it is not linked to the one after
  }

  // The heading measurement of a filter step: the horizontal direction of m = Σ R·m against north
  // (ENU y), ψ = atan2(m_E, m_N). With q_true = Exp(δθ) ⊗ q, R·m = m_true − δθ × m_true to first
  // order, and ψ = δθ_z + tan(dip)·(n·δθ), n the field's horizontal direction: a tilt error about n
  // turns the large vertical component (dip ≈ 68° in Berlin, tan ≈ 2.5) into a heading error, so
  // H = [tan(dip)·n_x, tan(dip)·n_y, 1, 0 …] on δθ, with variance σ_m²/T (T the step's time scaled by
  // the share of its readings used; after the longest rejection σ_m²·factor/T: VQF divides its gain
  // by the factor). The gain's tilt rows are zero (consider states, S. F. Schmidt 1966, as in
  // apply()): the field never tilts the estimate, the inclination is the accelerometer's alone, as
  // VQF's heading-only correction (Laidig & Seel 2023, sec. 3.3); the tilt's variance enters S all
  // the same. Joseph form for that gain: P ← P − (p·pᵀ − E·p·pᵀ·E)/s, p = P·Hᵀ, s = H·P·Hᵀ + r, E
  // selecting the tilt and the scale axes not excited.
  void correct_heading(const Vec3<Scalar>& excited) {
    const Vec3<Scalar>& m = st_.mag_sum;
    if (!(std::hypot(m.x(), m.y()) > Scalar(1e-3) * m.norm())) return;  // field vertical: no heading
    const Scalar h = std::hypot(m.x(), m.y());
    const Scalar nu = wrap_pi(std::atan2(m.x(), m.y()) - params_.mag_declination);
    const Scalar f = st_.mag_relaxed ? params_.mag_reject_factor : Scalar(1);
    const Scalar t = st_.dt_sum * Scalar(st_.mag_used) / Scalar(st_.mag_seen);
    const Scalar r = f * params_.mag_noise * params_.mag_noise / t;
    MatN pd = dense(st_.p);
    using VecN = Eigen::Matrix<Scalar, kN, 1>;
    const Scalar tn = -m.z() / h;  // tan(dip)
    const VecN pc = pd.col(2) + tn * (m.x() / h * pd.col(0) + m.y() / h * pd.col(1));
    const Scalar sv = pc(2) + tn * (m.x() / h * pc(0) + m.y() / h * pc(1)) + r;
    if (!(sv > Scalar(0)) || !std::isfinite(sv)) return;
    VecN e = VecN::Zero();
    e(0) = e(1) = Scalar(1);
    for (int i = 0; i < 3; ++i) e(9 + i) = Scalar(1) - excited(i);
    const VecN pe = e.cwiseProduct(pc);
    const VecN dx = (VecN::Ones() - e).cwiseProduct(pc) * (nu / sv);
    if (!dx.allFinite()) return;
    pd -= (pc * pc.transpose() - pe * pe.transpose()) / sv;
    store(blocks(pd));
    st_.q_earth_sensor = detail::renormalised_or(
        multiply(detail::exp_step(Vec3<Scalar>(dx.template segment<3>(0))), st_.q_earth_sensor),
        st_.q_earth_sensor);
    st_.vel_mps += dx.template segment<3>(3);
    st_.bias_radps += dx.template segment<3>(6);
    st_.gyr_scale = held_scale(Vec3<Scalar>(st_.gyr_scale + dx.template segment<3>(9)));
  }

  // Φ·P·Φᵀ + Q (predicted()) with G = −ΣR·dt, U = ΣR·diag(u)·dt, H = −[Σf·dt]×·Π.
  void predict_covariance(StepRecord* rec) {
    const Mat3<Scalar> g = -st_.rdt_sum;
    Mat3<Scalar> h = -skew(st_.fdt_sum);
    if (!heading_small(st_.p)) h.col(2).setZero();  // Π (header)
    const Scalar qb = params_.bias_walk * params_.bias_walk * st_.dt_sum;
    const Scalar qk = params_.gyr_scale_walk * params_.gyr_scale_walk * st_.dt_sum;
    if (rec) {
      rec->g = g;
      rec->u = st_.rudt_sum;
      rec->fdt = st_.fdt_sum;
      rec->heading_coupled = heading_small(st_.p);
      rec->qa = st_.qa_sum;
      rec->qv = st_.qv_sum;
      rec->qb = qb;
      rec->qk = qk;
      rec->q_pred = st_.q_earth_sensor;
      rec->v_pred = st_.vel_mps;
      rec->b_pred = st_.bias_radps;
      rec->k_pred = st_.gyr_scale;
    }
    store(predicted(st_.p, g, st_.rudt_sum, h, st_.qa_sum, st_.qv_sum, qb, qk));
  }
  void store(const Cov& n) {
    st_.p = n;
    st_.p.a = Scalar(0.5) * (n.a + n.a.transpose());
    st_.p.d = Scalar(0.5) * (n.d + n.d.transpose());
    st_.p.f = Scalar(0.5) * (n.f + n.f.transpose());
    st_.p.m = Scalar(0.5) * (n.m + n.m.transpose());
  }

  // z = 0 for v (H = [0 I 0]); r = variance per axis.
  void correct_velocity(Scalar r, const Vec3<Scalar>& excited) {
    const Cov& k = st_.p;
    apply(k.b, k.d, k.e.transpose(), k.h.transpose(), k.d, -st_.vel_mps, r, excited);
  }
  // z = ω_m for b (H = [0 0 I]) at rest.
  void correct_bias(const Vec3<Scalar>& gyr, Scalar r, const Vec3<Scalar>& excited) {
    const Cov& k = st_.p;
    apply(k.c, k.e, k.f, k.k.transpose(), k.f, gyr - st_.bias_radps, r, excited);
  }
  // The update for a measurement of one 3-state group with H = [0 I 0 0] or [0 0 I 0]: y1 … y4 are
  // the blocks of P·Hᵀ (rows θ, v, b, k), s0 the group's own block. P ← P − Y S⁻¹ Yᵀ, δx = Y S⁻¹ ν.
  // The scale components not `excited` (0/1 per axis: D) are consider states (S. F. Schmidt, 1966):
  // their gain rows are zero, so K = [K_θ; K_v; K_b; D·K_k], and the Joseph form for that gain leaves
  // the cross blocks as for the full gain and the scale block at m − D·A − A·D + D·A·D, A = y4 S⁻¹ y4ᵀ.
  // Without rotation about an axis its scale is unobservable, and the bounded-motion model's errors
  // (a translation is not white velocity noise) would otherwise be read as a scale error.
  // The arguments may alias blocks of P: P is written only at the end, from the new blocks.
  void apply(const Mat3<Scalar>& y1, const Mat3<Scalar>& y2, const Mat3<Scalar>& y3, const Mat3<Scalar>& y4,
             const Mat3<Scalar>& s0, const Vec3<Scalar>& nu, Scalar r, const Vec3<Scalar>& excited) {
    Mat3<Scalar> sm = s0;
    sm.diagonal().array() += r;
    // S⁻¹ in closed form (S is symmetric positive definite: a covariance block plus r·I).
    Mat3<Scalar> si;
    si(0, 0) = sm(1, 1) * sm(2, 2) - sm(1, 2) * sm(1, 2);
    si(0, 1) = sm(0, 2) * sm(1, 2) - sm(0, 1) * sm(2, 2);
    si(0, 2) = sm(0, 1) * sm(1, 2) - sm(0, 2) * sm(1, 1);
    si(1, 1) = sm(0, 0) * sm(2, 2) - sm(0, 2) * sm(0, 2);
    si(1, 2) = sm(0, 1) * sm(0, 2) - sm(0, 0) * sm(1, 2);
    si(2, 2) = sm(0, 0) * sm(1, 1) - sm(0, 1) * sm(0, 1);
    const Scalar det = sm(0, 0) * si(0, 0) + sm(0, 1) * si(0, 1) + sm(0, 2) * si(0, 2);
    if (!(det > Scalar(0)) || !std::isfinite(det)) return;
    si(1, 0) = si(0, 1);
    si(2, 0) = si(0, 2);
    si(2, 1) = si(1, 2);
    si *= Scalar(1) / det;
    const Mat3<Scalar> z1 = si.lazyProduct(y1.transpose()), z2 = si.lazyProduct(y2.transpose()),
                       z3 = si.lazyProduct(y3.transpose()), z4 = si.lazyProduct(y4.transpose());
    const Vec3<Scalar> sn = si * nu;
    const Vec3<Scalar> dth = y1 * sn, dv = y2 * sn, db = y3 * sn;
    const Vec3<Scalar> dk = excited.cwiseProduct(y4 * sn);
    if (!(dth.allFinite() && dv.allFinite() && db.allFinite() && dk.allFinite())) return;
    const Cov& k = st_.p;
    Cov n;
    n.a = k.a - y1.lazyProduct(z1);
    n.b = k.b - y1.lazyProduct(z2);
    n.c = k.c - y1.lazyProduct(z3);
    n.d = k.d - y2.lazyProduct(z2);
    n.e = k.e - y2.lazyProduct(z3);
    n.f = k.f - y3.lazyProduct(z3);
    n.g = k.g - y1.lazyProduct(z4);
    n.h = k.h - y2.lazyProduct(z4);
    n.k = k.k - y3.lazyProduct(z4);
    const Mat3<Scalar> am = y4.lazyProduct(z4);
    const Mat3<Scalar> da = excited.asDiagonal() * am;
    n.m = k.m - da - da.transpose() + da * excited.asDiagonal();
    store(n);
    st_.q_earth_sensor =
        detail::renormalised_or(multiply(detail::exp_step(dth), st_.q_earth_sensor), st_.q_earth_sensor);
    st_.vel_mps += dv;
    st_.bias_radps += db;
    st_.gyr_scale = held_scale(Vec3<Scalar>(st_.gyr_scale + dk));
  }

  // Caps the variance of the heading error (δθ_z, earth frame) by scaling its row and column.
  // Row 2 of P is row 2 of a, b, c, g; column 2 is column 2 of a and the transposes of those rows.
  void cap_yaw() {
    const Scalar v = st_.p.a(2, 2);
    if (!(v > params_.yaw_var_max)) return;
    const Scalar c = std::sqrt(params_.yaw_var_max / v);
    st_.p.a.row(2) *= c;
    st_.p.a.col(2) *= c;
    st_.p.b.row(2) *= c;
    st_.p.c.row(2) *= c;
    st_.p.g.row(2) *= c;
  }

  // rad², the heading variance below which the velocity keeps its coupling to the heading (Π).
  static constexpr Scalar kHeadingSmallVar = Scalar(0.1);
  // µT, the readings are scaled by this in the sphere fit's sums (the Earth's field is 25–65 µT), so
  // that they stay near 1 in float.
  static constexpr Scalar kFitScale_uT = Scalar(50);
  static constexpr Scalar kFitMin = Scalar(10);  // readings a sum needs before its fit is looked at

  Params params_;
  State st_;
  Diagnostics<Scalar> diag_;
  Scalar lp_dt_ = Scalar(-1);  // the step lp_k_ was computed for
  Scalar lp_k_ = Scalar(0);
  bool restarted_ = false;  // the tilt was set from the accelerometer since the last filter step
};

static_assert(OrientationEstimator<ErrorStateKf<double>>);
static_assert(OrientationEstimator<ErrorStateKf<float>>);

}  // namespace imulab::est
