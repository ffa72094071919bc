// libFuzzer target for what `imulab serve` reads from a request before its routes act: the request
// rules (http::RequestGuard) on any header values, and a JSON body through the readers every route
// uses. Besides not crashing, it checks what they promise: a refusal is one of the documented
// statuses, a body is an object or an HttpError 400 (never another exception), and a field that is
// read lies within the bounds it was read with.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "serve/http.hpp"

namespace {

void check(bool ok) {
  if (!ok) std::abort();
}

// The input as fields separated by NUL bytes: the header values, then the body.
std::string_view next_field(std::string_view& rest) {
  const auto nul = rest.find('\0');
  const std::string_view f = rest.substr(0, nul);
  rest = nul == std::string_view::npos ? std::string_view() : rest.substr(nul + 1);
  return f;
}

template <typename F>
void expect_400_or_value(F&& read) {
  try {
    read();
  } catch (const imulab::app::http::HttpError& e) {
    check(e.status == 400);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace imulab::app::http;
  std::string_view rest(reinterpret_cast<const char*>(data), size);
  const bool loopback = !rest.empty() && (rest.front() & 1) != 0;
  if (!rest.empty()) rest.remove_prefix(1);
  RequestHead head;
  head.method = next_field(rest);
  head.host = next_field(rest);
  const std::string_view origin = next_field(rest);
  if (!origin.empty()) head.origin = origin;
  head.content_type = next_field(rest);
  head.chunked = !next_field(rest).empty();
  head.authorization = next_field(rest);
  head.cookie = next_field(rest);
  head.token_param = next_field(rest);
  const std::string_view body = rest;

  const RequestGuard guard(loopback, loopback ? std::string() : std::string(32, 'a'));
  if (const auto refusal = guard.check(head)) {
    const int s = refusal->first;
    check(s == 400 || s == 401 || s == 403 || s == 411);
    check(!refusal->second.empty());
  }
  (void)is_loopback_host(head.host);
  (void)host_of(head.host);

  nlohmann::json j;
  try {
    j = body_object(body, "application/json");
  } catch (const HttpError& e) {
    check(e.status == 400);
    return 0;
  }
  check(j.is_object());
  expect_400_or_value([&] { only_keys(j, {"kind", "rate_hz", "seed", "id", "key", "value", "name"}); });
  for (const char* key : {"rate_hz", "value", "speed"}) {
    if (!j.contains(key)) continue;
    expect_400_or_value([&] {
      const double x = number_field(j, key, 1.0, 4000.0);
      check(x >= 1.0 && x <= 4000.0);
    });
  }
  for (const char* key : {"seed", "id", "baud"}) {
    if (!j.contains(key)) continue;
    expect_400_or_value([&] {
      const std::int64_t n = integer_field(j, key, 0, 1'000'000'000'000'000);
      check(n >= 0 && n <= 1'000'000'000'000'000);
    });
  }
  for (const char* key : {"kind", "key", "name"}) {
    if (!j.contains(key)) continue;
    expect_400_or_value([&] { (void)string_field(j, key); });
  }
  if (j.contains("loop")) expect_400_or_value([&] { (void)bool_field(j, "loop"); });
  return 0;
}
