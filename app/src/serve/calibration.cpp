// Calibration on the page: hold still (gyro bias), the guided multi-position accelerometer
// calibration (host::PoseCollector, imu_tk's method), the magnetometer's hard and soft iron from
// readings taken while the board turns (host::fit_magnetometer, with its sphere coverage live), the
// applied calibration as a file, saved calibrations by name, clear. What is applied goes into the
// pipeline as one correction (host::CalibrationCorrection: core's apply, as the firmware and
// `record --calibration` use it).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <regex>
#include <span>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <Eigen/Geometry>

#include "imulab/calib/calibration.hpp"
#include "imulab/calib/mag_calibration.hpp"
#include "imulab/io/calibration_file.hpp"
#include "serve.hpp"

// Last: it pulls in <resolv.h>, whose macros clash with Eigen's parameter names.
#include <httplib.h>

namespace imulab::app::serve {

namespace {

namespace fs = std::filesystem;

// The first n raw samples from the moment it is added to the pipeline.
class Capture final : public host::SampleSink {
 public:
  explicit Capture(std::size_t n) : n_(n) { samples_.reserve(n); }
  void on_samples(std::span<const host::ProcessedSample> s) override {
    std::lock_guard lock(mutex_);
    for (const auto& p : s)
      if (samples_.size() < n_) samples_.push_back(p.raw.imu);
    if (samples_.size() >= n_) cv_.notify_all();
  }
  std::vector<ImuSampled> wait(std::chrono::milliseconds limit) {
    std::unique_lock lock(mutex_);
    cv_.wait_for(lock, limit, [&] { return samples_.size() >= n_; });
    return samples_;
  }

 private:
  std::size_t n_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<ImuSampled> samples_;
};

// The guided accelerometer calibration: every raw sample into a PoseCollector (bounded: ten minutes
// at the source's rate), which tells the page the poses done and missing.
class PoseSink final : public host::SampleSink {
 public:
  PoseSink(std::size_t max_samples, double still_s) : max_(max_samples), still_s_(still_s) {}
  // The fit needs a still start (its noise thresholds come from it): until the last still_s seconds
  // of samples are still (accelerometer std below the fit's limit), the oldest ones are dropped, so the user
  // may press Start and then put the board down.
  void on_samples(std::span<const host::ProcessedSample> s) override {
    std::lock_guard lock(mutex_);
    for (const auto& p : s) {
      if (started_) {
        if (collector_.size() < max_) collector_.add(p.raw.imu);
        continue;
      }
      push_lead(p.raw.imu);
      while (lead_.back().time_s - lead_.front().time_s > still_s_) pop_lead();
      if (lead_.back().time_s - lead_.front().time_s >= 0.99 * still_s_ && lead_still()) {
        started_ = true;
        for (const auto& x : lead_) collector_.add(x);
        lead_.clear();
      }
    }
  }
  std::size_t size() const {
    std::lock_guard lock(mutex_);
    return collector_.size();
  }
  bool full() const { return size() >= max_; }
  // What was found stays found: a new sample can move the detector's threshold and merge or split an
  // interval, but poses the user has held do not turn undone on the page (the fit uses every sample).
  host::PoseCoverage status() const {
    std::lock_guard lock(mutex_);
    if (!started_) {
      host::PoseCoverage w;
      w.message = "hold the board still to start (2 s)";
      return w;
    }
    host::PoseCoverage c = collector_.status();
    if (best_ && best_->enough && !c.enough) return *best_;
    if (c.enough || !best_ || c.distinct_poses >= best_->distinct_poses) best_ = c;
    return c;
  }
  host::AccelCalibrationResult fit() const {
    std::lock_guard lock(mutex_);
    return collector_.fit();
  }

