// read(), write(), simulate(), stats(): recordings between the host's readers and writers and dicts of
// numpy arrays.
#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include "bindings.hpp"
#include "imulab/analysis/log_stats.hpp"
#include "imulab/core/mpu6050.hpp"
#include "imulab/hdf5/log_io.hpp"
#include "imulab/io/calibration_file.hpp"
#include "imulab/io/csv_log.hpp"
#include "imulab/io/stream_clock.hpp"
#include "imulab/pipeline/sinks.hpp"
#include "imulab/pipeline/source.hpp"
#include "imulab/pipeline/stages.hpp"
#include "imulab/sim/scenario.hpp"
#include "imulab/sim/sensor_model.hpp"
#include "imulab/sim/simulator.hpp"

namespace imulab::python {
namespace {

// Arrays of at least this many values are filled on several threads.
constexpr std::size_t kParallelValues = std::size_t{1} << 18U;

// Runs fill(begin, end) over rows [0, n) of `values_per_row` values each: a large job on every core,
// without the GIL (fill reads only C++ data): the kernel zeroes a fresh array's pages as they are first
// written, which then runs in parallel, as the CSV reader's own fault-in of its samples does.
template <typename F>
void fill_rows(std::size_t n, std::size_t values_per_row, F&& fill) {
  const std::size_t threads = n * values_per_row < kParallelValues
                                  ? 1
                                  : std::clamp<std::size_t>(std::thread::hardware_concurrency(), 1, 8);
  if (threads == 1) {
    fill(std::size_t{0}, n);
    return;
  }
  const py::gil_scoped_release unlocked;
  std::vector<std::thread> pool;
  for (std::size_t k = 1; k < threads; ++k) pool.emplace_back(fill, n * k / threads, n * (k + 1) / threads);
  fill(std::size_t{0}, n / threads);
  for (auto& t : pool) t.join();
}

template <typename T>
py::array_t<T> new_array(std::size_t n, std::size_t cols) {
  return cols == 0 ? py::array_t<T>(static_cast<py::ssize_t>(n))
                   : py::array_t<T>({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(cols)});
}

// An N×cols array (cols 0: N) filled by f(i, k).
template <typename T, typename F>
py::array_t<T> make_array(std::size_t n, std::size_t cols, F&& f) {
  py::array_t<T> a = new_array<T>(n, cols);
  T* p = a.mutable_data();
  const std::size_t c = std::max<std::size_t>(cols, 1);
  fill_rows(n, c, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i)
      for (std::size_t k = 0; k < c; ++k) p[i * c + k] = f(i, k);
  });
  return a;
}

py::dict meta_dict(const host::Metadata& meta) {
  py::dict d;
  for (const auto& [k, v] : meta.entries()) d[py::str(k)] = py::str(v);
  return d;
}

host::Metadata metadata_of(const py::handle& value, const char* what) {
  host::Metadata meta;
  if (value.is_none()) return meta;
  if (!py::isinstance<py::dict>(value))
    throw std::invalid_argument(fmt::format("{}: 'meta' must be a dict of str", what));
  for (const auto& [k, v] : py::reinterpret_borrow<py::dict>(value))
    meta.set(py::str(k).cast<std::string>(), py::str(v).cast<std::string>());
  return meta;
}

host::CsvReadOptions csv_options(const std::optional<std::string>& dialect,
                                 const std::vector<std::string>& columns, std::optional<double> rate_hz,
                                 const std::optional<std::string>& delimiter) {
  host::CsvReadOptions o;
  if (dialect) o.dialect = host::dialect_named(*dialect).name;
  for (const auto& c : columns) o.mappings.push_back(host::parse_column_mapping(c));
  if (rate_hz) {
    if (!(*rate_hz > 0.0)) throw std::invalid_argument(fmt::format("read: rate_hz {} must be > 0", *rate_hz));
    o.rate_hz = rate_hz;
  }
  if (delimiter) {
    if (*delimiter != "," && *delimiter != ";" && *delimiter != "\t" && *delimiter != "tab")
      throw std::invalid_argument(
          fmt::format("read: delimiter '{}': expected ',', ';' or 'tab'", *delimiter));
    o.delimiter = *delimiter == "tab" ? '\t' : (*delimiter)[0];
  }
  return o;
}

