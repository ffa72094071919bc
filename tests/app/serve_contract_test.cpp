// What `imulab serve` actually sends, against the schema the page's types are generated from
// (web/src/contract.schema.json → web/src/generated/contract.ts): GET /api/status, a stream frame, and
// the replies that carry the status, on the simulated board and on a replay (the status's replay part
// and the replay controls reached through the source's interface). A key the server sends that the
// schema lacks, one it lacks that the schema names, or a value of another type fails here, naming it.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "child_process.hpp"
#include "imulab/core/geomagnetic.hpp"
#include "json_schema.hpp"
#include "test_paths.hpp"

// Last: it pulls in <resolv.h>, whose macros clash with Eigen's parameter names.
#include <httplib.h>

namespace {

namespace fs = std::filesystem;
using imulab::test::Child;
using imulab::test::JsonSchema;
using nlohmann::json;
using namespace std::chrono_literals;

std::string joined(const std::vector<std::string>& errors) {
  std::string s;
  for (const auto& e : errors) s += e + "\n";
  return s;
}

class ServeContract : public ::testing::Test {
 protected:
  void SetUp() override {
    recordings_ = fs::temp_directory_path() / ("imulab-serve-contract-" + std::to_string(getpid()));
    fs::remove_all(recordings_);
    std::vector<std::string> argv{
        imulab::test::imulab_binary(), "serve", "--listen", "127.0.0.1:0", "--rate", "200", "--recordings",
        recordings_.string()};
    for (const auto& a : extra_args()) argv.push_back(a);
    server_.emplace(argv);
    const auto line = server_->line_starting("imulab serve: http://127.0.0.1:", 15s);
    ASSERT_TRUE(line) << "serve did not say where it listens";
    const auto from = line->find("127.0.0.1:") + 10;
    port_ = std::stoi(line->substr(from, line->find('/', from) - from));
    client_.emplace("127.0.0.1", port_);
    client_->set_read_timeout(10, 0);
  }
  void TearDown() override {
    if (server_) {
      server_->signal(SIGTERM);
      server_->wait();
    }
    fs::remove_all(recordings_);
  }

  virtual std::vector<std::string> extra_args() { return {}; }

  json get(const std::string& path) {
    const auto r = client_->Get(path);
    if (!r) return nullptr;
    EXPECT_EQ(r->status, 200) << path << ": " << r->body;
    return json::parse(r->body);
  }
  json post(const std::string& path, const json& body) {
    const auto r = client_->Post(path, body.dump(), "application/json");
    if (!r) return nullptr;
    EXPECT_EQ(r->status, 200) << path << ": " << r->body;
    return json::parse(r->body);
  }
  // The first stream frame holding samples and satisfying `want`.
  json frame(const std::function<bool(const json&)>& want = [](const json&) { return true; }) {
    httplib::Client c("127.0.0.1", port_);
    c.set_read_timeout(10, 0);
    std::string buf;
    json found;
    const auto deadline = std::chrono::steady_clock::now() + 10s;
    c.Get("/api/stream", [&](const char* data, std::size_t len) {
      buf.append(data, len);
      for (auto end = buf.find("\n\n"); end != std::string::npos; end = buf.find("\n\n")) {
        const std::string ev = buf.substr(0, end);
        buf.erase(0, end + 2);
        if (!ev.starts_with("data: ")) continue;  // a keep-alive comment
        const json f = json::parse(ev.substr(6));
        if (f["n"].get<int>() > 0 && want(f)) {
          found = f;
          return false;
        }
      }
      return std::chrono::steady_clock::now() < deadline;
    });
    return found;
  }

