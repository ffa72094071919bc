// What every orientation estimator of imulab shares: the input check, the update status, the
// diagnostics, the parameter table, and the concept the host side (pipeline, CLI, dashboard) relies on.
//
// Shape of an estimator (as VQF's Params/State/Coefficients):
//   struct Params  — every tunable, default, unit and meaning in its comment; plus a constexpr table
//                    `kParams` of ParamInfo so tools can list, validate and set them by name;
//   struct State   — copyable: save, log, restore;
//   coefficients   — derived from Params in one place (rebuilt by set_params), never by update();
//   update(sample, dt) per sample; set_params() keeps the state, so the output does not jump when a
//   user drags a slider; diagnostics() returns a struct the dashboard can plot.
//   The per-sample update() is IMULAB_FLATTEN, `[[gnu::flatten]]`: every helper it calls is inlined
//   into it, with the same arithmetic (no reassociation, no contraction), so the results are bit for
//   bit those of the calls (the measured gain: docs/estimators.md). Empty in unoptimised and
//   sanitized builds, where nothing is timed and flattening takes the compiler minutes per file.
// Header only, Scalar = float or double, no heap, no exceptions, no I/O.
#pragma once

#include <cmath>
#include <concepts>
#include <cstdint>
#include <span>
#include <string_view>

#include "imulab/core/conventions.hpp"
#include "imulab/core/earth.hpp"
#include "imulab/core/imu_sample.hpp"
#include "imulab/core/quaternion.hpp"
#include "imulab/core/types.hpp"

#if defined(__OPTIMIZE__) && !defined(__SANITIZE_ADDRESS__)
#define IMULAB_FLATTEN [[gnu::flatten]]
#else
#define IMULAB_FLATTEN
#endif