// A column of the CSV reader as a numpy array that owns its memory (no copy): N, or N×width.
py::array column_array(host::CsvColumnBuffer& b, const py::dtype& dtype) {
  std::vector<py::ssize_t> shape{static_cast<py::ssize_t>(b.rows())};
  if (b.width() > 1) shape.push_back(static_cast<py::ssize_t>(b.width()));
  void* p = b.release();
  const py::capsule owner(p, [](void* q) { std::free(q); });  // NOLINT(cppcoreguidelines-no-malloc)
  return {dtype, shape, p, owner};
}

// read()'s dict from a table CSV's columns: the same keys, numbers and order as to_dict gives for the
// Recording read_csv makes of the file.
py::dict columns_dict(host::CsvColumns& c) {
  std::optional<double> rate;
  {
    // The rate every verb integrates with, from the first rows' times as recorded_rate_hz takes them.
    std::vector<ImuSampled> first(std::min(c.rows, host::kRateProbeSamples));
    for (std::size_t i = 0; i < first.size(); ++i) first[i].time_s = c.time_s.as<double>()[i];
    rate = host::recorded_rate_hz(c.meta, first);
  }
  const py::dtype f64 = py::dtype::of<double>();
  py::dict d;
  d["t"] = column_array(c.time_s, f64);
  d["gyr"] = column_array(c.gyr_radps, f64);
  d["acc"] = column_array(c.acc_mps2, f64);
  if (!c.temperature_c.empty()) d["temp_c"] = column_array(c.temperature_c, f64);
  if (!c.sequence.empty()) d["seq"] = column_array(c.sequence, py::dtype::of<std::uint32_t>());
  if (!c.device_time_us.empty())
    d["device_time_us"] = column_array(c.device_time_us, py::dtype::of<std::uint64_t>());
  if (!c.mag_uT.empty()) d["mag"] = column_array(c.mag_uT, f64);
  if (!c.truth_q.empty()) d["truth_q"] = column_array(c.truth_q, f64);
  if (!c.truth_pos_m.empty()) d["truth_pos"] = column_array(c.truth_pos_m, f64);
  if (!c.movement.empty()) d["movement"] = column_array(c.movement, py::dtype::of<bool>());  // 0 or 1
  py::dict extra;
  for (auto& [name, values] : c.extra) extra[py::str(name)] = column_array(values, f64);
  d["extra"] = extra;
  d["rate_hz"] = rate ? py::object(py::float_(*rate)) : py::none();
  d["meta"] = meta_dict(c.meta);
  d["source"] = c.source;
  return d;
}

py::dict read(const std::filesystem::path& path, const std::optional<std::string>& dialect,
              const std::vector<std::string>& columns, std::optional<double> rate_hz,
              const std::optional<std::string>& delimiter,
              const std::optional<std::filesystem::path>& calibration) {
  const auto options = csv_options(dialect, columns, rate_hz, delimiter);
  const std::string file = path.string();
  // A table CSV goes straight into the arrays: the parser writes the columns, with no samples in
  // between and no second pass (for a 10^6-row log that was 104 MB of samples written, faulted in
  // and read again: a fifth of the read). Everything else through the Recording.
  std::optional<host::CsvColumns> table;
  host::Recording rec;
  std::string warning;
  {
    const py::gil_scoped_release unlocked;
    if (!calibration && std::filesystem::is_regular_file(path) &&
        host::detect_format(file) == host::LogFormat::Csv &&
        host::csv_dialect_of(file, options).kind == host::DialectKind::Csv) {
      table = host::read_csv_columns(file, options);
    } else {
      rec = host::load_recording(file, options);
      if (calibration)
        warning =
            host::apply_calibration(rec, host::load_calibration(calibration->string()), calibration->string())
                .warning();
    }
  }
  if (table) return columns_dict(*table);
  if (!warning.empty())
    PyErr_WarnEx(PyExc_UserWarning, fmt::format("{}: {}", calibration->string(), warning).c_str(), 1);
  return to_dict(rec);
}

