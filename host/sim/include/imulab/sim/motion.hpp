// The motion truth of a scenario: analytic orientation, position, velocity and acceleration at any
// time, segment after segment, each starting where the previous one ended (pose, position, at rest).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "imulab/core/earth.hpp"
#include "imulab/core/quaternion.hpp"
#include "imulab/sim/scenario.hpp"

namespace imulab::host::sim {

struct MotionState {
  Quatd q_earth_sensor = Quatd::identity();  // ENU ← sensor
  Vec3d pos_earth_m = Vec3d::Zero();         // m, ENU, from the start point
  Vec3d vel_earth_mps = Vec3d::Zero();       // m/s, ENU
  Vec3d acc_earth_mps2 = Vec3d::Zero();      // m/s², ENU, kinematic (not specific force)
};

// Minimum-jerk profile s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ on [0, 1] (Flash and Hogan, J. Neurosci. 5(7), 1985):
// s(0) = 0, s(1) = 1, and its first and second derivatives vanish at both ends.
struct MinJerk {
  double s, ds, dds;  // value and derivatives with respect to τ
};
MinJerk min_jerk(double tau);

class Motion {
 public:
  // `seed` drives the random segments (their own stream); gravity in m/s² for free falls.
  Motion(const Scenario& scenario, std::uint64_t seed, double gravity_mps2);

  // State at time t (s); before 0 the start, after the end the final state at rest. `hint` is the
  // segment index of the previous call (start with 0): lookups moving forward in time cost O(1).
  MotionState at(double t_s, std::size_t& hint) const;
  double duration_s() const { return duration_s_; }

 private:
  struct Sinusoid {
    double amplitude = 0.0;  // rad (rotation angle) or m (position)
    double omega = 0.0;      // rad/s
    double phase = 0.0;      // rad
  };
  struct Piece {
    SegmentType type = SegmentType::Hold;
    double t0 = 0.0, duration = 0.0;
    Quatd q0 = Quatd::identity(), q1 = Quatd::identity();
    Vec3d p0 = Vec3d::Zero();
    Vec3d axis = Vec3d::UnitZ();  // unit (rotate) or unit direction (translate)
    double rate_radps = 0.0;
    RotateFrame frame = RotateFrame::Sensor;
    TranslateProfile profile = TranslateProfile::Shake;
    double amplitude_m = 0.0, omega = 0.0, distance_m = 0.0;
    double fall_s = 0.0, impact_s = 0.0;
    double blend_s = 0.0;
    int sinusoids = 0;
    std::array<std::vector<Sinusoid>, 3> rot, pos;  // random: per axis
  };
  MotionState eval(const Piece& p, double tau) const;

  std::vector<Piece> pieces_;
  double duration_s_ = 0.0;
  double g_ = earth::kStandardGravity_mps2;
};

}  // namespace imulab::host::sim
