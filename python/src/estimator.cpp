// imulab.Estimator: an estimator of the registry by name, per sample (update) and over arrays (run),
// with the pipeline's dt rule (StepClock) so that a run over a log's arrays is `imulab filter`'s.
#include <algorithm>
#include <cstdint>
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
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/estimators/sensor_delay.hpp"
#include "imulab/estimators/sensor_range.hpp"
#include "imulab/io/stream_clock.hpp"

namespace imulab::python {
namespace {

const char* status_name(est::UpdateStatus s) {
  switch (s) {
    case est::UpdateStatus::Ok:
      return "ok";
    case est::UpdateStatus::AccRejected:
      return "acc_rejected";
    case est::UpdateStatus::SkippedNonFinite:
      return "skipped_nonfinite";
    case est::UpdateStatus::SkippedBadDt:
      return "skipped_dt";
    case est::UpdateStatus::SkippedOutOfRange:
      return "skipped_range";
  }
  return "?";
}

std::vector<host::ParamValue> params_of(const py::kwargs& kw) {
  std::vector<host::ParamValue> out;
  for (const auto& [k, v] : kw) out.push_back({py::str(k).cast<std::string>(), v.cast<double>()});
  return out;
}

class Estimator {
 public:
  Estimator(const std::string& name, std::optional<double> rate_hz, const std::string& precision,
            const py::object& meta, const py::kwargs& kw)
      : rate_hz_(rate_hz) {
    if (rate_hz && !(*rate_hz > 0.0))
      throw std::invalid_argument(fmt::format("Estimator: rate_hz {} must be > 0", *rate_hz));
    if (precision != "double" && precision != "float")
      throw std::invalid_argument(
          fmt::format("Estimator: precision '{}': expected 'double' or 'float'", precision));
    const auto prec = precision == "float" ? host::Precision::Float : host::Precision::Double;
    const auto params = params_of(kw);
    est_ = host::make_estimator(name, params, prec);
    if (!meta.is_none()) {
      // What `imulab filter` takes from a recording's metadata: the sensor's delay as the latency,
      // the field's declination, its ranges as the input limits and the saturation check.
      host::Metadata md;
      for (const auto& [k, v] : py::reinterpret_borrow<py::dict>(meta))
        md.set(py::str(k).cast<std::string>(), py::str(v).cast<std::string>());
      std::string note, declination_note;
      const auto from_log = host::with_stated_declination(
          name, host::with_sensor_delay(name, params, md, &note), md, &declination_note);
      for (const std::string* n : {&note, &declination_note})
        if (!n->empty()) notes_.push_back(*n);
      if (!note.empty() || !declination_note.empty()) est_ = host::make_estimator(name, from_log, prec);
      const std::string range_note =
          host::apply_sensor_range(*est_, host::sensor_range(md), host::follows_acc_range(name, params));
      if (!range_note.empty()) notes_.push_back(range_note);
    }
    clock_ = host::StepClock(rate_hz_);
  }

  py::array_t<double> update(const Array& gyr, const Array& acc, const py::object& mag,
                             std::optional<double> t) {
    if (gyr.size() != 3 || acc.size() != 3)
      throw std::invalid_argument("Estimator.update: gyr and acc are 3 values each");
    ImuSampled s;
    s.gyr_sensor_radps = {gyr.data()[0], gyr.data()[1], gyr.data()[2]};
    s.acc_sensor_mps2 = {acc.data()[0], acc.data()[1], acc.data()[2]};
    if (!mag.is_none()) {
      const Array m = Array::ensure(mag);
      if (!m || m.size() != 3)
        throw std::invalid_argument(
            "Estimator.update: mag is 3 values (µT; NaN: no reading) or None; the time goes as t=");
      s.mag_sensor_uT = {m.data()[0], m.data()[1], m.data()[2]};
    }
    s.time_s = t.value_or(double(steps_) * nominal_step("update"));
    const double dt = t ? clock_.step(*t) : nominal_step("update");
    last_ = est_->update(s, dt);
    ++steps_;
    return quat_array({est_->orientation()});
  }