  const JsonSchema schema_ =
      JsonSchema::load(std::string(imulab::test::source_dir()) + "/web/src/contract.schema.json");
  fs::path recordings_;
  std::optional<Child> server_;
  int port_ = 0;
  std::optional<httplib::Client> client_;
};

TEST_F(ServeContract, StatusAndFramesOnTheSimulatedBoard) {
  const json st = get("/api/status");
  EXPECT_EQ(joined(schema_.errors(st, "Status")), "") << st.dump(2);
  EXPECT_EQ(st["source"]["kind"], "sim");
  EXPECT_EQ(st["source"]["nominal_rate_hz"], 200.0);  // --rate 200
  // What the simulated board says of itself, in its order: the chip and its configured ranges.
  const json meta = get("/api/source/metadata");
  EXPECT_EQ(meta["kind"], "sim");
  const auto has = [&](const std::string& k, const std::string& v, const json& in = json()) {
    for (const auto& e : (in.is_null() ? meta : in)["entries"])
      if (e.at(0) == k) return e.at(1) == v;
    return false;
  };
  EXPECT_TRUE(has("sensor", "MPU6050")) << meta.dump();
  EXPECT_TRUE(has("accel_range_g", "2")) << meta.dump();
  EXPECT_TRUE(has("gyro_range_dps", "250")) << meta.dump();
  EXPECT_TRUE(st["replay"].is_null());
  // A scenario that states the ranges its motion needs gets them, as `imulab simulate` gives them.
  post("/api/source", {{"kind", "sim"}, {"scenario", "foot-walk"}});
  const json foot = get("/api/source/metadata");
  EXPECT_TRUE(has("accel_range_g", "16", foot)) << foot.dump();
  EXPECT_TRUE(has("gyro_range_dps", "2000", foot)) << foot.dump();
  post("/api/source", {{"kind", "sim"}, {"rate_hz", 200}});

  const json f = frame();
  ASSERT_FALSE(f.is_null()) << "no stream frame with samples within 10 s";
  EXPECT_EQ(joined(schema_.errors(f, "Frame")), "") << f.dump().substr(0, 3000);
  EXPECT_TRUE(f.contains("truth"));  // the simulator knows its orientation
  EXPECT_FALSE(f.contains("mag"));   // an MPU6050 has no magnetometer
  EXPECT_EQ(st["magnetometer"], json::parse(R"({"available": false, "used": false})"));
  for (const char* key : {"kind", "description", "running", "error", "link_lost"})
    EXPECT_EQ(f["status"]["source"][key], st["source"][key]) << key;  // idle_s moves with the clock

  // Replies that carry the status carry the same shape.
  const json est =
      post("/api/estimators", json::parse(R"({"estimators": [{"name": "madgwick"}, {"name": "madgwick"}]})"));
  EXPECT_EQ(joined(schema_.errors(est, "Status")), "") << est.dump(2);
  ASSERT_EQ(est["estimators"].size(), 2u);
  const json two = frame([](const json& x) { return x["est"].size() == 2; });
  EXPECT_EQ(joined(schema_.errors(two, "Frame")), "") << two.dump().substr(0, 3000);
}

// One estimator added, switched or removed: each reply is the status, and the first estimator keeps
// its id and its tuned parameter through all three.
TEST_F(ServeContract, OneEstimatorChangesWhileTheOthersRunOn) {
  json r =
      post("/api/estimators", json::parse(R"({"estimators": [{"name": "madgwick"}, {"name": "mahony"}]})"));
  const int first = r["estimators"][0]["id"].get<int>();
  const int second = r["estimators"][1]["id"].get<int>();
  post("/api/estimators/param", {{"id", first}, {"key", "beta"}, {"value", 0.3}});
  r = post("/api/estimators/add", {{"name", "complementary"}, {"params", {{"tau_s", 2.0}}}});
  EXPECT_EQ(joined(schema_.errors(r, "Status")), "") << r.dump(2);
  ASSERT_EQ(r["estimators"].size(), 3u);
  const int added = r["estimators"][2]["id"].get<int>();
  EXPECT_EQ(r["estimators"][2]["params"]["tau_s"], 2.0);
  r = post("/api/estimators/switch", {{"id", second}, {"name", "eskf"}});
  EXPECT_EQ(joined(schema_.errors(r, "Status")), "") << r.dump(2);
  EXPECT_EQ(r["estimators"][1]["name"], "eskf");
  EXPECT_NE(r["estimators"][1]["id"].get<int>(), second);
  r = post("/api/estimators/remove", {{"id", added}});
  EXPECT_EQ(joined(schema_.errors(r, "Status")), "") << r.dump(2);
  ASSERT_EQ(r["estimators"].size(), 2u);
  EXPECT_EQ(r["estimators"][0]["id"].get<int>(), first);
  EXPECT_EQ(r["estimators"][0]["params"]["beta"], 0.3);
  const auto refused =
      client_->Post("/api/estimators/remove", json{{"id", added}}.dump(), "application/json");
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 400) << refused->body;
}

