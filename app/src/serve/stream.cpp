// What the page reads: /api/info (what can run), /api/status (what runs) and /api/stream (the frames),
// the last two in host/stream_contract.hpp's one shape.
#include <chrono>
#include <filesystem>
#include <memory>
#include <string>

#include "imulab/calib/mag_calibration.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/pipeline/stream_contract.hpp"
#include "imulab/sim/scenario.hpp"
#include "imulab/sim/sensor_model.hpp"
#include "imulab/version.hpp"
#include "serve.hpp"

// Last: it pulls in <resolv.h>, whose macros clash with Eigen's parameter names.
#include <httplib.h>

namespace imulab::app::serve {

namespace {

host::PipelineOptions pipeline_options(const ServeArgs& a) {
  host::PipelineOptions o;
  o.stream_rate_hz = a.stream_rate;
  for (const auto& name : a.estimators) o.estimators.push_back({name, {}});
  return o;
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
  // The magnetometer calibration's equal-area sphere bins, by number (its progress says which are hit).
  json bins = json::array();
  for (int b = 0; b < host::kSphereBins; ++b) {
    const host::Vec3d c = host::sphere_bin_centre(b);
    bins.push_back({c.x(), c.y(), c.z()});
  }
  return {{"version", imulab::kVersion},
          {"default_estimator", std::string(host::kDefaultEstimator)},
          {"estimators", est},
          {"scenarios", host::sim::builtin_scenario_names()},
          {"models", host::sim::named_model_names()},
          {"sphere_bin_centres", bins},
          {"max_estimators", host::kMaxEstimators}};
}

// The stream's ?rate= (updates per second to this client), or nullopt when it is not one in [1, 60].
std::optional<double> stream_rate(const httplib::Request& req) {
  if (!req.has_param("rate")) return 60.0;
  try {
    std::size_t used = 0;
    const std::string v = req.get_param_value("rate");
    const double rate = std::stod(v, &used);
    if (used == v.size() && rate >= 1.0 && rate <= 60.0) return rate;
  } catch (const std::exception&) {  // NOLINT(bugprone-empty-catch): not a number, refused below
  }
  return std::nullopt;
}

}  // namespace

Dashboard::Dashboard(const ServeArgs& a) : args(a), pipeline(pipeline_options(a)) {
  namespace fs = std::filesystem;
  fs::create_directories(args.recordings);
  if (args.calibrations.empty()) args.calibrations = (fs::path(args.recordings) / "calibrations").string();
  fs::create_directories(args.calibrations);
}

json Dashboard::status() { return json::parse(host::status_json(host::dashboard_status(pipeline))); }

void add_stream_routes(Http& http, Dashboard& d) {
  http.get("/api/info", [](const auto&, auto&) { return info_json(); });
  http.get("/api/status", [&d](const auto&, auto&) { return d.status(); });

  // Server-Sent Events: one frame per event (serialised once by the pipeline for every client), a
  // keep-alive comment every 500 ms without one so that a dead connection is noticed.
  http.get_raw("/api/stream", [&d](const httplib::Request& req, httplib::Response& res) {
    const auto rate = stream_rate(req);
    if (!rate) {
      return error_reply(res, 400, "query 'rate' must be a number of updates per second in [1, 60]");
    }
    std::shared_ptr<host::StreamClient> client;
    try {
      client = d.pipeline.hub().subscribe(120, *rate);
    } catch (const std::exception& e) {
      return error_reply(res, 503, e.what());
    }
    res.set_header("Cache-Control", "no-cache");
    res.set_header("X-Accel-Buffering", "no");
    res.set_chunked_content_provider(
        "text/event-stream",
        [client](std::size_t, httplib::DataSink& sink) {
          using namespace std::chrono_literals;
          auto m = client->pop(500ms);
          if (client->closed()) return false;
          if (!m) {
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
        [&d, client](bool) { d.pipeline.hub().unsubscribe(client); });
  });
}

}  // namespace imulab::app::serve