  py::object run(const Array& gyr, const Array& acc, const py::object& mag_obj, const py::object& t_obj,
                 bool diagnostics) {
    std::optional<Array> t;
    if (!t_obj.is_none()) t = column(t_obj, "t", 0, "Estimator.run");
    std::optional<Array> mag;
    if (!mag_obj.is_none()) {
      const Array m = Array::ensure(mag_obj);
      if (m && m.ndim() == 1)
        throw std::invalid_argument(
            "Estimator.run: 'mag' must be N×3 (µT), not one-dimensional: the times go as t=");
      mag = column(mag_obj, "mag", 3, "Estimator.run");
    }
    const Array* m = mag ? &*mag : nullptr;
    const Array g = column(gyr, "gyr", 3, "Estimator.run");
    const Array a = column(acc, "acc", 3, "Estimator.run");
    const double step = t ? 0.0 : nominal_step("run");
    if (!diagnostics && !est_->smoother()) return run_filter(g, a, t ? &*t : nullptr, m, step);
    auto samples = samples_of(g, a, t ? &*t : nullptr, t ? 0.0 : *rate_hz_, "Estimator.run", m);
    const std::size_t n = samples.size();
    std::vector<double> dt(n);
    std::vector<Quatd> q(n);
    std::vector<est::UpdateStatus> status;
    std::vector<double> bias, acc_err, mag_norm, mag_dip;
    std::vector<bool> rest, mag_disturbed;
    {
      const py::gil_scoped_release unlocked;
      for (std::size_t i = 0; i < n; ++i) {
        if (!t) samples[i].time_s = double(steps_ + i) * step;
        dt[i] = t ? clock_.step(samples[i].time_s) : step;
      }
      if (est_->smoother()) est_->run(samples, dt, q);
      if (diagnostics) {
        // The pipeline's per-sample road (stages.cpp): update, the orientation, the diagnostics. A
        // smoother's are those of its forward filter, run on a copy.
        std::unique_ptr<host::AnyEstimator> forward = est_->smoother() ? est_->clone() : nullptr;
        host::AnyEstimator& e = forward ? *forward : *est_;
        status.resize(n);
        bias.resize(3 * n);
        acc_err.resize(n);
        rest.resize(n);
        if (m != nullptr) {
          mag_disturbed.resize(n);
          mag_norm.resize(n);
          mag_dip.resize(n);
        }
        for (std::size_t i = 0; i < n; ++i) {
          status[i] = e.update(samples[i], dt[i]);
          if (!forward) q[i] = e.orientation();
          const est::Diagnostics<double> d = e.diagnostics();
          for (int k = 0; k < 3; ++k) bias[3 * i + std::size_t(k)] = d.gyr_bias_radps[k];
          acc_err[i] = d.acc_norm_rel_error;
          rest[i] = d.rest;
          if (m != nullptr) {
            mag_disturbed[i] = d.mag_disturbed;
            mag_norm[i] = d.mag_norm_uT;
            mag_dip[i] = d.mag_dip_deg;
          }
        }
      }
    }
    steps_ += n;
    if (n > 0) last_ = diagnostics ? status.back() : est_->diagnostics().last_status;
    py::array_t<double> qa = quat_array(q);
    if (!diagnostics) return qa;
    py::dict d;
    py::array_t<std::uint8_t> st(static_cast<py::ssize_t>(n));
    py::array_t<double> b({static_cast<py::ssize_t>(n), py::ssize_t{3}});
    py::array_t<double> ae(static_cast<py::ssize_t>(n));
    py::array_t<bool> r(static_cast<py::ssize_t>(n));
    for (std::size_t i = 0; i < n; ++i) {
      st.mutable_data()[i] = static_cast<std::uint8_t>(status[i]);
      ae.mutable_data()[i] = acc_err[i];
      r.mutable_data()[i] = rest[i];
      for (std::size_t k = 0; k < 3; ++k) b.mutable_data()[3 * i + k] = bias[3 * i + k];
    }
    d["status"] = st;
    d["gyr_bias"] = b;
    d["acc_norm_rel_error"] = ae;
    d["rest"] = r;
    if (m != nullptr) {
      py::array_t<bool> md(static_cast<py::ssize_t>(n));
      py::array_t<double> mn(static_cast<py::ssize_t>(n));
      py::array_t<double> mp(static_cast<py::ssize_t>(n));
      for (std::size_t i = 0; i < n; ++i) {
        md.mutable_data()[i] = mag_disturbed[i];
        mn.mutable_data()[i] = mag_norm[i];
        mp.mutable_data()[i] = mag_dip[i];
      }
      d["mag_disturbed"] = md;
      d["mag_norm_uT"] = mn;
      d["mag_dip_deg"] = mp;
    }
    return py::make_tuple(qa, d);
  }