 private:
  // Running sums over the window, so the per-sample check costs the same at any rate.
  void push_lead(const ImuSampled& x) {
    lead_.push_back(x);
    sum_ += x.acc_sensor_mps2;
    sq_ += x.acc_sensor_mps2.cwiseProduct(x.acc_sensor_mps2);
  }
  void pop_lead() {
    const host::Vec3d& a = lead_.front().acc_sensor_mps2;
    sum_ -= a;
    sq_ -= a.cwiseProduct(a);
    lead_.pop_front();
  }
  bool lead_still() const {
    const double n = static_cast<double>(lead_.size());
    const host::Vec3d var = sq_ / n - (sum_ / n).cwiseProduct(sum_ / n);
    return var.maxCoeff() < std::pow(host::MultiPositionParams{}.max_init_acc_std_mps2 * 0.5, 2);
  }

  std::size_t max_;
  double still_s_;
  bool started_ = false;
  std::deque<ImuSampled> lead_;  // the last still_s of samples before the start
  host::Vec3d sum_ = host::Vec3d::Zero(), sq_ = host::Vec3d::Zero();  // m/s², (m/s²)² over lead_
  mutable std::mutex mutex_;
  host::PoseCollector collector_;
  mutable std::optional<host::PoseCoverage> best_;  // the most complete coverage reported so far
};

// The magnetometer calibration: every raw reading (before any calibration: the fit is of the chip's
// own readings) while the user turns the board, at most max_readings of them.
class MagSink final : public host::SampleSink {
 public:
  explicit MagSink(std::size_t max_readings) : max_(max_readings) { readings_.reserve(max_readings); }
  void on_samples(std::span<const host::ProcessedSample> s) override {
    std::lock_guard lock(mutex_);
    for (const auto& p : s)
      if (p.raw.imu.has_mag() && readings_.size() < max_) readings_.push_back(p.raw.imu);
  }
  std::vector<ImuSampled> readings() const {
    std::lock_guard lock(mutex_);
    return readings_;
  }
  std::size_t max() const { return max_; }

