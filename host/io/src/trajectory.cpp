#include "imulab/io/trajectory.hpp"

#include <cmath>
#include <cstdint>
#include <iterator>
#include <stdexcept>

#include <fmt/format.h>

namespace imulab::host {

TrajectoryFormat parse_trajectory_format(std::string_view name) {
  if (name == "csv") return TrajectoryFormat::Csv;
  if (name == "tum") return TrajectoryFormat::Tum;
  if (name == "euroc") return TrajectoryFormat::Euroc;
  throw std::invalid_argument(fmt::format("trajectory format '{}': expected csv, tum or euroc", name));
}

std::string_view trajectory_header(TrajectoryFormat format) {
  switch (format) {
    case TrajectoryFormat::Tum:
      return "# timestamp tx ty tz qx qy qz qw\n";
    case TrajectoryFormat::Euroc:
      // As the dataset's state_groundtruth_estimate0/data.csv spells it.
      return "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], "
             "q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], "
             "b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], "
             "b_a_RS_S_z [m s^-2]\n";
    case TrajectoryFormat::Csv:
      break;
  }
  throw std::invalid_argument("trajectory_header: the verb's own CSV has its own header");
}

void append_trajectory_row(std::string& out, TrajectoryFormat format, const TrajectoryRow& r) {
  const Quatd& q = r.q_earth_sensor;
  auto it = std::back_inserter(out);
  switch (format) {
    case TrajectoryFormat::Tum:
      // {} is the shortest representation that reads back to the same double.
      fmt::format_to(it, "{} {} {} {} {} {} {} {}\n", r.time_s, r.pos_m.x(), r.pos_m.y(), r.pos_m.z(), q.x,
                     q.y, q.z, q.w);
      return;
    case TrajectoryFormat::Euroc: {
      const double ns = std::round(r.time_s * 1e9);
      // 2^63 ns: the range of the dataset's (and its readers') signed 64-bit timestamps.
      if (!std::isfinite(ns) || std::fabs(ns) >= 9.2e18)
        throw std::invalid_argument(
            fmt::format("EuRoC trajectory: time {} s has no 64-bit ns timestamp", r.time_s));
      fmt::format_to(it, "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
                     static_cast<std::int64_t>(ns), r.pos_m.x(), r.pos_m.y(), r.pos_m.z(), q.w, q.x, q.y, q.z,
                     r.vel_mps.x(), r.vel_mps.y(), r.vel_mps.z(), r.gyr_bias_radps.x(), r.gyr_bias_radps.y(),
                     r.gyr_bias_radps.z(), r.acc_bias_mps2.x(), r.acc_bias_mps2.y(), r.acc_bias_mps2.z());
      return;
    }
    case TrajectoryFormat::Csv:
      break;
  }
  throw std::invalid_argument("append_trajectory_row: the verb's own CSV has its own rows");
}

}  // namespace imulab::host
