// imulab serve — the live dashboard: the pipeline (host/pipeline.hpp) on the simulated board, a log
// replay or a serial port, and an HTTP server (cpp-httplib) with the built page and its API
// (docs/dashboard.md). Listens on 127.0.0.1 unless told otherwise; every request is validated.
#include <array>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <regex>
#include <span>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <pthread.h>
#include <sys/resource.h>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "imulab/calib/calibration.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/hdf5/log_io.hpp"
#include "imulab/io/calibration_file.hpp"
#include "imulab/live/serial.hpp"
#include "imulab/live/serial_source.hpp"
#include "imulab/pipeline/pipeline.hpp"
#include "imulab/sim/scenario.hpp"
#include "imulab/version.hpp"
#include "serve/http.hpp"

// Last: it pulls in <resolv.h>, whose macros clash with Eigen's parameter names.
#include <httplib.h>

#ifndef IMULAB_WEB_DIR
#define IMULAB_WEB_DIR ""
#endif

namespace imulab::app {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using namespace std::chrono_literals;
using http::bool_field;
using http::HttpError;
using http::integer_field;
using http::number_field;
using http::only_keys;
using http::string_field;

struct ServeArgs {
  std::string listen = "127.0.0.1:8080";
  std::string token;  // the access token beyond loopback (empty: one is drawn at start)
  std::string replay;
  double speed = 1.0;
  bool loop = false;
  std::string serial_port;
  std::vector<std::string> allowed_ports;  // --allow-port: more paths the page may open
  int baud = 115200;
  std::string link_mode = "auto";  // auto, binary, text (the sketch's lines, default column map)
  std::string calibration;         // calibration file applied to every sample
  std::string calibrations;        // directory the page saves calibrations to and loads them from
  double rate_hz = 200.0;
  std::uint64_t seed = 1;
  std::string scenario = "random-motion";
  std::vector<std::string> estimators;
  std::string recordings = "recordings";
  std::string web = IMULAB_WEB_DIR;
  // 60 frames/s (the most the API allows): a sample waits at most 1/60 s for its frame, a third of the
  // page's 100 ms budget at 30/s but a sixth at 60/s (docs/dashboard.md, measurements).
  double stream_rate = 60.0;
  double quit_after_s = 0.0;
};

// ---- The page's own files, read once at start-up: nothing else is ever served. -------------------

struct StaticFile {
  std::string body;
  std::string type;
};

std::string mime_type(const fs::path& p) {
  static const std::map<std::string, std::string> types = {{".html", "text/html; charset=utf-8"},
                                                           {".js", "text/javascript; charset=utf-8"},
                                                           {".css", "text/css; charset=utf-8"},
                                                           {".svg", "image/svg+xml"},
                                                           {".png", "image/png"},
                                                           {".ico", "image/x-icon"},
                                                           {".json", "application/json"},
                                                           {".map", "application/json"},
                                                           {".woff2", "font/woff2"},
                                                           {".txt", "text/plain; charset=utf-8"}};
  const auto it = types.find(p.extension().string());
  return it == types.end() ? "application/octet-stream" : it->second;
}

std::map<std::string, StaticFile> load_page(const std::string& dir) {
  std::map<std::string, StaticFile> files;
  if (dir.empty() || !fs::is_regular_file(fs::path(dir) / "index.html")) return files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    std::ifstream in(e.path(), std::ios::binary);
    std::ostringstream ss;
    ss << in.rdbuf();
    const std::string url = "/" + fs::relative(e.path(), dir).generic_string();
    files[url] = {ss.str(), mime_type(e.path())};
  }
  files["/"] = files["/index.html"];
  return files;
}

// ---- Request validation helpers -------------------------------------------------------------------

json body_object(const httplib::Request& req) {
  return http::body_object(req.body, req.get_header_value("Content-Type"));
}

// A recording's file name: letters, digits, '-', '_', '.', ending in .csv; never a path.
bool valid_recording_name(const std::string& name) {
  static const std::regex re(R"([A-Za-z0-9][A-Za-z0-9._-]{0,120}\.csv)");
  return std::regex_match(name, re) && name.find("..") == std::string::npos;
}

// ---- Gyro bias from rest ("hold still") -----------------------------------------------------------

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
  std::string d = fmt::format("{}", fmt::join(parts, ", "));
  if (!origin.empty()) d += " from " + origin;
  return d;
}

// The baud rates a serial source may be opened with (termios' standard set from 9600 up).
constexpr std::array<unsigned, 7> kBauds{9600, 38400, 57600, 115200, 230400, 460800, 921600};

host::LinkMode parse_link_mode(const std::string& m) {
  if (m == "auto") return host::LinkMode::Auto;
  if (m == "binary") return host::LinkMode::Binary;
  if (m == "text") return host::LinkMode::Text;
  throw std::invalid_argument(fmt::format("link mode '{}': expected auto, binary or text", m));
}

std::unique_ptr<host::Source> serial_source(const std::string& port, unsigned baud, host::LinkMode mode) {
  host::LiveOptions o;
  o.port = port;
  o.baud = baud;
  o.mode = mode;
  return std::make_unique<host::SerialSource>(o);
}

// ---- The server ---------------------------------------------------------------------------------

// At most this many connections are served at once (each on its own thread: http::ConnectionThreads);
// more wait for one to end.
constexpr std::size_t kMaxConnections = 1024;

// cpp-httplib's task queue, on threads of one connection each.
class ConnectionQueue final : public httplib::TaskQueue {
 public:
  explicit ConnectionQueue(std::size_t n) : threads_(n) {}
  void enqueue(std::function<void()> fn) override { threads_.enqueue(std::move(fn)); }
  void shutdown() override { threads_.shutdown(); }