TEST_F(ServeContract, StatusAndFramesOnAReplay) {
  json r = post("/api/recording/start", {{"name", "contract"}});
  EXPECT_TRUE(r["recording"]["active"]);
  std::this_thread::sleep_for(1500ms);
  r = post("/api/recording/stop", json::object());
  EXPECT_EQ(r["stopped"], "contract.csv");

  r = post("/api/source", {{"kind", "replay"}, {"file", "contract.csv"}, {"speed", 0.5}, {"loop", true}});
  EXPECT_EQ(joined(schema_.errors(r, "Status")), "") << r.dump(2);
  ASSERT_TRUE(r["replay"].is_object()) << r.dump(2);
  EXPECT_EQ(r["replay"]["speed"], 0.5);

  // The replay controls, reached through the source's playback interface.
  r = post("/api/replay", {{"paused", true}, {"speed", 2.0}});
  EXPECT_EQ(joined(schema_.errors(r, "Status")), "") << r.dump(2);
  EXPECT_EQ(r["replay"]["paused"], true);
  EXPECT_EQ(r["replay"]["speed"], 2.0);
  r = post("/api/replay", {{"paused", false}});
  EXPECT_EQ(r["replay"]["paused"], false);
  // A seek within the recording is taken; one outside it, or not a number, is refused with the field
  // named, and nothing of that request is applied (the speed stays 2).
  const double duration = r["replay"]["duration_s"].get<double>();
  ASSERT_GT(duration, 1.0) << r.dump(2);
  r = post("/api/replay", {{"position_s", 0.5}});
  EXPECT_NEAR(r["replay"]["position_s"].get<double>(), 0.5, 0.05) << r.dump(2);
  for (const json& bad : {json{{"position_s", duration + 1.0}, {"speed", 4.0}}, json{{"position_s", -0.1}},
                          json{{"position_s", "start"}}}) {
    const auto res = client_->Post("/api/replay", bad.dump(), "application/json");
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 400) << bad.dump() << ": " << res->body;
    EXPECT_NE(res->body.find("position_s"), std::string::npos) << res->body;
  }
  EXPECT_EQ(get("/api/status")["replay"]["speed"], 2.0);

  const json f = frame([](const json& x) { return x["status"]["replay"].is_object(); });
  ASSERT_FALSE(f.is_null()) << "no stream frame of the replay within 10 s";
  EXPECT_EQ(joined(schema_.errors(f, "Frame")), "") << f.dump().substr(0, 3000);
  EXPECT_EQ(f["status"]["source"]["kind"], "replay");

  // Not a replay: the controls are refused.
  post("/api/source", {{"kind", "sim"}});
  const auto refused = client_->Post("/api/replay", json{{"paused", true}}.dump(), "application/json");
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 409);
}

// A simulated MPU-9250: the frames carry its readings, the page switches 6-D / 9-D, and the
// magnetometer calibration's capture, progress and fit reach the applied calibration.
class ServeMagnetometer : public ServeContract {
 protected:
  std::vector<std::string> extra_args() override {
    return {"--scenario", "mag-tumble", "--model", "mpu9250-datasheet"};
  }
  int status_of(const std::string& path, const json& body) {
    const auto r = client_->Post(path, body.dump(), "application/json");
    return r ? r->status : 0;
  }
};

