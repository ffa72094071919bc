// imulab filter --in LOG --estimator NAME [--param KEY=VALUE ...] [--mag] --out ORIENT.csv — one estimator
// over a recording, the orientation per sample (time_s,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg, or a TUM or
// EuRoC trajectory with --trajectory-format, or geometry_msgs/msg/QuaternionStamped in an MCAP file
// when ORIENT ends in .mcap).
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "commands.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/estimators/sensor_delay.hpp"
#include "imulab/estimators/sensor_range.hpp"
#include "imulab/io/output_file.hpp"
#include "imulab/io/trajectory.hpp"
#include "imulab/pipeline/sinks.hpp"
#include "imulab/pipeline/source.hpp"
#include "imulab/pipeline/stages.hpp"

namespace imulab::app {
namespace {

struct FilterArgs {
  std::string in;
  std::string out;
  std::string estimator{host::kDefaultEstimator};
  std::vector<std::string> params;
  std::string precision = "double";
  std::string trajectory_format = "csv";
  std::string compression = "zstd";
  bool mag = false;  // 9-D: the estimator gets the magnetometer readings
  InputOptions input;
};

host::Precision parse_precision(const std::string& p) {
  return p == "float" ? host::Precision::Float : host::Precision::Double;
}

}  // namespace

void add_filter_command(CLI::App& app) {
  auto args = std::make_shared<FilterArgs>();
  auto* cmd = app.add_subcommand(
      "filter", "Run an orientation estimator over a recording and write time_s,qw,qx,qy,qz,roll/pitch/yaw");
  cmd->add_option("--in", args->in, "Recording (imulab CSV, other CSV, BROAD HDF5, MCAP, .db3)")->required();
  cmd->add_option(
         "--out", args->out,
         "Orientation to write: a CSV, or an MCAP file (.mcap: geometry_msgs/msg/QuaternionStamped on "
         "/imulab/orientation, for Foxglove and PlotJuggler)")
      ->required();
  cmd->add_option("--estimator", args->estimator,
                  fmt::format("Estimator (see `imulab estimators`; default {})", host::kDefaultEstimator));
  cmd->add_option("--param", args->params, "Estimator parameter KEY=VALUE (repeatable)");
  cmd->add_option("--precision", args->precision, "Arithmetic of the estimator: double or float")
      ->check(CLI::IsMember({"double", "float"}));
  cmd->add_flag("--mag", args->mag,
                "9-D: give the estimator the recording's magnetometer readings; without, it runs on gyro "
                "and accelerometer alone");
  add_trajectory_format_option(*cmd, args->trajectory_format, "orientation only: positions and velocities 0");
  const CLI::Option* compression = add_mcap_compression_option(*cmd, args->compression);
  args->input.add_to(*cmd);
  cmd->callback([args, compression] {
    check_mcap_compression(*compression, args->out);
    host::check_output_path(args->out, {args->in, args->input.calibration});
    const auto params = host::parse_param_assignments(args->params);
    const auto precision = parse_precision(args->precision);
    const auto format = host::parse_trajectory_format(args->trajectory_format);
    const bool mcap = std::filesystem::path(args->out).extension() == ".mcap";
    if (mcap && format != host::TrajectoryFormat::Csv)
      throw std::invalid_argument("--out " + args->out + " is an MCAP file: --trajectory-format " +
                                  args->trajectory_format + " does not apply to it");
    auto est = host::make_estimator(args->estimator, params, precision);  // a bad name or value fails first
    // The one road: the log streamed in chunks → calibration → the estimator → the orientation CSV.
    host::LogFileSource source(args->in, args->input.csv());
    if (args->mag && !source.has_mag())
      throw std::invalid_argument(fmt::format("--mag: {} has no magnetometer readings", args->in));
    host::Stages stages(source);
    stages.set_correction(args->input.correction());
    stages.set_magnetometer(args->mag);
    host::Metadata meta = source.metadata();
    host::annotate_correction(meta, stages.correction().get(), args->in);  // refuses calibrating twice
    std::string note, declination_note;
    const auto from_log = host::with_stated_declination(
        args->estimator, host::with_sensor_delay(args->estimator, params, meta, &note), meta,
        &declination_note);
    for (const std::string* n : {&note, &declination_note})
      if (!n->empty()) std::fprintf(stderr, "imulab filter: %s\n", n->c_str());
    if (!note.empty() || !declination_note.empty())
      est = host::make_estimator(args->estimator, from_log, precision);
    const std::string range_note = host::apply_sensor_range(*est, host::sensor_range(meta),
                                                            host::follows_acc_range(args->estimator, params));
    if (!range_note.empty()) std::fprintf(stderr, "imulab filter: %s\n", range_note.c_str());
    std::unique_ptr<host::SampleSink> out;
    if (mcap) {
      // A bag's samples keep their absolute stamps (an integer: ns since the epoch need 61 bits).
      const auto origin = meta.get("ros_time_origin_ns");
      out = std::make_unique<host::OrientationMcapSink>(args->out, 0, origin ? std::stoll(*origin) : 0,
                                                        args->compression);
    } else {
      out = std::make_unique<host::OrientationCsvSink>(args->out, 0, format);
    }
    host::AnyEstimator* estimators[] = {est.get()};
    host::SampleSink* sinks[] = {out.get()};
    const auto counters = host::run_to_end(source, stages, estimators, sinks);
    warn_correction(args->input.calibration, counters.calibration);
    const auto d = est->diagnostics();
    const std::uint64_t skipped = d.skipped_nonfinite + d.skipped_dt + d.skipped_range;
    if (skipped > 0)
      std::fprintf(
          stderr,
          "imulab filter: %llu samples skipped (%llu NaN/Inf, %llu bad dt, %llu beyond the sensor's "
          "range)\n",
          static_cast<unsigned long long>(skipped), static_cast<unsigned long long>(d.skipped_nonfinite),
          static_cast<unsigned long long>(d.skipped_dt), static_cast<unsigned long long>(d.skipped_range));
  });
}

}  // namespace imulab::app
