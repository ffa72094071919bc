// End to end through the real binary: `imulab eval` on the BROAD subset against the peers' figures
// `imulab filter`, `imulab estimators`, the grid search and the errors users see.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <numbers>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "imulab/analysis/evaluation.hpp"
#include "imulab/core/quaternion.hpp"
#include "imulab/io/csv_log.hpp"
#include "run_imulab.hpp"
#include "shared_data.hpp"

namespace imulab::test {
namespace {

struct Timed {
  test::Run run;
  double seconds = 0.0;
};

Timed timed(const std::string& args) {
  const auto t0 = std::chrono::steady_clock::now();
  test::Run r = imulab(args, false);
  return {r, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()};
}

// Mean inclination RMSE (deg) over the 22 trials of `imulab eval --json`, NaN if the data are absent
// (the caller skips then). The figures are printed for the closing notes.
double broad_mean(const std::string& estimator_args) {
  const Timed t = timed("eval --json --dataset " + quote(broad_dir()) + " " + estimator_args);
  EXPECT_EQ(t.run.status, 0) << t.run.out;
  if (t.run.status != 0) return std::nan("");
  const auto j = nlohmann::json::parse(t.run.out);
  EXPECT_EQ(j["trials"].size(), 22U);
  const double mean = j["mean"]["inclination_deg"].get<double>();
  std::cout << "[ figures  ] " << estimator_args << ": mean inclination " << mean << " deg, heading "
            << j["mean"]["heading_deg"] << ", total " << j["mean"]["total_deg"] << " (" << t.seconds
            << " s)\n";
  // The issue asks for ≤ 2 s per estimator in release; this bound only catches gross regressions on a
  // shared machine (the measured figure is printed above and in docs/estimators.md).
  EXPECT_LT(t.seconds, 30.0);
  return mean;
}

// Against the figure a peer measured with its own code on the same 22 trials.
void expect_broad_mean(const std::string& estimator_args, double expected_deg, double tol_deg) {
  IMULAB_REQUIRE_FILE(broad_trial("02_undisturbed_slow_rotation_B"));
  EXPECT_NEAR(broad_mean(estimator_args), expected_deg, tol_deg) << estimator_args;
}

TEST(EvalBroad, MadgwickBeta003MatchesThePeer) {
  expect_broad_mean("--estimator madgwick --param beta=0.03", 1.743, 0.05);
}
TEST(EvalBroad, MahonyKp03Ki0MatchesThePeer) {
  expect_broad_mean("--estimator mahony --param kp=0.3 --param ki=0", 2.512, 0.05);
}
// Pure integration accumulates the gyro bias: the figure depends on every rounding of the integration
// scheme over ~10⁵ steps, so a wider tolerance (±0.2°, 1 %) is stated for it.
TEST(EvalBroad, GyroIntegrationMatchesThePeer) { expect_broad_mean("--estimator gyro", 22.23, 0.2); }

// The published real-time leader on these 22 trials, measured with its own code: VQF at its
// defaults 0.647°, OfflineVQF 0.497°. imulab's default estimator at its defaults must beat VQF, and
// the offline smoother the real-time filter. The smoother ties OfflineVQF (a paired per-trial
// comparison finds no difference either way): it must stay within 1 % of OfflineVQF's mean.
constexpr double kVqfDeg = 0.647;
constexpr double kOfflineVqfDeg = 0.497;

TEST(EvalBroad, DefaultEstimatorBeatsVqfAndTheSmootherBeatsIt) {
  IMULAB_REQUIRE_FILE(broad_trial("02_undisturbed_slow_rotation_B"));
  const double eskf = broad_mean("");  // no --estimator: the default
  EXPECT_LT(eskf, 0.9 * kVqfDeg);      // the issue's 0.58°: 10 % better than VQF
  const double offline = broad_mean("--estimator offline");
  EXPECT_LT(offline, 1.01 * kOfflineVqfDeg);
  EXPECT_LT(offline, eskf);
}

// The IMU of BROAD lags its optical reference by about 2 ms (the error falls when the estimate is
// compared with the reference shifted by 0.6 samples, in every trial). With that delay compensated
// (latency = 0.002 s, the output turned on by the last rate), both land past their VQF counterparts by
// the issue's margins: real-time ≤ 0.58°, offline ≤ 0.45°.
TEST(EvalBroad, WithTheSensorDelayCompensatedBothBeatTheTargets) {
  IMULAB_REQUIRE_FILE(broad_trial("02_undisturbed_slow_rotation_B"));
  EXPECT_LT(broad_mean("--estimator eskf --param latency=0.002"), 0.58);
  EXPECT_LT(broad_mean("--estimator offline --param latency=0.002"), std::min(0.45, kOfflineVqfDeg));
}

TEST(EvalCli, MissingOrEmptyDatasetIsAClearError) {
  TempDir dir;
  const test::Run missing = imulab("eval --dataset " + quote(dir.file("nope")));
  EXPECT_NE(missing.status, 0);
  EXPECT_NE(missing.out.find("no such directory"), std::string::npos) << missing.out;
  const test::Run empty = imulab("eval --dataset " + quote(dir.path().string()));
  EXPECT_NE(empty.status, 0);
  EXPECT_NE(empty.out.find("no BROAD-layout HDF5 files"), std::string::npos) << empty.out;
}

TEST(EvalCli, BadEstimatorOrParameterIsAClearError) {
  TempDir dir;
  const test::Run unknown = imulab("eval --dataset " + quote(dir.path().string()) + " --estimator kalmann");
  EXPECT_NE(unknown.status, 0);
  EXPECT_NE(unknown.out.find("unknown estimator 'kalmann'"), std::string::npos) << unknown.out;
  const test::Run range =
      imulab("eval --dataset " + quote(dir.path().string()) + " --estimator mahony --param kp=-1");
  EXPECT_NE(range.status, 0);
  EXPECT_NE(range.out.find("kp = -1 is outside the valid range"), std::string::npos) << range.out;
}

// Two simulated recordings in BROAD layout: the grid search picks the best of the values and the
// whole run works without movement flags (every sample counts).
TEST(EvalCli, TuneFindsTheBestOfTheGrid) {
  TempDir dir;
  for (const char* s : {"static-tilt --roll 40", "random-motion --duration 10"}) {
    const std::string out = dir.file(std::string(s).substr(0, 6) + ".hdf5");
    ASSERT_EQ(imulab(std::string("simulate --model ideal --scenario ") + s + " --out " + quote(out)).status,
              0);
  }
  const test::Run r = imulab("eval --json --dataset " + quote(dir.path().string()) +
                                 " --estimator madgwick --tune beta=0,0.05,0.5 --tune init_from_acc=0,1",
                             false);
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["trials"].size(), 2U);
  EXPECT_EQ(j["tune"]["grid"].size(), 6U);
  double best = 1e9;
  for (const auto& g : j["tune"]["grid"]) best = std::min(best, g["mean"]["inclination_deg"].get<double>());
  EXPECT_DOUBLE_EQ(j["mean"]["inclination_deg"].get<double>(), best);
  EXPECT_EQ(j["params"]["init_from_acc"].get<double>(), 1.0);  // starting from the tilt beats identity
  const test::Run text =
      imulab("eval --dataset " + quote(dir.path().string()) + " --estimator mahony --tune kp=0.5,2");
  EXPECT_EQ(text.status, 0) << text.out;
  EXPECT_NE(text.out.find("<- best"), std::string::npos) << text.out;
}

// `--paired` compares with a saved result trial by trial: the differences are this run's figures
// less the saved ones (both read back from the JSON), a result against itself differs by 0 with a
// point interval, and a file that is no eval result is named with what is wrong in it.
TEST(EvalCli, PairedComparesWithASavedResultTrialByTrial) {
  TempDir dir, data;
  for (const char* s : {"static-tilt --roll 40", "random-motion --duration 10"}) {
    const std::string out = data.file(std::string(s).substr(0, 6) + ".hdf5");
    ASSERT_EQ(imulab(std::string("simulate --model mpu6050 --scenario ") + s + " --out " + quote(out)).status,
              0);
  }
  const std::string ds = " --dataset " + quote(data.path().string());
  const test::Run saved = imulab("eval --json --estimator madgwick" + ds, false);
  ASSERT_EQ(saved.status, 0) << saved.out;
  const std::string saved_file = dir.file("madgwick.json");
  std::ofstream(saved_file) << saved.out;
  const auto js = nlohmann::json::parse(saved.out);

  const test::Run r = imulab("eval --json --estimator mahony --paired " + quote(saved_file) + ds, false);
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  const auto& p = j["paired"];
  EXPECT_EQ(p["n"], 2U);
  EXPECT_EQ(p["other_estimator"], "madgwick");
  double sum = 0.0;
  for (const auto& [name, t] : j["trials"].items()) {
    const double d = t["inclination_deg"].get<double>() - js["trials"][name]["inclination_deg"].get<double>();
    EXPECT_DOUBLE_EQ(p["trials"][name].get<double>(), d) << name;
    sum += d;
  }
  EXPECT_DOUBLE_EQ(p["mean_diff"].get<double>(), sum / 2.0);
  EXPECT_LE(p["ci95"][0].get<double>(), p["mean_diff"].get<double>());
  EXPECT_GE(p["ci95"][1].get<double>(), p["mean_diff"].get<double>());

  const test::Run self = imulab("eval --estimator madgwick --paired " + quote(saved_file) + ds);
  ASSERT_EQ(self.status, 0) << self.out;
  EXPECT_NE(self.out.find("mean difference +0.0000 (sd 0.0000), bootstrap 95 % interval [+0.0000, +0.0000]"),
            std::string::npos)
      << self.out;
  EXPECT_NE(self.out.find("no difference shown"), std::string::npos) << self.out;

  const std::string bad = dir.file("bad.json");
  std::ofstream(bad) << R"({"trials": {"random": {"inclination_deg": "small"}}})";
  const test::Run e = imulab("eval --estimator madgwick --paired " + quote(bad) + ds);
  EXPECT_NE(e.status, 0);
  EXPECT_NE(e.out.find("trials.random.inclination_deg is \"small\": expected a number"), std::string::npos)
      << e.out;
  std::ofstream(bad) << "[1, 2";
  const test::Run t = imulab("eval --estimator madgwick --paired " + quote(bad) + ds);
  EXPECT_NE(t.status, 0);
  EXPECT_NE(t.out.find("not JSON"), std::string::npos) << t.out;
}

// A trial whose reference is no unit quaternion (all zero, or scaled) cannot score an estimate: it
// is named and left out, and the mean is the valid trials'. Without the check the zero reference
// made every error NaN and the mean NaN (null in JSON), exit 0.
TEST(EvalCli, ATrialWhoseReferenceIsNoUnitQuaternionIsSkippedAndNamed) {
  TempDir dir;
  const std::string csv = dir.file("tilt.csv");
  ASSERT_EQ(imulab("simulate --model ideal --scenario static-tilt --roll 20 --duration 5 --out " + quote(csv))
                .status,
            0);
  ASSERT_EQ(imulab("convert " + quote(csv) + " " + quote(dir.file("a_good.hdf5"))).status, 0);
  for (const auto& [name, scale] : {std::pair{"b_zero", 0.0}, std::pair{"c_double", 2.0}}) {
    host::Recording rec = host::read_csv(csv);
    ASSERT_TRUE(rec.has_truth());
    for (auto& q : rec.truth_q_earth_sensor) q = {scale * q.w, scale * q.x, scale * q.y, scale * q.z};
    const std::string bad_csv = dir.file(std::string(name) + ".csv");
    host::write_csv(bad_csv, rec);
    ASSERT_EQ(imulab("convert " + quote(bad_csv) + " " + quote(dir.file(std::string(name) + ".hdf5"))).status,
              0);
  }
  const test::Run r =
      imulab("eval --json --dataset " + quote(dir.path().string()) + " --estimator madgwick", false);
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["trials"].size(), 1U);
  ASSERT_TRUE(j["mean"]["inclination_deg"].is_number()) << j.dump();
  EXPECT_EQ(j["mean"]["inclination_deg"], j["trials"]["a_good"]["inclination_deg"]);
  ASSERT_EQ(j["skipped"].size(), 2U) << j.dump();
  EXPECT_NE(j["skipped"]["b_zero"].get<std::string>().find("norm 0"), std::string::npos) << j.dump();
  EXPECT_NE(j["skipped"]["c_double"].get<std::string>().find("norm 2"), std::string::npos) << j.dump();
  // Nothing left to evaluate is an error, with each file's reason on stderr.
  std::filesystem::remove(dir.file("a_good.hdf5"));
  const test::Run none = imulab("eval --dataset " + quote(dir.path().string()));
  EXPECT_NE(none.status, 0);
  EXPECT_NE(none.out.find("b_zero.hdf5: skipped: reference sample 0 has norm 0"), std::string::npos)
      << none.out;
}

