// `imulab filter` and `imulab navigate` writing TUM and EuRoC trajectories: read back here with a parser
// of the published layouts (not imulab's), as evo reads them: TUM's 8 space-separated fields with the
// quaternion scalar last, EuRoC's header and 17 comma-separated fields with integer nanoseconds and the
// quaternion scalar first. The quaternion order is checked on a simulated yaw spin of known angle.
#include <cctype>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "run_imulab.hpp"
#include "shared_data.hpp"

namespace {

using imulab::test::imulab;
using imulab::test::quote;

// A level board at rest 0.5 s, turned about its z axis (up) at 30 °/s for 2 s, at rest 0.5 s: yaw
// 30·(t − 0.5)° during the turn, 60° after it. Yaw ψ about z is q = [cos ψ/2, 0, 0, sin ψ/2]: at 60°
// qw = cos 30° ≠ qz = sin 30°, so a swapped order shows.
constexpr const char* kSpin = R"({"segments": [
  {"type": "hold", "duration": 0.5},
  {"type": "rotate", "duration": 2, "rate_dps": 30, "axis": [0, 0, 1]},
  {"type": "hold", "duration": 0.5}]})";
constexpr double kSpinStart_s = 0.5, kSpinEnd_s = 2.5, kSpinRate_dps = 30.0;

double spin_yaw_rad(double t_s) {
  const double t = std::fmin(std::fmax(t_s - kSpinStart_s, 0.0), kSpinEnd_s - kSpinStart_s);
  return kSpinRate_dps * t * std::numbers::pi / 180.0;
}

// An error-free sensor integrated at 100 Hz: the estimator's yaw is the integral of an exact rate, so
// 0.5° covers the discretisation. 0.5° of rotation moves a unit quaternion's components by at most
// sin(0.25°) = 0.0044.
constexpr double kQuatTol = 0.0044;

std::vector<std::string> split(const std::string& line, char delim) {
  std::vector<std::string> fields(1);
  for (const char c : line) {
    if (c == delim) {
      fields.emplace_back();
    } else {
      fields.back() += c;
    }
  }
  return fields;
}

double number(const std::string& s) {
  std::size_t used = 0;
  const double v = std::stod(s, &used);
  EXPECT_EQ(used, s.size()) << "not a number: '" << s << "'";
  return v;
}

struct Table {
  std::vector<std::string> comments;          // lines starting with '#'
  std::vector<std::vector<double>> rows;      // the other lines' fields
  std::vector<std::vector<std::string>> raw;  // the same, as written
};

// Every line split at each `delim` (as Python's csv reader with that delimiter: two delimiters in a row
// or one at the end give an empty field, which number() refuses), after `header_rows` lines of column
// names (imulab's own CSV has one).
Table read_table(const std::string& path, char delim, int header_rows = 0) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  Table t;
  std::string line;
  for (int i = 0; i < header_rows && std::getline(in, line); ++i) t.comments.push_back(line);
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] == '#') {
      t.comments.push_back(line);
      continue;
    }
    t.raw.push_back(split(line, delim));
    std::vector<double> row;
    for (const auto& f : t.raw.back()) row.push_back(number(f));
    t.rows.push_back(std::move(row));
  }
  return t;
}

class TrajectoryCli : public ::testing::Test {
 protected:
  void SetUp() override {
    std::ofstream(scenario_) << kSpin;
    const auto r =
        imulab("simulate --scenario " + quote(scenario_) + " --model ideal --rate 100 --out " + quote(log_));
    ASSERT_EQ(r.status, 0) << r.out;
  }
  imulab::test::TempDir dir_;
  const std::string scenario_ = dir_.file("spin.json"), log_ = dir_.file("spin.csv");
};

