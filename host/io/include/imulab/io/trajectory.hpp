// Trajectories in the layouts the odometry evaluation tools read (evo, rpg_trajectory_evaluation),
// beside each verb's own CSV:
//   TUM    the TUM RGB-D benchmark's trajectory text: one pose per line, `timestamp tx ty tz qx qy qz
//          qw`, single spaces, time in seconds, position in metres, the quaternion scalar LAST; a
//          `#` comment line first (the benchmark's own files start with one; readers skip it).
//   EuRoC  the EuRoC MAV dataset's ground-truth CSV (state_groundtruth_estimate0/data.csv): its header
//          line, then 17 comma-separated fields: timestamp in integer nanoseconds, p_RS_R (m),
//          q_RS (w x y z, scalar first), v_RS_R (m/s), gyro bias b_w_RS_S (rad/s), accelerometer
//          bias b_a_RS_S (m/s²).
// R is the earth frame (ENU at the start point), S the sensor frame: q_RS is imulab's q_earth_sensor,
// and TUM's pose is the sensor's in the earth frame, the same rotation. Numbers in shortest round-trip
// form. Reference: Sturm et al., "A Benchmark for the Evaluation of RGB-D SLAM Systems", IROS 2012
// (file formats page); Burri et al., "The EuRoC micro aerial vehicle datasets", IJRR 35(10), 2016.
#pragma once

#include <string>
#include <string_view>

#include "imulab/core/types.hpp"
#include "imulab/io/recording.hpp"

namespace imulab::host {

enum class TrajectoryFormat {
  Csv,    // the verb's own CSV (its header names the columns)
  Tum,    // TUM RGB-D trajectory
  Euroc,  // EuRoC MAV ground-truth CSV
};

// The names the command line takes: "csv", "tum", "euroc".
inline constexpr std::string_view kTrajectoryFormatNames[] = {"csv", "tum", "euroc"};
// Throws std::invalid_argument naming the value and the accepted names.
TrajectoryFormat parse_trajectory_format(std::string_view name);

// One state of a trajectory. What a verb does not estimate stays zero (and its documentation says so).
struct TrajectoryRow {
  double time_s = 0.0;                       // s from the start of the stream
  Vec3d pos_m = Vec3d::Zero();               // m, earth frame
  Vec3d vel_mps = Vec3d::Zero();             // m/s, earth frame
  Quatd q_earth_sensor = Quatd::identity();  // sensor to earth, [w x y z]
  Vec3d gyr_bias_radps = Vec3d::Zero();      // rad/s, sensor frame
  Vec3d acc_bias_mps2 = Vec3d::Zero();       // m/s², sensor frame
};

// The first line (newline included) of a TUM or EuRoC file.
std::string_view trajectory_header(TrajectoryFormat format);
// Appends one line (newline included) of a TUM or EuRoC file. Throws std::invalid_argument for a
// time that is not finite or does not fit EuRoC's 64-bit nanoseconds (±292 years).
void append_trajectory_row(std::string& out, TrajectoryFormat format, const TrajectoryRow& row);

}  // namespace imulab::host
