// The HTTP server of imulab serve: cpp-httplib set up on http.hpp's rules (127.0.0.1 by default, the
// request guard, a thread per connection, bounded bodies, send buffers and timeouts), the JSON error
// replies and the page's own files. Every route goes through here; none sets these up itself.
#include <sys/socket.h>

#include <cstdio>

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
  // Browsers and other tools ask for /favicon.ico whatever the page links: the page's icon answers.
  if (files.contains("/favicon.svg") && !files.contains("/favicon.ico"))
    files["/favicon.ico"] = files["/favicon.svg"];
  return files;
}

// An error may quote the request's own bytes, which need not be UTF-8: replaced, not thrown.
std::string dump(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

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
    if (res.body.empty()) res.set_content(dump(out), "application/json");
  };
}

// cpp-httplib's task queue, on threads of one connection each.
class ConnectionQueue final : public httplib::TaskQueue {
 public:
  explicit ConnectionQueue(std::size_t n) : threads_(n) {}
  void enqueue(std::function<void()> fn) override { threads_.enqueue(std::move(fn)); }
  void shutdown() override { threads_.shutdown(); }

 private:
  http::ConnectionThreads threads_;
};

}  // namespace

// ---- Request validation -------------------------------------------------------------------------

json body_object(const httplib::Request& req) {
  return http::body_object(req.body, req.get_header_value("Content-Type"));
}

void error_reply(httplib::Response& res, int status, const std::string& message) {
  res.status = status;
  res.set_content(dump(json{{"error", message}}), "application/json");
}

// ---- The server ---------------------------------------------------------------------------------

Http::Http(const std::string& listen, const std::string& token)
    : server_(std::make_unique<httplib::Server>()), at_(http::parse_listen(listen)) {
  if (!at_.loopback) {
    guard_ = std::make_unique<http::RequestGuard>(false, token.empty() ? http::new_token() : token);
    std::fprintf(stderr,
                 "imulab serve: WARNING: listening on %s, which other machines may reach. Anyone who "
                 "can reach it can record, calibrate and open serial ports, so every request needs "
                 "the access token (--token, or the one drawn now): open the link below, or send "
                 "Authorization: Bearer TOKEN. Listen on 127.0.0.1 unless you need this.\n",
                 at_.host.c_str());
  } else {
    guard_ = std::make_unique<http::RequestGuard>(true, token);
  }
  port_ = at_.port;
  // Before any route and before a body is read: http::RequestGuard's rules.
  server_->set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    const std::string host = req.get_header_value("Host"), origin = req.get_header_value("Origin"),
                      type = req.get_header_value("Content-Type"),
                      auth = req.get_header_value("Authorization"), cookie = req.get_header_value("Cookie"),
                      query = req.get_param_value("token");
    http::RequestHead head{req.method, host,   std::nullopt, type, req.has_header("Transfer-Encoding"),
                           auth,       cookie, query};
    if (req.has_header("Origin")) head.origin = origin;
    if (const auto refusal = guard_->check(head)) {
      error_reply(res, refusal->first, refusal->second);
      return httplib::Server::HandlerResponse::Handled;
    }
    if (guard_->token_in_query(head)) res.set_header("Set-Cookie", guard_->cookie());
    return httplib::Server::HandlerResponse::Unhandled;
  });
  server_->new_task_queue = [] { return new ConnectionQueue(kMaxConnections); };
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
  const int bound = port_ == 0 ? server_->bind_to_any_port(at_.host)
                               : (server_->bind_to_port(at_.host, port_) ? port_ : -1);
  if (bound < 0) throw std::runtime_error(fmt::format("cannot listen on {}:{} (in use?)", at_.host, port_));
  // Debian's cpp-httplib is a compiled library that listens with a backlog of 5 pending connections;
  // 50 stream clients connecting at once overflow it, and a connection whose handshake is dropped
  // waits for SYN retries (1, 3, 7, 15 s): one of the browser test's 50 clients got nothing in 13 s
  // on a loaded machine. listen() again on the bound socket raises the backlog.
  if (listen_fd_ >= 0) ::listen(listen_fd_, 128);
  port_ = bound;
  return bound;
}

std::string Http::link() const {
  const bool v6 = at_.host.find(':') != std::string::npos;
  return fmt::format("http://{}{}{}:{}/{}", v6 ? "[" : "", at_.host, v6 ? "]" : "", port_,
                     at_.loopback ? "" : "?token=" + guard_->token());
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