 private:
  http::ConnectionThreads threads_;
};

class Dashboard {
 public:
  explicit Dashboard(const ServeArgs& a) : args_(a), pipeline_(make_options(a)) {
    fs::create_directories(args_.recordings);
    if (args_.calibrations.empty())
      args_.calibrations = (fs::path(args_.recordings) / "calibrations").string();
    fs::create_directories(args_.calibrations);
    page_ = load_page(args_.web);
  }

  static host::PipelineOptions make_options(const ServeArgs& a) {
    host::PipelineOptions o;
    o.stream_rate_hz = a.stream_rate;
    for (const auto& name : a.estimators) o.estimators.push_back({name, {}});
    return o;
  }

  std::unique_ptr<host::Source> sim_source(double rate_hz, std::uint64_t seed, const std::string& scenario,
                                           double speed = 1.0) {
    host::SimulatedSource::Options o;
    o.speed = speed;
    o.config.rate_hz = rate_hz;
    o.config.seed = seed;
    o.scenario = scenario;
    if (scenario != "random-motion") o.duration_s = 0.0;  // the scenario's own length
    return std::make_unique<host::SimulatedSource>(o);
  }

  int run() {
    if (!args_.calibration.empty()) {
      std::lock_guard lock(cal_mutex_);
      cal_ = host::load_calibration(args_.calibration);
      cal_origin_ = fs::path(args_.calibration).filename().string();
      apply_calibration_locked();
    }
    if (!args_.replay.empty()) {
      pipeline_.set_source(host::ReplaySource::open(args_.replay, args_.speed, args_.loop));
    } else if (!args_.serial_port.empty()) {
      pipeline_.set_source(serial_source(args_.serial_port, static_cast<unsigned>(args_.baud),
                                         parse_link_mode(args_.link_mode)));
    } else {
      pipeline_.set_source(sim_source(args_.rate_hz, args_.seed, args_.scenario));
    }
    const http::ListenAddress at = http::parse_listen(args_.listen);
    if (!at.loopback) {
      const std::string token = args_.token.empty() ? http::new_token() : args_.token;
      guard_.emplace(false, token);
      std::fprintf(stderr,
                   "imulab serve: WARNING: listening on %s, which other machines may reach. Anyone who "
                   "can reach it can record, calibrate and open serial ports, so every request needs "
                   "the access token (--token, or the one drawn now): open the link below, or send "
                   "Authorization: Bearer TOKEN. Listen on 127.0.0.1 unless you need this.\n",
                   at.host.c_str());
    } else {
      guard_.emplace(true, args_.token);
    }
    routes();
    pipeline_.start();
    server_.new_task_queue = [] { return new ConnectionQueue(kMaxConnections); };
    // A bounded send buffer per connection (no kernel autotuning to megabytes), so a stalled client's
    // socket fills within seconds; its write then times out and the client is cut off.
    server_.set_socket_options([this](socket_t sock) {
      if (listen_fd_ < 0) listen_fd_ = sock;  // the first socket made is the listening one
      int yes = 1;
      setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
      int sndbuf = 256 * 1024;
      setsockopt(sock, SOL_SOCKET, SO_SNDBUF, &sndbuf, sizeof sndbuf);
    });
    server_.set_write_timeout(2s);
    server_.set_read_timeout(5s);
    server_.set_payload_max_length(1 << 20);
    const int bound = at.port == 0 ? server_.bind_to_any_port(at.host)
                                   : (server_.bind_to_port(at.host, at.port) ? at.port : -1);
    if (bound < 0) throw std::runtime_error(fmt::format("cannot listen on {} (in use?)", args_.listen));
    // Debian's cpp-httplib is a compiled library that listens with a backlog of 5 pending connections;
    // 50 stream clients connecting at once overflow it, and a connection whose handshake is dropped
    // waits for SYN retries (1, 3, 7, 15 s): one of the browser test's 50 clients got nothing in 13 s
    // on a loaded machine. listen() again on the bound socket raises the backlog.
    if (listen_fd_ >= 0) ::listen(listen_fd_, 128);
    port_ = bound;
    const bool v6 = at.host.find(':') != std::string::npos;
    std::printf("imulab serve: http://%s%s%s:%d/%s  (%s)\n", v6 ? "[" : "", at.host.c_str(), v6 ? "]" : "",
                bound, at.loopback ? "" : ("?token=" + guard_->token()).c_str(),
                pipeline_.status().source_description.c_str());
    if (page_.empty())
      std::printf("imulab serve: no built page in '%s' (run scripts/setup.sh build); the API works\n",
                  args_.web.c_str());
    std::fflush(stdout);
    std::thread quitter;
    if (args_.quit_after_s > 0.0)
      quitter = std::thread([this] {
        std::unique_lock lock(quit_mutex_);
        quit_cv_.wait_for(lock, std::chrono::duration<double>(args_.quit_after_s), [&] { return quitting_; });
        server_.stop();
      });
    server_.listen_after_bind();
    {
      std::lock_guard lock(quit_mutex_);
      quitting_ = true;
    }
    quit_cv_.notify_all();
    if (quitter.joinable()) quitter.join();
    pipeline_.stop();
    return 0;
  }

  void stop() { server_.stop(); }

 private:
  using Handler = std::function<json(const httplib::Request&, httplib::Response&)>;