TEST(FilterCli, WritesTheOrientationCsv) {
  TempDir dir;
  const std::string log = dir.file("tilt.csv"), out = dir.file("orient.csv");
  ASSERT_EQ(imulab("simulate --scenario static-tilt --roll 30 --pitch 10 --model ideal --duration 20 --out " +
                   quote(log))
                .status,
            0);
  const test::Run r =
      imulab("filter --in " + quote(log) + " --estimator mahony --param kp=2 --out " + quote(out));
  ASSERT_EQ(r.status, 0) << r.out;
  std::ifstream f(out);
  std::string header, line, last;
  std::getline(f, header);
  EXPECT_EQ(header, "time_s,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg");
  std::size_t rows = 0;
  while (std::getline(f, line)) {
    last = line;
    ++rows;
  }
  EXPECT_GT(rows, 3000U);
  std::stringstream ss(last);
  std::string cell;
  std::vector<double> v;
  while (std::getline(ss, cell, ',')) v.push_back(std::stod(cell));
  ASSERT_EQ(v.size(), 8U);
  EXPECT_NEAR(v[5], 30.0, 0.1);  // roll
  EXPECT_NEAR(v[6], 10.0, 0.1);  // pitch
  const test::Run bad =
      imulab("filter --in " + quote(log) + " --estimator madgwick --param beta=x --out " + quote(out));
  EXPECT_NE(bad.status, 0);
  EXPECT_NE(bad.out.find("not a number"), std::string::npos) << bad.out;
}

