// The HTTP layer of imulab serve: the server's set-up (127.0.0.1 by default, bounded bodies, send
// buffers and timeouts), the Host check, request validation, the JSON error replies and the page's
// own files. Every route goes through here; none sets these up itself.
#include <sys/socket.h>

#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include <fmt/format.h>

#include "imulab/io/recording.hpp"
#include "serve.hpp"

// Last: it pulls in <resolv.h>, whose macros clash with Eigen's parameter names.
#include <httplib.h>

namespace imulab::app::serve {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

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

struct StaticFile {
  std::string body;
  std::string type;
};

// The page's own files, read once at start-up: nothing else is ever served.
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

// JSON out; HttpError → its status, invalid_argument and InputError → 400, anything else → 500.
httplib::Server::Handler api(Http::Handler h) {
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

}  // namespace

// ---- Request validation -------------------------------------------------------------------------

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

void error_reply(httplib::Response& res, int status, const std::string& message) {
  res.status = status;
  res.set_content(json{{"error", message}}.dump(), "application/json");
}

// ---- The server ---------------------------------------------------------------------------------

Http::Http(const std::string& listen) : server_(std::make_unique<httplib::Server>()) {
  const auto colon = listen.rfind(':');
  if (colon == std::string::npos)
    throw std::invalid_argument("--listen must be HOST:PORT, e.g. 127.0.0.1:8080");
  host_ = listen.substr(0, colon);
  port_ = std::stoi(listen.substr(colon + 1));
  if (port_ < 0 || port_ > 65535) throw std::invalid_argument("--listen: port outside 0..65535");

  // Host header check (a page on another site reaching 127.0.0.1 by DNS rebinding names another host)
  // when listening on this machine only. Every POST is JSON only (body_object): a cross-site form
  // cannot send it without a preflight, which is refused.
  const bool local = host_ == "127.0.0.1" || host_ == "localhost";
  server_->set_pre_routing_handler([local](const httplib::Request& req, httplib::Response& res) {
    if (!local) return httplib::Server::HandlerResponse::Unhandled;
    const std::string h = req.get_header_value("Host");
    const std::string hn = h.substr(0, h.rfind(':'));
    if (!h.empty() && hn != "127.0.0.1" && hn != "localhost") {
      error_reply(res, 400, "unexpected Host header: " + h);
      return httplib::Server::HandlerResponse::Handled;
    }
    return httplib::Server::HandlerResponse::Unhandled;
  });
  // 50+ stream clients each hold a worker thread while they are connected.
  server_->new_task_queue = [] { return new httplib::ThreadPool(96); };
  // A bounded send buffer per connection (no kernel autotuning to megabytes), so a stalled client's
  // socket fills within seconds; its write then times out and the client is cut off.
  server_->set_socket_options([this](socket_t sock) {
    if (listen_fd_ < 0) listen_fd_ = sock;  // the first socket made is the listening one
    int yes = 1;
    setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    int sndbuf = 256 * 1024;
    setsockopt(sock, SOL_SOCKET, SO_SNDBUF, &sndbuf, sizeof sndbuf);
  });
  server_->set_write_timeout(2s);
  server_->set_read_timeout(5s);
  server_->set_payload_max_length(1 << 20);
}

Http::~Http() = default;

void Http::get(const std::string& pattern, Handler h) { server_->Get(pattern, api(std::move(h))); }
void Http::post(const std::string& pattern, Handler h) { server_->Post(pattern, api(std::move(h))); }
void Http::get_raw(const std::string& pattern, RawHandler h) { server_->Get(pattern, std::move(h)); }

bool Http::serve_page(const std::string& dir) {
  auto page = std::make_shared<const std::map<std::string, StaticFile>>(load_page(dir));
  server_->Get(R"(/.*)", [page](const httplib::Request& req, httplib::Response& res) {
    if (req.path.starts_with("/api/")) return error_reply(res, 404, "no such API endpoint: " + req.path);
    const auto it = page->find(req.path);
    if (it == page->end()) {
      res.status = 404;
      res.set_content(page->empty() ? "the page is not built: run scripts/setup.sh build\n" : "not found\n",
                      "text/plain");
      return;
    }
    res.set_header("Cache-Control",
                   req.path.starts_with("/assets/") ? "max-age=31536000, immutable" : "no-cache");
    res.set_content(it->second.body, it->second.type);
  });
  server_->Post(R"(/.*)", [](const httplib::Request& req, httplib::Response& res) {
    error_reply(res, 404, "no such API endpoint: " + req.path);
  });
  return !page->empty();
}

int Http::bind() {
  const int bound =
      port_ == 0 ? server_->bind_to_any_port(host_) : (server_->bind_to_port(host_, port_) ? port_ : -1);
  if (bound < 0) throw std::runtime_error(fmt::format("cannot listen on {}:{} (in use?)", host_, port_));
  // Debian's cpp-httplib is a compiled library that listens with a backlog of 5 pending connections;
  // 50 stream clients connecting at once overflow it, and a connection whose handshake is dropped
  // waits for SYN retries (1, 3, 7, 15 s): one of the browser test's 50 clients got nothing in 13 s
  // on a loaded machine. listen() again on the bound socket raises the backlog.
  if (listen_fd_ >= 0) ::listen(listen_fd_, 128);
  port_ = bound;
  return bound;
}

void Http::run(double quit_after_s) {
  std::mutex m;
  std::condition_variable cv;
  bool done = false;
  std::thread quitter;
  if (quit_after_s > 0.0)
    quitter = std::thread([&] {
      std::unique_lock lock(m);
      cv.wait_for(lock, std::chrono::duration<double>(quit_after_s), [&] { return done; });
      server_->stop();
    });
  server_->listen_after_bind();
  {
    std::lock_guard lock(m);
    done = true;
  }
  cv.notify_all();
  if (quitter.joinable()) quitter.join();
}

void Http::stop() { server_->stop(); }

}  // namespace imulab::app::serve