namespace imulab::est {

// What update() did with a sample.
enum class UpdateStatus : std::uint8_t {
  Ok,                 // predicted and (if the estimator corrects) corrected
  AccRejected,        // predicted; the accelerometer correction was not applied (|a| far from g, saturated)
  SkippedNonFinite,   // NaN/Inf in gyro or accel: the sample was not used, state unchanged
  SkippedBadDt,       // dt <= 0, NaN, or above InputLimits::max_dt_s: a gap, not integrated over
  SkippedOutOfRange,  // a gyro or accel component beyond InputLimits (physically impossible): as NaN
};

// Limits applied at the input boundary, the same for every estimator. A sample beyond the physical
// limits is a corrupt one (a garbled line, a bad conversion), not a measurement: one gyro sample of
// 1e20 rad/s integrated turns the estimate anywhere, and no later correction undoes it quickly. The
// defaults are twice the largest ranges of today's consumer MEMS IMUs, ±4000 °/s and ±32 g: no such
// chip can report more, even after a calibration's scale and bias corrections (a few %), so they
// never reject a real sample of an unknown sensor. The host narrows them to a recording's own ranges
// when its metadata states them. +Inf turns a limit off.
template <typename Scalar>
struct InputLimits {
  Scalar max_dt_s = Scalar(0.5);  // s; a longer step is a gap: skipped and counted, never integrated
  Scalar max_gyr_radps = deg_to_rad(Scalar(8000));                    // rad/s, largest |ω_i| per component
  Scalar max_acc_mps2 = Scalar(64.0 * earth::kStandardGravity_mps2);  // m/s², largest |a_i| per component
};

// Counters and last-sample values every estimator keeps; estimators may extend it by composition.
template <typename Scalar>
struct Diagnostics {
  std::uint64_t samples = 0;            // update() calls
  std::uint64_t skipped_nonfinite = 0;  // samples with NaN/Inf
  std::uint64_t skipped_dt = 0;         // samples with a bad or too long dt
  std::uint64_t skipped_range = 0;      // samples beyond InputLimits' gyro or accel limit
  std::uint64_t acc_rejected = 0;       // samples whose accel correction was not applied
  UpdateStatus last_status = UpdateStatus::Ok;
  Scalar acc_norm_rel_error = Scalar(0);               // | |a| − g | / g of the last used sample
  Vec3<Scalar> innovation = Vec3<Scalar>::Zero();      // last correction signal (estimator-specific, stated)
  Vec3<Scalar> gyr_bias_radps = Vec3<Scalar>::Zero();  // current bias estimate, rad/s (0 if none)
  bool rest = false;                                   // rest detected (estimators that detect it)
  // 9-D estimators (magnetometer); 0 / false for the others and before the first reading.
  bool mag_disturbed = false;      // the field differs from the learnt one: its readings are rejected
  std::uint64_t mag_rejected = 0;  // magnetometer readings not used (disturbed)
  Scalar mag_norm_uT = Scalar(0);  // µT, the learnt field norm
  Scalar mag_dip_deg = Scalar(0);  // °, the learnt dip (the field's angle below the horizontal)
};

// The check every update() starts with; returns Ok or the Skipped* status to return at once.
template <typename Scalar>
constexpr UpdateStatus check_input(const ImuSample<Scalar>& s, Scalar dt, const InputLimits<Scalar>& lim) {
  // x − x is 0 for every finite x and NaN for ±Inf and NaN: one test for the six values instead of
  // six (the bench: Mahony 30 → 27 ns).
  const Vec3<Scalar> z = (s.gyr_sensor_radps - s.gyr_sensor_radps) + (s.acc_sensor_mps2 - s.acc_sensor_mps2);
  if (!(z.x() + z.y() + z.z() == Scalar(0))) return UpdateStatus::SkippedNonFinite;
  // Finite here, so the largest |component| is well defined; a NaN limit rejects, +Inf admits all.
  if (!(s.gyr_sensor_radps.cwiseAbs().maxCoeff() <= lim.max_gyr_radps &&
        s.acc_sensor_mps2.cwiseAbs().maxCoeff() <= lim.max_acc_mps2))
    return UpdateStatus::SkippedOutOfRange;
  if (!(dt > Scalar(0)) || !(dt <= lim.max_dt_s)) return UpdateStatus::SkippedBadDt;  // NaN fails both
  return UpdateStatus::Ok;
}

// Counts a skipped or rejected sample in the diagnostics.
template <typename Scalar>
constexpr void count(Diagnostics<Scalar>& d, UpdateStatus st) {
  d.last_status = st;
  if (st == UpdateStatus::SkippedNonFinite) ++d.skipped_nonfinite;
  if (st == UpdateStatus::SkippedBadDt) ++d.skipped_dt;
  if (st == UpdateStatus::SkippedOutOfRange) ++d.skipped_range;
  if (st == UpdateStatus::AccRejected) ++d.acc_rejected;
}

// One tunable of a Params struct, for listing (README table, `--help`, the dashboard) and for setting
// by name (`--param beta=0.03`). `field` points into Params; only Scalar fields are tunable by name.
// The unit "0/1" (kFlagUnit) declares a flag: off 0, on 1, nothing between.
template <typename Params, typename Scalar>
struct ParamInfo {
  std::string_view name;     // as on the command line, e.g. "beta"
  std::string_view unit;     // e.g. "rad/s", "1", "s", or "0/1" for a flag
  std::string_view meaning;  // one line
  Scalar Params::*field;
  Scalar min;  // valid range, inclusive
  Scalar max;
};

inline constexpr std::string_view kFlagUnit = "0/1";

template <typename Params, typename Scalar>
constexpr bool is_flag(const ParamInfo<Params, Scalar>& info) {
  return info.unit == kFlagUnit;
}

// The one rule for a parameter's value: finite, within [min, max], and 0 or 1 for a flag.
template <typename Params, typename Scalar>
constexpr bool param_value_valid(const ParamInfo<Params, Scalar>& info, Scalar value) {
  if (!(value >= info.min && value <= info.max)) return false;  // NaN fails
  return !is_flag(info) || value == Scalar(0) || value == Scalar(1);
}

// The accelerometer saturation check every estimator shares (parameter `acc_sat_mps2`, m/s²): true
// when the largest component |a_i| of a sample reaches the accelerometer's full scale `sat_mps2`,
// whose readings then say nothing about the direction of gravity. 0 turns the check off.
template <typename Scalar>
constexpr bool at_full_scale(Scalar max_abs_component_mps2, Scalar sat_mps2) {
  return sat_mps2 > Scalar(0) && max_abs_component_mps2 >= sat_mps2;
}

// Sets one parameter by name in `p`; false if the name is unknown or the value not valid
// (param_value_valid; p unchanged then).
template <typename Params, typename Scalar, std::size_t N>
constexpr bool set_param(Params& p, std::span<const ParamInfo<Params, Scalar>, N> table,
                         std::string_view name, Scalar value) {
  for (const auto& info : table) {
    if (info.name != name) continue;
    if (!param_value_valid(info, value)) return false;
    p.*(info.field) = value;
    return true;
  }
  return false;
}

// What the host side relies on. Every estimator in core satisfies it (a static_assert beside each).
template <typename E>
concept OrientationEstimator = requires(E e, const E ce, const ImuSample<typename E::ScalarType>& s,
                                        typename E::ScalarType dt, const typename E::Params& p,
                                        const typename E::State& st,
                                        const Quaternion<typename E::ScalarType>& q) {
  typename E::ScalarType;
  typename E::Params;
  typename E::State;
  { E::kName } -> std::convertible_to<std::string_view>;  // e.g. "madgwick"
  { E::kParams.size() } -> std::convertible_to<std::size_t>;
  { e.update(s, dt) } -> std::same_as<UpdateStatus>;
  { ce.orientation() } -> std::convertible_to<Quaternion<typename E::ScalarType>>;  // q_earth_sensor, ENU
  { ce.params() } -> std::convertible_to<typename E::Params>;
  e.set_params(p);  // keeps the state: no jump in the output
  { ce.state() } -> std::convertible_to<typename E::State>;
  e.set_state(st);
  e.reset();   // back to the initial state (identity, or initialised from the first sample)
  e.reset(q);  // start from a given orientation
  { ce.diagnostics() } -> std::convertible_to<Diagnostics<typename E::ScalarType>>;
};

}  // namespace imulab::est