void write(const std::filesystem::path& path, const py::dict& data) {
  const host::Recording rec = from_dict(data, "write");
  const py::gil_scoped_release unlocked;
  host::save_recording(path.string(), rec);
}

int range_setting(double value, const char* name) {
  for (auto r : mpu6050::kAccelRanges)
    if (std::string_view(name) == "accel_range_g" && mpu6050::full_scale_g(r) == value) return int(r);
  for (auto r : mpu6050::kGyroRanges)
    if (std::string_view(name) == "gyro_range_dps" && mpu6050::full_scale_dps(r) == value) return int(r);
  throw std::invalid_argument(fmt::format("simulate: {} {} is not one of the MPU6050's ranges", name, value));
}

py::dict simulate(const std::filesystem::path& scenario_path, const std::string& model_name,
                  std::uint64_t seed, double rate_hz, std::optional<double> duration_s,
                  std::optional<double> roll_deg, std::optional<double> pitch_deg,
                  std::optional<double> yaw_deg, std::optional<double> height_m,
                  std::optional<double> accel_range_g, std::optional<double> gyro_range_dps, int dlpf,
                  int chips) {
  const std::string scenario_name = scenario_path.string();
  host::sim::Scenario scenario;
  const bool file = scenario_name.ends_with(".json") || std::filesystem::is_regular_file(scenario_name);
  if (file) {
    if (duration_s || roll_deg || pitch_deg || yaw_deg || height_m)
      throw std::invalid_argument(
          "simulate: roll_deg/pitch_deg/yaw_deg/duration_s/height_m apply to the ready scenarios only; a "
          "scenario file says everything itself");
    scenario = host::sim::load_scenario_file(scenario_name);
  } else {
    scenario =
        host::sim::builtin_scenario(scenario_name, {roll_deg, pitch_deg, yaw_deg, duration_s, height_m});
  }
  host::SimulatedSource::Options so;
  so.config.rate_hz = rate_hz;
  so.config.seed = seed;
  so.config.dlpf_cfg = dlpf;
  host::sim::apply_ranges(scenario, so.config);  // what the scenario needs (foot-walk), unless given
  if (accel_range_g)
    so.config.accel_range = mpu6050::AccelRange(range_setting(*accel_range_g, "accel_range_g"));
  if (gyro_range_dps)
    so.config.gyro_range = mpu6050::GyroRange(range_setting(*gyro_range_dps, "gyro_range_dps"));
  so.config.chips = chips;
  so.paced = false;
  so.scenario = scenario.name;
  const host::sim::SensorModel model = host::sim::named_model(model_name);
  so.model = model.name;
  host::Recording rec;
  {
    // The road of `imulab simulate --out LOG.hdf5`: the simulated board, unpaced, through the stages
    // into one recording.
    const py::gil_scoped_release unlocked;
    host::SimulatedSource source(scenario, model, so);
    host::Stages stages(source);
    host::RecordingSink whole(source, "simulator:" + scenario.name);
    host::SampleSink* sinks[] = {&whole};
    host::run_to_end(source, stages, {}, sinks);
    rec = std::move(whole.recording());
  }
  return to_dict(rec);
}

py::dict axes(const std::array<host::AxisStats, 3>& a) {
  py::dict d;
  const char* names[] = {"x", "y", "z"};
  for (std::size_t k = 0; k < 3; ++k)
    d[names[k]] = py::dict(py::arg("min") = a[k].min, py::arg("mean") = a[k].mean, py::arg("max") = a[k].max,
                           py::arg("std") = a[k].std);
  return d;
}