TEST_F(TrajectoryCli, FilterWritesTumWithTheScalarLast) {
  const std::string out = dir_.file("spin.tum");
  const auto r = imulab("filter --in " + quote(log_) + " --trajectory-format tum --out " + quote(out));
  ASSERT_EQ(r.status, 0) << r.out;
  const Table t = read_table(out, ' ');
  ASSERT_EQ(t.rows.size(), 300U);  // 3 s at 100 Hz
  double last_t = -1.0;
  for (std::size_t i = 0; i < t.rows.size(); ++i) {
    const auto& row = t.rows[i];
    ASSERT_EQ(row.size(), 8U) << "row " << i;  // evo: 8 entries, no trailing space
    EXPECT_GT(row[0], last_t) << "row " << i;  // seconds, increasing
    last_t = row[0];
    EXPECT_EQ(row[1], 0.0);  // an orientation has no position
    EXPECT_EQ(row[2], 0.0);
    EXPECT_EQ(row[3], 0.0);
    const double half = 0.5 * spin_yaw_rad(row[0]);
    EXPECT_NEAR(row[4], 0.0, kQuatTol) << "qx at t = " << row[0];
    EXPECT_NEAR(row[5], 0.0, kQuatTol) << "qy at t = " << row[0];
    EXPECT_NEAR(row[6], std::sin(half), kQuatTol) << "qz at t = " << row[0];
    EXPECT_NEAR(row[7], std::cos(half), kQuatTol) << "qw at t = " << row[0];
  }
  EXPECT_NEAR(t.rows.back()[6], 0.5, kQuatTol);  // sin 30°
  EXPECT_NEAR(t.rows.back()[7], std::sqrt(3.0) / 2.0, kQuatTol);
}

TEST_F(TrajectoryCli, FilterWritesEurocWithNanosecondsAndTheScalarFirst) {
  const std::string out = dir_.file("data.csv"), own = dir_.file("orient.csv");
  ASSERT_EQ(imulab("filter --in " + quote(log_) + " --trajectory-format euroc --out " + quote(out)).status,
            0);
  ASSERT_EQ(imulab("filter --in " + quote(log_) + " --out " + quote(own)).status, 0);
  const Table t = read_table(out, ',');
  // The header of the dataset's state_groundtruth_estimate0/data.csv (Burri et al. 2016).
  ASSERT_EQ(t.comments.size(), 1U);
  EXPECT_EQ(
      t.comments[0],
      "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], "
      "v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], "
      "b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], "
      "b_a_RS_S_z [m s^-2]");
  const Table o = read_table(own, ',', 1);  // time_s,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg
  ASSERT_EQ(t.rows.size(), o.rows.size());
  std::int64_t last_ns = -1;
  for (std::size_t i = 0; i < t.rows.size(); ++i) {
    const auto& row = t.rows[i];
    ASSERT_EQ(row.size(), 17U) << "row " << i;
    const std::string& stamp = t.raw[i][0];
    ASSERT_FALSE(stamp.empty());
    for (const char c : stamp) ASSERT_TRUE(std::isdigit(static_cast<unsigned char>(c))) << stamp;
    const std::int64_t ns = std::stoll(stamp);
    EXPECT_GT(ns, last_ns) << "row " << i;
    last_ns = ns;
    EXPECT_LE(std::fabs(static_cast<double>(ns) - o.rows[i][0] * 1e9), 0.5) << "row " << i;
    for (int c : {1, 2, 3, 8, 9, 10, 14, 15, 16}) EXPECT_EQ(row[c], 0.0) << "row " << i << " column " << c;
    const double half = 0.5 * spin_yaw_rad(o.rows[i][0]);
    EXPECT_NEAR(row[4], std::cos(half), kQuatTol) << "qw at row " << i;
    EXPECT_NEAR(row[5], 0.0, kQuatTol);
    EXPECT_NEAR(row[6], 0.0, kQuatTol);
    EXPECT_NEAR(row[7], std::sin(half), kQuatTol) << "qz at row " << i;
    for (int c = 0; c < 4; ++c) EXPECT_EQ(row[4 + c], o.rows[i][1 + c]) << "the same estimate, row " << i;
    for (int c : {11, 12, 13}) EXPECT_LT(std::fabs(row[c]), 1e-3) << "an error-free gyro's bias, row " << i;
  }
}