TEST_F(ServeMagnetometer, FramesCarryTheReadingsAndThePageSwitchesSixAndNineD) {
  const json st = get("/api/status");
  EXPECT_EQ(st["magnetometer"], json::parse(R"({"available": true, "used": false})"));
  // The AK8963 at 100 Hz beside the IMU at 200 Hz: a frame has readings on about half its samples,
  // each of the field's strength (49.5 µT at 50° N, 10° E) within the chip's hard and soft iron.
  const json f = frame([](const json& x) { return x["n"].get<int>() >= 4; });
  ASSERT_FALSE(f.is_null());
  EXPECT_EQ(joined(schema_.errors(f, "Frame")), "") << f.dump().substr(0, 3000);
  ASSERT_TRUE(f.contains("mag"));
  int with = 0;
  const auto n = f["n"].get<std::size_t>();
  for (std::size_t i = 0; i < n; ++i) {
    if (f["mag"][0][i].is_null()) continue;
    ++with;
    const double norm =
        std::hypot(f["mag"][0][i].get<double>(), f["mag"][1][i].get<double>(), f["mag"][2][i].get<double>());
    EXPECT_NEAR(norm, 49.5, 25.0) << i;
  }
  EXPECT_NEAR(double(with) / double(n), 0.5, 0.3) << f["mag"].dump();

  for (const json& bad : {json{{"use", 1}}, json::object(), json{{"use", true}, {"estimator", 1}}})
    EXPECT_EQ(status_of("/api/magnetometer", bad), 400) << bad.dump();
  const json on = post("/api/magnetometer", {{"use", true}});
  EXPECT_EQ(joined(schema_.errors(on, "Status")), "") << on.dump(2);
  EXPECT_TRUE(on["magnetometer"]["used"]);
  EXPECT_FALSE(post("/api/magnetometer", {{"use", false}})["magnetometer"]["used"]);
  // An MPU6050 has nothing to give: 9-D is refused, saying why.
  post("/api/source", {{"kind", "sim"}});
  EXPECT_EQ(status_of("/api/magnetometer", {{"use", true}}), 409);
  EXPECT_EQ(status_of("/api/calibration/mag/start", json::object()), 409);
}

TEST_F(ServeMagnetometer, TheCalibrationFitsWhatTheBoardTurnedThroughAndAppliesIt) {
  EXPECT_EQ(status_of("/api/calibration/mag/fit", json::object()), 409);  // nothing started
  // Tumbling at 20 × its pace: the sphere is covered within seconds.
  post("/api/source",
       {{"kind", "sim"}, {"scenario", "mag-tumble"}, {"model", "mpu9250-datasheet"}, {"speed", 20}});
  const json started = post("/api/calibration/mag/start", json::object());
  EXPECT_TRUE(started["active"]);
  EXPECT_EQ(started["readings"], 0);
  EXPECT_EQ(status_of("/api/calibration/mag/fit", json::object()), 422);  // too few readings: refused
  json p;
  for (int i = 0; i < 100; ++i) {
    p = get("/api/calibration/mag");
    if (p["fit_ok"] == true && p["coverage_percent"].get<double>() >= 70.0) break;
    std::this_thread::sleep_for(100ms);
  }
  ASSERT_TRUE(p["fit_ok"]) << p["message"];
  EXPECT_GE(p["coverage_percent"].get<double>(), 70.0);
  EXPECT_LE(p["points_uT"].size(), 600U);
  int hit = 0;
  for (const auto& b : p["bins"]) hit += b.get<int>();
  EXPECT_EQ(double(hit), p["coverage_percent"].get<double>());  // 100 bins: one per cent each
  json fitted = post("/api/calibration/mag/fit", json::object());
  EXPECT_NEAR(fitted["fit"]["quality"]["coverage_percent"].get<double>(), p["coverage_percent"].get<double>(),
              10.0);
  fitted.erase("fit");  // the fit's report beside the status
  EXPECT_EQ(joined(schema_.errors(fitted, "Status")), "") << fitted.dump(2).substr(0, 2000);
  EXPECT_NE(fitted["calibration"].get<std::string>().find("magnetometer ellipsoid"), std::string::npos)
      << fitted["calibration"];
  EXPECT_FALSE(get("/api/calibration/mag")["active"]);
  // The applied file's field strength is the simulated earth's (the WMM2025 dipole at 50° N, 10° E):
  // the datasheet chip's soft iron changes the volume of its ellipsoid by a few per cent at most.
  const json file = get("/api/calibration");
  ASSERT_TRUE(file.contains("magnetometer")) << file.dump(2);
  const double field = imulab::geomagnetic::dipole_field_enu_uT(50.0, 10.0).norm();
  EXPECT_NEAR(file["magnetometer"]["field_uT"].get<double>(), field, 0.03 * field);
  EXPECT_NE(file["report"].dump().find("coverage_percent"), std::string::npos);
}