  // Wraps an API handler: JSON out, HttpError → its status, invalid_argument → 400.
  httplib::Server::Handler api(Handler h) {
    return [h = std::move(h)](const httplib::Request& req, httplib::Response& res) {
      int status = 200;
      json out;
      try {
        out = h(req, res);
      } catch (const HttpError& e) {
        status = e.status;
        out = {{"error", e.what()}};
      } catch (const std::invalid_argument& e) {
        status = 400;
        out = {{"error", e.what()}};
      } catch (const host::InputError& e) {
        status = 400;
        out = {{"error", e.what()}};
      } catch (const std::exception& e) {
        status = 500;
        out = {{"error", e.what()}};
      }
      res.status = status;
      // An error may quote the request's own bytes, which need not be UTF-8: replaced, not thrown.
      if (res.body.empty())
        res.set_content(out.dump(-1, ' ', false, json::error_handler_t::replace), "application/json");
    };
  }

  json status_json() {
    const auto st = pipeline_.status();
    json j = {
        {"source",
         {{"kind", st.source_kind},
          {"description", st.source_description},
          {"running", st.running},
          {"error", st.last_error}}},
        {"samples", st.samples},
        {"rate_hz", st.rate_hz},
        {"sequence_gaps", st.sequence_gaps},
        {"lost_samples", st.lost_samples},
        {"time_gaps", st.time_gaps},
        {"crc_errors", st.wire.crc_errors},
        {"dropped_bytes", st.wire.dropped_bytes},
        {"dropped_backlog", st.dropped_backlog},
        {"recording",
         {{"active", st.recording},
          {"file", fs::path(st.recording_path).filename().string()},
          {"rows", st.recorded_rows},
          {"status", st.recording_status}}},
        {"stream",
         {{"clients", st.stream_clients}, {"dropped", st.stream_dropped}, {"frames", st.frames_published}}},
        {"calibration", st.calibration},
        {"sensor_delay", st.sensor_delay},
        {"load", st.processing_load}};
    json est = json::array();
    for (const auto& s : pipeline_.estimators()) {
      json params = json::object();
      for (const auto& p : s.params) params[p.name] = p.value;
      est.push_back({{"id", s.id}, {"name", s.name}, {"params", params}});
    }
    j["estimators"] = est;
    json replay = nullptr;
    pipeline_.with_source([&](host::Source& s) {
      if (auto* r = dynamic_cast<host::ReplaySource*>(&s))
        replay = {{"paused", r->paused()},
                  {"speed", r->speed()},
                  {"position_s", r->position_s()},
                  {"duration_s", r->duration_s()}};
    });
    j["replay"] = replay;
    return j;
  }

  json info_json() {
    json est = json::array();
    for (const auto& e : host::list_estimators()) {
      json params = json::array();
      for (const auto& p : e.params)
        params.push_back({{"name", p.name},
                          {"unit", p.unit},
                          {"meaning", p.meaning},
                          {"default", p.default_value},
                          {"min", p.min},
                          {"max", p.max},
                          {"flag", p.flag}});
      est.push_back({{"name", e.name}, {"summary", e.summary}, {"params", params}});
    }
    return {{"version", imulab::kVersion},
            {"default_estimator", std::string(host::kDefaultEstimator)},
            {"estimators", est},
            {"scenarios", host::sim::builtin_scenario_names()},
            {"max_estimators", host::kMaxEstimators}};
  }

  std::vector<host::EstimatorSpec> parse_estimators(const json& j) {
    if (!j.contains("estimators") || !j["estimators"].is_array())
      throw HttpError(400, "field 'estimators' must be an array of {\"name\": ..., \"params\": {...}}");
    std::vector<host::EstimatorSpec> specs;
    for (const auto& e : j["estimators"]) {
      if (!e.is_object()) throw HttpError(400, "each entry of 'estimators' must be an object");
      only_keys(e, {"name", "params"});
      host::EstimatorSpec spec{string_field(e, "name"), {}};
      if (e.contains("params")) {
        if (!e["params"].is_object()) throw HttpError(400, "'params' must be an object of KEY: number");
        for (const auto& [k, v] : e["params"].items()) {
          if (!v.is_number())
            throw HttpError(400, fmt::format("parameter '{}' must be a number, not {}", k, v.dump()));
          spec.params.push_back({k, v.get<double>()});
        }
      }
      specs.push_back(std::move(spec));
    }
    return specs;
  }

  json recordings_json() {
    json list = json::array();
    std::vector<fs::directory_entry> entries;
    for (const auto& e : fs::directory_iterator(args_.recordings))
      if (e.is_regular_file() && valid_recording_name(e.path().filename().string())) entries.push_back(e);
    std::sort(entries.begin(), entries.end(),
              [](const auto& a, const auto& b) { return a.path() < b.path(); });
    for (const auto& e : entries)
      list.push_back({{"name", e.path().filename().string()}, {"bytes", e.file_size()}});
    return {{"directory", fs::absolute(args_.recordings).string()}, {"recordings", list}};
  }

  // The calibration the page built or loaded goes into the pipeline as one correction (core's apply).
  void apply_calibration_locked() {
    cal_.cal.apply_acc = cal_.acc_method != "none";
    cal_.cal.apply_gyr = cal_.gyr_method != "none";
    if (!cal_.cal.apply_acc && !cal_.cal.apply_gyr) {
      pipeline_.set_correction(nullptr);
      return;
    }
    pipeline_.set_correction(
        std::make_shared<host::CalibrationCorrection>(cal_, describe_calibration(cal_, cal_origin_)));
  }

  static bool valid_calibration_name(const std::string& n) {
    static const std::regex re(R"([A-Za-z0-9][A-Za-z0-9_.-]{0,63})");
    return std::regex_match(n, re) && n.find("..") == std::string::npos;
  }

