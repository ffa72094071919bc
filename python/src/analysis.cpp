// The analyses: the benchmark's metrics and evaluation (host/pipeline benchmark.hpp, as `imulab eval`),
// Allan deviation and the calibration fits (host/calib).
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <pybind11/stl.h>

#include "bindings.hpp"
#include "imulab/analysis/evaluation.hpp"
#include "imulab/calib/allan.hpp"
#include "imulab/calib/calibration.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/pipeline/benchmark.hpp"

namespace imulab::python {
namespace {

py::dict errors_dict(const host::TrialErrors& e) {
  return py::dict(py::arg("inclination_deg") = e.inclination_deg, py::arg("heading_deg") = e.heading_deg,
                  py::arg("total_deg") = e.total_deg, py::arg("samples") = e.samples);
}

py::array_t<double> vec(const Vec3<double>& v) {
  py::array_t<double> a(3);
  for (int k = 0; k < 3; ++k) a.mutable_data()[k] = v[k];
  return a;
}

py::array_t<double> mat(const Mat3<double>& m) {
  py::array_t<double> a({3, 3});
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) a.mutable_data()[3 * r + c] = m(r, c);
  return a;
}

py::object parse_json(const std::string& text) { return py::module_::import("json").attr("loads")(text); }

// evaluate(dataset, estimator, precision, mag, **params): `imulab eval [--mag] --json`'s result
// without --tune.
py::dict evaluate(const py::object& dataset, const std::string& estimator, const std::string& precision,
                  bool mag, const py::kwargs& kw) {
  if (precision != "double" && precision != "float")
    throw std::invalid_argument(
        fmt::format("evaluate: precision '{}': expected 'double' or 'float'", precision));
  const auto prec = precision == "float" ? host::Precision::Float : host::Precision::Double;
  std::vector<host::ParamValue> params;
  for (const auto& [k, v] : kw) params.push_back({py::str(k).cast<std::string>(), v.cast<double>()});
  const auto chosen =
      host::make_estimator(estimator, params, prec)->params();  // a bad name or value fails first
  std::vector<std::string> files;
  if (py::isinstance<py::str>(dataset) || py::hasattr(dataset, "__fspath__")) {
    const std::string path = py::str(py::module_::import("os").attr("fspath")(dataset)).cast<std::string>();
    files =
        std::filesystem::is_directory(path) ? host::benchmark_files(path) : std::vector<std::string>{path};
  } else {
    for (const auto& f : dataset)
      files.push_back(py::str(py::module_::import("os").attr("fspath")(f)).cast<std::string>());
  }
  std::vector<std::pair<std::string, host::TrialErrors>> scored;
  std::vector<std::pair<std::string, std::string>> skipped;
  {
    const py::gil_scoped_release unlocked;
    for (const auto& f : files) {
      const std::string name = std::filesystem::path(f).stem().string();
      const auto trial = host::load_benchmark_trial(f, mag);
      if (mag && !trial->has_mag)
        throw std::invalid_argument(
            fmt::format("evaluate: mag=True: {} has no magnetometer readings (imu_mag)", f));
      if (auto why = host::reference_problem(*trial)) {
        skipped.emplace_back(name, std::move(*why));
        continue;
      }
      auto est = host::make_estimator(estimator, params, prec);
      scored.emplace_back(name, host::evaluate_trial(trial, *est, mag));
    }
  }
  if (scored.empty())
    throw std::invalid_argument(fmt::format(
        "evaluate: none of the {} files has a reference that can score an estimate", files.size()));
  py::dict out, trials, skip, p;
  std::vector<host::TrialErrors> all;
  for (const auto& [name, e] : scored) {
    trials[py::str(name)] = errors_dict(e);
    all.push_back(e);
  }
  for (const auto& [name, why] : skipped) skip[py::str(name)] = why;
  for (const auto& v : chosen) p[py::str(v.name)] = v.value;
  out["estimator"] = estimator;
  out["magnetometer"] = mag;
  out["params"] = p;
  out["trials"] = trials;
  out["mean"] = errors_dict(host::mean_errors(all));
  out["skipped"] = skip;
  return out;
}

py::dict error_angles(const Array& q_est, const Array& q_ref) {
  const auto a = quats_of(q_est, "q_est", "error_angles");
  const auto b = quats_of(q_ref, "q_ref", "error_angles");
  if (a.size() != b.size())
    throw std::invalid_argument(fmt::format("error_angles: q_est has {} rows, q_ref {}", a.size(), b.size()));
  const auto n = static_cast<py::ssize_t>(a.size());
  py::array_t<double> inc(n), head(n), tot(n);
  for (std::size_t i = 0; i < a.size(); ++i) {
    const host::ErrorAngles e = host::error_angles(a[i], b[i]);
    inc.mutable_data()[i] = e.inclination_rad;
    head.mutable_data()[i] = e.heading_rad;
    tot.mutable_data()[i] = e.total_rad;
  }
  return py::dict(py::arg("inclination_rad") = inc, py::arg("heading_rad") = head,
                  py::arg("total_rad") = tot);
}

py::dict broad_errors(const Array& q_est, const Array& q_ref, const py::object& movement) {
  const auto a = quats_of(q_est, "q_est", "broad_errors");
  const auto b = quats_of(q_ref, "q_ref", "broad_errors");
  std::vector<std::uint8_t> mv;
  if (!movement.is_none()) {
    const Array m = column(movement, "movement", 0, "broad_errors");
    for (py::ssize_t i = 0; i < m.shape(0); ++i) mv.push_back(m.data()[i] != 0.0 ? 1 : 0);
  }
  return errors_dict(host::broad_errors(a, b, mv));
}

py::dict term(const host::NoiseTerm& t) {
  return py::dict(py::arg("value") = t.value, py::arg("tau_min_s") = t.tau_min_s,
                  py::arg("tau_max_s") = t.tau_max_s, py::arg("points") = t.points,
                  py::arg("bound") = t.bound);
}

py::list sensor(const std::array<host::AxisNoise, 3>& axes) {
  py::list out;
  for (const auto& a : axes)
    out.append(py::dict(
        py::arg("tau_s") = py::array(py::cast(a.curve.tau_s)),
        py::arg("adev") = py::array(py::cast(a.curve.adev)),
        py::arg("error") = py::array(py::cast(a.curve.error)), py::arg("white") = term(a.white),
        py::arg("bias_instability") = term(a.bias_instability), py::arg("random_walk") = term(a.random_walk),
        py::arg("arw") = a.arw, py::arg("floor") = a.floor));
  return out;
}

py::dict allan(const py::dict& data, int points_per_decade) {
  const host::Recording rec = from_dict(data, "allan");
  host::AllanResult r;
  {
    const py::gil_scoped_release unlocked;
    r = host::allan_analysis(rec.samples, points_per_decade);
  }
  const auto& s = r.stillness;
  return py::dict(py::arg("rate_hz") = r.rate_hz, py::arg("duration_s") = r.duration_s,
                  py::arg("gyr") = sensor(r.gyr), py::arg("acc") = sensor(r.acc),
                  py::arg("still") = s.still(), py::arg("stillness") = s.summary(),
                  py::arg("kalibr_yaml") = host::kalibr_imu_yaml(r));
}

py::dict interval(const host::StaticInterval& i) {
  return py::dict(py::arg("begin") = i.begin, py::arg("end") = i.end, py::arg("t_begin_s") = i.t_begin_s,
                  py::arg("t_end_s") = i.t_end_s, py::arg("acc_mean_mps2") = vec(i.acc_mean_mps2),
                  py::arg("gyr_mean_radps") = vec(i.gyr_mean_radps),
                  py::arg("temperature_c") = i.temperature_c);
}

py::dict gyro_bias(const py::dict& data) {
  const host::Recording rec = from_dict(data, "calibrate_gyro_bias");
  host::GyroBiasResult r;
  {
    const py::gil_scoped_release unlocked;
    r = host::fit_gyro_bias(rec.samples);
  }
  py::list intervals;
  for (const auto& i : r.intervals) intervals.append(interval(i));
  return py::dict(py::arg("bias_radps") = vec(r.bias_radps), py::arg("std_radps") = vec(r.std_radps),
                  py::arg("uncertainty_radps") = vec(r.uncertainty_radps), py::arg("samples") = r.samples,
                  py::arg("rest_s") = r.rest_s, py::arg("temperature_c") = r.temperature_c,
                  py::arg("intervals") = intervals);
}

py::dict accel(const py::dict& data, const std::string& method) {
  if (method != "multi-position" && method != "three-point")
    throw std::invalid_argument(
        fmt::format("calibrate_accel: method '{}': expected 'multi-position' or 'three-point'", method));
  const host::Recording rec = from_dict(data, "calibrate_accel");
  host::AccelCalibrationResult r;
  {
    const py::gil_scoped_release unlocked;
    r = method == "three-point" ? host::calibrate_accel_three_point(rec.samples)
                                : host::calibrate_accel_multi_position(rec.samples, {});
  }
  return py::dict(py::arg("method") = r.method, py::arg("bias_mps2") = vec(r.cal.bias),
                  py::arg("correction") = mat(r.cal.correction),
                  py::arg("negative_scale") = vec(r.cal.negative_scale), py::arg("cubic") = vec(r.cal.cubic),
                  py::arg("scale") = vec(r.scale), py::arg("misalignment_rad") = vec(r.misalignment_rad),
                  py::arg("distinct_poses") = r.distinct_poses,
                  py::arg("residual_rms_mps2") = r.residual_rms_mps2,
                  py::arg("raw_residual_rms_mps2") = r.raw_residual_rms_mps2,
                  py::arg("report") = parse_json(r.report_json()));
}

py::dict temperature(const py::dict& data) {
  const host::Recording rec = from_dict(data, "calibrate_temperature");
  if (!rec.has_temperature) throw std::invalid_argument("calibrate_temperature: the data has no 'temp_c'");
  host::TemperatureFitResult r;
  {
    const py::gil_scoped_release unlocked;
    r = host::fit_temperature(std::span<const ImuSampled>(rec.samples));
  }
  return py::dict(py::arg("min_c") = r.min_c, py::arg("max_c") = r.max_c,
                  py::arg("reference_c") = r.reference_c, py::arg("samples") = r.samples,
                  py::arg("report") = parse_json(r.report_json()));
}

}  // namespace

