// `imulab serve` refuses what another site's page could make a browser send, and runs on through a
// full disk and a load it cannot keep up with: the real server on loopback, spoken to over a plain
// socket so that every header is exactly as written here.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "child_process.hpp"
#include "imulab/pipeline/pipeline.hpp"
#include "run_imulab.hpp"
#include "shared_data.hpp"
#include "test_paths.hpp"

namespace {

using imulab::test::Child;
using imulab::test::TempDir;
using json = nlohmann::json;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

// One request on a fresh connection; the answer's start (its status line, headers and the first of
// its body), empty if none.
// A connected socket to `address`:`port` (-1 if none).
int connect_to(int port, const char* address = "127.0.0.1") {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return -1;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  ::inet_pton(AF_INET, address, &a.sin_addr);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

std::string converse(int port, const std::string& text, const char* address = "127.0.0.1") {
  const int fd = connect_to(port, address);
  if (fd < 0) return {};
  timeval tv{5, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  std::string answer;
  if (::send(fd, text.data(), text.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(text.size())) {
    char buf[4096];
    for (ssize_t n; (n = ::recv(fd, buf, sizeof buf, 0)) > 0;) answer.append(buf, std::size_t(n));
  }
  ::close(fd);
  return answer;
}

// The status code of the answer to one request (0 if none).
int request(int port, const std::string& text, const char* address = "127.0.0.1") {
  int status = 0;
  std::sscanf(converse(port, text, address).c_str(), "HTTP/1.%*d %d", &status);
  return status;
}

std::string post(int port, const std::string& path, const std::string& headers, const std::string& body) {
  return "POST " + path + " HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) + "\r\n" + headers +
         "Content-Length: " + std::to_string(body.size()) + "\r\nConnection: close\r\n\r\n" + body;
}

// The body of the answer to GET `path` ("" if none).
std::string get_body(int port, const std::string& path) {
  const std::string a =
      converse(port, "GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
  const auto at = a.find("\r\n\r\n");
  return at == std::string::npos ? std::string() : a.substr(at + 4);
}

json status_of(int port) { return json::parse(get_body(port, "/api/status"), nullptr, false); }

// `imulab serve` on the simulated board at `rate_hz`, its (empty) page and calibrations in `dir`.
std::vector<std::string> serve_argv(const std::string& dir, const std::string& recordings,
                                    const std::string& rate_hz) {
  return {imulab::test::imulab_binary(),
          "serve",
          "--listen",
          "127.0.0.1:0",
          "--rate",
          rate_hz,
          "--recordings",
          recordings,
          "--calibrations",
          dir,
          "--web",
          dir,
          "--quit-after",
          "60"};
}

// The port a starting server (or a wrapper that execs one) says it listens on, from its line
// "imulab serve: http://HOST:PORT/..."; 0 if it did not say. `link` gets the whole link.
int listening_port(Child& server, std::string* link = nullptr) {
  const std::string prefix = "imulab serve: http://";
  const auto line = server.line_starting(prefix, std::chrono::seconds(20));
  if (!line) return 0;
  const auto slash = line->find('/', prefix.size());
  const auto colon = line->rfind(':', slash);
  if (slash == std::string::npos || colon == std::string::npos || colon < prefix.size()) return 0;
  if (link) *link = line->substr(prefix.size() - 7, line->find(' ', slash) - (prefix.size() - 7));
  return std::stoi(line->substr(colon + 1));
}

const std::string kJson = "Content-Type: application/json\r\n";

class Serve : public ::testing::Test {
 protected:
  void SetUp() override {
    server_ = std::make_unique<Child>(serve_argv(dir_.file(""), dir_.file(""), "100"));
    port_ = listening_port(*server_);
    ASSERT_NE(port_, 0) << "the server did not start";
  }
  TempDir dir_;
  std::unique_ptr<Child> server_;
  int port_ = 0;
};

// A cross-site <form method=post> (any of its encodings, or an empty body as `curl -X POST` sends)
// used to clear the calibration, stop recordings and disconnect the source: 200.
TEST_F(Serve, ACrossSiteFormOrAForeignOriginCannotChangeState) {
  const std::string form =
      "Content-Type: application/x-www-form-urlencoded\r\nOrigin: http://evil.example\r\n";
  EXPECT_EQ(request(port_, post(port_, "/api/calibration/clear", form, "")), 403);
  EXPECT_EQ(request(port_, post(port_, "/api/recording/stop", "Content-Type: text/plain\r\n", "{}")), 403);
  EXPECT_EQ(request(port_, post(port_, "/api/source/disconnect", "", "")), 403);  // no type at all
  const std::string foreign_json = "Content-Type: application/json\r\nOrigin: http://evil.example\r\n";
  EXPECT_EQ(request(port_, post(port_, "/api/calibration/clear", foreign_json, "{}")), 403);
  EXPECT_EQ(request(port_, post(port_, "/api/calibration/clear",
                                "Content-Type: application/json\r\nOrigin: null\r\n", "{}")),
            403);
  // The page itself (its own origin) and the command line (no Origin) are served.
  const std::string own =
      "Content-Type: application/json\r\nOrigin: http://127.0.0.1:" + std::to_string(port_) + "\r\n";
  EXPECT_EQ(request(port_, post(port_, "/api/calibration/clear", own, "{}")), 200);
  EXPECT_EQ(request(port_, post(port_, "/api/calibration/clear", "Content-Type: application/json\r\n", "{}")),
            200);
  EXPECT_EQ(request(port_, "GET /api/status HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n"), 200);
}

// A chunked body has no length to check before it is read: it was buffered whole, past the 1 MiB limit.
TEST_F(Serve, AChunkedBodyIsRefusedBeforeItIsRead) {
  const std::string req = "POST /api/calibration/clear HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port_) +
                          "\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\nConnection: "
                          "close\r\n\r\n2\r\n{}\r\n0\r\n\r\n";
  EXPECT_EQ(request(port_, req), 411);
  // A body over 1 MiB with its length stated is refused by that length.
  EXPECT_EQ(request(port_, post(port_, "/api/calibration/clear", "Content-Type: application/json\r\n",
                                std::string((1U << 20U) + 1U, ' '))),
            413);
}

// Bodies that broke the server's own error path: a number no double holds was a 500, invalid UTF-8
// a 500 with an empty body.
TEST_F(Serve, OddJsonGetsA400WithItsReason) {
  EXPECT_EQ(request(port_, post(port_, "/api/calibration/gyro-bias", kJson, R"({"seconds":1e400})")), 400);
  const std::string answer =
      converse(port_, post(port_, "/api/recording/start", kJson, "{\"name\":\"\xff\xfe\"}"));
  EXPECT_EQ(answer.rfind("HTTP/1.1 400", 0), 0U) << answer;
  EXPECT_NE(answer.find("\"error\""), std::string::npos) << answer;
}

// The page may open only a serial port: /dev/null (any character device, another user's terminal)
// used to be opened, set raw and written to. And a second recording is a conflict (409) named by its
// file, not a 400 that showed the recordings folder's absolute path.
TEST_F(Serve, ThePageOpensOnlySerialPortsAndASecondRecordingIsAConflict) {
  const std::string tty =
      converse(port_, post(port_, "/api/source", kJson, R"({"kind":"serial","port":"/dev/null"})"));
  EXPECT_EQ(tty.rfind("HTTP/1.1 403", 0), 0U) << tty;
  EXPECT_NE(tty.find("--allow-port"), std::string::npos) << tty;
  EXPECT_EQ(request(port_, post(port_, "/api/recording/start", kJson, R"({"name":"first"})")), 200);
  const std::string second =
      converse(port_, post(port_, "/api/recording/start", kJson, R"({"name":"second"})"));
  EXPECT_EQ(second.rfind("HTTP/1.1 409", 0), 0U) << second;
  EXPECT_NE(second.find("'first.csv'"), std::string::npos) << second;
  EXPECT_EQ(second.find(dir_.path().string()), std::string::npos) << second;
  EXPECT_EQ(request(port_, post(port_, "/api/recording/stop", kJson, "{}")), 200);
}

// A full disk while recording aborted the server (the writer's exception crossed the pipeline
// thread): the source, the stream and every client died with it. The recording stops and says why,
// its file keeps whole rows only, and the rest runs on. A real full file system: a 1 MiB tmpfs in a
// mount namespace of the server's own (as root, or mapped to root in a user namespace).
TEST(ServeDiskFull, TheRecordingStopsOnWholeRowsAndTheServerRunsOn) {
  if (::access("/usr/bin/unshare", X_OK) != 0)
    GTEST_SKIP() << "no /usr/bin/unshare to mount a small tmpfs with";
  TempDir dir;
  const std::string full = dir.file("full");
  std::filesystem::create_directories(full);
  std::vector<std::string> argv = {"/usr/bin/unshare", "--mount"};
  if (::geteuid() != 0) argv.insert(argv.begin() + 1, {"--user", "--map-root-user"});
  for (const std::string a :
       {"/bin/sh", "-c", R"(mount -t tmpfs -o size=1m tmpfs "$0" && echo mounted && exec "$@")"})
    argv.push_back(a);
  argv.push_back(full);
  for (const auto& a : serve_argv(dir.file(""), full, "1000")) argv.push_back(a);
  Child server(argv);
  const auto mounted = server.line(std::chrono::seconds(20));
  if (!mounted || *mounted != "mounted")
    GTEST_SKIP() << "cannot mount a 1 MiB tmpfs here (neither as root nor in a user namespace)";
  const int port = listening_port(server);
  ASSERT_NE(port, 0) << "the server did not start";

  ASSERT_EQ(request(port, post(port, "/api/recording/start", kJson, R"({"name":"full"})")), 200);
  // About 210 bytes a row at 1000 rows/s: the 1 MiB is full after some 5 s.
  json st;
  for (const auto until = Clock::now() + 20s; Clock::now() < until; std::this_thread::sleep_for(200ms)) {
    st = status_of(port);
    ASSERT_TRUE(st.is_object()) << "the server stopped answering";
    if (!st["recording"]["active"].get<bool>()) break;
  }
  EXPECT_EQ(st["recording"]["status"], "stopped: disk full") << st["recording"].dump();
  EXPECT_EQ(st["recording"]["file"], "full.csv");
  const auto rows = st["recording"]["rows"].get<std::size_t>();

  // The rest runs on: the source delivers, stream frames go out, the API answers.
  std::this_thread::sleep_for(500ms);
  const json later = status_of(port);
  ASSERT_TRUE(later.is_object()) << "the server stopped answering";
  EXPECT_TRUE(later["source"]["running"].get<bool>());
  EXPECT_GT(later["samples"].get<std::uint64_t>(), st["samples"].get<std::uint64_t>());
  EXPECT_GT(later["stream"]["frames"].get<std::uint64_t>(), st["stream"]["frames"].get<std::uint64_t>());

  // The file: whole rows, as many as the status says, and all of the disk but the last flush (the
  // writer flushes every 100 ms: some 21 kB here).
  const std::string csv = get_body(port, "/api/recordings/full.csv");
  ASSERT_FALSE(csv.empty());
  EXPECT_EQ(csv.back(), '\n');
  EXPECT_GT(csv.size(), (1U << 20U) - (100U << 10U));
  std::istringstream in(csv);
  std::string line, header;
  std::size_t data_rows = 0;
  while (std::getline(in, line)) {
    if (line.starts_with('#')) continue;
    if (header.empty()) {
      header = line;
      continue;
    }
    ++data_rows;
    EXPECT_EQ(std::count(line.begin(), line.end(), ','), std::count(header.begin(), header.end(), ','))
        << "row " << data_rows << ": " << line;
  }
  EXPECT_EQ(data_rows, rows);
  EXPECT_GT(rows, 1000U);
  std::printf("disk full: %zu bytes kept, %zu whole rows\n", csv.size(), data_rows);
  server.signal(SIGTERM);
  EXPECT_EQ(server.wait(), 0);
}

// Eight eskf updating at every sample on a 4 kHz board at 100× real time: every due sample was read
// into one batch before any was processed, and the server grew by gigabytes and stalled its API.
// Now what the processing cannot take is dropped and counted, and memory stays bounded.
TEST(ServeLoad, MemoryStaysBoundedAndTheApiAnswersWhenTheProcessingFallsBehind) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "under AddressSanitizer the memory is its shadow and quarantine, not imulab's: the "
                  "release run measures it";
#endif
  TempDir dir;
  Child server(serve_argv(dir.file(""), dir.file(""), "200"));
  const int port = listening_port(server);
  ASSERT_NE(port, 0) << "the server did not start";
  std::string eskfs;
  for (int i = 0; i < 8; ++i)
    eskfs += std::string(i ? "," : "") + R"({"name":"eskf","params":{"update_s":0}})";
  ASSERT_EQ(request(port, post(port, "/api/estimators", kJson, R"({"estimators":[)" + eskfs + "]}")), 200);
  const auto start = Clock::now();
  ASSERT_EQ(request(port, post(port, "/api/source", kJson, R"({"kind":"sim","rate_hz":4000,"speed":100})")),
            200);

  const auto rss_bytes = [&] {
    std::ifstream f("/proc/" + std::to_string(server.pid()) + "/status");
    std::string key;
    std::size_t kb = 0;
    while (f >> key)
      if (key == "VmRSS:" && f >> kb) break;
    return kb * 1024;
  };
  // The pipeline's samples, plus the rest of the server: its code, the estimators, the HTTP threads'
  // stacks and buffers, the allocator's slack (24 MB at this load, 19 MB idle).
  constexpr std::size_t kAllowance = 64U << 20U;
  std::size_t max_rss = 0;
  double max_answer_s = 0.0;
  json st;
  while (Clock::now() - start < 10s) {
    const auto t0 = Clock::now();
    st = status_of(port);
    max_answer_s = std::max(max_answer_s, std::chrono::duration<double>(Clock::now() - t0).count());
    ASSERT_TRUE(st.is_object()) << "no status answer";
    max_rss = std::max(max_rss, rss_bytes());
    std::this_thread::sleep_for(100ms);
  }
  const double elapsed_s = std::chrono::duration<double>(Clock::now() - start).count();
  std::printf("load: max RSS %.1f MB (bound %.1f + %.1f MB), slowest status answer %.0f ms\n",
              double(max_rss) / 1e6, double(imulab::host::kMaxPipelineSampleBytes) / 1e6,
              double(kAllowance) / 1e6, max_answer_s * 1e3);
  EXPECT_LT(max_rss, imulab::host::kMaxPipelineSampleBytes + kAllowance);
  EXPECT_LT(max_answer_s, 1.0);
  // The board numbers its samples: those dropped are exactly the ones the sequence misses, and no more
  // were made than its clock asks for.
  const auto processed = st["samples"].get<std::uint64_t>();
  const auto dropped = st.value("dropped_backlog", std::uint64_t{0});  // absent before it was counted
  EXPECT_GT(processed, 0U);
  EXPECT_GT(dropped, 0U);
  EXPECT_EQ(st["lost_samples"].get<std::uint64_t>(), dropped);
  EXPECT_LE(double(processed + dropped), 4000.0 * 100.0 * elapsed_s);
  server.signal(SIGTERM);
  EXPECT_EQ(server.wait(), 0);
}

// `--listen` with a port that is not a number said only "error: stoi".
TEST(ServeOptions, AListenPortThatIsNotANumberIsNamed) {
  const auto r = imulab::test::imulab("serve --listen 127.0.0.1:abc --quit-after 1");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.out.find("the port 'abc' is not a number"), std::string::npos) << r.out;
}

// Whole-number fields were read as doubles and truncated: an estimator id of 1.5 changed estimator 1,
// a seed of 1.5 ran seed 1.
TEST_F(Serve, AWholeNumberFieldRefusesAFraction) {
  const std::string id =
      converse(port_, post(port_, "/api/estimators/param", kJson, R"({"id":1.5,"key":"beta","value":0.1})"));
  EXPECT_EQ(id.rfind("HTTP/1.1 400", 0), 0U) << id;
  EXPECT_NE(id.find("whole number"), std::string::npos) << id;
  EXPECT_EQ(request(port_, post(port_, "/api/source", kJson, R"({"kind":"sim","seed":1.5})")), 400);
  EXPECT_EQ(request(port_, post(port_, "/api/source", kJson, R"({"kind":"sim","seed":1e300})")), 400);
  EXPECT_EQ(request(port_, post(port_, "/api/source", kJson, R"({"kind":"sim","seed":-1})")), 400);
  EXPECT_EQ(request(port_, post(port_, "/api/source", kJson, R"({"kind":"sim","seed":7.0})")), 200);
  EXPECT_EQ(request(port_, post(port_, "/api/source", kJson, R"({"kind":"sim","seed":7})")), 200);
}

// Only 127.0.0.1 and localhost checked the Host header: on 127.0.0.2 (loopback too) a page on another
// site that reached the server by DNS rebinding was served.
TEST(ServeListen, EveryLoopbackAddressRefusesAForeignHost) {
  TempDir dir;
  auto argv = serve_argv(dir.file(""), dir.file(""), "100");
  argv[3] = "127.0.0.2:0";
  Child server(argv);
  const int port = listening_port(server);
  ASSERT_NE(port, 0) << "the server did not start";
  const auto get = [&](const std::string& host) {
    return request(port, "GET /api/status HTTP/1.1\r\nHost: " + host + "\r\nConnection: close\r\n\r\n",
                   "127.0.0.2");
  };
  EXPECT_EQ(get("evil.example"), 400);
  EXPECT_EQ(get("evil.example:" + std::to_string(port)), 400);
  EXPECT_EQ(get("127.0.0.2:" + std::to_string(port)), 200);
  EXPECT_EQ(get("localhost:" + std::to_string(port)), 200);
  EXPECT_EQ(get("[::1]:" + std::to_string(port)), 200);
}

// `--listen 0.0.0.0` said nothing and served anyone who could reach it. Now it warns, and every
// request needs the access token drawn at start: by header, by the page's link, or by the cookie that
// link sets.
TEST(ServeListen, BeyondLoopbackItWarnsAndEveryRequestNeedsTheToken) {
  TempDir dir;
  auto argv = serve_argv(dir.file(""), dir.file(""), "100");
  argv[3] = "0.0.0.0:0";
  std::string cmd = "exec";
  for (const auto& a : argv) cmd += " '" + a + "'";
  Child server({"/bin/sh", "-c", cmd + " 2>&1"});
  const auto warning = server.line_starting("imulab serve: WARNING", std::chrono::seconds(20));
  ASSERT_TRUE(warning.has_value()) << "no warning";
  EXPECT_NE(warning->find("0.0.0.0"), std::string::npos) << *warning;
  std::string link;
  const int port = listening_port(server, &link);
  ASSERT_NE(port, 0) << "the server did not start";
  const auto at = link.find("?token=");
  ASSERT_NE(at, std::string::npos) << link;
  const std::string token = link.substr(at + 7);
  EXPECT_EQ(token.size(), 32U) << "128 bits in hex: " << token;

  const auto get = [&](const std::string& target, const std::string& headers) {
    return converse(port, "GET " + target + " HTTP/1.1\r\nHost: 192.0.2.1:" + std::to_string(port) + "\r\n" +
                              headers + "Connection: close\r\n\r\n");
  };
  const auto status = [](const std::string& answer) {
    int s = 0;
    std::sscanf(answer.c_str(), "HTTP/1.%*d %d", &s);
    return s;
  };
  EXPECT_EQ(status(get("/api/status", "")), 401);
  EXPECT_EQ(status(get("/api/status", "Authorization: Bearer " + std::string(32, '0') + "\r\n")), 401);
  EXPECT_EQ(status(get("/api/status", "Authorization: Bearer " + token + "\r\n")), 200);
  const std::string page = get("/?token=" + token, "");
  EXPECT_NE(page.find("Set-Cookie: imulab_token=" + token + "; Path=/; HttpOnly; SameSite=Strict"),
            std::string::npos)
      << page;
  EXPECT_EQ(status(get("/api/status", "Cookie: theme=dark; imulab_token=" + token + "\r\n")), 200);
  // The token does not lift the other rules: a form post is still refused.
  EXPECT_EQ(request(port, post(port, "/api/calibration/clear",
                               "Authorization: Bearer " + token +
                                   "\r\nContent-Type: application/x-www-form-urlencoded\r\n",
                               "")),
            403);
  EXPECT_EQ(request(port, post(port, "/api/calibration/clear", "Content-Type: application/json\r\n", "{}")),
            401);
}

// 96 slow or streaming connections locked the API out: each held one of a fixed pool of worker
// threads, and /api/status waited for as long as they lasted. With 500 idle or slow connections and
// 100 streams open, the API answers within 100 ms.
TEST(ServeLoad, TheApiAnswersWithSlowConnectionsAndStreamsOpen) {
#if defined(__SANITIZE_ADDRESS__)
  constexpr double kBound_s = 1.0;  // the sanitizers slow every request down, not the design
#else
  constexpr double kBound_s = 0.1;
#endif
  TempDir dir;
  Child server(serve_argv(dir.file(""), dir.file(""), "200"));
  const int port = listening_port(server);
  ASSERT_NE(port, 0) << "the server did not start";
  std::vector<int> idle, slow, streams;
  const std::string start = "GET /api/status HTTP/1.1\r\nHost: 127.0.0.1\r\n";
  for (int i = 0; i < 250; ++i) {
    idle.push_back(connect_to(port));
    slow.push_back(connect_to(port));
    ASSERT_GE(idle.back(), 0);
    ASSERT_GE(slow.back(), 0);
    ::send(slow.back(), start.data(), start.size(), MSG_NOSIGNAL);
  }
  const std::string stream_request = "GET /api/stream?rate=10 HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";
  for (int i = 0; i < 100; ++i) {
    streams.push_back(connect_to(port));
    ASSERT_GE(streams.back(), 0);
    ::send(streams.back(), stream_request.data(), stream_request.size(), MSG_NOSIGNAL);
  }
  // The slow ones send a header line a second (never the end of their headers); the streams are read.
  std::atomic<bool> stop{false};
  std::vector<std::size_t> streamed(streams.size(), 0);
  std::thread clients([&] {
    auto next_line = Clock::now();
    char buf[65536];
    while (!stop) {
      if (Clock::now() >= next_line) {
        for (const int fd : slow) ::send(fd, "X-Slow: 1\r\n", 11, MSG_NOSIGNAL);
        next_line += 1s;
      }
      for (std::size_t i = 0; i < streams.size(); ++i)
        for (ssize_t n; (n = ::recv(streams[i], buf, sizeof buf, MSG_DONTWAIT)) > 0;)
          streamed[i] += std::size_t(n);
      std::this_thread::sleep_for(20ms);
    }
  });
  std::this_thread::sleep_for(1s);
  std::size_t rss_kb = 0;
  {
    std::ifstream f("/proc/" + std::to_string(server.pid()) + "/status");
    for (std::string key; f >> key;)
      if (key == "VmRSS:" && f >> rss_kb) break;
  }
  std::vector<double> answers_s;
  int answered = 0;
  for (int i = 0; i < 100; ++i) {
    const auto t0 = Clock::now();
    answered += request(port, start + "Connection: close\r\n\r\n") == 200 ? 1 : 0;
    answers_s.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
    std::this_thread::sleep_for(20ms);
  }
  stop = true;
  clients.join();
  std::sort(answers_s.begin(), answers_s.end());
  std::printf(
      "with 250 idle, 250 slow and 100 stream connections: /api/status median %.1f ms, p99 %.1f ms; "
      "server RSS %.1f MB\n",
      answers_s[50] * 1e3, answers_s[98] * 1e3, double(rss_kb) / 1e3);
  EXPECT_EQ(answered, 100);
  EXPECT_LT(answers_s[98], kBound_s);
  std::size_t fed = 0;
  for (const auto n : streamed) fed += n > 0 ? 1 : 0;
  EXPECT_EQ(fed, streams.size()) << "every stream is served too";
  for (const auto* set : {&idle, &slow, &streams})
    for (const int fd : *set) ::close(fd);
  server.signal(SIGTERM);
  EXPECT_EQ(server.wait(), 0);
}

}  // namespace