// `imulab info`'s statistics (the same accumulator), as a dict with info --json's names.
py::dict stats(const py::dict& data) {
  const host::Recording rec = from_dict(data, "stats");
  host::LogStats st;
  {
    const py::gil_scoped_release unlocked;
    st = host::compute_stats(rec);
  }
  py::dict d;
  d["samples"] = st.samples;
  d["duration_s"] = st.duration_s;
  d["rate_hz"] = st.rate_hz;
  d["nominal_rate_hz"] = st.nominal_rate_hz ? py::object(py::float_(*st.nominal_rate_hz)) : py::none();
  d["dt_s"] = py::dict(py::arg("mean") = st.dt_mean_s, py::arg("std") = st.dt_std_s,
                       py::arg("min") = st.dt_min_s, py::arg("max") = st.dt_max_s);
  d["gaps"] = st.gap_count;
  d["missing_samples"] = st.missing_samples;
  d["sequence_restarts"] = st.sequence_restarts;
  d["time_backwards"] = st.time_backwards;
  d["time_repeated"] = st.time_repeated;
  d["acc_mps2"] = axes(st.acc_mps2);
  d["gyr_radps"] = axes(st.gyr_radps);
  d["mag_uT"] = st.mag_uT ? py::object(axes(*st.mag_uT)) : py::none();
  d["ground_truth"] = py::dict(py::arg("present") = st.has_truth, py::arg("valid_samples") = st.truth_valid);
  return d;
}

}  // namespace

// "(3, 2)", as numpy prints a shape: also for a list, which has none of its own.
std::string shape_of(const Array& a) {
  std::vector<py::ssize_t> dims(a.shape(), a.shape() + a.ndim());
  return dims.size() == 1 ? fmt::format("({},)", dims[0]) : fmt::format("({})", fmt::join(dims, ", "));
}

Array column(const py::handle& value, const char* name, std::size_t cols, const char* what) {
  Array a = Array::ensure(value);
  if (!a) {
    PyErr_Clear();
    throw std::invalid_argument(fmt::format("{}: '{}' is not an array of numbers", what, name));
  }
  const bool ok = cols == 0 ? a.ndim() == 1 : (a.ndim() == 2 && std::size_t(a.shape(1)) == cols);
  if (!ok)
    throw std::invalid_argument(
        cols == 0
            ? fmt::format("{}: '{}' must be one-dimensional (N), not of {} dimensions", what, name, a.ndim())
            : fmt::format("{}: '{}' must be N×{}, not of shape {}", what, name, cols, shape_of(a)));
  return a;
}

std::size_t rows_of(const Array& gyr, const Array& acc, const Array* t, const char* what, const Array* mag) {
  const auto n = std::size_t(gyr.shape(0));
  if (std::size_t(acc.shape(0)) != n || (t != nullptr && std::size_t(t->shape(0)) != n) ||
      (mag != nullptr && std::size_t(mag->shape(0)) != n))
    throw std::invalid_argument(
        fmt::format("{}: gyr has {} rows, acc {}{}{}", what, n, acc.shape(0),
                    t != nullptr ? fmt::format(", t {}", t->shape(0)) : std::string{},
                    mag != nullptr ? fmt::format(", mag {}", mag->shape(0)) : std::string{}));
  return n;
}

void fill_samples(const Array& gyr, const Array& acc, const Array* t, double rate_hz, std::size_t first,
                  std::span<ImuSampled> out, const Array* mag) {
  const double* g = gyr.data();
  const double* a = acc.data();
  const double* ts = t != nullptr ? t->data() : nullptr;
  const double* m = mag != nullptr ? mag->data() : nullptr;
  for (std::size_t k = 0; k < out.size(); ++k) {
    const std::size_t i = first + k;
    ImuSampled& s = out[k];
    s.time_s = ts != nullptr ? ts[i] : double(i) / rate_hz;
    s.gyr_sensor_radps = {g[3 * i], g[3 * i + 1], g[3 * i + 2]};
    s.acc_sensor_mps2 = {a[3 * i], a[3 * i + 1], a[3 * i + 2]};
    if (m != nullptr) s.mag_sensor_uT = {m[3 * i], m[3 * i + 1], m[3 * i + 2]};
  }
}

