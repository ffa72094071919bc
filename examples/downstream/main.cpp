// An installed imulab::core from another project: Mahony's filter on one second of a level board turning
// about its vertical axis at 60 °/s, 100 samples. Prints the orientation, which is a 60° yaw:
// q = [cos 30°, 0, 0, sin 30°] = [0.866025 0 0 0.5] (w x y z, sensor to earth).
#include <cstdio>
#include <numbers>

#include "imulab/core/estimators/mahony.hpp"

int main() {
  imulab::est::Mahony<double> filter;
  imulab::ImuSampled s;
  s.acc_sensor_mps2 = {0.0, 0.0, 9.80665};                // m/s², level, face up
  s.gyr_sensor_radps = {0.0, 0.0, std::numbers::pi / 3};  // rad/s, 60 °/s about z (up)
  const double dt = 0.01;                                 // s, 100 Hz
  for (int k = 1; k <= 100; ++k) {
    s.time_s = k * dt;
    if (filter.update(s, dt) != imulab::est::UpdateStatus::Ok) {
      std::fprintf(stderr, "sample %d was not used\n", k);
      return 1;
    }
  }
  const auto q = filter.orientation();
  std::printf("q_earth_sensor %.6f %.6f %.6f %.6f\n", q.w, q.x, q.y, q.z);
  return 0;
}
