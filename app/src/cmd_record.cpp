// imulab record — a live device (serial port, Bluetooth rfcomm, or the simulated board's pty) to a raw
// log, with the link's counters in the log's metadata, a live status line, clean Ctrl-C and a file that
// survives a crash up to its last fraction of a second.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "commands.hpp"
#include "imulab/io/calibration_file.hpp"
#include "imulab/io/output_file.hpp"
#include "imulab/live/live_source.hpp"
#include "imulab/live/serial_source.hpp"
#include "imulab/pipeline/sinks.hpp"
#include "imulab/pipeline/stages.hpp"

namespace imulab::app {
namespace {

struct RecordArgs {
  std::string port;
  unsigned baud = 115200;
  std::optional<double> duration;
  std::string out;
  std::string mode = "auto";
  std::string dialect;
  std::string columns;
  std::string acc_unit, gyr_unit, temp_unit, time_unit;
  std::optional<int> accel_range_g;
  std::optional<int> gyro_range_dps;
  double wait_s = 5.0;
  double reconnect_timeout_s = 30.0;
  bool quiet = false;
  std::string calibration;
};

std::atomic<bool> g_stop{false};
extern "C" void on_record_signal(int /*signal*/) { g_stop.store(true); }

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return b;
}

host::LiveOptions live_options(const RecordArgs& a) {
  host::LiveOptions o;
  o.port = a.port;
  o.baud = a.baud;
  o.mode = a.mode == "binary" ? host::LinkMode::Binary
           : a.mode == "text" ? host::LinkMode::Text
                              : host::LinkMode::Auto;
  host::TextOverrides ov;
  ov.columns = a.columns;
  ov.acc_unit = a.acc_unit;
  ov.gyr_unit = a.gyr_unit;
  ov.temp_unit = a.temp_unit;
  ov.time_unit = a.time_unit;
  for (auto r : mpu6050::kAccelRanges)
    if (a.accel_range_g && mpu6050::full_scale_g(r) == *a.accel_range_g) ov.accel_range = r;
  for (auto r : mpu6050::kGyroRanges)
    if (a.gyro_range_dps && mpu6050::full_scale_dps(r) == *a.gyro_range_dps) ov.gyro_range = r;
  o.text = host::live_text_formats(a.dialect, ov);
  return o;
}

// Why a link gave no sample, from what its bytes became: nothing at all, bytes that never made a
// frame or a line (another device, or the baud rate), frames mostly damaged (a noisy link; a wrong
// baud rate makes no frame at all), or frames without the board's info.
std::string why_no_samples(const host::LiveStats& st, int baud) {
  const auto& d = st.decoder;
  if (d.bytes == 0) return "nothing arrived (is the board powered and streaming, on this port?)";
  if (d.frames == 0 && st.text_lines == 0)
    return fmt::format(
        "{} bytes arrived but made neither a frame nor a text line (is the baud rate {} "
        "right, or is another device on this port?)",
        d.bytes, baud);
  if (d.resyncs > d.frames)
    return fmt::format(
        "{} bytes arrived, but {} of their frames were damaged (crc {}, cobs {}, short {}, "
        "length {}) and {} whole: the link corrupts most of what the board sends (a loose "
        "cable, interference, a radio link at its limit), and the board's device info did "
        "not come through",
        d.bytes, d.resyncs, d.crc_errors, d.cobs_errors, d.too_short, d.length_errors, d.frames);
  return fmt::format(
      "{} bytes arrived, {} frames, {} text lines, but no sample (the board's device info "
      "did not arrive, or its lines hold no sample columns)",
      d.bytes, d.frames, st.text_lines);
}

int run(const RecordArgs& a) {
  if (a.duration && !(*a.duration > 0.0)) throw std::invalid_argument("--duration must be > 0 s");
  std::shared_ptr<const host::SampleCorrection> correction;
  host::check_output_path(a.out, {a.calibration, a.port});
  if (!a.calibration.empty())  // refuses a bad file before recording
    correction = std::make_shared<const host::CalibrationCorrection>(host::load_calibration(a.calibration),
                                                                     a.calibration);
  const host::LiveOptions options = live_options(a);
  host::SerialSource src(options);
  std::signal(SIGINT, on_record_signal);
  std::signal(SIGTERM, on_record_signal);
  std::signal(SIGPIPE, SIG_IGN);
  const bool tty = !a.quiet && isatty(STDERR_FILENO) != 0;

  // The first samples tell the mode and, for a binary board, its settings (device info comes first).
  std::vector<host::SourceSample> batch;
  const auto t_open = std::chrono::steady_clock::now();
  while (batch.empty() && !g_stop.load()) {
    src.read(batch, std::chrono::milliseconds(100));
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t_open).count() > a.wait_s &&
        batch.empty()) {
      throw std::runtime_error(fmt::format("{}: no samples within {} s: {}", a.port, a.wait_s,
                                           why_no_samples(src.stats(), a.baud)));
    }
  }
  if (batch.empty()) return 130;

  host::Metadata meta = src.metadata();
  meta.set("recording_started_utc", utc_now());
  if (a.duration) meta.set("recording_duration_requested_s", fmt::format("{}", *a.duration));
  host::annotate_correction(meta, correction.get(), a.port);
  // The one road: the device → calibration → the recorder (the corrected samples).
  host::RecorderSink::Options rec_options;
  rec_options.corrected = true;
  host::CsvLogWriter::Layout& layout = rec_options.layout;
  const bool binary = src.mode() == host::LinkMode::Binary;
  const host::TextLineParser lines(options.text);
  layout.columns.device_time = binary || lines.always_has(host::TextField::Time);
  layout.columns.temperature = binary || lines.always_has(host::TextField::Temp);
  layout.columns.mag = src.has_mag() || (!binary && lines.always_has(host::TextField::MagX));
  layout.live_meta.emplace_back("recording_status", 40);
  for (const auto& [k, v] : src.counter_entries())
    layout.live_meta.emplace_back(k, k == "link_gaps"                       ? 440
                                     : k == "link_frames_dropped_by_reason" ? 120
                                                                            : 24);
  if (!src.stats().device_status) {  // the board's own counters arrive with its first status frame
    for (const char* k : {"device_tx_dropped", "device_i2c_errors", "device_fifo_overflows"})
      layout.live_meta.emplace_back(k, 24);
  }
  if (correction) layout.live_meta.emplace_back("calibration_samples_flagged", 24);
  host::RecorderSink recorder(a.out, meta, rec_options);
  recorder.writer().set_live_meta("recording_status", "recording (a crash leaves this)");
  host::Stages stages(src.nominal_rate_hz(), true);
  stages.set_correction(correction);
  std::vector<host::ProcessedSample> processed;

  bool done = false;
  std::string status = "complete";
  // The counters as the file's rows show them, set before the rows of a batch go to the writer so
  // that every flush holds both (the link also counts the sample that ended a --duration run, which
  // the file does not hold): `rows` samples, and the stages' count of losses in them.
  auto update_meta = [&](std::size_t rows) {
    const auto& c = stages.counters();
    for (const auto& [k, v] : src.counter_entries()) {
      if (k == "link_samples")
        recorder.writer().set_live_meta(k, fmt::format("{}", rows));
      else if (k == "link_samples_lost")
        recorder.writer().set_live_meta(k, fmt::format("{}", c.lost_samples));
      else if (k == "link_sample_gaps")
        recorder.writer().set_live_meta(k, fmt::format("{}", c.sequence_gaps));
      else
        recorder.writer().set_live_meta(k, v);
    }
    if (correction)
      recorder.writer().set_live_meta(
          "calibration_samples_flagged",
          fmt::format("{}", c.calibration.out_of_range + c.calibration.unknown_temperature));
  };
  auto last_line = std::chrono::steady_clock::now();
  std::size_t rows_at_line = 0;
  bool away = false;
  auto lost_since = std::chrono::steady_clock::now();
  while (!done) {
    auto end = batch.end();
    if (a.duration) {
      end = std::find_if(batch.begin(), batch.end(),
                         [&](const host::SourceSample& s) { return s.imu.time_s >= *a.duration; });
      done = end != batch.end();
    }
    processed.clear();
    stages.process(std::span(batch.begin(), end), {}, processed);
    update_meta(recorder.rows() + processed.size());
    recorder.on_samples(processed);
    batch.clear();
    if (done) break;
    if (g_stop.load()) {
      status = "stopped by signal (Ctrl-C)";
      break;
    }
    const auto now = std::chrono::steady_clock::now();
    if (!src.connected()) {
      if (!away) away = true, lost_since = now;
      if (a.reconnect_timeout_s > 0.0 &&
          std::chrono::duration<double>(now - lost_since).count() > a.reconnect_timeout_s) {
        status = fmt::format("device lost for more than {} s", a.reconnect_timeout_s);
        break;
      }
    } else {
      away = false;
    }
    if (tty && now - last_line >= std::chrono::milliseconds(500)) {
      const double dt = std::chrono::duration<double>(now - last_line).count();
      const auto st = src.stats();
      const std::size_t rows = recorder.rows();
      std::fprintf(
          stderr,
          "\r\033[Krecording %s: %zu samples, %.0f samples/s, lost %llu, CRC errors %llu, reconnects %llu%s",
          a.out.c_str(), rows, double(rows - rows_at_line) / dt,
          static_cast<unsigned long long>(st.samples_lost),
          static_cast<unsigned long long>(st.decoder.crc_errors),
          static_cast<unsigned long long>(st.reconnects), src.connected() ? "" : " (device away)");
      std::fflush(stderr);
      last_line = now;
      rows_at_line = rows;
    }
    src.read(batch, std::chrono::milliseconds(50));
  }
  update_meta(recorder.rows());
  recorder.writer().set_live_meta("recording_status", status);
  recorder.finish();
  src.close();
  if (tty) std::fputs("\r\033[K", stderr);
  const auto st = src.stats();
  fmt::print("recorded {} samples to {} ({}): lost {}, CRC errors {}, frames dropped {}, reconnects {}\n",
             recorder.rows(), a.out, status, stages.counters().lost_samples, st.decoder.crc_errors,
             st.decoder.resyncs, st.reconnects);
  if (correction) warn_correction(a.calibration, stages.counters().calibration);
  return status.starts_with("device lost") ? 3 : 0;
}

}  // namespace

