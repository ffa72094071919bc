// The running estimators: the set (by registry name, with parameters) and one parameter live.
#include <string>
#include <vector>

#include <fmt/format.h>

#include "serve.hpp"

// Last: it pulls in <resolv.h>, whose macros clash with Eigen's parameter names.
#include <httplib.h>

namespace imulab::app::serve {

namespace {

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

}  // namespace

void add_estimator_routes(Http& http, Dashboard& d) {
  // The registry refuses unknown names and parameters and values out of range (std::invalid_argument: 400).
  http.post("/api/estimators", [&d](const httplib::Request& req, auto&) {
    const json j = body_object(req);
    only_keys(j, {"estimators"});
    d.pipeline.replace_estimators(parse_estimators(j));
    return d.status();
  });
  http.post("/api/estimators/param", [&d](const httplib::Request& req, auto&) {
    const json j = body_object(req);
    only_keys(j, {"id", "key", "value"});
    const auto id = integer_field(j, "id", 1, 1'000'000'000);
    const std::string key = string_field(j, "key");
    if (!j.contains("value") || !j["value"].is_number())
      throw HttpError(400, "field 'value' must be a number");
    d.pipeline.set_estimator_param(static_cast<int>(id), key, j["value"].get<double>());
    return d.status();
  });
}

}  // namespace imulab::app::serve
