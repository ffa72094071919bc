// The on-board estimator for boards that can run core (C++20, Eigen: the Arduino Due's Cortex-M3, not
// the Uno): the Estimator interface of imulab_firmware.h over core's float estimators, so a Due sends
// orientation frames as the thesis ran its EKF on the Due. Static memory only (all four estimators are
// members; the largest, eskf, keeps a 9×9 float covariance), no heap, no exceptions.
//
// Estimator ids on the wire (device info, orientation frames, `set estimator`): 0 none, 1 madgwick,
// 2 mahony, 3 quaternion-ekf, 4 eskf. `set estimator parameter` indexes the estimator's kParams table
// (the order `imulab estimators` lists) and refuses values outside its [min, max].
#pragma once

#include <cstdint>

#include "imulab/core/estimators/error_state_kf.hpp"
#include "imulab/core/estimators/madgwick.hpp"
#include "imulab/core/estimators/mahony.hpp"
#include "imulab/core/estimators/quaternion_ekf.hpp"
#include "imulab/core/mpu6050.hpp"

namespace imulab::fw {

inline constexpr std::uint8_t kEstimatorNone = 0;
inline constexpr std::uint8_t kEstimatorMadgwick = 1;
inline constexpr std::uint8_t kEstimatorMahony = 2;
inline constexpr std::uint8_t kEstimatorQuaternionEkf = 3;
inline constexpr std::uint8_t kEstimatorEskf = 4;

class CoreEstimator {
 public:
  std::uint8_t id() const { return id_; }

  // Selects an estimator and starts it afresh (identity or its first-sample initialisation).
  bool select(std::uint8_t id) {
    if (id > kEstimatorEskf) return false;
    id_ = id;
    with([](auto& e) { e.reset(); });
    return true;
  }

  bool set_param(std::uint8_t index, float value) {
    bool ok = false;
    with([&](auto& e) {
      const auto& table = e.kParams;
      if (index >= table.size()) return;
      const auto& info = table[index];
      if (!(value >= info.min && value <= info.max)) return;  // NaN fails
      auto p = e.params();
      p.*(info.field) = value;
      e.set_params(p);  // the state carries on: no jump in the output
      ok = true;
    });
    return ok;
  }

  // Raw words (ACCEL_X/Y/Z, TEMP, GYRO_X/Y/Z) at the chip's ranges → one update; q_wxyz is the
  // orientation after it. False when the sample was not used (first sample, bad dt, non-finite).
  bool update(const std::int16_t* words, std::uint8_t accel_fs, std::uint8_t gyro_fs, float dt_s,
              float* q_wxyz) {
    mpu6050::RawWords w;
    w.acc = {words[0], words[1], words[2]}, w.temp = words[3], w.gyr = {words[4], words[5], words[6]};
    const ImuSamplef s =
        mpu6050::to_si<float>(w, mpu6050::AccelRange(accel_fs & 3U), mpu6050::GyroRange(gyro_fs & 3U));
    bool used = false;
    with([&](auto& e) {
      const est::UpdateStatus st = e.update(s, dt_s);
      used = st == est::UpdateStatus::Ok || st == est::UpdateStatus::AccRejected;
      const Quaternion<float> q = e.orientation();
      q_wxyz[0] = q.w, q_wxyz[1] = q.x, q_wxyz[2] = q.y, q_wxyz[3] = q.z;
    });
    return used;
  }

 private:
  template <typename F>
  void with(F&& f) {
    switch (id_) {
      case kEstimatorMadgwick:
        f(madgwick_);
        break;
      case kEstimatorMahony:
        f(mahony_);
        break;
      case kEstimatorQuaternionEkf:
        f(qekf_);
        break;
      case kEstimatorEskf:
        f(eskf_);
        break;
      default:
        break;
    }
  }

  std::uint8_t id_ = kEstimatorNone;
  est::Madgwick<float> madgwick_;
  est::Mahony<float> mahony_;
  est::QuaternionEkf<float> qekf_;
  est::ErrorStateKf<float> eskf_;
};

}  // namespace imulab::fw