void add_record_command(CLI::App& app) {
  auto a = std::make_shared<RecordArgs>();
  auto* cmd =
      app.add_subcommand("record",
                         "Record a live device (serial port, Bluetooth rfcomm, the simulated board's pty) "
                         "to a raw log; binary imulab frames or a sketch's text lines, detected");
  cmd->add_option("--port", a->port, "Serial device path, e.g. /dev/ttyACM0 (see 'imulab ports')")
      ->required();
  cmd->add_option("--baud", a->baud, "Baud rate")->capture_default_str();
  cmd->add_option("--duration", a->duration,
                  "Seconds to record (by the stream's clock); default: until Ctrl-C");
  cmd->add_option("--out", a->out, "Output raw log (.csv)")->required();
  cmd->add_option("--mode", a->mode,
                  "auto (detect from the bytes), binary (imulab frames), text (sketch lines)")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "binary", "text"}));
  cmd->add_option("--dialect", a->dialect,
                  "Text mode: the sketch's line dialect (docs/formats.md: motioncal, i2cdev, playground, "
                  "mpu6050-csv, text); default: each line by its look")
      ->check(CLI::IsMember([] {
        std::vector<std::string> names;
        for (const auto& d : host::dialects())
          if (d.kind == host::DialectKind::Lines) names.emplace_back(d.name);
        return names;
      }()));
  cmd->add_option("--columns", a->columns,
                  "Text mode: fields of the unlabelled numbers in a line, e.g. ax,ay,az,temp,gx,gy,gz "
                  "('skip' ignores one; default: the dialect's)");
  cmd->add_option("--acc-unit", a->acc_unit,
                  "Text mode: accelerometer unit, e.g. lsb (raw words at --accel-range), g, mps2 "
                  "(default: the dialect's, raw words at ±2 g for most)");
  cmd->add_option("--gyr-unit", a->gyr_unit,
                  "Text mode: gyroscope unit, e.g. lsb (raw words at --gyro-range), dps, radps (default: the "
                  "dialect's)");
  cmd->add_option("--temp-unit", a->temp_unit, "Text mode: lsb or c (default: the dialect's)");
  cmd->add_option("--time-unit", a->time_unit, "Text mode: unit of a time field: ms, us or s (default ms)");
  cmd->add_option("--accel-range", a->accel_range_g, "Text mode with raw LSB: accelerometer full scale, g")
      ->check(CLI::IsMember({2, 4, 8, 16}));
  cmd->add_option("--gyro-range", a->gyro_range_dps, "Text mode with raw LSB: gyroscope full scale, deg/s")
      ->check(CLI::IsMember({250, 500, 1000, 2000}));
  cmd->add_option("--wait", a->wait_s, "Seconds to wait for the first samples")->capture_default_str();
  cmd->add_option("--reconnect-timeout", a->reconnect_timeout_s,
                  "Give up when the device stays away this long, s (0: never)")
      ->capture_default_str();
  cmd->add_flag("--quiet", a->quiet, "No live status line");
  cmd->add_option(
      "--calibration", a->calibration,
      "Calibration file (JSON, docs/calibration.md) applied to every sample before it is written");
  cmd->callback([a] {
    const int rc = run(*a);
    if (rc != 0) throw CLI::RuntimeError(rc);
  });
}

}  // namespace imulab::app