// The serial console's replies on the simulated board's pty, against the contract's Console.
class ServeConsole : public ServeContract {
 protected:
  void SetUp() override {
    link_ = fs::temp_directory_path() / ("imulab-serve-console-" + std::to_string(getpid()));
    fs::remove(link_);
    board_.emplace(std::vector<std::string>{imulab::test::imulab_binary(), "simulate", "--pty", "--link",
                                            link_.string(), "--rate", "200", "--scenario", "random-motion"});
    ASSERT_TRUE(board_->line_starting("pty: ", 10s)) << "simulate --pty did not start";
    ServeContract::SetUp();
  }
  void TearDown() override {
    ServeContract::TearDown();
    if (board_) {
      board_->signal(SIGTERM);
      board_->wait();
    }
    fs::remove(link_);
  }
  std::vector<std::string> extra_args() override { return {"--allow-port", link_.string()}; }
  fs::path link_;
  std::optional<Child> board_;
};

TEST_F(ServeConsole, RepliesFollowTheSchema) {
  const auto none = client_->Get("/api/source/console");
  ASSERT_TRUE(none);
  EXPECT_EQ(none->status, 409) << none->body;  // the simulated board in the server has no link
  post("/api/source", {{"kind", "serial"}, {"port", link_.string()}});
  json c;
  for (int i = 0; i < 50; ++i) {
    c = get("/api/source/console");
    if (c["mode"] == "binary") break;
    std::this_thread::sleep_for(100ms);
  }
  EXPECT_EQ(joined(schema_.errors(c, "Console")), "") << c.dump(2);
  const json sent = post("/api/source/console", {{"line", "info"}});
  EXPECT_EQ(joined(schema_.errors(sent, "ConsoleEntry")), "") << sent.dump();
  EXPECT_EQ(sent["kind"], "sent");
  std::this_thread::sleep_for(300ms);
  c = get("/api/source/console?after=" + std::to_string(sent["index"].get<std::uint64_t>() - 1));
  EXPECT_EQ(joined(schema_.errors(c, "Console")), "") << c.dump(2).substr(0, 3000);
  ASSERT_FALSE(c["entries"].empty());
  EXPECT_EQ(c["entries"][0]["text"], "info");
  bool info = false;
  for (const auto& e : c["entries"]) info = info || e["text"].get<std::string>().starts_with("info #");
  EXPECT_TRUE(info) << c.dump(2).substr(0, 3000);
  for (const char* bad : {R"({"line":"reboot"})", R"({"line":7})", R"({"text":"info"})"}) {
    const auto r = client_->Post("/api/source/console", bad, "application/json");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400) << bad << ": " << r->body;
  }
  const auto r = client_->Get("/api/source/console?after=-1");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400) << r->body;
}

}  // namespace