  // A filter over arrays, a piece at a time: each piece's samples, steps and orientations stay in the
  // cache and the binding's memory does not grow with the log, so that it adds no per-sample cost to
  // the estimator's own (a smoother needs the whole log at once). The same updates in the same order
  // as one run over all of it.
  py::array_t<double> run_filter(const Array& g, const Array& a, const Array* t, const Array* mag,
                                 double step) {
    const std::size_t n = rows_of(g, a, t, "Estimator.run", mag);
    py::array_t<double> out({static_cast<py::ssize_t>(n), py::ssize_t{4}});
    double* o = out.mutable_data();
    {
      const py::gil_scoped_release unlocked;
      constexpr std::size_t kPiece = 1024;
      std::vector<ImuSampled> samples(std::min(n, kPiece));
      std::vector<double> dt(samples.size());
      std::vector<Quatd> q(samples.size());
      for (std::size_t first = 0; first < n; first += kPiece) {
        const std::size_t m = std::min(kPiece, n - first);
        const std::span<ImuSampled> piece = std::span(samples).first(m);
        fill_samples(g, a, t, 1.0, first, piece, mag);
        for (std::size_t k = 0; k < m; ++k) {
          if (t == nullptr) piece[k].time_s = double(steps_ + first + k) * step;
          dt[k] = t != nullptr ? clock_.step(piece[k].time_s) : step;
        }
        est_->run(piece, std::span(dt).first(m), std::span(q).first(m));
        for (std::size_t k = 0; k < m; ++k) {
          double* row = o + 4 * (first + k);
          row[0] = q[k].w;
          row[1] = q[k].x;
          row[2] = q[k].y;
          row[3] = q[k].z;
        }
      }
    }
    steps_ += n;
    if (n > 0) last_ = est_->diagnostics().last_status;
    return out;
  }

  py::dict counters() const {
    const est::Diagnostics<double> d = est_->diagnostics();
    py::dict out;
    out["samples"] = d.samples;
    out["skipped_nonfinite"] = d.skipped_nonfinite;
    out["skipped_dt"] = d.skipped_dt;
    out["skipped_range"] = d.skipped_range;
    out["acc_rejected"] = d.acc_rejected;
    out["last_status"] = status_name(last_);
    out["acc_norm_rel_error"] = d.acc_norm_rel_error;
    out["gyr_bias"] = py::make_tuple(d.gyr_bias_radps.x(), d.gyr_bias_radps.y(), d.gyr_bias_radps.z());
    out["innovation"] = py::make_tuple(d.innovation.x(), d.innovation.y(), d.innovation.z());
    out["rest"] = d.rest;
    return out;
  }

  py::dict params() const {
    py::dict out;
    for (const auto& p : est_->params()) out[py::str(p.name)] = p.value;
    return out;
  }

  void reset(const py::object& q) {
    if (q.is_none()) {
      est_->reset();
    } else {
      const Array a = Array::ensure(q);
      if (!a || a.size() != 4) throw std::invalid_argument("Estimator.reset: q must be 4 values [w x y z]");
      est_->reset(Quatd{a.data()[0], a.data()[1], a.data()[2], a.data()[3]});
    }
    clock_ = host::StepClock(rate_hz_);
    steps_ = 0;
    last_ = est::UpdateStatus::Ok;
  }

  host::AnyEstimator& any() { return *est_; }
  const std::vector<std::string>& notes() const { return notes_; }
  std::optional<double> rate_hz() const { return rate_hz_; }

 private:
  double nominal_step(const char* what) const {
    if (!rate_hz_)
      throw std::invalid_argument(
          fmt::format("Estimator.{}: without t the estimator needs rate_hz (Hz)", what));
    return 1.0 / *rate_hz_;
  }