 private:
  std::size_t max_;
  mutable std::mutex mutex_;
  std::vector<ImuSampled> readings_;
};

// What the page's sphere shows of the readings so far: a trial fit (its figures, or why it refuses),
// the sphere's 100 equal-area bins the corrected directions hit (about the readings' mean while no fit
// holds), and a bounded, evenly spaced subset of the raw points.
json mag_progress(const std::vector<ImuSampled>& r, std::size_t max_readings) {
  constexpr std::size_t kMaxPoints = 600;  // points drawn on the page (MotionCal keeps 650)
  json j = {{"active", true}, {"readings", r.size()}, {"full", r.size() >= max_readings}};
  json points = json::array();
  const std::size_t stride = std::max<std::size_t>(1, (r.size() + kMaxPoints - 1) / kMaxPoints);
  for (std::size_t i = 0; i < r.size(); i += stride) {
    const host::Vec3d& m = r[i].mag_sensor_uT;
    points.push_back({m.x(), m.y(), m.z()});
  }
  j["points_uT"] = points;
  host::Vec3d centre = host::Vec3d::Zero();
  for (const auto& x : r) centre += x.mag_sensor_uT;
  if (!r.empty()) centre /= static_cast<double>(r.size());
  Eigen::Matrix3d soft = Eigen::Matrix3d::Identity();
  std::optional<host::MagFitResult> fit;
  try {
    fit = host::fit_magnetometer(r);
    j["message"] = "ready: the fit holds";
  } catch (const host::CalibrationError& e) {
    j["message"] = e.what();
  }
  std::vector<host::Vec3d> corrected;
  corrected.reserve(r.size());
  double field = 0.0;
  if (fit) {
    centre = fit->cal.hard_iron_uT;
    soft = fit->cal.soft_iron;
    field = fit->field_uT;
  }
  for (const auto& x : r) corrected.push_back(soft * (x.mag_sensor_uT - centre));
  if (!fit) {
    for (const auto& c : corrected) field += c.norm();
    if (!corrected.empty()) field /= static_cast<double>(corrected.size());
  }
  const host::MagQuality q = fit ? fit->quality : host::mag_quality(corrected, field);
  std::array<int, host::kSphereBins> bins{};
  for (const auto& c : corrected)
    if (c.squaredNorm() > 0.0) bins[std::size_t(host::sphere_bin(c))] = 1;
  j["fit_ok"] = fit.has_value();
  j["centre_uT"] = {centre.x(), centre.y(), centre.z()};
  j["soft_iron"] = {{soft(0, 0), soft(0, 1), soft(0, 2)},
                    {soft(1, 0), soft(1, 1), soft(1, 2)},
                    {soft(2, 0), soft(2, 1), soft(2, 2)}};
  j["field_uT"] = field;
  j["bins"] = bins;
  j["coverage_percent"] = q.coverage_percent;
  j["gaps_percent"] = q.gaps_percent;
  j["variance_percent"] = q.variance_percent;
  j["wobble_percent"] = q.wobble_percent;
  j["fit_error_percent"] = q.fit_error_percent;
  return j;
}

// One line for the page: what the applied calibration corrects.
std::string describe_calibration(const host::CalibrationFile& c, const std::string& origin) {
  std::vector<std::string> parts;
  if (c.gyr_method != "none") {
    const host::Vec3d b = c.cal.gyr.bias * (180.0 / M_PI);
    parts.push_back(
        fmt::format("gyro bias [{:.3f}, {:.3f}, {:.3f}] °/s ({})", b.x(), b.y(), b.z(), c.gyr_method));
  }
  if (c.acc_method != "none") {
    const host::Vec3d b = c.cal.acc.bias / 9.80665 * 1000.0;
    parts.push_back(fmt::format("accelerometer {} (bias [{:.1f}, {:.1f}, {:.1f}] mg)", c.acc_method, b.x(),
                                b.y(), b.z()));
  }
  if (c.cal.apply_mag) {
    const host::Vec3d& h = c.cal.mag.hard_iron_uT;
    parts.push_back(fmt::format("magnetometer {} (hard iron [{:.1f}, {:.1f}, {:.1f}] µT)", c.mag_method,
                                h.x(), h.y(), h.z()));
  }
  if (c.cal.apply_mounting) {
    const double turn = Eigen::AngleAxisd(c.cal.board_from_sensor).angle() * (180.0 / M_PI);
    parts.push_back(fmt::format("mounting {:.2f}° ({})", turn, c.mounting_method));
  }
  std::string d = fmt::format("{}", fmt::join(parts, ", "));
  if (!origin.empty()) d += " from " + origin;
  return d;
}

// The gyro at rest: mean rate and its worst per-axis spread.
struct Rest {
  host::Vec3d gyr_mean_radps;
  double gyr_worst_std_radps;
};

Rest rest(const std::vector<ImuSampled>& s) {
  host::Vec3d mean = host::Vec3d::Zero();
  for (const auto& x : s) mean += x.gyr_sensor_radps;
  const double n = static_cast<double>(s.size());
  mean /= n;
  double worst_std = 0.0;
  for (int a = 0; a < 3; ++a) {
    double v = 0.0;
    for (const auto& x : s) v += (x.gyr_sensor_radps[a] - mean[a]) * (x.gyr_sensor_radps[a] - mean[a]);
    worst_std = std::max(worst_std, std::sqrt(v / n));
  }
  return {mean, worst_std};
}

bool valid_calibration_name(const std::string& n) {
  static const std::regex re(R"([A-Za-z0-9][A-Za-z0-9_.-]{0,63})");
  return std::regex_match(n, re) && n.find("..") == std::string::npos;
}

// The calibration the page built or loaded, and the guided calibration running, if one is.
class Calibrations {
 public:
  explicit Calibrations(Dashboard& d) : d_(d) {}

  std::mutex mutex;  // guards everything below and the pipeline's correction
  host::CalibrationFile cal{};
  std::string origin;  // the file it was loaded from; empty when built on the page
  std::shared_ptr<PoseSink> poses;
  std::shared_ptr<MagSink> mag;

  // Puts `cal` into the pipeline as one correction (none when it corrects nothing).
  void apply_locked() {
    cal.cal.apply_acc = cal.acc_method != "none";
    cal.cal.apply_gyr = cal.gyr_method != "none";
    if (!cal.cal.apply_acc && !cal.cal.apply_gyr && !cal.cal.apply_mag && !cal.cal.apply_mounting) {
      d_.pipeline.set_correction(nullptr);
      return;
    }
    d_.pipeline.set_correction(
        std::make_shared<host::CalibrationCorrection>(cal, describe_calibration(cal, origin)));
  }
  bool applied_locked() const {
    return cal.acc_method != "none" || cal.gyr_method != "none" || cal.cal.apply_mag ||
           cal.cal.apply_mounting;
  }

