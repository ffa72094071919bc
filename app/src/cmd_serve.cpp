// imulab serve — the live dashboard: the pipeline (host/pipeline.hpp) on the simulated board, a log
// replay or a serial port, and an HTTP server (cpp-httplib) with the built page and its API
// (docs/dashboard.md). Listens on 127.0.0.1 unless told otherwise; every request is validated.
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <ctime>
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

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "imulab/host/estimator_registry.hpp"
#include "imulab/host/log_io.hpp"
#include "imulab/host/pipeline.hpp"
#include "imulab/host/sim/scenario.hpp"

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

struct ServeArgs {
  std::string listen = "127.0.0.1:8080";
  std::string replay;
  double speed = 1.0;
  bool loop = false;
  std::string serial_port;
  int baud = 115200;
  double rate_hz = 200.0;
  std::uint64_t seed = 1;
  std::string scenario = "random-motion";
  std::vector<std::string> estimators;
  std::string recordings = "recordings";
  std::string web = IMULAB_WEB_DIR;
  double stream_rate = 30.0;
  double quit_after_s = 0.0;
};

// A request the server refuses: HTTP status and a message for the page.
struct HttpError : std::runtime_error {
  HttpError(int s, const std::string& m) : std::runtime_error(m), status(s) {}
  int status;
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
  if (req.body.empty()) return json::object();
  const auto ct = req.get_header_value("Content-Type");
  if (ct.rfind("application/json", 0) != 0)
    throw HttpError(400, "the body must be JSON, sent with Content-Type: application/json");
  json j;
  try {
    j = json::parse(req.body);
  } catch (const json::parse_error& e) {
    throw HttpError(400, fmt::format("the body is not valid JSON: {}", e.what()));
  }
  if (!j.is_object()) throw HttpError(400, "the body must be a JSON object");
  return j;
}

void only_keys(const json& j, std::initializer_list<std::string_view> keys) {
  for (const auto& [k, v] : j.items()) {
    bool known = false;
    for (const auto key : keys) known = known || k == key;
    if (!known) {
      std::string list;
      for (const auto key : keys) list += fmt::format("{}{}", list.empty() ? "" : ", ", key);
      throw HttpError(400, fmt::format("unknown field '{}' (known: {})", k, list));
    }
  }
}

double number_field(const json& j, const std::string& key, double lo, double hi) {
  if (!j.contains(key)) throw HttpError(400, fmt::format("field '{}' is missing", key));
  const auto& v = j.at(key);
  if (!v.is_number()) throw HttpError(400, fmt::format("field '{}' must be a number, not {}", key, v.dump()));
  const double x = v.get<double>();
  if (!(x >= lo && x <= hi))
    throw HttpError(400, fmt::format("field '{}' = {} is outside [{}, {}]", key, x, lo, hi));
  return x;
}

std::string string_field(const json& j, const std::string& key) {
  if (!j.contains(key)) throw HttpError(400, fmt::format("field '{}' is missing", key));
  const auto& v = j.at(key);
  if (!v.is_string()) throw HttpError(400, fmt::format("field '{}' must be a string, not {}", key, v.dump()));
  return v.get<std::string>();
}

