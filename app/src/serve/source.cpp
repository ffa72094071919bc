// The source: the simulated board, a replay of a recording, a serial port; the ports there are.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "imulab/live/serial.hpp"
#include "imulab/live/serial_source.hpp"
#include "imulab/sim/scenario.hpp"
#include "serve.hpp"

// Last: it pulls in <resolv.h>, whose macros clash with Eigen's parameter names.
#include <httplib.h>

namespace imulab::app::serve {

namespace {

namespace fs = std::filesystem;

std::unique_ptr<host::Source> serial_source(const std::string& port, unsigned baud, host::LinkMode mode) {
  host::LiveOptions o;
  o.port = port;
  o.baud = baud;
  o.mode = mode;
  return std::make_unique<host::SerialSource>(o);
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

std::unique_ptr<host::Source> requested_sim(const json& j) {
  only_keys(j, {"kind", "rate_hz", "seed", "scenario", "speed"});
  const double speed = j.contains("speed") ? number_field(j, "speed", 0.1, 100.0) : 1.0;
  const double rate = j.contains("rate_hz") ? number_field(j, "rate_hz", 1.0, 4000.0) : 200.0;
  const auto seed = j.contains("seed") ? integer_field(j, "seed", 0, 1'000'000'000'000'000) : 1;
  const std::string sc = j.contains("scenario") ? string_field(j, "scenario") : "random-motion";
  const auto& names = host::sim::builtin_scenario_names();
  if (std::find(names.begin(), names.end(), sc) == names.end())
    throw HttpError(400, fmt::format("unknown scenario '{}'", sc));
  return sim_source(rate, static_cast<std::uint64_t>(seed), sc, speed);
}

std::unique_ptr<host::Source> requested_replay(const json& j, const std::string& recordings) {
  only_keys(j, {"kind", "file", "speed", "loop"});
  const std::string file = string_field(j, "file");
  if (!valid_recording_name(file))
    throw HttpError(400, fmt::format("'{}' is not a recording name (see /api/recordings)", file));
  const fs::path p = fs::path(recordings) / file;
  if (!fs::is_regular_file(p)) throw HttpError(404, fmt::format("no recording '{}'", file));
  const double speed = j.contains("speed") ? number_field(j, "speed", 0.01, 1000.0) : 1.0;
  const bool loop = j.contains("loop") && bool_field(j, "loop");
  return host::ReplaySource::open(p.string(), speed, loop);
}

// A serial port the page may open: one libserialport lists, --port, or an --allow-port path
// (compared as files: a link names its target).
bool port_allowed(const ServeArgs& a, const std::string& port) {
  std::vector<std::string> allowed = a.allowed_ports;
  if (!a.serial_port.empty()) allowed.push_back(a.serial_port);
  for (const auto& p : host::list_ports()) allowed.push_back(p.path);
  std::error_code ec;
  for (const auto& path : allowed)
    if (path == port || fs::equivalent(path, port, ec)) return true;
  return false;
}

std::unique_ptr<host::Source> requested_serial(const json& j, const ServeArgs& a) {
  only_keys(j, {"kind", "port", "baud", "mode"});
  const std::string port = string_field(j, "port");
  // A device node only: a real port (/dev/ttyACM0, /dev/rfcomm0) or a pseudo-terminal, or a path
  // the command line named.
  if ((!port.starts_with("/dev/") || port.find("..") != std::string::npos) &&
      std::find(a.allowed_ports.begin(), a.allowed_ports.end(), port) == a.allowed_ports.end())
    throw HttpError(400, fmt::format("field 'port' = '{}': expected a device path under /dev/", port));
  std::error_code ec;
  if (!fs::is_character_file(port, ec))
    throw HttpError(404, fmt::format("field 'port' = '{}': no such serial device", port));
  const auto baud = j.contains("baud") ? integer_field(j, "baud", 1, 4'000'000) : 115200;
  if (std::find(kBauds.begin(), kBauds.end(), static_cast<unsigned>(baud)) == kBauds.end())
    throw HttpError(400, fmt::format("field 'baud' = {}: expected one of {}", baud, fmt::join(kBauds, ", ")));
  host::LinkMode mode = host::LinkMode::Auto;
  if (j.contains("mode")) {
    try {
      mode = parse_link_mode(string_field(j, "mode"));
    } catch (const std::invalid_argument& e) {
      throw HttpError(400, std::string("field 'mode': ") + e.what());
    }
  }
  // Only a serial port (what `imulab ports` lists) or a path named on the command line: any other
  // character device (another user's terminal, a pty of another program) is not the page's to open,
  // set raw and write to.
  if (!port_allowed(a, port))
    throw HttpError(403, fmt::format("field 'port' = '{}': not a serial port `imulab ports` lists, nor one "
                                     "named with --port or --allow-port",
                                     port));
  try {
    return serial_source(port, static_cast<unsigned>(baud), mode);
  } catch (const std::runtime_error& e) {
    throw HttpError(409, e.what());  // exists but cannot be opened (busy, permissions)
  }
}

}  // namespace

host::LinkMode parse_link_mode(const std::string& m) {
  if (m == "auto") return host::LinkMode::Auto;
  if (m == "binary") return host::LinkMode::Binary;
  if (m == "text") return host::LinkMode::Text;
  throw std::invalid_argument(fmt::format("link mode '{}': expected auto, binary or text", m));
}

std::unique_ptr<host::Source> initial_source(const ServeArgs& a) {
  if (!a.replay.empty()) return host::ReplaySource::open(a.replay, a.speed, a.loop);
  if (!a.serial_port.empty())
    return serial_source(a.serial_port, static_cast<unsigned>(a.baud), parse_link_mode(a.link_mode));
  return sim_source(a.rate_hz, a.seed, a.scenario);
}

void add_source_routes(Http& http, Dashboard& d) {
  http.post("/api/source", [&d](const httplib::Request& req, auto&) {
    const json j = body_object(req);
    const std::string kind = string_field(j, "kind");
    if (kind == "sim") {
      d.pipeline.set_source(requested_sim(j));
    } else if (kind == "replay") {
      d.pipeline.set_source(requested_replay(j, d.args.recordings));
    } else if (kind == "serial") {
      d.pipeline.set_source(requested_serial(j, d.args));
    } else {
      throw HttpError(400, fmt::format("field 'kind' = '{}': expected sim, replay or serial", kind));
    }
    return d.status();
  });
  http.post("/api/source/disconnect", [&d](const httplib::Request& req, auto&) {
    only_keys(body_object(req), {});
    d.pipeline.disconnect();
    return d.status();
  });
  // What the source says of itself, in its own order: a board's device info (board, firmware, ranges,
  // DLPF, rate), a log's header, the simulator's model. For the page's device panel.
  http.get("/api/source/metadata", [&d](const auto&, auto&) {
    json entries = json::array();
    std::string kind;
    d.pipeline.with_source([&](host::Source& s) {
      kind = s.kind();
      const host::Metadata meta = s.metadata();  // the loop must not run over a temporary's member
      for (const auto& [key, value] : meta.entries()) entries.push_back(json::array({key, value}));
    });
    return json{{"kind", kind}, {"entries", entries}};
  });
  http.get("/api/ports", [](const auto&, auto&) {
    // libserialport's list (USB, Bluetooth rfcomm, native); a pty is opened by its path.
    json ports = json::array();
    for (const auto& p : host::list_ports()) {
      std::string desc = p.description.empty() ? p.path : p.description;
      if (!p.transport.empty() && p.transport != "unknown") desc += " (" + p.transport + ")";
      ports.push_back({{"path", p.path}, {"description", desc}, {"transport", p.transport}});
    }
    return json{{"ports", ports}, {"bauds", kBauds}};
  });
}

}  // namespace imulab::app::serve
