// imulab simulate — a simulated MPU6050 run (motion scenario + chip error model) written as a raw log
// with the truth beside the measurements (docs/simulator.md).
#include <array>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

#include "commands.hpp"
#include "imulab/host/csv_log.hpp"
#include "imulab/host/log_io.hpp"
#include "imulab/host/progress.hpp"
#include "imulab/host/sim/simulator.hpp"

namespace imulab::app {
namespace {

struct SimulateArgs {
  std::string scenario;
  std::optional<double> roll, pitch, yaw, duration, height;
  double rate_hz = 200.0;
  std::string model = "mpu6050";
  std::uint64_t seed = 1;
  int accel_range_g = 2;
  int gyro_range_dps = 250;
  int dlpf = 0;
  bool earth_rate = false;
  std::optional<double> latitude;
  int chips = 1;
  bool show_model = false;
  std::string out;
};

bool is_file_name(const std::string& s) {
  return s.ends_with(".json") || s.find('/') != std::string::npos || std::filesystem::is_regular_file(s);
}

host::sim::SensorModel load_model(const std::string& name) {
  if (!is_file_name(name)) return host::sim::named_model(name);
  std::ifstream in(name, std::ios::binary);
  if (!in) throw host::InputError({name, 0, 0, "", ""}, "cannot open the model file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return host::sim::parse_model_json(ss.str(), name);
}

void run(const SimulateArgs& a) {
  host::sim::Scenario scenario;
  const host::sim::ScenarioOptions opts{a.roll, a.pitch, a.yaw, a.duration, a.height};
  if (is_file_name(a.scenario)) {
    if (a.roll || a.pitch || a.yaw || a.duration || a.height)
      throw std::invalid_argument(
          "--roll/--pitch/--yaw/--duration/--height apply to the ready scenarios only; "
          "a scenario file says everything itself");
    scenario = host::sim::load_scenario_file(a.scenario);
  } else {
    scenario = host::sim::builtin_scenario(a.scenario, opts);
  }
  const host::sim::SensorModel model = load_model(a.model);
  if (a.show_model) {
    fmt::print("{}\n", host::sim::model_to_json(model));
    if (a.out.empty()) return;
  }
  if (a.out.empty()) throw std::invalid_argument("--out LOG.csv|LOG.hdf5 is required");
  host::format_for_output(a.out);  // refuses an unknown extension before the work is done

  host::sim::SimConfig cfg;
  cfg.rate_hz = a.rate_hz;
  cfg.seed = a.seed;
  cfg.dlpf_cfg = a.dlpf;
  for (auto r : mpu6050::kAccelRanges)
    if (mpu6050::full_scale_g(r) == a.accel_range_g) cfg.accel_range = r;
  for (auto r : mpu6050::kGyroRanges)
    if (mpu6050::full_scale_dps(r) == a.gyro_range_dps) cfg.gyro_range = r;
  if (a.earth_rate) cfg.earth_rate = true;
  cfg.latitude_deg = a.latitude;
  cfg.chips = a.chips;

  std::size_t rows = 0;
  double last_time_s = 0.0;
  if (host::format_for_output(a.out) == host::LogFormat::Csv) {
    // Streamed sample by sample: memory stays flat however long the run.
    host::sim::RedundantSimulator sim(scenario, model, cfg);
    host::Progress progress("simulating " + scenario.name, sim.total_ticks());
    const auto& names = host::sim::sim_extra_column_names();
    host::CsvLogWriter::Layout layout;
    layout.truth_q = layout.truth_pos = true;
    layout.extra_columns.assign(names.begin(), names.end());
    host::CsvLogWriter writer(a.out, sim.metadata(), layout, std::chrono::milliseconds(500));
    std::array<double, host::sim::kSimExtraColumns> extra{};
    while (auto s = sim.next()) {
      host::sim::sim_extra_values(*s, extra);
      writer.append_with_truth(s->measured, {s->true_q_earth_sensor, s->true_pos_earth_m}, extra);
      last_time_s = s->measured.time_s;
      if ((++rows & 0x3FFFU) == 0) progress.update(sim.ticks_done());
    }
    writer.close();
    progress.finish();
  } else {
    host::Progress progress("simulating " + scenario.name);
    const host::Recording rec = host::sim::simulate(scenario, model, cfg);
    progress.finish();
    host::save_recording(a.out, rec);
    rows = rec.size();
    last_time_s = rec.samples.empty() ? 0.0 : rec.samples.back().time_s;
  }
  fmt::print("wrote {} samples ({:.3f} s at {} Hz, model {}, seed {}) to {}\n", rows, last_time_s, a.rate_hz,
             model.name, a.seed, a.out);
}

}  // namespace

void add_simulate_command(CLI::App& app) {
  auto a = std::make_shared<SimulateArgs>();
  auto* cmd = app.add_subcommand(
      "simulate",
      "Simulate an MPU6050 (motion scenario + the chip's error model) and write a raw log with the ground "
      "truth as extra columns (see docs/simulator.md)");
  cmd->add_option(
         "--scenario", a->scenario,
         "static-tilt, constant-rate, cooling, six-position, multi-position, drop, random-motion, walk, "
         "or a FILE.json")
      ->required();
  cmd->add_option("--roll", a->roll,
                  "Roll of the pose, deg (static-tilt, constant-rate, cooling, drop, "
                  "random-motion)");
  cmd->add_option("--pitch", a->pitch, "Pitch of the pose, deg");
  cmd->add_option("--yaw", a->yaw, "Yaw of the pose, deg");
  cmd->add_option("--duration", a->duration,
                  "Duration, s (static-tilt 10, constant-rate 45, cooling 2400, random-motion 60 of motion; "
                  "six-/multi-position: hold per pose, 5 / 3)");
  cmd->add_option("--height", a->height, "Drop height, m (drop; default 1)");
  cmd->add_option("--rate", a->rate_hz, "Output data rate, Hz")
      ->capture_default_str()
      ->check(CLI::Range(1.0, 1e5));
  cmd->add_option("--model", a->model,
                  "Error model: ideal, mpu6050, thesis-unit, mpu6050-calibrated, tactical, or a FILE.json")
      ->capture_default_str();
  cmd->add_option("--seed", a->seed, "Seed: draws the chip (same seed, same chip) and the noise")
      ->capture_default_str();
  cmd->add_option("--accel-range", a->accel_range_g, "Accelerometer full scale, g")
      ->capture_default_str()
      ->check(CLI::IsMember({2, 4, 8, 16}));
  cmd->add_option("--gyro-range", a->gyro_range_dps, "Gyroscope full scale, deg/s")
      ->capture_default_str()
      ->check(CLI::IsMember({250, 500, 1000, 2000}));
  cmd->add_option("--dlpf", a->dlpf, "DLPF_CFG 0..6 (applied when its bandwidth is below Nyquist)")
      ->capture_default_str()
      ->check(CLI::Range(0, 6));
  cmd->add_option("--chips", a->chips,
                  "Redundant chips on the board, fused by their mean into one stream (noise / √N)")
      ->capture_default_str()
      ->check(CLI::Range(1, 64));
  cmd->add_flag("--earth-rate", a->earth_rate, "Add the earth's rotation to the gyro (needs --latitude)");
  cmd->add_option("--latitude", a->latitude, "Latitude, deg: WGS84 normal gravity and the earth rate")
      ->check(CLI::Range(-90.0, 90.0));
  cmd->add_flag("--show-model", a->show_model, "Print the error model's parameters as JSON");
  cmd->add_option("--out", a->out, "Output log: .csv or .hdf5");
  cmd->callback([a] { run(*a); });
}

}  // namespace imulab::app