// navigate: the spin, then a 1 m move east (earth frame) in 2 s and a rest, with the simulator's
// orientation: TUM's and EuRoC's positions, velocities and times are the navigation CSV's, and the
// move ends 1 m east at rest.
TEST_F(TrajectoryCli, NavigateWritesTumAndEurocOfTheSameStates) {
  const std::string walk = dir_.file("move.json"), log = dir_.file("move.csv");
  std::ofstream(walk) << R"({"segments": [
    {"type": "hold", "duration": 1},
    {"type": "rotate", "duration": 2, "rate_dps": 30, "axis": [0, 0, 1]},
    {"type": "hold", "duration": 0.5},
    {"type": "translate", "profile": "move", "distance_m": 1, "duration": 2, "axis": [1, 0, 0]},
    {"type": "hold", "duration": 1}]})";
  ASSERT_EQ(
      imulab("simulate --scenario " + quote(walk) + " --model ideal --rate 100 --out " + quote(log)).status,
      0);
  const std::string nav = dir_.file("nav.csv"), tum = dir_.file("nav.tum"),
                    euroc = dir_.file("nav_euroc.csv");
  const std::string run = "navigate --in " + quote(log) + " --truth-orientation --out ";
  ASSERT_EQ(imulab(run + quote(nav)).status, 0);
  ASSERT_EQ(imulab(run + quote(tum) + " --trajectory-format tum").status, 0);
  ASSERT_EQ(imulab(run + quote(euroc) + " --trajectory-format euroc").status, 0);
  // time_s,pos_x_m,pos_y_m,pos_z_m,vel_x_mps,vel_y_mps,vel_z_mps,qw,qx,qy,qz
  const Table n = read_table(nav, ',', 1), t = read_table(tum, ' '), e = read_table(euroc, ',');
  ASSERT_EQ(n.rows.size(), 650U);  // 6.5 s at 100 Hz
  ASSERT_EQ(t.rows.size(), n.rows.size());
  ASSERT_EQ(e.rows.size(), n.rows.size());
  for (std::size_t i = 0; i < n.rows.size(); ++i) {
    const auto &a = n.rows[i], &b = t.rows[i], &c = e.rows[i];
    ASSERT_EQ(b.size(), 8U);
    ASSERT_EQ(c.size(), 17U);
    EXPECT_EQ(b[0], a[0]);
    EXPECT_EQ(std::stoll(e.raw[i][0]), std::llround(a[0] * 1e9));
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(b[1 + k], a[1 + k]) << "TUM position, row " << i;
      EXPECT_EQ(c[1 + k], a[1 + k]) << "EuRoC position, row " << i;
      EXPECT_EQ(c[8 + k], a[4 + k]) << "EuRoC velocity, row " << i;
    }
    EXPECT_EQ(b[4], a[8]);  // TUM x y z w
    EXPECT_EQ(b[5], a[9]);
    EXPECT_EQ(b[6], a[10]);
    EXPECT_EQ(b[7], a[7]);
    for (int k = 0; k < 4; ++k) EXPECT_EQ(c[4 + k], a[7 + k]);  // EuRoC w x y z
    for (int k = 11; k < 17; ++k) EXPECT_LT(std::fabs(c[k]), 1e-3) << "an error-free sensor's bias";
  }
  // The move: 1 m east, at rest again; heading 60° (qz = sin 30° in TUM's seventh field).
  const auto& end = t.rows.back();
  EXPECT_NEAR(end[1], 1.0, 0.01);
  EXPECT_NEAR(end[2], 0.0, 0.01);
  EXPECT_NEAR(end[3], 0.0, 0.01);
  EXPECT_NEAR(end[6], 0.5, kQuatTol);
  EXPECT_NEAR(end[7], std::sqrt(3.0) / 2.0, kQuatTol);
  EXPECT_NEAR(e.rows.back()[8], 0.0, 0.01);  // m/s, at rest
}

TEST_F(TrajectoryCli, RefusesAnUnknownFormat) {
  const auto r =
      imulab("filter --in " + quote(log_) + " --trajectory-format kitti --out " + quote(dir_.file("x.txt")));
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.out.find("--trajectory-format"), std::string::npos) << r.out;
}

}  // namespace