std::vector<ImuSampled> samples_of(const Array& gyr, const Array& acc, const Array* t, double rate_hz,
                                   const char* what, const Array* mag) {
  std::vector<ImuSampled> out(rows_of(gyr, acc, t, what, mag));
  fill_samples(gyr, acc, t, rate_hz, 0, out, mag);
  return out;
}

py::array_t<double> quat_array(const std::vector<Quatd>& q) {
  return make_array<double>(q.size(), 4, [&](std::size_t i, std::size_t k) {
    const Quatd& v = q[i];
    return k == 0 ? v.w : k == 1 ? v.x : k == 2 ? v.y : v.z;
  });
}

std::vector<Quatd> quats_of(const Array& q, const char* name, const char* what) {
  if (q.ndim() != 2 || q.shape(1) != 4)
    throw std::invalid_argument(fmt::format("{}: '{}' must be N×4 [w x y z]", what, name));
  std::vector<Quatd> out(std::size_t(q.shape(0)));
  const double* p = q.data();
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = {p[4 * i], p[4 * i + 1], p[4 * i + 2], p[4 * i + 3]};
  return out;
}

py::dict to_dict(const host::Recording& rec) {
  const std::size_t n = rec.size();
  const auto& s = rec.samples;
  py::dict d;
  // The samples' own fields in one pass: a pass per array read every whole sample (104 bytes) again
  // for each of its 8 to 24.
  auto t = new_array<double>(n, 0);
  auto gyr = new_array<double>(n, 3);
  auto acc = new_array<double>(n, 3);
  std::optional<py::array_t<double>> temp;
  std::optional<py::array_t<std::uint32_t>> seq;
  std::optional<py::array_t<std::uint64_t>> device_time;
  if (rec.has_temperature) temp = new_array<double>(n, 0);
  if (rec.has_sequence) seq = new_array<std::uint32_t>(n, 0);
  if (rec.has_device_time) device_time = new_array<std::uint64_t>(n, 0);
  double* const tp = t.mutable_data();
  double* const gp = gyr.mutable_data();
  double* const ap = acc.mutable_data();
  double* const temp_p = temp ? temp->mutable_data() : nullptr;
  std::uint32_t* const seq_p = seq ? seq->mutable_data() : nullptr;
  std::uint64_t* const dev_p = device_time ? device_time->mutable_data() : nullptr;
  fill_rows(n, 10, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      const ImuSampled& v = s[i];
      tp[i] = v.time_s;
      for (int k = 0; k < 3; ++k) {
        gp[3 * i + std::size_t(k)] = v.gyr_sensor_radps[k];
        ap[3 * i + std::size_t(k)] = v.acc_sensor_mps2[k];
      }
      if (temp_p != nullptr) temp_p[i] = v.temperature_c;
      if (seq_p != nullptr) seq_p[i] = v.sequence;
      if (dev_p != nullptr) dev_p[i] = v.device_time_us;
    }
  });
  d["t"] = t;
  d["gyr"] = gyr;
  d["acc"] = acc;
  if (temp) d["temp_c"] = *temp;
  if (seq) d["seq"] = *seq;
  if (device_time) d["device_time_us"] = *device_time;
  if (rec.has_mag)
    d["mag"] =
        make_array<double>(n, 3, [&](std::size_t i, std::size_t k) { return s[i].mag_sensor_uT[int(k)]; });
  if (rec.has_truth()) d["truth_q"] = quat_array(rec.truth_q_earth_sensor);
  if (!rec.truth_pos_m.empty())
    d["truth_pos"] =
        make_array<double>(n, 3, [&](std::size_t i, std::size_t k) { return rec.truth_pos_m[i][int(k)]; });
  if (!rec.movement.empty())
    d["movement"] = make_array<bool>(n, 0, [&](std::size_t i, std::size_t) { return rec.movement[i] != 0; });
  py::dict extra;
  for (const auto& c : rec.extra)
    extra[py::str(c.name)] =
        make_array<double>(c.values.size(), 0, [&](std::size_t i, std::size_t) { return c.values[i]; });
  d["extra"] = extra;
  const auto rate = host::recorded_rate_hz(
      rec.meta, std::span(rec.samples).first(std::min(rec.samples.size(), host::kRateProbeSamples)));
  d["rate_hz"] = rate ? py::object(py::float_(*rate)) : py::none();
  d["meta"] = meta_dict(rec.meta);
  d["source"] = rec.source;
  return d;
}

