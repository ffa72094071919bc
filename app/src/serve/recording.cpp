// Recording the raw stream to an imulab CSV log in the recordings directory: start (a name, or one made
// from the time), stop.
#include <ctime>
#include <filesystem>
#include <string>

#include <fmt/format.h>

#include "serve.hpp"

// Last: it pulls in <resolv.h>, whose macros clash with Eigen's parameter names.
#include <httplib.h>

namespace imulab::app::serve {

namespace {

namespace fs = std::filesystem;

// rec-YYYYMMDD-HHMMSS.csv (UTC), with -2, -3, ... when that exists already.
std::string fresh_name(const std::string& dir) {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[64];
  std::strftime(buf, sizeof buf, "rec-%Y%m%d-%H%M%S", &tm);
  std::string name = std::string(buf) + ".csv";
  for (int i = 2; fs::exists(fs::path(dir) / name); ++i) name = fmt::format("{}-{}.csv", buf, i);
  return name;
}

}  // namespace

void add_recording_routes(Http& http, Dashboard& d) {
  http.post("/api/recording/start", [&d](const httplib::Request& req, auto&) {
    const json j = body_object(req);
    only_keys(j, {"name"});
    std::string name;
    if (j.contains("name")) {
      name = string_field(j, "name");
      if (!name.ends_with(".csv")) name += ".csv";
      if (!valid_recording_name(name))
        throw HttpError(400,
                        fmt::format("'{}' is not a valid recording name (letters, digits, . _ -)", name));
    } else {
      name = fresh_name(d.args.recordings);
    }
    const fs::path p = fs::path(d.args.recordings) / name;
    if (fs::exists(p)) throw HttpError(409, fmt::format("a recording '{}' exists already", name));
    if (const auto running = d.pipeline.status(); running.recording)  // by name, not by path
      throw HttpError(409, fmt::format("a recording is already running: '{}'",
                                       fs::path(running.recording_path).filename().string()));
    d.pipeline.start_recording(p.string());
    return d.status();
  });
  http.post("/api/recording/stop", [&d](const httplib::Request& req, auto&) {
    only_keys(body_object(req), {});
    const std::string path = d.pipeline.stop_recording();
    if (path.empty()) throw HttpError(409, "no recording is running");
    json j = d.status();
    j["stopped"] = fs::path(path).filename().string();
    return j;
  });
}

}  // namespace imulab::app::serve