  json coverage_locked() const {
    json j = {{"active", poses != nullptr}};
    if (!poses) return j;
    const host::PoseCoverage c = poses->status();
    json done = json::array(), missing = json::array();
    for (const auto f : c.faces_done) done.push_back(host::face_name(f));
    for (const auto f : c.faces_missing) missing.push_back(host::face_name(f));
    j["samples"] = poses->size();
    j["full"] = poses->full();
    j["poses"] = c.poses.size();
    j["distinct_poses"] = c.distinct_poses;
    j["faces_done"] = done;
    j["faces_missing"] = missing;
    j["enough"] = c.enough;
    j["message"] = c.message;
    return j;
  }

  json saved() const {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(d_.args.calibrations))
      if (e.is_regular_file() && e.path().extension() == ".json") names.push_back(e.path().stem().string());
    std::sort(names.begin(), names.end());
    return {{"directory", fs::absolute(d_.args.calibrations).string()}, {"calibrations", names}};
  }

  // The saved calibration `name` (validated), or 404.
  fs::path saved_path(const std::string& name, bool must_exist) const {
    if (!valid_calibration_name(name))
      throw HttpError(
          400,
          fmt::format("'{}' is not a valid calibration name (letters, digits, _ . -; at most 64)", name));
    fs::path p = fs::path(d_.args.calibrations) / (name + ".json");
    if (must_exist && !fs::is_regular_file(p)) throw HttpError(404, fmt::format("no calibration '{}'", name));
    return p;
  }

