// imulab serve — the live dashboard: the pipeline (host/pipeline.hpp) on the simulated board, a log
// replay or a serial port, and an HTTP server (cpp-httplib) with the built page and its API
// (docs/dashboard.md). Listens on 127.0.0.1 unless told otherwise; every request is validated.
// The server and the API's routes are in serve/ (serve/serve.hpp).
#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include <pthread.h>
#include <sys/resource.h>

#include <fmt/format.h>

#include "commands.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/sim/sensor_model.hpp"
#include "serve/serve.hpp"

namespace imulab::app {
namespace {

using serve::kBauds;
using serve::ServeArgs;

// The dashboard: the pipeline and the HTTP server with every route, until stop().
class Server {
 public:
  explicit Server(const ServeArgs& a) : d_(a), http_(a.listen, a.token) {
    serve::add_stream_routes(http_, d_);
    serve::add_source_routes(http_, d_);
    serve::add_replay_routes(http_, d_);
    serve::add_estimator_routes(http_, d_);
    serve::add_recording_routes(http_, d_);
    serve::add_file_routes(http_, d_);
    serve::add_calibration_routes(http_, d_);  // applies --calibration
    page_ = http_.serve_page(d_.args.web);     // last: after the API's routes
  }

  int run() {
    d_.pipeline.set_source(serve::initial_source(d_.args));
    d_.pipeline.set_magnetometer(d_.args.mag);  // a source without readings leaves it 6-D in effect
    d_.pipeline.start();
    http_.bind();
    std::printf("imulab serve: %s  (%s)\n", http_.link().c_str(),
                d_.pipeline.status().source_description.c_str());
    if (!page_)
      std::printf("imulab serve: no built page in '%s' (run scripts/setup.sh build); the API works\n",
                  d_.args.web.c_str());
    std::fflush(stdout);
    http_.run(d_.args.quit_after_s);
    d_.pipeline.stop();
    return 0;
  }

  void stop() { http_.stop(); }

 private:
  serve::Dashboard d_;  // outlives the server, whose handlers use it
  serve::Http http_;
  bool page_ = false;
};

int run_dashboard(const ServeArgs& a) {
  if (!a.replay.empty() && !a.serial_port.empty())
    throw std::invalid_argument("--replay and --port exclude each other");
  // SIGINT / SIGTERM stop the server cleanly (the recording is closed): they are waited for by a thread.
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  // Each connection is a file descriptor: room for kMaxConnections of them besides the files (a
  // fresh system's soft limit is 1024).
  rlimit fds{};
  if (getrlimit(RLIMIT_NOFILE, &fds) == 0 && fds.rlim_cur < serve::kMaxConnections + 256) {
    fds.rlim_cur = std::min<rlim_t>(fds.rlim_max, serve::kMaxConnections + 256);
    setrlimit(RLIMIT_NOFILE, &fds);
  }
  Server d(a);
  std::atomic<bool> done{false};
  std::thread waiter([&] {
    const timespec tick{0, 200'000'000};  // 200 ms: also notices that the server stopped by itself
    while (!done) {
      if (sigtimedwait(&set, nullptr, &tick) > 0) {
        d.stop();
        return;
      }
    }
  });
  int rc = 1;
  try {
    rc = d.run();
  } catch (...) {
    done = true;
    waiter.join();
    throw;
  }
  done = true;
  waiter.join();
  return rc;
}

// The page installed beside the command (`cmake --install`, the .deb), else the clone's web/dist.
std::string default_web_dir() {
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const std::filesystem::path installed = exe.parent_path() / IMULAB_INSTALLED_WEB_DIR;
    if (std::filesystem::exists(installed / "index.html", ec)) return installed.lexically_normal().string();
  }
  return IMULAB_WEB_DIR;
}

}  // namespace

void add_serve_command(CLI::App& app) {
  auto a = std::make_shared<ServeArgs>();
  a->web = default_web_dir();
  auto* cmd = app.add_subcommand(
      "serve",
      "The live dashboard: the pipeline on the simulated board (default), a log replay or a serial port, "
      "and the page at http://127.0.0.1:8080");
  cmd->add_option("--listen", a->listen, "HOST:PORT to listen on (port 0: any free port)")
      ->capture_default_str();
  cmd->add_option("--token", a->token,
                  "Access token every request needs when listening beyond loopback (default: a random "
                  "one, printed in the page's link)");
  cmd->add_option("--replay", a->replay, "Play back a recording instead of the simulated board")
      ->check(CLI::ExistingFile);
  cmd->add_option("--speed", a->speed, "Replay speed (× real time)")
      ->check(CLI::Range(0.01, 1000.0))
      ->capture_default_str();
  cmd->add_flag("--loop", a->loop, "Replay from the start again at the end");
  cmd->add_option("--port", a->serial_port, "Serial port of a board (e.g. /dev/ttyUSB0)");
  cmd->add_option("--allow-port", a->allowed_ports,
                  "A device the page may open besides the serial ports `imulab ports` lists (e.g. a "
                  "simulated board's pty or its --link; repeatable)");
  cmd->add_option("--baud", a->baud, "Baud rate of the serial port")
      ->check(CLI::IsMember(std::vector<int>(kBauds.begin(), kBauds.end())))
      ->capture_default_str();
  cmd->add_option("--mode", a->link_mode, "Serial link: auto (detected from the bytes), binary or text")
      ->check(CLI::IsMember({"auto", "binary", "text"}))
      ->capture_default_str();
  cmd->add_option("--calibration", a->calibration, "Calibration file (JSON) applied to every sample")
      ->check(CLI::ExistingFile);
  cmd->add_option("--calibrations", a->calibrations,
                  "Directory of the page's saved calibrations (default: RECORDINGS/calibrations)");
  cmd->add_option("--rate", a->rate_hz, "Sample rate of the simulated board, Hz")
      ->check(CLI::Range(1.0, 4000.0))
      ->capture_default_str();
  cmd->add_option("--seed", a->seed, "Seed of the simulated board")->capture_default_str();
  cmd->add_option("--scenario", a->scenario, "Motion of the simulated board (see `imulab simulate --help`)")
      ->capture_default_str();
  cmd->add_option("--model", a->model,
                  "Sensor model of the simulated board (see `imulab simulate --help`; mpu9250-*: with a "
                  "magnetometer)")
      ->check(CLI::IsMember(host::sim::named_model_names()))
      ->capture_default_str();
  cmd->add_flag("--mag", a->mag,
                "9-D from the start: the estimators get the magnetometer's readings (the page switches "
                "between 6-D and 9-D)");
  cmd->add_option("--estimator", a->estimators,
                  fmt::format("Estimator(s) to run (repeatable; default {})", host::kDefaultEstimator));
  cmd->add_option("--recordings", a->recordings, "Directory of the recordings")->capture_default_str();
  cmd->add_option("--web", a->web, "Directory of the built page")->capture_default_str();
  cmd->add_option("--stream-rate", a->stream_rate, "Stream updates per second")
      ->check(CLI::Range(1.0, 60.0))
      ->capture_default_str();
  cmd->add_option("--quit-after", a->quit_after_s, "Stop after this many seconds (measurements, tests)");
  cmd->callback([a] {
    const int rc = run_dashboard(*a);
    if (rc != 0) throw std::runtime_error("serve failed");
  });
}

}  // namespace imulab::app