host::Recording from_dict(const py::dict& data, const char* what) {
  for (const char* key : {"gyr", "acc"})
    if (!data.contains(key))
      throw std::invalid_argument(fmt::format("{}: the data has no '{}' (N×3)", what, key));
  const Array gyr = column(data["gyr"], "gyr", 3, what);
  const Array acc = column(data["acc"], "acc", 3, what);
  host::Recording rec;
  rec.meta = metadata_of(data.contains("meta") ? py::object(data["meta"]) : py::none(), what);
  double rate = 0.0;
  std::optional<Array> t;
  if (data.contains("t") && !data["t"].is_none()) {
    t = column(data["t"], "t", 0, what);
  } else {
    const py::object r = data.contains("rate_hz") ? py::object(data["rate_hz"]) : py::none();
    rate = r.is_none() ? rec.meta.get_number("sample_rate_hz").value_or(0.0) : r.cast<double>();
    if (!(rate > 0.0))
      throw std::invalid_argument(
          fmt::format("{}: the data has neither 't' (s) nor a positive 'rate_hz'", what));
  }
  rec.samples = samples_of(gyr, acc, t ? &*t : nullptr, rate, what);
  const std::size_t n = rec.size();
  if (data.contains("source")) rec.source = py::str(data["source"]).cast<std::string>();
  const auto rows = [&](const Array& a, const char* name) {
    if (std::size_t(a.shape(0)) != n)
      throw std::invalid_argument(fmt::format("{}: '{}' has {} rows, gyr {}", what, name, a.shape(0), n));
    return a.data();
  };
  const auto has = [&](const char* key) { return data.contains(key) && !data[key].is_none(); };
  if (has("temp_c")) {
    const Array a = column(data["temp_c"], "temp_c", 0, what);
    const double* p = rows(a, "temp_c");
    for (std::size_t i = 0; i < n; ++i) rec.samples[i].temperature_c = p[i];
    rec.has_temperature = true;
  }
  if (has("seq")) {
    const Array a = column(data["seq"], "seq", 0, what);
    const double* p = rows(a, "seq");
    for (std::size_t i = 0; i < n; ++i) rec.samples[i].sequence = static_cast<std::uint32_t>(p[i]);
    rec.has_sequence = true;
  }
  if (has("device_time_us")) {
    const Array a = column(data["device_time_us"], "device_time_us", 0, what);
    const double* p = rows(a, "device_time_us");
    for (std::size_t i = 0; i < n; ++i) rec.samples[i].device_time_us = static_cast<std::uint64_t>(p[i]);
    rec.has_device_time = true;
  }
  const auto vec3 = [&](const char* key, std::vector<host::Vec3d>& out) {
    if (!has(key)) return;
    const Array a = column(data[key], key, 3, what);
    const double* p = rows(a, key);
    out.resize(n);
    for (std::size_t i = 0; i < n; ++i) out[i] = {p[3 * i], p[3 * i + 1], p[3 * i + 2]};
  };
  if (has("mag")) {
    std::vector<host::Vec3d> mag;
    vec3("mag", mag);
    for (std::size_t i = 0; i < n; ++i) rec.samples[i].mag_sensor_uT = mag[i];
    rec.has_mag = true;
  }
  vec3("truth_pos", rec.truth_pos_m);
  if (has("truth_q")) {
    const Array a = column(data["truth_q"], "truth_q", 4, what);
    rows(a, "truth_q");
    rec.truth_q_earth_sensor = quats_of(a, "truth_q", what);
  }
  if (has("movement")) {
    const Array a = column(data["movement"], "movement", 0, what);
    const double* p = rows(a, "movement");
    rec.movement.resize(n);
    for (std::size_t i = 0; i < n; ++i) rec.movement[i] = p[i] != 0.0 ? 1 : 0;
  }
  if (has("extra")) {
    for (const auto& [k, v] : py::reinterpret_borrow<py::dict>(data["extra"])) {
      const std::string name = py::str(k).cast<std::string>();
      const Array a = column(v, name.c_str(), 0, what);
      const double* p = rows(a, name.c_str());
      rec.extra.push_back({name, std::vector<double>(p, p + n)});
    }
  }
  return rec;
}

