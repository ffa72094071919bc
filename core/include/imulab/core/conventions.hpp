// The conventions of imulab, stated once. Every other header and every file format follows them; a
// function that departs from one says so in its name (e.g. enu_to_ned).
//
// Quaternions
//   Hamilton algebra (i² = j² = k² = ijk = −1), stored scalar first [w x y z] (types.hpp). Eigen's
//   Eigen::Quaternion stores [x y z w] and is used only as a test oracle and through to_eigen/from_eigen.
//   An orientation is q_earth_sensor: it maps a sensor-frame vector into the earth frame,
//       v_E = q ⊗ [0, v_S] ⊗ q*,        v_E = R(q) · v_S,        R(q) = R_earth_sensor.
//   Composition reads right to left like the matrices: q_a_c = q_a_b ⊗ q_b_c.
//   Integration of a body rate ω_S (rad/s, sensor frame) over dt multiplies on the right:
//       q ← q ⊗ exp(ω_S · dt).
//   q and −q are the same orientation; canonical() picks the representative with w ≥ 0.
//
// Earth frame
//   ENU: x east, y north, z up (as in BROAD and VQF). NED (x north, y east, z down) is an output
//   option only: enu_to_ned / ned_to_enu below convert an orientation; the sensor frame stays the
//   chip's own in both.
//
// Sensor frame and gravity
//   The chip's own axes as printed on the GY-521 board. The accelerometer measures specific force
//   f = a − g, so lying flat, face up, at rest it reads +1 g on sensor z: acc_sensor_mps2 = (0, 0, +g).
//   In the ENU earth frame the specific force at rest is therefore specific_force_at_rest_enu_dir() · g,
//   pointing up, and acc_sensor = R(q)ᵀ · (0, 0, g).
//
// Euler angles
//   ZYX (Tait–Bryan, intrinsic yaw–pitch–roll): R = Rz(yaw) · Ry(pitch) · Rx(roll), roll about
//   sensor x, pitch about y, yaw about earth z. Ranges: roll, yaw in (−π, π], pitch in [−π/2, π/2].
//   Radians inside every computation; degrees only at the API edges (files, dashboard, CLI), via
//   deg_to_rad / rad_to_deg and the *_deg fields of EulerZyxDeg (rotation.hpp).
//
// Names carry frame and unit: q_earth_sensor, acc_sensor_mps2, gyr_sensor_radps, roll_rad, yaw_deg.
#pragma once

#include <numbers>

#include "imulab/core/types.hpp"

namespace imulab {

template <typename Scalar>
inline constexpr Scalar kPi = std::numbers::pi_v<Scalar>;

template <typename Scalar>
constexpr Scalar deg_to_rad(Scalar deg) {
  return deg * (kPi<Scalar> / Scalar(180));
}
template <typename Scalar>
constexpr Scalar rad_to_deg(Scalar rad) {
  return rad * (Scalar(180) / kPi<Scalar>);
}

// Which earth frame an orientation output is expressed in.
enum class EarthFrame : unsigned char { Enu, Ned };

// Unit direction of the specific force an accelerometer at rest measures, in the ENU earth frame (up).
template <typename Scalar>
Vec3<Scalar> specific_force_at_rest_enu_dir() {
  return Vec3<Scalar>(Scalar(0), Scalar(0), Scalar(1));
}

// q_ned_enu: the rotation taking ENU coordinates to NED ones, v_N = (v_E.y, v_E.x, −v_E.z). Its matrix
// [[0,1,0],[1,0,0],[0,0,−1]] has det +1: a half turn about (1, 1, 0)/√2, hence w = 0. It is its own
// inverse up to sign (q_enu_ned = −q_ned_enu), so the conversion works both ways.
template <typename Scalar>
constexpr Quaternion<Scalar> q_ned_enu() {
  return {Scalar(0), std::numbers::sqrt2_v<Scalar> / Scalar(2), std::numbers::sqrt2_v<Scalar> / Scalar(2),
          Scalar(0)};
}

// q_ned_sensor = q_ned_enu ⊗ q_enu_sensor, the product written out for the constant left factor
// (0, a, a, 0), a = 1/√2: w' = −a(x + y), x' = a(w + z), y' = a(w − z), z' = a(y − x).
template <typename Scalar>
constexpr Quaternion<Scalar> enu_to_ned(const Quaternion<Scalar>& q_enu_sensor) {
  const Scalar a = std::numbers::sqrt2_v<Scalar> / Scalar(2);
  const Quaternion<Scalar>& q = q_enu_sensor;
  return {-a * (q.x + q.y), a * (q.w + q.z), a * (q.w - q.z), a * (q.y - q.x)};
}

// q_enu_sensor = q_enu_ned ⊗ q_ned_sensor; q_enu_ned = −q_ned_enu, so this is −enu_to_ned(q), and the
// sign is kept so that ned_to_enu(enu_to_ned(q)) returns q itself rather than −q.
template <typename Scalar>
constexpr Quaternion<Scalar> ned_to_enu(const Quaternion<Scalar>& q_ned_sensor) {
  const Quaternion<Scalar> p = enu_to_ned(q_ned_sensor);
  return {-p.w, -p.x, -p.y, -p.z};
}

// A vector's coordinates in the other frame (the same map both ways).
template <typename Scalar>
Vec3<Scalar> enu_to_ned(const Vec3<Scalar>& v_enu) {
  return Vec3<Scalar>(v_enu.y(), v_enu.x(), -v_enu.z());
}
template <typename Scalar>
Vec3<Scalar> ned_to_enu(const Vec3<Scalar>& v_ned) {
  return Vec3<Scalar>(v_ned.y(), v_ned.x(), -v_ned.z());
}

}  // namespace imulab