  json calibrations_json() {
    json list = json::array();
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(args_.calibrations))
      if (e.is_regular_file() && e.path().extension() == ".json") names.push_back(e.path().stem().string());
    std::sort(names.begin(), names.end());
    for (const auto& n : names) list.push_back(n);
    return {{"directory", fs::absolute(args_.calibrations).string()}, {"calibrations", list}};
  }

  json coverage_json() {
    json j = {{"active", poses_ != nullptr}};
    if (!poses_) return j;
    const host::PoseCoverage c = poses_->status();
    json done = json::array(), missing = json::array();
    for (const auto f : c.faces_done) done.push_back(host::face_name(f));
    for (const auto f : c.faces_missing) missing.push_back(host::face_name(f));
    j["samples"] = poses_->size();
    j["full"] = poses_->full();
    j["poses"] = c.poses.size();
    j["distinct_poses"] = c.distinct_poses;
    j["faces_done"] = done;
    j["faces_missing"] = missing;
    j["enough"] = c.enough;
    j["message"] = c.message;
    return j;
  }

  void calibration_routes() {
    // The guided multi-position accelerometer calibration (host::PoseCollector, imu_tk's method).
    server_.Post("/api/calibration/accel/start", api([this](const auto& req, auto&) {
                   only_keys(body_object(req), {});
                   const auto st = pipeline_.status();
                   if (!st.running) throw HttpError(409, "no source is connected");
                   std::lock_guard lock(cal_mutex_);
                   if (poses_) pipeline_.remove_sink(poses_);
                   const double rate = st.rate_hz > 0.0 ? st.rate_hz : 200.0;
                   const double init_s = host::MultiPositionParams{}.init_s;
                   poses_ = std::make_shared<PoseSink>(static_cast<std::size_t>(600.0 * rate), init_s + 0.2);
                   pipeline_.add_sink(poses_);
                   return coverage_json();
                 }));
    server_.Get("/api/calibration/accel", api([this](const auto&, auto&) {
                  std::lock_guard lock(cal_mutex_);
                  return coverage_json();
                }));
    server_.Post("/api/calibration/accel/cancel", api([this](const auto& req, auto&) {
                   only_keys(body_object(req), {});
                   std::lock_guard lock(cal_mutex_);
                   if (poses_) pipeline_.remove_sink(poses_);
                   poses_.reset();
                   return coverage_json();
                 }));
    server_.Post("/api/calibration/accel/fit", api([this](const auto& req, auto&) {
                   const json j = body_object(req);
                   only_keys(j, {"method"});
                   // The guided flow collects free poses: the imu_tk fit. (The thesis' three-point method
                   // needs the six faces exactly; `imulab calibrate accel --method three-point` has it.)
                   const std::string method =
                       j.contains("method") ? string_field(j, "method") : "multi-position";
                   if (method != "multi-position")
                     throw HttpError(400, fmt::format("field 'method' = '{}': the guided calibration fits "
                                                      "multi-position",
                                                      method));
                   std::lock_guard lock(cal_mutex_);
                   if (!poses_) throw HttpError(409, "no guided calibration is running (start one first)");
                   host::AccelCalibrationResult r;
                   try {
                     r = poses_->fit();
                   } catch (const host::CalibrationError& e) {
                     throw HttpError(422, e.what());  // too few or too similar poses, failed check: say which
                   }
                   pipeline_.remove_sink(poses_);
                   poses_.reset();
                   cal_.cal.acc = r.cal;
                   cal_.acc_method = r.method;
                   cal_.created_utc = host::utc_now_iso8601();
                   cal_.source = "dashboard: guided " + r.method + " calibration";
                   cal_.report_json = r.report_json();
                   cal_origin_.clear();
                   apply_calibration_locked();
                   json out = status_json();
                   out["fit"] = json::parse(r.report_json());
                   return out;
                 }));
    // The applied calibration as a file (download), saved beside the others, or loaded from them.
    server_.Get("/api/calibration", api([this](const auto&, httplib::Response& res) {
                  std::lock_guard lock(cal_mutex_);
                  if (cal_.acc_method == "none" && cal_.gyr_method == "none")
                    throw HttpError(404, "no calibration is applied");
                  res.set_header("Content-Disposition", "attachment; filename=\"calibration.json\"");
                  res.set_content(host::calibration_to_json(cal_), "application/json");
                  return json{};
                }));
    server_.Get("/api/calibrations", api([this](const auto&, auto&) { return calibrations_json(); }));
    server_.Post("/api/calibration/save", api([this](const auto& req, auto&) {
                   const json j = body_object(req);
                   only_keys(j, {"name"});
                   const std::string name = string_field(j, "name");
                   if (!valid_calibration_name(name))
                     throw HttpError(
                         400, fmt::format("'{}' is not a valid calibration name (letters, digits, _ . -; "
                                          "at most 64)",
                                          name));
                   std::lock_guard lock(cal_mutex_);
                   if (cal_.acc_method == "none" && cal_.gyr_method == "none")
                     throw HttpError(409, "no calibration is applied: nothing to save");
                   host::save_calibration((fs::path(args_.calibrations) / (name + ".json")).string(), cal_);
                   json out = calibrations_json();
                   out["saved"] = name;
                   return out;
                 }));
    server_.Post("/api/calibration/load", api([this](const auto& req, auto&) {
                   const json j = body_object(req);
                   only_keys(j, {"name"});
                   const std::string name = string_field(j, "name");
                   if (!valid_calibration_name(name))
                     throw HttpError(400, fmt::format("'{}' is not a valid calibration name", name));
                   const fs::path p = fs::path(args_.calibrations) / (name + ".json");
                   if (!fs::is_regular_file(p))
                     throw HttpError(404, fmt::format("no calibration '{}'", name));
                   host::CalibrationFile c;
                   try {
                     c = host::load_calibration(p.string());
                   } catch (const std::exception& e) {
                     throw HttpError(422, e.what());  // names the file, the field and the value
                   }
                   std::lock_guard lock(cal_mutex_);
                   cal_ = std::move(c);
                   cal_origin_ = name;
                   apply_calibration_locked();
                   return status_json();
                 }));
  }

  // A serial port the page may open: one libserialport lists, --port, or an --allow-port path
  // (compared as files: a link names its target).
  bool port_allowed(const std::string& port) const {
    std::vector<std::string> allowed = args_.allowed_ports;
    if (!args_.serial_port.empty()) allowed.push_back(args_.serial_port);
    for (const auto& p : host::list_ports()) allowed.push_back(p.path);
    std::error_code ec;
    for (const auto& a : allowed)
      if (a == port || fs::equivalent(a, port, ec)) return true;
    return false;
  }

  void routes() {
    // Before any route and before a body is read: http::RequestGuard's rules.
    server_.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      const std::string host = req.get_header_value("Host"), origin = req.get_header_value("Origin"),
                        type = req.get_header_value("Content-Type"),
                        auth = req.get_header_value("Authorization"), cookie = req.get_header_value("Cookie"),
                        token = req.get_param_value("token");
      http::RequestHead head{req.method, host,   std::nullopt, type, req.has_header("Transfer-Encoding"),
                             auth,       cookie, token};
      if (req.has_header("Origin")) head.origin = origin;
      if (const auto refusal = guard_->check(head)) {
        res.status = refusal->first;
        res.set_content(json{{"error", refusal->second}}.dump(-1, ' ', false, json::error_handler_t::replace),
                        "application/json");
        return httplib::Server::HandlerResponse::Handled;
      }
      if (guard_->token_in_query(head)) res.set_header("Set-Cookie", guard_->cookie());
      return httplib::Server::HandlerResponse::Unhandled;
    });

    server_.Get("/api/info", api([this](const auto&, auto&) { return info_json(); }));
    server_.Get("/api/status", api([this](const auto&, auto&) { return status_json(); }));

    server_.Get("/api/stream", [this](const httplib::Request& req, httplib::Response& res) {
      double rate = 60.0;
      if (req.has_param("rate")) {
        try {
          std::size_t used = 0;
          const std::string v = req.get_param_value("rate");
          rate = std::stod(v, &used);
          if (used != v.size()) throw std::invalid_argument(v);
        } catch (const std::exception&) {
          rate = -1.0;
        }
        if (!(rate >= 1.0 && rate <= 60.0)) {
          res.status = 400;
          res.set_content(
              json{{"error", "query 'rate' must be a number of updates per second in [1, 60]"}}.dump(),
              "application/json");
          return;
        }
      }
      std::shared_ptr<host::StreamClient> client;
      try {
        client = pipeline_.hub().subscribe(120, rate);
      } catch (const std::exception& e) {
        res.status = 503;
        res.set_content(json{{"error", e.what()}}.dump(), "application/json");
        return;
      }
      res.set_header("Cache-Control", "no-cache");
      res.set_header("X-Accel-Buffering", "no");
      auto last = std::make_shared<std::chrono::steady_clock::time_point>(std::chrono::steady_clock::now());
      res.set_chunked_content_provider(
          "text/event-stream",
          [client, last](std::size_t, httplib::DataSink& sink) {
            auto m = client->pop(500ms);
            if (client->closed()) return false;
            if (!m) {  // keep-alive comment, so a dead connection is noticed
              static const std::string ka = ": keep-alive\n\n";
              return sink.write(ka.data(), ka.size());
            }
            std::string ev;
            ev.reserve(m->size() + 8);
            ev += "data: ";
            ev += *m;
            ev += "\n\n";
            return sink.write(ev.data(), ev.size());
          },
          [this, client](bool) { pipeline_.hub().unsubscribe(client); });
    });

    server_.Post("/api/estimators", api([this](const auto& req, auto&) {
                   const json j = body_object(req);
                   only_keys(j, {"estimators"});
                   pipeline_.replace_estimators(parse_estimators(j));
                   return status_json();
                 }));
    server_.Post("/api/estimators/param", api([this](const auto& req, auto&) {
                   const json j = body_object(req);
                   only_keys(j, {"id", "key", "value"});
                   const auto id = integer_field(j, "id", 1, 1'000'000'000);
                   const std::string key = string_field(j, "key");
                   if (!j.contains("value") || !j["value"].is_number())
                     throw HttpError(400, "field 'value' must be a number");
                   pipeline_.set_estimator_param(static_cast<int>(id), key, j["value"].get<double>());
                   return status_json();
                 }));

    server_.Post(
        "/api/source", api([this](const auto& req, auto&) {
          const json j = body_object(req);
          const std::string kind = string_field(j, "kind");
          if (kind == "sim") {
            only_keys(j, {"kind", "rate_hz", "seed", "scenario", "speed"});
            const double speed = j.contains("speed") ? number_field(j, "speed", 0.1, 100.0) : 1.0;
            const double rate = j.contains("rate_hz") ? number_field(j, "rate_hz", 1.0, 4000.0) : 200.0;
            const auto seed = j.contains("seed") ? integer_field(j, "seed", 0, 1'000'000'000'000'000) : 1;
            const std::string sc = j.contains("scenario") ? string_field(j, "scenario") : "random-motion";
            const auto& names = host::sim::builtin_scenario_names();
            if (std::find(names.begin(), names.end(), sc) == names.end())
              throw HttpError(400, fmt::format("unknown scenario '{}'", sc));
            pipeline_.set_source(sim_source(rate, static_cast<std::uint64_t>(seed), sc, speed));
          } else if (kind == "replay") {
            only_keys(j, {"kind", "file", "speed", "loop"});
            const std::string file = string_field(j, "file");
            if (!valid_recording_name(file))
              throw HttpError(400, fmt::format("'{}' is not a recording name (see /api/recordings)", file));
            const fs::path p = fs::path(args_.recordings) / file;
            if (!fs::is_regular_file(p)) throw HttpError(404, fmt::format("no recording '{}'", file));
            const double speed = j.contains("speed") ? number_field(j, "speed", 0.01, 1000.0) : 1.0;
            const bool loop = j.contains("loop") && bool_field(j, "loop");
            pipeline_.set_source(host::ReplaySource::open(p.string(), speed, loop));
          } else if (kind == "serial") {
            only_keys(j, {"kind", "port", "baud", "mode"});
            const std::string port = string_field(j, "port");
            // A device node only: a real port (/dev/ttyACM0, /dev/rfcomm0) or a pseudo-terminal.
            if (!port.starts_with("/dev/") || port.find("..") != std::string::npos)
              if (std::find(args_.allowed_ports.begin(), args_.allowed_ports.end(), port) ==
                  args_.allowed_ports.end())
                throw HttpError(400,
                                fmt::format("field 'port' = '{}': expected a device path under /dev/", port));
            std::error_code ec;
            if (!fs::is_character_file(port, ec))
              throw HttpError(404, fmt::format("field 'port' = '{}': no such serial device", port));
            const auto baud = j.contains("baud") ? integer_field(j, "baud", 1, 4'000'000) : 115200;
            if (std::find(kBauds.begin(), kBauds.end(), static_cast<unsigned>(baud)) == kBauds.end())
              throw HttpError(
                  400, fmt::format("field 'baud' = {}: expected one of {}", baud, fmt::join(kBauds, ", ")));
            host::LinkMode mode = host::LinkMode::Auto;
            if (j.contains("mode")) {
              try {
                mode = parse_link_mode(string_field(j, "mode"));
              } catch (const std::invalid_argument& e) {
                throw HttpError(400, std::string("field 'mode': ") + e.what());
              }
            }
            // Only a serial port (what `imulab ports` lists) or a path named on the command line: any
            // other character device (another user's terminal, a pty of another program) is not the
            // page's to open, set raw and write to.
            if (!port_allowed(port))
              throw HttpError(
                  403, fmt::format("field 'port' = '{}': not a serial port `imulab ports` lists, nor one "
                                   "named with --port or --allow-port",
                                   port));
            try {
              pipeline_.set_source(serial_source(port, static_cast<unsigned>(baud), mode));
            } catch (const std::runtime_error& e) {
              throw HttpError(409, e.what());  // exists but cannot be opened (busy, permissions)
            }
          } else {
            throw HttpError(400, fmt::format("field 'kind' = '{}': expected sim, replay or serial", kind));
          }
          return status_json();
        }));
    server_.Post("/api/source/disconnect", api([this](const auto& req, auto&) {
                   only_keys(body_object(req), {});
                   pipeline_.disconnect();
                   return status_json();
                 }));
    server_.Post("/api/replay", api([this](const auto& req, auto&) {
                   const json j = body_object(req);
                   only_keys(j, {"paused", "speed"});
                   std::optional<bool> paused;
                   std::optional<double> speed;
                   if (j.contains("paused")) paused = bool_field(j, "paused");
                   if (j.contains("speed")) speed = number_field(j, "speed", 0.01, 1000.0);
                   bool is_replay = false;
                   pipeline_.with_source([&](host::Source& s) {
                     if (auto* r = dynamic_cast<host::ReplaySource*>(&s)) {
                       is_replay = true;
                       if (paused) r->set_paused(*paused);
                       if (speed) r->set_speed(*speed);
                     }
                   });
                   if (!is_replay) throw HttpError(409, "the source is not a replay");
                   return status_json();
                 }));

    server_.Get("/api/ports", api([](const auto&, auto&) {
                  // libserialport's list (USB, Bluetooth rfcomm, native); a pty is opened by its path.
                  json ports = json::array();
                  for (const auto& p : host::list_ports()) {
                    std::string d = p.description.empty() ? p.path : p.description;
                    if (!p.transport.empty() && p.transport != "unknown") d += " (" + p.transport + ")";
                    ports.push_back({{"path", p.path}, {"description", d}, {"transport", p.transport}});
                  }
                  return json{{"ports", ports}, {"bauds", kBauds}};
                }));

    server_.Post("/api/recording/start", api([this](const auto& req, auto&) {
                   const json j = body_object(req);
                   only_keys(j, {"name"});
                   std::string name;
                   if (j.contains("name")) {
                     name = string_field(j, "name");
                     if (!name.ends_with(".csv")) name += ".csv";
                     if (!valid_recording_name(name))
                       throw HttpError(
                           400,
                           fmt::format("'{}' is not a valid recording name (letters, digits, . _ -)", name));
                   } else {
                     const std::time_t t = std::time(nullptr);
                     std::tm tm{};
                     gmtime_r(&t, &tm);
                     char buf[64];
                     std::strftime(buf, sizeof buf, "rec-%Y%m%d-%H%M%S", &tm);
                     name = std::string(buf) + ".csv";
                     for (int i = 2; fs::exists(fs::path(args_.recordings) / name); ++i)
                       name = fmt::format("{}-{}.csv", buf, i);
                   }
                   const fs::path p = fs::path(args_.recordings) / name;
                   if (fs::exists(p))
                     throw HttpError(409, fmt::format("a recording '{}' exists already", name));
                   if (const auto running = pipeline_.status(); running.recording)  // by name, not by path
                     throw HttpError(409, fmt::format("a recording is already running: '{}'",
                                                      fs::path(running.recording_path).filename().string()));
                   pipeline_.start_recording(p.string());
                   return status_json();
                 }));
    server_.Post("/api/recording/stop", api([this](const auto& req, auto&) {
                   only_keys(body_object(req), {});
                   const std::string path = pipeline_.stop_recording();
                   if (path.empty()) throw HttpError(409, "no recording is running");
                   json j = status_json();
                   j["stopped"] = fs::path(path).filename().string();
                   return j;
                 }));
    server_.Get("/api/recordings", api([this](const auto&, auto&) { return recordings_json(); }));
    server_.Get(R"(/api/recordings/([^/]+))",
                api([this](const httplib::Request& req, httplib::Response& res) {
                  const std::string name = req.matches[1];
                  if (!valid_recording_name(name))
                    throw HttpError(400, fmt::format("'{}' is not a recording name", name));
                  const fs::path p = fs::path(args_.recordings) / name;
                  if (!fs::is_regular_file(p)) throw HttpError(404, fmt::format("no recording '{}'", name));
                  std::ifstream in(p, std::ios::binary);
                  std::ostringstream ss;
                  ss << in.rdbuf();
                  res.set_header("Content-Disposition", fmt::format("attachment; filename=\"{}\"", name));
                  res.set_content(ss.str(), "text/csv");
                  return json{};
                }));

    server_.Post(
        "/api/calibration/gyro-bias", api([this](const auto& req, auto&) {
          const json j = body_object(req);
          only_keys(j, {"seconds"});
          const double seconds = j.contains("seconds") ? number_field(j, "seconds", 0.2, 30.0) : 2.0;
          const auto st = pipeline_.status();
          if (!st.running) throw HttpError(409, "no source is connected");
          const double rate = st.rate_hz > 0.0 ? st.rate_hz : 200.0;
          auto cap = std::make_shared<Capture>(static_cast<std::size_t>(seconds * rate));
          pipeline_.add_sink(cap);
          const auto s = cap->wait(std::chrono::milliseconds(static_cast<int>(seconds * 1500.0 + 1000.0)));
          pipeline_.remove_sink(cap);
          if (s.size() < 10) throw HttpError(409, "too few samples arrived during the capture");
          host::Vec3d mean = host::Vec3d::Zero(), acc = host::Vec3d::Zero();
          for (const auto& x : s) {
            mean += x.gyr_sensor_radps;
            acc += x.acc_sensor_mps2;
          }
          const double n = static_cast<double>(s.size());
          mean /= n;
          acc /= n;
          double worst_std = 0.0;
          for (int a = 0; a < 3; ++a) {
            double v = 0.0;
            for (const auto& x : s)
              v += (x.gyr_sensor_radps[a] - mean[a]) * (x.gyr_sensor_radps[a] - mean[a]);
            worst_std = std::max(worst_std, std::sqrt(v / n));
          }
          // Still: gyro spread below 0.5 °/s per axis (MPU6050 noise is ~0.05 °/s rms at 200 Hz).
          constexpr double kStillStd = 0.5 * M_PI / 180.0;
          if (worst_std > kStillStd)
            throw HttpError(422, fmt::format("the board moved during the capture (gyro spread {:.2f} °/s, "
                                             "at most {:.2f} °/s): hold it still and try again",
                                             worst_std * 180.0 / M_PI, kStillStd * 180.0 / M_PI));
          {
            std::lock_guard lock(cal_mutex_);
            cal_.cal.gyr = {};
            cal_.cal.gyr.bias = mean;
            cal_.gyr_method = "rest";
            cal_.created_utc = host::utc_now_iso8601();
            cal_.source =
                fmt::format("dashboard: {:.1f} s still, {}", seconds, pipeline_.status().source_description);
            cal_origin_.clear();
            apply_calibration_locked();
          }
          json out = status_json();
          out["gyro_bias_radps"] = {mean.x(), mean.y(), mean.z()};
          out["gyro_std_dps"] = worst_std * 180.0 / M_PI;
          out["samples"] = s.size();
          return out;
        }));
    server_.Post("/api/calibration/clear", api([this](const auto& req, auto&) {
                   only_keys(body_object(req), {});
                   std::lock_guard lock(cal_mutex_);
                   cal_ = {};
                   cal_origin_.clear();
                   apply_calibration_locked();
                   return status_json();
                 }));
    calibration_routes();

    // The page's files; anything else under /api is a 404 in JSON, anything else a plain 404.
    server_.Get(R"(/.*)", [this](const httplib::Request& req, httplib::Response& res) {
      if (req.path.starts_with("/api/")) {
        res.status = 404;
        res.set_content(json{{"error", "no such API endpoint: " + req.path}}.dump(), "application/json");
        return;
      }
      const auto it = page_.find(req.path);
      if (it == page_.end()) {
        res.status = 404;
        res.set_content(page_.empty() ? "the page is not built: run scripts/setup.sh build\n" : "not found\n",
                        "text/plain");
        return;
      }
      res.set_header("Cache-Control",
                     req.path.starts_with("/assets/") ? "max-age=31536000, immutable" : "no-cache");
      res.set_content(it->second.body, it->second.type);
    });
    server_.Post(R"(/.*)", [](const httplib::Request& req, httplib::Response& res) {
      res.status = 404;
      res.set_content(json{{"error", "no such API endpoint: " + req.path}}.dump(), "application/json");
    });
  }

  ServeArgs args_;
  host::Pipeline pipeline_;
  httplib::Server server_;
  std::map<std::string, StaticFile> page_;
  int port_ = 0;
  socket_t listen_fd_ = -1;                  // the listening socket (httplib keeps it private)
  std::optional<http::RequestGuard> guard_;  // set in run(), once the address is known
  std::mutex cal_mutex_;                     // guards cal_, cal_origin_, poses_
  host::CalibrationFile cal_{};
  std::string cal_origin_;  // the file it was loaded from; empty when built on the page
  std::shared_ptr<PoseSink> poses_;
  std::mutex quit_mutex_;
  std::condition_variable quit_cv_;
  bool quitting_ = false;
};