void bind_recordings(py::module_& m) {
  m.def("read", &read, py::arg("path"), py::arg("dialect") = py::none(), py::kw_only(),
        py::arg("columns") = std::vector<std::string>{}, py::arg("rate_hz") = py::none(),
        py::arg("delimiter") = py::none(), py::arg("calibration") = py::none(),
        R"(Reads a recording (imulab CSV, another CSV in a dialect, BROAD HDF5) with imulab's log reader.

dialect: a name of `imulab.dialects()`; None detects it from the first lines.
columns: FIELD=COLUMN[:UNIT] mappings, as `--column` (docs/formats.md).
rate_hz: Hz, for a CSV without a time column. delimiter: ',', ';' or 'tab'; None detects it.
calibration: a calibration JSON (from `imulab calibrate`) applied to every sample.
Returns a dict: t (s, N), gyr (rad/s, N×3), acc (m/s², N×3), and when the file has them temp_c (°C),
seq, device_time_us (µs), mag (µT, N×3), truth_q ([w x y z], N×4), truth_pos (m, N×3), movement
(bool, N); extra (name → N array); rate_hz (Hz, the rate every verb integrates with, or None);
meta (str → str, the file's metadata); source (the path).
Raises imulab.InputError (file, line, column, field, value) on input it cannot take.)");
  m.def(
      "write", &write, py::arg("path"), py::arg("data"),
      R"(Writes a recording dict (as read() returns; t or rate_hz, gyr and acc required) with imulab's writers:
an imulab CSV for .csv/.txt, the BROAD HDF5 layout for .h5/.hdf5. Numbers in shortest round-trip form.)");
  m.def(
      "simulate", &simulate, py::arg("scenario") = "random-motion", py::arg("model") = "mpu6050",
      py::arg("seed") = 1, py::kw_only(), py::arg("rate_hz") = 200.0, py::arg("duration_s") = py::none(),
      py::arg("roll_deg") = py::none(), py::arg("pitch_deg") = py::none(), py::arg("yaw_deg") = py::none(),
      py::arg("height_m") = py::none(), py::arg("accel_range_g") = py::none(),
      py::arg("gyro_range_dps") = py::none(), py::arg("dlpf") = 0, py::arg("chips") = 1,
      R"(Simulates an MPU6050 (docs/simulator.md) as `imulab simulate` does, into a recording dict (see read())
with the truth: truth_q, truth_pos (m) and the true rates, forces and temperature in `extra`.

scenario: a ready scenario (`imulab.scenarios()`) or a scenario JSON file. model: `imulab.models()`.
seed: draws the chip and the noise. rate_hz: Hz. duration_s (s), roll/pitch/yaw_deg (°), height_m (m):
options of the ready scenarios. accel_range_g (g), gyro_range_dps (°/s): the chip's full scale (default:
the scenario's, ±16 g and ±2000 °/s for foot-walk, else ±2 g and ±250 °/s).
dlpf: DLPF_CFG 0..6. chips: redundant chips fused into one stream.)");
  m.def("stats", &stats, py::arg("data"),
        "The statistics `imulab info` reports (the same code), with info --json's names and units (s, Hz, "
        "m/s², rad/s, µT).");
  m.def(
      "dialects",
      [] {
        std::vector<std::string> names;
        for (const auto& d : host::dialects()) names.emplace_back(d.name);
        return names;
      },
      "The names read() takes as dialect.");
  m.def(
      "scenarios", [] { return host::sim::builtin_scenario_names(); }, "The ready scenarios of simulate().");
  m.def(
      "models", [] { return host::sim::named_model_names(); }, "The sensor models of simulate().");
}

}  // namespace imulab::python