void bind_analysis(py::module_& m) {
  m.def(
      "evaluate", &evaluate, py::arg("dataset"), py::arg("estimator") = std::string(host::kDefaultEstimator),
      py::kw_only(), py::arg("precision") = "double", py::arg("mag") = false,
      R"(The BROAD benchmark as `imulab eval --json` scores it (the same code): `estimator` with **params over
every BROAD-layout file of the folder `dataset` (or one file, or a list of files); mag=True: 9-D, the
estimator also gets the magnetometer readings (`eval --mag`). Returns a dict: estimator, magnetometer,
params (every value, defaults included), trials (name → inclination_deg, heading_deg,
total_deg RMSE in degrees over the movement phases, samples), mean, skipped (name → why).)");
  m.def("error_angles", &error_angles, py::arg("q_est"), py::arg("q_ref"),
        "Per sample, the benchmark's error angles (rad) between two N×4 [w x y z] orientations: "
        "inclination_rad, heading_rad, total_rad (NaN where either is NaN).");
  m.def(
      "broad_errors", &broad_errors, py::arg("q_est"), py::arg("q_ref"), py::arg("movement") = py::none(),
      "RMS of the error angles (degrees) over the samples where movement is true (None: all), NaN ignored.");
  m.def(
      "allan", &allan, py::arg("data"), py::arg("points_per_decade") = 10,
      R"(Allan deviation (IEEE Std 952-1997) of a still recording dict, as `imulab allan`: per sensor (gyr in
rad/s, acc in m/s²) and axis, the curve (tau_s, adev, error) and the noise terms white (unit/√Hz),
bias_instability (unit), random_walk (unit/√s), arw, floor; still / stillness say whether it lay still.
Raises imulab.CalibrationError for a recording shorter than 100 s.)");
  m.def("calibrate_gyro_bias", &gyro_bias, py::arg("data"),
        "The gyroscope's bias at rest (rad/s), as `imulab calibrate` fits it, with its scatter and the rest "
        "intervals.");
  m.def("calibrate_accel", &accel, py::arg("data"), py::arg("method") = "multi-position",
        R"(The accelerometer's calibration from a multi-position recording (docs/calibration.md), as `imulab
calibrate` fits it: bias_mps2, correction (3×3, bias-free raw → true), scale, misalignment_rad, the
residuals (m/s²) and the fit's report. method: "multi-position" (imu_tk) or "three-point" (the thesis').)");
  m.def("calibrate_temperature", &temperature, py::arg("data"),
        "Offsets against temperature (°C) from a still recording with temp_c, as `imulab calibrate` fits "
        "them.");
}

}  // namespace imulab::python
