// The running estimators: one added, switched or removed while the others run on (their states, ids
// and tuned parameters kept), the whole set at once, and one parameter live.
#include <string>
#include <vector>

#include <fmt/format.h>

#include "serve.hpp"

// Last: it pulls in <resolv.h>, whose macros clash with Eigen's parameter names.
#include <httplib.h>

namespace imulab::app::serve {

namespace {

// {"name": ..., "params": {KEY: number}}, and "id" (the estimator it replaces) when `with_id`.
host::EstimatorSpec parse_spec(const json& e, bool with_id = false) {
  if (with_id) {
    only_keys(e, {"id", "name", "params"});
  } else {
    only_keys(e, {"name", "params"});
  }
  host::EstimatorSpec spec{string_field(e, "name"), {}};
  if (e.contains("params")) {
    if (!e["params"].is_object()) throw HttpError(400, "'params' must be an object of KEY: number");
    for (const auto& [k, v] : e["params"].items()) {
      if (!v.is_number())
        throw HttpError(400, fmt::format("parameter '{}' must be a number, not {}", k, v.dump()));
      spec.params.push_back({k, v.get<double>()});
    }
  }
  return spec;
}

std::vector<host::EstimatorSpec> parse_estimators(const json& j) {
  if (!j.contains("estimators") || !j["estimators"].is_array())
    throw HttpError(400, "field 'estimators' must be an array of {\"name\": ..., \"params\": {...}}");
  std::vector<host::EstimatorSpec> specs;
  for (const auto& e : j["estimators"]) {
    if (!e.is_object()) throw HttpError(400, "each entry of 'estimators' must be an object");
    specs.push_back(parse_spec(e));
  }
  return specs;
}

int id_field(const json& j) { return static_cast<int>(integer_field(j, "id", 1, 1'000'000'000)); }

}  // namespace

void add_estimator_routes(Http& http, Dashboard& d) {
  // 6-D or 9-D: whether every running estimator gets the magnetometer's readings.
  http.post("/api/magnetometer", [&d](const httplib::Request& req, auto&) {
    const json j = body_object(req);
    only_keys(j, {"use"});
    const bool use = bool_field(j, "use");
    if (use && !d.pipeline.status().magnetometer_available)
      throw HttpError(409, "the source has no magnetometer: its samples carry no readings");
    d.pipeline.set_magnetometer(use);
    return d.status();
  });
  // The registry refuses unknown names and parameters and values out of range (std::invalid_argument: 400).
  http.post("/api/estimators", [&d](const httplib::Request& req, auto&) {
    const json j = body_object(req);
    only_keys(j, {"estimators"});
    d.pipeline.replace_estimators(parse_estimators(j));
    return d.status();
  });
  http.post("/api/estimators/add", [&d](const httplib::Request& req, auto&) {
    d.pipeline.add_estimator(parse_spec(body_object(req)));
    return d.status();
  });
  http.post("/api/estimators/switch", [&d](const httplib::Request& req, auto&) {
    const json j = body_object(req);
    d.pipeline.replace_estimator(id_field(j), parse_spec(j, true));
    return d.status();
  });
  http.post("/api/estimators/remove", [&d](const httplib::Request& req, auto&) {
    const json j = body_object(req);
    only_keys(j, {"id"});
    d.pipeline.remove_estimator(id_field(j));
    return d.status();
  });
  http.post("/api/estimators/param", [&d](const httplib::Request& req, auto&) {
    const json j = body_object(req);
    only_keys(j, {"id", "key", "value"});
    const std::string key = string_field(j, "key");
    if (!j.contains("value") || !j["value"].is_number())
      throw HttpError(400, "field 'value' must be a number");
    d.pipeline.set_estimator_param(id_field(j), key, j["value"].get<double>());
    return d.status();
  });
}

}  // namespace imulab::app::serve