 private:
  Dashboard& d_;
};

// "Hold still": the mean gyro rate over `seconds` becomes the bias, refused when the board moved.
json gyro_bias(Dashboard& d, Calibrations& c, double seconds) {
  const auto st = d.pipeline.status();
  if (!st.running) throw HttpError(409, "no source is connected");
  const double rate = st.rate_hz > 0.0 ? st.rate_hz : 200.0;
  auto cap = std::make_shared<Capture>(static_cast<std::size_t>(seconds * rate));
  d.pipeline.add_sink(cap);
  const auto s = cap->wait(std::chrono::milliseconds(static_cast<int>(seconds * 1500.0 + 1000.0)));
  d.pipeline.remove_sink(cap);
  if (s.size() < 10) throw HttpError(409, "too few samples arrived during the capture");
  const Rest r = rest(s);
  // Still: gyro spread below 0.5 °/s per axis (MPU6050 noise is ~0.05 °/s rms at 200 Hz).
  constexpr double kStillStd = 0.5 * M_PI / 180.0;
  if (r.gyr_worst_std_radps > kStillStd)
    throw HttpError(422, fmt::format("the board moved during the capture (gyro spread {:.2f} °/s, "
                                     "at most {:.2f} °/s): hold it still and try again",
                                     r.gyr_worst_std_radps * 180.0 / M_PI, kStillStd * 180.0 / M_PI));
  {
    std::lock_guard lock(c.mutex);
    c.cal.cal.gyr = {};
    c.cal.cal.gyr.bias = r.gyr_mean_radps;
    c.cal.gyr_method = "rest";
    c.cal.created_utc = host::utc_now_iso8601();
    c.cal.source =
        fmt::format("dashboard: {:.1f} s still, {}", seconds, d.pipeline.status().source_description);
    c.origin.clear();
    c.apply_locked();
  }
  json out = d.status();
  out["gyro_bias_radps"] = {r.gyr_mean_radps.x(), r.gyr_mean_radps.y(), r.gyr_mean_radps.z()};
  out["gyro_std_dps"] = r.gyr_worst_std_radps * 180.0 / M_PI;
  out["samples"] = s.size();
  return out;
}

// The guided calibration's fit (imu_tk's multi-position method), applied at once.
json accel_fit(Dashboard& d, Calibrations& c, const json& j) {
  only_keys(j, {"method"});
  // The guided flow collects free poses: the imu_tk fit. (The thesis' three-point method needs the six
  // faces exactly; `imulab calibrate accel --method three-point` has it.)
  const std::string method = j.contains("method") ? string_field(j, "method") : "multi-position";
  if (method != "multi-position")
    throw HttpError(400,
                    fmt::format("field 'method' = '{}': the guided calibration fits multi-position", method));
  std::lock_guard lock(c.mutex);
  if (!c.poses) throw HttpError(409, "no guided calibration is running (start one first)");
  host::AccelCalibrationResult r;
  try {
    r = c.poses->fit();
  } catch (const host::CalibrationError& e) {
    throw HttpError(422, e.what());  // too few or too similar poses, failed check: say which
  }
  d.pipeline.remove_sink(c.poses);
  c.poses.reset();
  c.cal.cal.acc = r.cal;
  c.cal.acc_method = r.method;
  c.cal.created_utc = host::utc_now_iso8601();
  c.cal.source = "dashboard: guided " + r.method + " calibration";
  host::put_report(c.cal, "accelerometer", r.report_json());
  c.origin.clear();
  c.apply_locked();
  json out = d.status();
  out["fit"] = json::parse(r.report_json());
  return out;
}

// The magnetometer's fit from the readings taken, applied at once (before the mounting, as core's
// apply does); the other sensors' calibration stays.
json mag_fit(Dashboard& d, Calibrations& c) {
  std::lock_guard lock(c.mutex);
  if (!c.mag) throw HttpError(409, "no magnetometer calibration is running (start one first)");
  host::MagFitResult r;
  try {
    r = host::fit_magnetometer(c.mag->readings());
  } catch (const host::CalibrationError& e) {
    throw HttpError(422, e.what());  // too few, planar, too little covered, not one ellipsoid: say which
  }
  d.pipeline.remove_sink(c.mag);
  c.mag.reset();
  c.cal.cal.mag = r.cal;
  c.cal.cal.apply_mag = true;
  c.cal.mag_method = "ellipsoid";
  c.cal.mag_field_uT = r.field_uT;
  c.cal.created_utc = host::utc_now_iso8601();
  c.cal.source = "dashboard: magnetometer ellipsoid fit";
  host::put_report(c.cal, "magnetometer", r.report_json());
  c.origin.clear();
  c.apply_locked();
  json out = d.status();
  out["fit"] = json::parse(r.report_json());
  return out;
}

}  // namespace

