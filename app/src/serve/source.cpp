// The source: the simulated board, a replay of a recording, a serial port; the ports there are.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "imulab/io/dialects.hpp"
#include "imulab/io/text_stream.hpp"
#include "imulab/live/serial.hpp"
#include "imulab/live/serial_source.hpp"
#include "imulab/sim/scenario.hpp"
#include "imulab/sim/sensor_model.hpp"
#include "serve.hpp"

// Last: it pulls in <resolv.h>, whose macros clash with Eigen's parameter names.
#include <httplib.h>

namespace imulab::app::serve {

namespace {

namespace fs = std::filesystem;

std::unique_ptr<host::Source> serial_source(const std::string& port, unsigned baud, host::LinkMode mode,
                                            std::vector<host::TextFormat> text = host::auto_text_formats()) {
  host::LiveOptions o;
  o.port = port;
  o.baud = baud;
  o.mode = mode;
  o.text = std::move(text);
  return std::make_unique<host::SerialSource>(o);
}

// A sketch's lines as the page describes them: a line dialect (GET /api/dialects), the column map and
// units it changes, the ranges of raw words; none of them: any line dialect, line by line.
std::vector<host::TextFormat> requested_text(const json& j) {
  host::TextOverrides ov;
  const auto text = [&](const char* key, std::string& to) {
    if (j.contains(key)) to = string_field(j, key);
  };
  std::string dialect;
  text("dialect", dialect);
  text("columns", ov.columns);
  text("acc_unit", ov.acc_unit);
  text("gyr_unit", ov.gyr_unit);
  text("temp_unit", ov.temp_unit);
  text("time_unit", ov.time_unit);
  if (j.contains("accel_range_g")) {
    const auto g = integer_field(j, "accel_range_g", 2, 16);
    for (auto r : mpu6050::kAccelRanges)
      if (mpu6050::full_scale_g(r) == double(g)) ov.accel_range = r;
    if (!ov.accel_range)
      throw HttpError(400, fmt::format("field 'accel_range_g' = {}: expected 2, 4, 8 or 16", g));
  }
  if (j.contains("gyro_range_dps")) {
    const auto dps = integer_field(j, "gyro_range_dps", 250, 2000);
    for (auto r : mpu6050::kGyroRanges)
      if (mpu6050::full_scale_dps(r) == double(dps)) ov.gyro_range = r;
    if (!ov.gyro_range)
      throw HttpError(400, fmt::format("field 'gyro_range_dps' = {}: expected 250, 500, 1000 or 2000", dps));
  }
  if (!dialect.empty()) {
    const host::Dialect* d = nullptr;
    for (const host::Dialect& x : host::dialects())
      if (x.name == dialect) d = &x;
    if (d == nullptr || d->kind != host::DialectKind::Lines)
      throw HttpError(400,
                      fmt::format("field 'dialect' = '{}': not a line dialect (see /api/dialects)", dialect));
  }
  try {
    return host::live_text_formats(dialect, ov);
  } catch (const std::invalid_argument& e) {
    throw HttpError(400, e.what());
  }
}

std::unique_ptr<host::Source> sim_source(double rate_hz, std::uint64_t seed, const std::string& scenario,
                                         const std::string& model, double speed = 1.0) {
  host::SimulatedSource::Options o;
  o.model = model;
  o.speed = speed;
  o.config.rate_hz = rate_hz;
  o.config.seed = seed;
  o.scenario = scenario;
  if (scenario != "random-motion") o.duration_s = 0.0;  // the scenario's own length
  return std::make_unique<host::SimulatedSource>(o);
}

std::unique_ptr<host::Source> requested_sim(const json& j) {
  only_keys(j, {"kind", "rate_hz", "seed", "scenario", "model", "speed"});
  const double speed = j.contains("speed") ? number_field(j, "speed", 0.1, 100.0) : 1.0;
  const double rate = j.contains("rate_hz") ? number_field(j, "rate_hz", 1.0, 4000.0) : 200.0;
  const auto seed = j.contains("seed") ? integer_field(j, "seed", 0, 1'000'000'000'000'000) : 1;
  const std::string sc = j.contains("scenario") ? string_field(j, "scenario") : "random-motion";
  const auto& names = host::sim::builtin_scenario_names();
  if (std::find(names.begin(), names.end(), sc) == names.end())
    throw HttpError(400, fmt::format("unknown scenario '{}'", sc));
  const std::string model = j.contains("model") ? string_field(j, "model") : "mpu6050";
  const auto& models = host::sim::named_model_names();
  if (std::find(models.begin(), models.end(), model) == models.end())
    throw HttpError(400, fmt::format("unknown model '{}' (see /api/info)", model));
  return sim_source(rate, static_cast<std::uint64_t>(seed), sc, model, speed);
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
  only_keys(j, {"kind", "port", "baud", "mode", "dialect", "columns", "acc_unit", "gyr_unit", "temp_unit",
                "time_unit", "accel_range_g", "gyro_range_dps"});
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
  auto text = requested_text(j);
  // Only a serial port (what `imulab ports` lists) or a path named on the command line: any other
  // character device (another user's terminal, a pty of another program) is not the page's to open,
  // set raw and write to.
  if (!port_allowed(a, port))
    throw HttpError(403, fmt::format("field 'port' = '{}': not a serial port `imulab ports` lists, nor one "
                                     "named with --port or --allow-port",
                                     port));
  try {
    return serial_source(port, static_cast<unsigned>(baud), mode, std::move(text));
  } catch (const std::runtime_error& e) {
    throw HttpError(409, e.what());  // exists but cannot be opened (busy, permissions)
  }
}

const char* console_kind(host::ConsoleEntry::Kind k) {
  switch (k) {
    case host::ConsoleEntry::Kind::Line:
      return "line";
    case host::ConsoleEntry::Kind::Skipped:
      return "skipped";
    case host::ConsoleEntry::Kind::Frame:
      return "frame";
    case host::ConsoleEntry::Kind::Damaged:
      return "damaged";
    case host::ConsoleEntry::Kind::Sent:
      return "sent";
  }
  return "line";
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
  return sim_source(a.rate_hz, a.seed, a.scenario, a.model);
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
  // The line dialects a sketch's text may be read in (docs/formats.md), for the page's source panel.
  http.get("/api/dialects", [](const auto&, auto&) {
    json list = json::array();
    for (const host::Dialect& x : host::dialects()) {
      if (x.kind != host::DialectKind::Lines) continue;
      list.push_back({{"name", x.name},
                      {"description", x.description},
                      {"acc_unit", x.acc_unit},
                      {"gyr_unit", x.gyr_unit},
                      {"detected", x.detected}});
    }
    return json{{"dialects", list}};
  });
  // The serial link's raw console: what its bytes became after entry `after`, and lines sent to it.
  http.get("/api/source/console", [&d](const httplib::Request& req, auto&) {
    std::uint64_t after = 0;
    if (req.has_param("after")) {
      const std::string v = req.get_param_value("after");
      const auto r = std::from_chars(v.data(), v.data() + v.size(), after);
      if (r.ec != std::errc() || r.ptr != v.data() + v.size())
        throw HttpError(400, fmt::format("parameter 'after' = '{}': expected an entry index (0 or more)", v));
    }
    json out;
    d.pipeline.with_source([&](host::Source& s) {
      host::LinkConsole* c = s.console();
      if (c == nullptr) return;
      const host::ConsoleView v = c->console_after(after);
      json entries = json::array();
      for (const auto& e : v.entries)
        entries.push_back(
            {{"index", e.index}, {"time_s", e.time_s}, {"kind", console_kind(e.kind)}, {"text", e.text}});
      out = {{"mode", v.mode}, {"next", v.next}, {"missed", v.missed}, {"entries", entries}};
    });
    if (out.is_null()) throw HttpError(409, "the source is not a serial link: it has no console");
    return out;
  });
  http.post("/api/source/console", [&d](const httplib::Request& req, auto&) {
    const json j = body_object(req);
    only_keys(j, {"line"});
    const std::string line = string_field(j, "line");
    json out;
    d.pipeline.with_source([&](host::Source& s) {
      host::LinkConsole* c = s.console();
      if (c == nullptr) return;
      try {
        const host::ConsoleEntry e = c->send_line(line);
        out = {{"index", e.index}, {"time_s", e.time_s}, {"kind", console_kind(e.kind)}, {"text", e.text}};
      } catch (const std::invalid_argument& e) {
        throw HttpError(400, fmt::format("field 'line': {}", e.what()));
      } catch (const std::runtime_error& e) {
        throw HttpError(409, e.what());
      }
    });
    if (out.is_null()) throw HttpError(409, "the source is not a serial link: it has no console");
    return out;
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