int serve(const ServeArgs& a) {
  if (!a.replay.empty() && !a.serial_port.empty())
    throw std::invalid_argument("--replay and --port exclude each other");
  // SIGINT / SIGTERM stop the server cleanly (the recording is closed): they are waited for by a thread.
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  // Each connection is a file descriptor: room for kMaxConnections of them besides the files (a
  // fresh system's soft limit is 1024).
  rlimit fds{};
  if (getrlimit(RLIMIT_NOFILE, &fds) == 0 && fds.rlim_cur < kMaxConnections + 256) {
    fds.rlim_cur = std::min<rlim_t>(fds.rlim_max, kMaxConnections + 256);
    setrlimit(RLIMIT_NOFILE, &fds);
  }
  Dashboard d(a);
  std::atomic<bool> done{false};
  std::thread waiter([&] {
    const timespec tick{0, 200'000'000};  // 200 ms: also notices that the server stopped by itself
    while (!done) {
      if (sigtimedwait(&set, nullptr, &tick) > 0) {
        d.stop();
        return;
      }
    }
  });
  int rc = 1;
  try {
    rc = d.run();
  } catch (...) {
    done = true;
    waiter.join();
    throw;
  }
  done = true;
  waiter.join();
  return rc;
}

}  // namespace

void add_serve_command(CLI::App& app) {
  auto a = std::make_shared<ServeArgs>();
  auto* cmd = app.add_subcommand(
      "serve",
      "The live dashboard: the pipeline on the simulated board (default), a log replay or a serial port, "
      "and the page at http://127.0.0.1:8080");
  cmd->add_option("--listen", a->listen, "HOST:PORT to listen on (port 0: any free port)")
      ->capture_default_str();
  cmd->add_option("--token", a->token,
                  "Access token every request needs when listening beyond loopback (default: a random "
                  "one, printed in the page's link)");
  cmd->add_option("--replay", a->replay, "Play back a recording instead of the simulated board")
      ->check(CLI::ExistingFile);
  cmd->add_option("--speed", a->speed, "Replay speed (× real time)")
      ->check(CLI::Range(0.01, 1000.0))
      ->capture_default_str();
  cmd->add_flag("--loop", a->loop, "Replay from the start again at the end");
  cmd->add_option("--port", a->serial_port, "Serial port of a board (e.g. /dev/ttyUSB0)");
  cmd->add_option("--allow-port", a->allowed_ports,
                  "A device the page may open besides the serial ports `imulab ports` lists (e.g. a "
                  "simulated board's pty or its --link; repeatable)");
  cmd->add_option("--baud", a->baud, "Baud rate of the serial port")
      ->check(CLI::IsMember(std::vector<int>(kBauds.begin(), kBauds.end())))
      ->capture_default_str();
  cmd->add_option("--mode", a->link_mode, "Serial link: auto (detected from the bytes), binary or text")
      ->check(CLI::IsMember({"auto", "binary", "text"}))
      ->capture_default_str();
  cmd->add_option("--calibration", a->calibration, "Calibration file (JSON) applied to every sample")
      ->check(CLI::ExistingFile);
  cmd->add_option("--calibrations", a->calibrations,
                  "Directory of the page's saved calibrations (default: RECORDINGS/calibrations)");
  cmd->add_option("--rate", a->rate_hz, "Sample rate of the simulated board, Hz")
      ->check(CLI::Range(1.0, 4000.0))
      ->capture_default_str();
  cmd->add_option("--seed", a->seed, "Seed of the simulated board")->capture_default_str();
  cmd->add_option("--scenario", a->scenario, "Motion of the simulated board (see `imulab simulate --help`)")
      ->capture_default_str();
  cmd->add_option("--estimator", a->estimators,
                  fmt::format("Estimator(s) to run (repeatable; default {})", host::kDefaultEstimator));
  cmd->add_option("--recordings", a->recordings, "Directory of the recordings")->capture_default_str();
  cmd->add_option("--web", a->web, "Directory of the built page")->capture_default_str();
  cmd->add_option("--stream-rate", a->stream_rate, "Stream updates per second")
      ->check(CLI::Range(1.0, 60.0))
      ->capture_default_str();
  cmd->add_option("--quit-after", a->quit_after_s, "Stop after this many seconds (measurements, tests)");
  cmd->callback([a] {
    const int rc = serve(*a);
    if (rc != 0) throw std::runtime_error("serve failed");
  });
}

}  // namespace imulab::app
