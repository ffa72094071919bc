// The HTTP layer of `imulab serve`, apart from its routes: where it listens and whether that is
// loopback, the rules every request must pass before a route runs (Host, cross-site, access token,
// body framing), the readers of a JSON request body, and the threads that serve connections.
// Nothing here knows the pipeline; the routes (cmd_serve.cpp) use it.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <initializer_list>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace imulab::app::http {

// A request the server refuses: HTTP status and a message for the page.
struct HttpError : std::runtime_error {
  HttpError(int s, const std::string& m) : std::runtime_error(m), status(s) {}
  int status;
};

// `--listen HOST:PORT`: an IPv4 address, a name, or an IPv6 address in brackets ("[::1]:8080").
struct ListenAddress {
  std::string host;  // as given to bind(): brackets removed
  int port = 0;      // 0: any free port
  bool loopback = false;
};
// Throws std::invalid_argument naming the text when it is not HOST:PORT with PORT in 0..65535.
ListenAddress parse_listen(const std::string& text);

// True for names that reach only this machine: localhost, 127.0.0.0/8 and ::1 (with or without
// brackets). Any other name or address may be reachable from elsewhere.
bool is_loopback_host(std::string_view host);

// The host of a Host header ("127.0.0.1:8080" → "127.0.0.1", "[::1]:8080" → "[::1]").
std::string_view host_of(std::string_view host_header);

// What a request brings to the guard: its method and the headers the rules read.
struct RequestHead {
  std::string_view method;
  std::string_view host;  // Host header ("" when absent)
  std::optional<std::string_view> origin;
  std::string_view content_type;
  bool chunked = false;            // any Transfer-Encoding
  std::string_view authorization;  // Authorization header
  std::string_view cookie;         // Cookie header
  std::string_view token_param;    // the `token` query parameter
};

// The rules every request passes before a route runs or its body is read:
// - on a loopback address the Host must be a loopback name (a page on another site that reaches the
//   server by DNS rebinding names its own host);
// - beyond loopback every request needs the access token: `Authorization: Bearer TOKEN`, the cookie
//   `imulab_token=TOKEN` (set when the page is opened with `?token=TOKEN`), or `?token=TOKEN`;
// - a request that changes state (any method but GET and HEAD) must be JSON
//   (`Content-Type: application/json`, which a cross-site form cannot send), state its length (no
//   chunked body) and, when it carries an Origin, come from this server's own page.
class RequestGuard {
 public:
  // `token` empty: no token needed (loopback only; the constructor refuses otherwise).
  RequestGuard(bool loopback, std::string token);
  // The refusal (status, reason) or nothing when the request may go on.
  std::optional<std::pair<int, std::string>> check(const RequestHead& r) const;
  // True when the request carried the token in its query (the page was opened by its link): the
  // answer then sets the cookie, so the page's own requests carry it.
  bool token_in_query(const RequestHead& r) const;
  std::string cookie() const;  // the Set-Cookie value
  const std::string& token() const { return token_; }

 private:
  bool has_token(const RequestHead& r) const;
  bool loopback_;
  std::string token_;
};

// A new access token: 128 random bits from the system's source, in hex.
std::string new_token();

// ---- A JSON request body -------------------------------------------------------------------------

// The body as a JSON object ({} when empty). HttpError 400 when it is not JSON, not an object, or
// holds a number no double holds.
nlohmann::json body_object(std::string_view body, std::string_view content_type);
// HttpError 400 naming the first field not in `keys`.
void only_keys(const nlohmann::json& j, std::initializer_list<std::string_view> keys);
// A required number in [lo, hi]; HttpError 400 naming the field otherwise.
double number_field(const nlohmann::json& j, const std::string& key, double lo, double hi);
// A required whole number in [lo, hi] (1.5 or 1e300 is refused, never truncated).
std::int64_t integer_field(const nlohmann::json& j, const std::string& key, std::int64_t lo, std::int64_t hi);
std::string string_field(const nlohmann::json& j, const std::string& key);
bool bool_field(const nlohmann::json& j, const std::string& key);

// ---- Connections ---------------------------------------------------------------------------------

// Serves each connection on a thread of its own, up to `max_connections` at once; more wait in line
// for one to end. A slow or idle client, or a stream, holds its own thread and never the one an API
// request needs (a fixed pool of N workers is locked out by N such connections).
class ConnectionThreads {
 public:
  explicit ConnectionThreads(std::size_t max_connections) : max_(max_connections) {}
  ConnectionThreads(const ConnectionThreads&) = delete;
  ConnectionThreads& operator=(const ConnectionThreads&) = delete;
  ~ConnectionThreads() { shutdown(); }
  void enqueue(std::function<void()> fn);
  // Waits for every connection, running or waiting, to end.
  void shutdown();

 private:
  void work(std::function<void()> fn);
  const std::size_t max_;
  std::mutex mutex_;
  std::condition_variable idle_;
  std::deque<std::function<void()>> waiting_;
  std::size_t running_ = 0;
};

}  // namespace imulab::app::http
