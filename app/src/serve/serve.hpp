// imulab serve's parts: the HTTP layer (http.cpp: set-up, the safety checks, request validation, error
// replies, the page's files) and the API's routes, one file per concern, all on one Dashboard (the
// options and the pipeline). docs/dashboard.md describes the API; host/stream_contract.hpp serialises
// the status and the stream frame.
//
// A route file includes <httplib.h> last (it pulls in <resolv.h>, whose macros clash with Eigen's
// parameter names); this header only names httplib's types.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "imulab/live/live_source.hpp"
#include "imulab/pipeline/pipeline.hpp"
#include "serve/http.hpp"

namespace httplib {
struct Request;
struct Response;
class Server;
}  // namespace httplib

namespace imulab::app::serve {

using json = nlohmann::json;

struct ServeArgs {
  std::string listen = "127.0.0.1:8080";
  std::string token;  // the access token beyond loopback (empty: one is drawn at start)
  std::string replay;
  double speed = 1.0;
  bool loop = false;
  std::string serial_port;
  std::vector<std::string> allowed_ports;  // --allow-port: more paths the page may open
  int baud = 115200;
  std::string link_mode = "auto";  // auto, binary, text (the sketch's lines, default column map)
  std::string calibration;         // calibration file applied to every sample
  std::string calibrations;        // directory the page saves calibrations to and loads them from
  double rate_hz = 200.0;
  std::uint64_t seed = 1;
  std::string scenario = "random-motion";
  std::string model = "mpu6050";  // the simulated board's sensor model (sim::named_model)
  bool mag = false;               // 9-D from the start: the estimators get the magnetometer's readings
  std::vector<std::string> estimators;
  std::string recordings = "recordings";
  std::string web;  // the built page's directory
  // 60 frames/s (the most the API allows): a sample waits at most 1/60 s for its frame, a third of the
  // page's 100 ms budget at 30/s but a sixth at 60/s (docs/dashboard.md, measurements).
  double stream_rate = 60.0;
  double quit_after_s = 0.0;
};

// ---- The HTTP layer (server.cpp, on http.hpp's rules) --------------------------------------------

using http::bool_field;
using http::HttpError;
using http::integer_field;
using http::number_field;
using http::only_keys;
using http::string_field;

// The request's body as a JSON object (http::body_object on its body and Content-Type).
json body_object(const httplib::Request& req);
// The reply to a refused request outside Http's handlers (the stream's): {"error": message}.
void error_reply(httplib::Response& res, int status, const std::string& message);

// At most this many connections are served at once, each on its own thread (http::ConnectionThreads);
// more wait for one to end.
inline constexpr std::size_t kMaxConnections = 1024;

class Http {
 public:
  // A JSON API handler: returns the reply's body; throws HttpError (its status), std::invalid_argument
  // or host::InputError (400) or anything else (500), each answered {"error": message}.
  using Handler = std::function<json(const httplib::Request&, httplib::Response&)>;
  using RawHandler = std::function<void(const httplib::Request&, httplib::Response&)>;

  // `listen` is HOST:PORT (port 0: any free one); throws std::invalid_argument when it is not.
  // Beyond loopback every request needs `token` (drawn now when empty), and a warning goes to stderr.
  Http(const std::string& listen, const std::string& token);
  ~Http();
  Http(const Http&) = delete;
  Http& operator=(const Http&) = delete;

  void get(const std::string& pattern, Handler h);
  void post(const std::string& pattern, Handler h);
  void get_raw(const std::string& pattern, RawHandler h);  // a handler that writes its own reply (the stream)

  // After the API's routes: the built page's files from `dir` (read now, nothing else is ever served),
  // a JSON 404 for any other /api path and a plain 404 for the rest. False when `dir` holds no page.
  bool serve_page(const std::string& dir);
  // Binds and returns the port; throws std::runtime_error when it cannot.
  int bind();
  // The page's address once bound: http://HOST:PORT/, with ?token=… beyond loopback.
  std::string link() const;
  // Answers requests until stop() or, when quit_after_s > 0, that many seconds.
  void run(double quit_after_s);
  void stop();

 private:
  std::unique_ptr<httplib::Server> server_;
  http::ListenAddress at_;
  std::unique_ptr<http::RequestGuard> guard_;
  int port_ = 0;
  int listen_fd_ = -1;  // the listening socket (httplib keeps it private)
};

// ---- What the routes share -----------------------------------------------------------------------

struct Dashboard {
  ServeArgs args;  // the calibrations directory filled in
  host::Pipeline pipeline;
  explicit Dashboard(const ServeArgs& a);
  json status();  // the one status (host::status_json), as GET /api/status answers
};

// The baud rates a serial source may be opened with (termios' standard set from 9600 up).
inline constexpr std::array<unsigned, 7> kBauds{9600, 38400, 57600, 115200, 230400, 460800, 921600};
host::LinkMode parse_link_mode(const std::string& m);  // throws std::invalid_argument
// A recording's file name: letters, digits, '-', '_', '.', ending in .csv; never a path.
bool valid_recording_name(const std::string& name);
// The source the options name: a replay, a serial port, or the simulated board.
std::unique_ptr<host::Source> initial_source(const ServeArgs& a);

// ---- The routes, one file each -------------------------------------------------------------------

void add_stream_routes(Http& http, Dashboard& d);       // /api/info, /api/status, /api/stream
void add_source_routes(Http& http, Dashboard& d);       // /api/source[/disconnect], /api/ports
void add_replay_routes(Http& http, Dashboard& d);       // /api/replay
void add_estimator_routes(Http& http, Dashboard& d);    // /api/estimators[/param]
void add_recording_routes(Http& http, Dashboard& d);    // /api/recording/start, /stop
void add_file_routes(Http& http, Dashboard& d);         // /api/recordings[/NAME]
void add_calibration_routes(Http& http, Dashboard& d);  // /api/calibration*; applies --calibration

}  // namespace imulab::app::serve
