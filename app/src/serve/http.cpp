#include "serve/http.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/random.h>

#include <array>
#include <charconv>
#include <cmath>
#include <memory>
#include <system_error>
#include <thread>
#include <utility>

#include <fmt/format.h>

namespace imulab::app::http {

using json = nlohmann::json;

namespace {

std::string_view unbracketed(std::string_view h) {
  if (h.size() >= 2 && h.front() == '[' && h.back() == ']') return h.substr(1, h.size() - 2);
  return h;
}

// Equal strings, in a time that does not tell how much of a guess was right.
bool same_secret(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

constexpr std::string_view kCookieName = "imulab_token";

// A field's value as the error quotes it (any bytes: replaced, never thrown on).
std::string shown(const json& v) { return v.dump(-1, ' ', false, json::error_handler_t::replace); }

}  // namespace

ListenAddress parse_listen(const std::string& text) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0)
    throw std::invalid_argument(
        fmt::format("--listen {}: expected HOST:PORT, e.g. 127.0.0.1:8080 or [::1]:8080", text));
  ListenAddress a;
  a.host = std::string(unbracketed(std::string_view(text).substr(0, colon)));
  const std::string_view port_text = std::string_view(text).substr(colon + 1);
  const auto [end, ec] = std::from_chars(port_text.data(), port_text.data() + port_text.size(), a.port);
  if (ec != std::errc{} || end != port_text.data() + port_text.size() || a.port < 0 || a.port > 65535)
    throw std::invalid_argument(
        fmt::format("--listen {}: the port '{}' is not a number in 0..65535", text, port_text));
  a.loopback = is_loopback_host(a.host);
  return a;
}

bool is_loopback_host(std::string_view host) {
  const std::string h(unbracketed(host));
  if (h.size() == 9) {
    std::string lower = h;
    for (auto& c : lower) c = static_cast<char>(c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c);
    if (lower == "localhost") return true;
  }
  in_addr v4{};
  if (inet_pton(AF_INET, h.c_str(), &v4) == 1) return (ntohl(v4.s_addr) >> 24U) == 127U;
  in6_addr v6{};
  if (inet_pton(AF_INET6, h.c_str(), &v6) == 1) return IN6_IS_ADDR_LOOPBACK(&v6) != 0;
  return false;
}

std::string_view host_of(std::string_view host_header) {
  if (host_header.starts_with('[')) {
    const auto close = host_header.find(']');
    return close == std::string_view::npos ? host_header : host_header.substr(0, close + 1);
  }
  const auto colon = host_header.rfind(':');
  if (colon != std::string_view::npos && host_header.find(':') == colon) return host_header.substr(0, colon);
  return host_header;
}

RequestGuard::RequestGuard(bool loopback, std::string token) : loopback_(loopback), token_(std::move(token)) {
  if (!loopback_ && token_.empty())
    throw std::invalid_argument("a server reachable beyond loopback needs an access token");
}

bool RequestGuard::has_token(const RequestHead& r) const {
  if (token_.empty()) return true;
  if (r.authorization.starts_with("Bearer ") && same_secret(r.authorization.substr(7), token_)) return true;
  if (same_secret(r.token_param, token_)) return true;
  // Cookie: a=b; imulab_token=T; c=d
  std::string_view c = r.cookie;
  while (!c.empty()) {
    const auto semi = c.find(';');
    std::string_view item = c.substr(0, semi);
    c = semi == std::string_view::npos ? std::string_view() : c.substr(semi + 1);
    while (item.starts_with(' ')) item.remove_prefix(1);
    const auto eq = item.find('=');
    if (eq != std::string_view::npos && item.substr(0, eq) == kCookieName &&
        same_secret(item.substr(eq + 1), token_))
      return true;
  }
  return false;
}

bool RequestGuard::token_in_query(const RequestHead& r) const {
  return !token_.empty() && same_secret(r.token_param, token_);
}

std::string RequestGuard::cookie() const {
  return fmt::format("{}={}; Path=/; HttpOnly; SameSite=Strict", kCookieName, token_);
}

std::optional<std::pair<int, std::string>> RequestGuard::check(const RequestHead& r) const {
  using Refusal = std::pair<int, std::string>;
  if (loopback_) {
    if (!r.host.empty() && !is_loopback_host(host_of(r.host)))
      return Refusal{400, fmt::format("unexpected Host header: {} (this server answers only to this "
                                      "machine's own names)",
                                      r.host)};
  } else if (!has_token(r)) {
    return Refusal{401,
                   "this server is reachable beyond this machine, so every request needs its access "
                   "token: open the page by the link `imulab serve` printed (…/?token=…), or send "
                   "Authorization: Bearer TOKEN"};
  }
  if (r.method == "GET" || r.method == "HEAD") return std::nullopt;
  if (r.chunked)
    return Refusal{411, "a request body must state its length (Content-Length); chunked bodies are refused"};
  if (!r.content_type.starts_with("application/json"))
    return Refusal{403,
                   "a request that changes the server's state must be JSON, sent with Content-Type: "
                   "application/json (a cross-site form cannot send it)"};
  if (r.origin && *r.origin != fmt::format("http://{}", r.host))
    return Refusal{403, fmt::format("cross-site request refused: Origin '{}' is not this server (http://{})",
                                    *r.origin, r.host)};
  return std::nullopt;
}

