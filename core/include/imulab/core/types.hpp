// Basic value types of imulab::core. The conventions they carry are stated once, in conventions.hpp.
#pragma once

#include <Eigen/Core>

namespace imulab {

template <typename Scalar>
using Vec3 = Eigen::Matrix<Scalar, 3, 1>;

template <typename Scalar>
using Mat3 = Eigen::Matrix<Scalar, 3, 3>;

// Hamilton quaternion, scalar first [w x y z]. As an orientation it is q_earth_sensor: it maps a
// sensor-frame vector into the earth frame, v_E = q ⊗ v_S ⊗ q*. Plain aggregate, no invariant
// enforced by the type: functions that need a unit quaternion say so.
template <typename Scalar>
struct Quaternion {
  Scalar w{1};
  Scalar x{0};
  Scalar y{0};
  Scalar z{0};

  static constexpr Quaternion identity() { return {Scalar(1), Scalar(0), Scalar(0), Scalar(0)}; }
  constexpr Vec3<Scalar> vec() const { return {x, y, z}; }
  friend constexpr bool operator==(const Quaternion&, const Quaternion&) = default;
};

using Quatf = Quaternion<float>;
using Quatd = Quaternion<double>;

}  // namespace imulab
