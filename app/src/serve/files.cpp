// The recordings as files: the list and a download, addressed by name only (never a path).
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "serve.hpp"

// Last: it pulls in <resolv.h>, whose macros clash with Eigen's parameter names.
#include <httplib.h>

namespace imulab::app::serve {

namespace fs = std::filesystem;

bool valid_recording_name(const std::string& name) {
  static const std::regex re(R"([A-Za-z0-9][A-Za-z0-9._-]{0,120}\.csv)");
  return std::regex_match(name, re) && name.find("..") == std::string::npos;
}

void add_file_routes(Http& http, Dashboard& d) {
  http.get("/api/recordings", [&d](const auto&, auto&) {
    std::vector<fs::directory_entry> entries;
    for (const auto& e : fs::directory_iterator(d.args.recordings))
      if (e.is_regular_file() && valid_recording_name(e.path().filename().string())) entries.push_back(e);
    std::sort(entries.begin(), entries.end(),
              [](const auto& a, const auto& b) { return a.path() < b.path(); });
    json list = json::array();
    for (const auto& e : entries)
      list.push_back({{"name", e.path().filename().string()}, {"bytes", e.file_size()}});
    return json{{"directory", fs::absolute(d.args.recordings).string()}, {"recordings", list}};
  });
  http.get(R"(/api/recordings/([^/]+))", [&d](const httplib::Request& req, httplib::Response& res) {
    const std::string name = req.matches[1];
    if (!valid_recording_name(name)) throw HttpError(400, fmt::format("'{}' is not a recording name", name));
    const fs::path p = fs::path(d.args.recordings) / name;
    if (!fs::is_regular_file(p)) throw HttpError(404, fmt::format("no recording '{}'", name));
    std::ifstream in(p, std::ios::binary);
    std::ostringstream ss;
    ss << in.rdbuf();
    res.set_header("Content-Disposition", fmt::format("attachment; filename=\"{}\"", name));
    res.set_content(ss.str(), "text/csv");
    return json{};
  });
}

}  // namespace imulab::app::serve