std::string new_token() {
  std::array<unsigned char, 16> bytes{};
  std::size_t got = 0;
  while (got < bytes.size()) {
    const ssize_t n = getrandom(bytes.data() + got, bytes.size() - got, 0);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::system_error(errno, std::generic_category(), "cannot draw an access token (getrandom)");
    }
    got += static_cast<std::size_t>(n);
  }
  std::string hex;
  for (const unsigned char b : bytes) hex += fmt::format("{:02x}", b);
  return hex;
}

// ---- A JSON request body -------------------------------------------------------------------------

json body_object(std::string_view body, std::string_view content_type) {
  if (body.empty()) return json::object();
  if (!content_type.starts_with("application/json"))
    throw HttpError(400, "the body must be JSON, sent with Content-Type: application/json");
  json j;
  try {
    j = json::parse(body);
  } catch (const json::exception& e) {  // a syntax error, invalid UTF-8, or a number no double holds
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
  if (!v.is_number()) throw HttpError(400, fmt::format("field '{}' must be a number, not {}", key, shown(v)));
  const double x = v.get<double>();
  if (!(x >= lo && x <= hi))
    throw HttpError(400, fmt::format("field '{}' = {} is outside [{}, {}]", key, x, lo, hi));
  return x;
}

std::int64_t integer_field(const json& j, const std::string& key, std::int64_t lo, std::int64_t hi) {
  if (!j.contains(key)) throw HttpError(400, fmt::format("field '{}' is missing", key));
  const auto& v = j.at(key);
  const auto refuse = [&] {
    return HttpError(
        400, fmt::format("field '{}' must be a whole number in [{}, {}], not {}", key, lo, hi, shown(v)));
  };
  std::int64_t n = 0;
  if (v.is_number_unsigned()) {
    const auto u = v.get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(hi)) throw refuse();
    n = static_cast<std::int64_t>(u);
  } else if (v.is_number_integer()) {
    n = v.get<std::int64_t>();
  } else if (v.is_number_float()) {
    // 3.0 is a whole number; 1.5, 1e300 and the like are not (they used to be truncated).
    const double x = v.get<double>();
    if (!(x == std::floor(x) && x >= static_cast<double>(lo) && x <= static_cast<double>(hi))) throw refuse();
    n = static_cast<std::int64_t>(x);
  } else {
    throw refuse();
  }
  if (n < lo || n > hi) throw refuse();
  return n;
}

std::string string_field(const json& j, const std::string& key) {
  if (!j.contains(key)) throw HttpError(400, fmt::format("field '{}' is missing", key));
  const auto& v = j.at(key);
  if (!v.is_string()) throw HttpError(400, fmt::format("field '{}' must be a string, not {}", key, shown(v)));
  return v.get<std::string>();
}

bool bool_field(const json& j, const std::string& key) {
  if (!j.contains(key)) throw HttpError(400, fmt::format("field '{}' is missing", key));
  const auto& v = j.at(key);
  if (!v.is_boolean())
    throw HttpError(400, fmt::format("field '{}' must be true or false, not {}", key, shown(v)));
  return v.get<bool>();
}

// ---- Connections ---------------------------------------------------------------------------------

void ConnectionThreads::enqueue(std::function<void()> fn) {
  {
    std::lock_guard lock(mutex_);
    if (running_ >= max_) {
      waiting_.push_back(std::move(fn));
      return;
    }
    ++running_;
  }
  auto task = std::make_shared<std::function<void()>>(std::move(fn));
  try {
    std::thread([this, task] { work(std::move(*task)); }).detach();
  } catch (const std::system_error&) {
    // No thread to be had (the system's limit): served on the accepting thread, never dropped (the
    // task owns the connection's socket and closes it).
    work(std::move(*task));
  }
}

void ConnectionThreads::work(std::function<void()> fn) {
  for (;;) {
    fn();
    std::lock_guard lock(mutex_);
    if (waiting_.empty()) {
      --running_;
      if (running_ == 0) idle_.notify_all();
      return;
    }
    fn = std::move(waiting_.front());
    waiting_.pop_front();
  }
}

void ConnectionThreads::shutdown() {
  std::unique_lock lock(mutex_);
  idle_.wait(lock, [&] { return running_ == 0 && waiting_.empty(); });
}

}  // namespace imulab::app::http