  std::unique_ptr<host::AnyEstimator> est_;
  std::optional<double> rate_hz_;
  host::StepClock clock_;
  std::size_t steps_ = 0;  // samples since the start or reset (the time of a sample without t)
  est::UpdateStatus last_ = est::UpdateStatus::Ok;
  std::vector<std::string> notes_;
};

py::list estimator_list() {
  py::list out;
  for (const auto& e : host::list_estimators()) {
    py::list params;
    for (const auto& p : e.params)
      params.append(py::dict(py::arg("name") = p.name, py::arg("default") = p.default_value,
                             py::arg("unit") = p.unit, py::arg("min") = p.min, py::arg("max") = p.max,
                             py::arg("meaning") = p.meaning));
    out.append(
        py::dict(py::arg("name") = e.name, py::arg("summary") = e.summary, py::arg("params") = params));
  }
  return out;
}

}  // namespace

void bind_estimators(py::module_& m) {
  m.attr("DEFAULT_ESTIMATOR") = std::string(host::kDefaultEstimator);
  m.def("estimators", &estimator_list,
        "Every registered estimator as `imulab estimators --json` lists it: name, summary, params (name, "
        "default, unit, min, max, meaning).");
  py::class_<Estimator>(m, "Estimator",
                        R"(An orientation estimator of imulab's registry (`imulab.estimators()`).

Estimator(name="eskf", rate_hz=None, *, precision="double", meta=None, **params)
  rate_hz: Hz, the nominal rate: the step of every sample when no times are given, and of the first
           sample when they are (the pipeline's dt rule).
  precision: "double" or "float" arithmetic.
  meta: a recording's metadata (read()["meta"]): then, as `imulab filter` does, the sensor's delay
        becomes the latency and its ranges the input limits (`notes` says what was applied).
  params: the estimator's parameters by name (units as `imulab estimators` lists them).
Orientation: quaternion [w x y z], Hamilton, sensor to earth (ENU). Raises ValueError naming the
estimator, the key, the value and the valid range.)")
      .def(py::init<const std::string&, std::optional<double>, const std::string&, const py::object&,
                    const py::kwargs&>(),
           py::arg("name") = std::string(host::kDefaultEstimator), py::arg("rate_hz") = py::none(),
           py::kw_only(), py::arg("precision") = "double", py::arg("meta") = py::none())
      .def("update", &Estimator::update, py::arg("gyr"), py::arg("acc"), py::arg("mag") = py::none(),
           py::arg("t") = py::none(),
           "One sample: gyr (rad/s, 3), acc (m/s², 3), mag (µT, 3, sensor frame; None or NaN: no "
           "reading with this sample), t (s; None: one nominal step after the last). Returns the "
           "orientation after it, [w x y z].")
      .def("run", &Estimator::run, py::arg("gyr"), py::arg("acc"), py::arg("mag") = py::none(),
           py::arg("t") = py::none(), py::kw_only(), py::arg("diagnostics") = false,
           R"(Every sample of gyr (rad/s, N×3) and acc (m/s², N×3), with magnetometer readings mag (µT,
N×3, sensor frame; a row of NaN: no reading with that sample, as read() gives a slower magnetometer;
None: 6-D) and times t (s, N; None: the nominal step), continuing from the current state: bit for bit
what update() per sample gives, in one C++ loop (with mag, `imulab filter --mag`). Returns the N×4
orientations [w x y z]; a smoother's result over the whole of the arrays. With diagnostics=True, a
tuple (q, dict) with per sample: status (uint8: 0 ok, 1 acc_rejected, 2 skipped_nonfinite,
3 skipped_dt, 4 skipped_range), gyr_bias (rad/s, N×3), acc_norm_rel_error (| |a| − g | / g), rest
(bool), and with mag: mag_disturbed (bool), mag_norm_uT (µT) and mag_dip_deg (°), the learnt field;
a smoother's are those of its forward filter.)")
      .def("reset", &Estimator::reset, py::arg("q") = py::none(),
           "Back to the start (or to orientation q, [w x y z]); the time starts again.")
      .def(
          "set_param",
          [](Estimator& e, const std::string& key, double value) { e.any().set_param(key, value); },
          py::arg("key"), py::arg("value"), "Changes one parameter through its setter (state kept, no jump).")
      .def_property_readonly(
          "q", [](Estimator& e) { return quat_array({e.any().orientation()}); },
          "The current orientation [w x y z].")
      .def_property_readonly("params", &Estimator::params, "The current parameter values (units as listed).")
      .def_property_readonly(
          "diagnostics", &Estimator::counters,
          "Counters since the start (samples, skipped_*, acc_rejected) and the last sample's "
          "status, acc_norm_rel_error, gyr_bias (rad/s), innovation, rest.")
      .def_property_readonly("name", [](Estimator& e) { return std::string(e.any().name()); })
      .def_property_readonly(
          "precision",
          [](Estimator& e) { return e.any().precision() == host::Precision::Float ? "float" : "double"; })
      .def_property_readonly(
          "smoother", [](Estimator& e) { return e.any().smoother(); },
          "True for an offline smoother: run() gives its result over the whole stream.")
      .def_property_readonly("rate_hz", &Estimator::rate_hz, "Hz, the nominal rate (None: not given).")
      .def_property_readonly(
          "notes", &Estimator::notes,
          "What was taken from `meta` (the sensor's delay, its ranges), as `imulab filter` "
          "says it on stderr.");
}

}  // namespace imulab::python