// The orientation CSV `filter` writes: the quaternion of every row.
std::vector<Quatd> read_orientation_csv(const std::string& path) {
  std::ifstream f(path);
  std::string line;
  std::getline(f, line);  // header
  std::vector<Quatd> q;
  while (std::getline(f, line)) {
    std::stringstream ss(line);
    std::string cell;
    std::vector<double> v;
    while (std::getline(ss, cell, ',')) v.push_back(std::stod(cell));
    if (v.size() >= 5) q.push_back({v[1], v[2], v[3], v[4]});
  }
  return q;
}

double rms_inclination_deg(const std::vector<Quatd>& est, const std::vector<Quatd>& ref, std::size_t from) {
  double sum = 0.0;
  std::size_t n = 0;
  for (std::size_t i = from; i < std::min(est.size(), ref.size()); ++i) {
    const double e = host::error_angles(est[i], ref[i]).inclination_rad;
    sum += e * e;
    ++n;
  }
  return std::sqrt(sum / double(n)) * 180.0 / std::numbers::pi;
}

// The MPU6050's DLPF delays what it reports (register map 4.3: the gyroscope by 4.8 ms at DLPF_CFG 3),
// so a causal filter's output lags the motion by that much. The simulator's log says the filter was
// applied; `filter` takes the delay from it as eskf's `latency`. Expected from the truth alone: the lag
// error is the inclination between the true orientation and the true orientation 4.8 ms earlier; it
// adds to the filter's own error (independent of it) as √(lag² + own²).
TEST(FilterCli, CompensatesTheDlpfDelayTheLogStates) {
  TempDir dir;
  const std::string log = dir.file("dlpf3.csv"), on = dir.file("on.csv"), off = dir.file("off.csv");
  ASSERT_EQ(
      imulab("simulate --scenario random-motion --model mpu6050-calibrated --dlpf 3 --rate 200 --seed 3 "
             "--duration 30 --out " +
             quote(log))
          .status,
      0);
  const test::Run r = imulab("filter --in " + quote(log) + " --out " + quote(on));
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("latency = 0.0048 s"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("DLPF_CFG 3"), std::string::npos) << r.out;
  const test::Run r0 = imulab("filter --in " + quote(log) + " --param latency=0 --out " + quote(off));
  ASSERT_EQ(r0.status, 0) << r0.out;
  EXPECT_EQ(r0.out.find("latency ="), std::string::npos) << "a latency the user gives is kept: " << r0.out;

  const auto rec = host::read_csv(log);
  ASSERT_TRUE(rec.has_truth());
  const auto& truth = rec.truth_q_earth_sensor;
  const auto q_on = read_orientation_csv(on), q_off = read_orientation_csv(off);
  ASSERT_EQ(q_on.size(), truth.size());
  ASSERT_EQ(q_off.size(), truth.size());
  const std::size_t from = 5 * 200;  // after the start-up transient
  const double delay_s = 0.0048, dt = 1.0 / 200.0;
  const double back = delay_s / dt;  // q_true(t − 4.8 ms): 0.96 of a step back
  std::vector<Quatd> delayed(truth.size(), truth.front());
  for (std::size_t i = 1; i < truth.size(); ++i) delayed[i] = slerp(truth[i - 1], truth[i], 1.0 - back);
  const double lag = rms_inclination_deg(delayed, truth, from);
  const double with = rms_inclination_deg(q_on, truth, from),
               without = rms_inclination_deg(q_off, truth, from);
  std::cout << "[ figures  ] DLPF 3 random motion: inclination RMSE " << without << " deg uncompensated, "
            << with << " deg compensated; the truth's own lag over 4.8 ms " << lag << " deg\n";
  EXPECT_GT(lag, 0.2);  // the motion turns fast enough for the test to mean something
  EXPECT_NEAR(without, std::hypot(lag, with), 0.25 * without);
  EXPECT_LT(with, 0.4 * without);
}