void add_calibration_routes(Http& http, Dashboard& d) {
  auto c = std::make_shared<Calibrations>(d);
  if (!d.args.calibration.empty()) {
    std::lock_guard lock(c->mutex);
    c->cal = host::load_calibration(d.args.calibration);
    c->origin = fs::path(d.args.calibration).filename().string();
    c->apply_locked();
  }

  http.post("/api/calibration/gyro-bias", [&d, c](const httplib::Request& req, auto&) {
    const json j = body_object(req);
    only_keys(j, {"seconds"});
    return gyro_bias(d, *c, j.contains("seconds") ? number_field(j, "seconds", 0.2, 30.0) : 2.0);
  });
  http.post("/api/calibration/clear", [&d, c](const httplib::Request& req, auto&) {
    only_keys(body_object(req), {});
    std::lock_guard lock(c->mutex);
    c->cal = {};
    c->origin.clear();
    c->apply_locked();
    return d.status();
  });

  http.post("/api/calibration/accel/start", [&d, c](const httplib::Request& req, auto&) {
    only_keys(body_object(req), {});
    const auto st = d.pipeline.status();
    if (!st.running) throw HttpError(409, "no source is connected");
    std::lock_guard lock(c->mutex);
    if (c->poses) d.pipeline.remove_sink(c->poses);
    const double rate = st.rate_hz > 0.0 ? st.rate_hz : 200.0;
    const double init_s = host::MultiPositionParams{}.init_s;
    c->poses = std::make_shared<PoseSink>(static_cast<std::size_t>(600.0 * rate), init_s + 0.2);
    d.pipeline.add_sink(c->poses);
    return c->coverage_locked();
  });
  http.get("/api/calibration/accel", [c](const auto&, auto&) {
    std::lock_guard lock(c->mutex);
    return c->coverage_locked();
  });
  http.post("/api/calibration/accel/cancel", [&d, c](const httplib::Request& req, auto&) {
    only_keys(body_object(req), {});
    std::lock_guard lock(c->mutex);
    if (c->poses) d.pipeline.remove_sink(c->poses);
    c->poses.reset();
    return c->coverage_locked();
  });
  http.post("/api/calibration/accel/fit",
            [&d, c](const httplib::Request& req, auto&) { return accel_fit(d, *c, body_object(req)); });

  // The magnetometer: readings while the board turns through every orientation, the live sphere, the fit.
  http.post("/api/calibration/mag/start", [&d, c](const httplib::Request& req, auto&) {
    only_keys(body_object(req), {});
    const auto st = d.pipeline.status();
    if (!st.running) throw HttpError(409, "no source is connected");
    if (!st.magnetometer_available) throw HttpError(409, "the source has no magnetometer");
    std::lock_guard lock(c->mutex);
    if (c->mag) d.pipeline.remove_sink(c->mag);
    // Two minutes of a 100 Hz magnetometer (AK8963, HMC5883L at their fastest continuous rates).
    c->mag = std::make_shared<MagSink>(12000);
    d.pipeline.add_sink(c->mag);
    return mag_progress({}, c->mag->max());
  });
  http.get("/api/calibration/mag", [c](const auto&, auto&) {
    std::shared_ptr<MagSink> m;
    {
      std::lock_guard lock(c->mutex);
      m = c->mag;
    }
    if (!m) return json{{"active", false}};
    return mag_progress(m->readings(), m->max());  // outside the lock: the fit takes milliseconds
  });
  http.post("/api/calibration/mag/cancel", [&d, c](const httplib::Request& req, auto&) {
    only_keys(body_object(req), {});
    std::lock_guard lock(c->mutex);
    if (c->mag) d.pipeline.remove_sink(c->mag);
    c->mag.reset();
    return json{{"active", false}};
  });
  http.post("/api/calibration/mag/fit", [&d, c](const httplib::Request& req, auto&) {
    only_keys(body_object(req), {});
    return mag_fit(d, *c);
  });

  // The applied calibration as a file (download), saved beside the others, or loaded from them.
  http.get("/api/calibration", [c](const auto&, httplib::Response& res) {
    std::lock_guard lock(c->mutex);
    if (!c->applied_locked()) throw HttpError(404, "no calibration is applied");
    res.set_header("Content-Disposition", "attachment; filename=\"calibration.json\"");
    res.set_content(host::calibration_to_json(c->cal), "application/json");
    return json{};
  });
  http.get("/api/calibrations", [c](const auto&, auto&) { return c->saved(); });
  http.post("/api/calibration/save", [c](const httplib::Request& req, auto&) {
    const json j = body_object(req);
    only_keys(j, {"name"});
    const std::string name = string_field(j, "name");
    const fs::path p = c->saved_path(name, false);
    std::lock_guard lock(c->mutex);
    if (!c->applied_locked()) throw HttpError(409, "no calibration is applied: nothing to save");
    host::save_calibration(p.string(), c->cal);
    json out = c->saved();
    out["saved"] = name;
    return out;
  });
  http.post("/api/calibration/load", [&d, c](const httplib::Request& req, auto&) {
    const json j = body_object(req);
    only_keys(j, {"name"});
    const std::string name = string_field(j, "name");
    const fs::path p = c->saved_path(name, true);
    host::CalibrationFile file;
    try {
      file = host::load_calibration(p.string());
    } catch (const std::exception& e) {
      throw HttpError(422, e.what());  // names the file, the field and the value
    }
    std::lock_guard lock(c->mutex);
    c->cal = std::move(file);
    c->origin = name;
    c->apply_locked();
    return d.status();
  });
}

}  // namespace imulab::app::serve