bool bool_field(const json& j, const std::string& key) {
  const auto& v = j.at(key);
  if (!v.is_boolean())
    throw HttpError(400, fmt::format("field '{}' must be true or false, not {}", key, v.dump()));
  return v.get<bool>();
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

class GyroBias final : public host::SampleCorrection {
 public:
  explicit GyroBias(const host::Vec3d& b) : b_(b) {}
  void apply(ImuSampled& s) const override { s.gyr_sensor_radps -= b_; }
  std::string describe() const override {
    return fmt::format("gyro bias [{:.6f}, {:.6f}, {:.6f}] rad/s removed", b_.x(), b_.y(), b_.z());
  }
  const host::Vec3d& bias() const { return b_; }

 private:
  host::Vec3d b_;
};

// ---- The server ---------------------------------------------------------------------------------

class Dashboard {
 public:
  explicit Dashboard(const ServeArgs& a) : args_(a), pipeline_(make_options(a)) {
    fs::create_directories(args_.recordings);
    page_ = load_page(args_.web);
  }

  static host::PipelineOptions make_options(const ServeArgs& a) {
    host::PipelineOptions o;
    o.stream_rate_hz = a.stream_rate;
    for (const auto& name : a.estimators) o.estimators.push_back({name, {}});
    return o;
  }

  std::unique_ptr<host::Source> sim_source(double rate_hz, std::uint64_t seed, const std::string& scenario) {
    host::SimulatedSource::Options o;
    o.config.rate_hz = rate_hz;
    o.config.seed = seed;
    o.scenario = scenario;
    if (scenario != "random-motion") o.duration_s = 0.0;  // the scenario's own length
    return std::make_unique<host::SimulatedSource>(o);
  }

  int run() {
    if (!args_.replay.empty()) {
      pipeline_.set_source(host::ReplaySource::open(args_.replay, args_.speed, args_.loop));
    } else if (!args_.serial_port.empty()) {
      throw std::invalid_argument("--port: the serial source is not built into this version yet (issue 6)");
    } else {
      pipeline_.set_source(sim_source(args_.rate_hz, args_.seed, args_.scenario));
    }
    const auto colon = args_.listen.rfind(':');
    if (colon == std::string::npos)
      throw std::invalid_argument("--listen must be HOST:PORT, e.g. 127.0.0.1:8080");
    const std::string host = args_.listen.substr(0, colon);
    const int port = std::stoi(args_.listen.substr(colon + 1));
    if (port < 0 || port > 65535) throw std::invalid_argument("--listen: port outside 0..65535");

    routes();
    pipeline_.start();
    // 50+ stream clients each hold a worker thread while they are connected.
    server_.new_task_queue = [] { return new httplib::ThreadPool(96); };
    // A bounded send buffer per connection (no kernel autotuning to megabytes), so a stalled client's
    // socket fills within seconds; its write then times out and the client is cut off.
    server_.set_socket_options([](socket_t sock) {
      int yes = 1;
      setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
      int sndbuf = 256 * 1024;
      setsockopt(sock, SOL_SOCKET, SO_SNDBUF, &sndbuf, sizeof sndbuf);
    });
    server_.set_write_timeout(2s);
    server_.set_read_timeout(5s);
    server_.set_payload_max_length(1 << 20);
    const int bound =
        port == 0 ? server_.bind_to_any_port(host) : (server_.bind_to_port(host, port) ? port : -1);
    if (bound < 0) throw std::runtime_error(fmt::format("cannot listen on {} (in use?)", args_.listen));
    port_ = bound;
    std::printf("imulab serve: http://%s:%d/  (%s)\n", host.c_str(), bound,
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
      if (res.body.empty()) res.set_content(out.dump(), "application/json");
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
        {"recording",
         {{"active", st.recording},
          {"file", fs::path(st.recording_path).filename().string()},
          {"rows", st.recorded_rows}}},
        {"stream",
         {{"clients", st.stream_clients}, {"dropped", st.stream_dropped}, {"frames", st.frames_published}}},
        {"calibration", st.calibration},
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
                          {"max", p.max}});
      est.push_back({{"name", e.name}, {"summary", e.summary}, {"params", params}});
    }
    return {{"version", "0.1.0"},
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

  void routes() {
    // Host header check (a page on another site reaching 127.0.0.1 by DNS rebinding names another host)
    // and, for every POST, JSON only (a cross-site form cannot send it without a preflight we refuse).
    server_.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      if (!args_.listen.starts_with("127.0.0.1:") && !args_.listen.starts_with("localhost:"))
        return httplib::Server::HandlerResponse::Unhandled;
      const std::string h = req.get_header_value("Host");
      const std::string hn = h.substr(0, h.rfind(':'));
      if (!h.empty() && hn != "127.0.0.1" && hn != "localhost") {
        res.status = 400;
        res.set_content(json{{"error", "unexpected Host header: " + h}}.dump(), "application/json");
        return httplib::Server::HandlerResponse::Handled;
      }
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
                   const double id = number_field(j, "id", 1, 1e9);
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
            only_keys(j, {"kind", "rate_hz", "seed", "scenario"});
            const double rate = j.contains("rate_hz") ? number_field(j, "rate_hz", 1.0, 4000.0) : 200.0;
            const double seed = j.contains("seed") ? number_field(j, "seed", 0, 1e15) : 1.0;
            const std::string sc = j.contains("scenario") ? string_field(j, "scenario") : "random-motion";
            const auto& names = host::sim::builtin_scenario_names();
            if (std::find(names.begin(), names.end(), sc) == names.end())
              throw HttpError(400, fmt::format("unknown scenario '{}'", sc));
            pipeline_.set_source(sim_source(rate, static_cast<std::uint64_t>(seed), sc));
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
            throw HttpError(501, "the serial source is not built into this version yet (issue 6)");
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

    server_.Get(
        "/api/ports", api([](const auto&, auto&) {
          // Serial ports as the OS names them (the issue-6 listing replaces this).
          json ports = json::array();
          for (const char* dir : {"/dev/serial/by-id"})
            if (fs::is_directory(dir))
              for (const auto& e : fs::directory_iterator(dir))
                ports.push_back({{"path", e.path().string()}, {"description", e.path().filename().string()}});
          if (fs::is_directory("/dev"))
            for (const auto& e : fs::directory_iterator("/dev")) {
              const std::string n = e.path().filename().string();
              if (n.starts_with("ttyUSB") || n.starts_with("ttyACM") || n.starts_with("rfcomm"))
                ports.push_back({{"path", e.path().string()}, {"description", n}});
            }
          return json{{"ports", ports}, {"bauds", {9600, 38400, 57600, 115200, 230400, 460800, 921600}}};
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
          pipeline_.set_correction(std::make_shared<GyroBias>(mean));
          json out = status_json();
          out["gyro_bias_radps"] = {mean.x(), mean.y(), mean.z()};
          out["gyro_std_dps"] = worst_std * 180.0 / M_PI;
          out["samples"] = s.size();
          return out;
        }));
    server_.Post("/api/calibration/clear", api([this](const auto& req, auto&) {
                   only_keys(body_object(req), {});
                   pipeline_.set_correction(nullptr);
                   return status_json();
                 }));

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
  cmd->add_option("--replay", a->replay, "Play back a recording instead of the simulated board")
      ->check(CLI::ExistingFile);
  cmd->add_option("--speed", a->speed, "Replay speed (× real time)")
      ->check(CLI::Range(0.01, 1000.0))
      ->capture_default_str();
  cmd->add_flag("--loop", a->loop, "Replay from the start again at the end");
  cmd->add_option("--port", a->serial_port, "Serial port of a board (e.g. /dev/ttyUSB0)");
  cmd->add_option("--baud", a->baud, "Baud rate of the serial port")->capture_default_str();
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