TEST(EstimatorsCli, ListsEveryEstimatorWithParameters) {
  const test::Run text = imulab("estimators");
  ASSERT_EQ(text.status, 0) << text.out;
  for (const char* s : {"madgwick", "mahony", "complementary", "gyro", "beta", "rad/s", "tau_s", "(default)"})
    EXPECT_NE(text.out.find(s), std::string::npos) << s;
  const test::Run js = imulab("estimators --json", false);
  ASSERT_EQ(js.status, 0);
  const auto j = nlohmann::json::parse(js.out);
  EXPECT_EQ(j["default"], "eskf");
  bool found = false;
  for (const auto& e : j["estimators"])
    if (e["name"] == "mahony") {
      found = true;
      EXPECT_EQ(e["params"][0]["name"], "kp");
      EXPECT_EQ(e["params"][0]["default"].get<double>(), 0.5);
      EXPECT_FALSE(e["params"][0]["meaning"].get<std::string>().empty());
    }
  EXPECT_TRUE(found);
}

// README's table of estimator parameters is the registry's: every estimator, parameter, default and
// unit appears as a row `| `name` | `param` | default | unit |`.
TEST(EstimatorsCli, ReadmeTableListsEveryParameterWithItsDefaultAndUnit) {
  std::ifstream in(std::string(imulab::test::source_dir()) + "/README.md");
  ASSERT_TRUE(in) << "README.md not found";
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string readme = ss.str();
  const test::Run js = imulab("estimators --json", false);
  ASSERT_EQ(js.status, 0);
  const auto j = nlohmann::json::parse(js.out);
  for (const auto& e : j["estimators"]) {
    const std::string name = e["name"];
    if (e["params"].empty()) {
      EXPECT_NE(readme.find("| `" + name + "` | — |"), std::string::npos) << name;
      continue;
    }
    for (const auto& p : e["params"]) {
      const std::string row = fmt::format("| `{}` | `{}` | {:g} | {} |", name, p["name"].get<std::string>(),
                                          p["default"].get<double>(), p["unit"].get<std::string>());
      EXPECT_NE(readme.find(row), std::string::npos) << "README.md lacks the row " << row;
    }
  }
}

// docs/estimators.md's parameter table, which adds references and derivations to the registry's
// one-line meanings, is checked against the registry too: every row names a parameter the estimator
// has, with its default, and no parameter is missing. (A renamed parameter left a stale row behind.)
TEST(EstimatorsCli, TheDocsParameterTableIsTheRegistrys) {
  std::ifstream in(std::string(imulab::test::source_dir()) + "/docs/estimators.md");
  ASSERT_TRUE(in) << "docs/estimators.md not found";
  const test::Run js = imulab("estimators --json", false);
  ASSERT_EQ(js.status, 0);
  const auto j = nlohmann::json::parse(js.out);
  std::map<std::pair<std::string, std::string>, double> registry;
  for (const auto& e : j["estimators"])
    for (const auto& p : e["params"]) registry[{e["name"], p["name"]}] = p["default"].get<double>();
  std::set<std::pair<std::string, std::string>> documented;
  std::string line;
  std::size_t rows = 0;
  while (std::getline(in, line)) {
    // | `estimator` | `parameter` | default | unit | meaning |
    if (!line.starts_with("| `")) continue;
    std::vector<std::string> cells;
    std::stringstream ss(line.substr(1));
    for (std::string c; std::getline(ss, c, '|');) {
      const auto first = c.find_first_not_of(' ');
      cells.push_back(first == std::string::npos ? "" : c.substr(first));
    }
    if (cells.size() < 3 || !cells[1].starts_with('`')) continue;  // "—" (none) or "(as `eskf`)"
    const auto name = [](std::string c) { return c.substr(1, c.find('`', 1) - 1); };
    const std::pair<std::string, std::string> key{name(cells[0]), name(cells[1])};
    ++rows;
    documented.insert(key);
    const auto it = registry.find(key);
    if (it == registry.end()) {
      ADD_FAILURE() << "docs/estimators.md lists " << key.first << "." << key.second
                    << ", which it does not have";
      continue;
    }
    EXPECT_NEAR(std::stod(cells[2]), it->second, 1e-12 * std::max(1.0, std::fabs(it->second)))
        << key.first << "." << key.second << ": the docs say " << cells[2];
  }
  EXPECT_GT(rows, 40U) << "the table was not found";
  for (const auto& [key, value] : registry) {
    if (key.first == "offline") continue;  // one row says it has eskf's parameters
    EXPECT_TRUE(documented.count(key)) << "docs/estimators.md lacks " << key.first << "." << key.second;
  }
}

}  // namespace
}  // namespace imulab::test
