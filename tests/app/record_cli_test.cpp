// `imulab record` end to end over a real pseudo-terminal, against `imulab simulate --pty` (the simulated
// board, real-time paced, same codec as the firmware). Values are checked against the simulator run
// again in-process with the same scenario, model, rate and seed: what the board sent, word for word.
#include <fcntl.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "child_process.hpp"
#include "imulab/io/csv_log.hpp"
#include "imulab/sim/simulator.hpp"
#include "run_imulab.hpp"
#include "shared_data.hpp"

namespace {

using imulab::test::Child;
using imulab::test::imulab;
using imulab::test::imulab_binary;
using imulab::test::quote;
namespace sim = imulab::host::sim;

// The board as a child process; returns once it printed its pty.
struct Board {
  Child child;
  std::string pty;
  explicit Board(std::vector<std::string> args)
      : child([&] {
          args.insert(args.begin(), {imulab_binary(), "simulate", "--pty"});
          return args;
        }()) {
    const auto l = child.line_starting("pty: ");
    if (l) pty = l->substr(5, l->find(' ', 5) - 5);
  }
  // Stops it and returns its statistics.
  nlohmann::json stop() {
    child.signal(SIGTERM);
    const auto l = child.line_starting("stats: ", std::chrono::seconds(10));
    child.wait();
    return l ? nlohmann::json::parse(l->substr(7)) : nlohmann::json();
  }
};

// The raw words the board sent, by sequence number, from the same simulator run.
std::vector<imulab::mpu6050::RawWords> board_words(const std::string& scenario, double duration_s,
                                                   double rate_hz, std::uint64_t seed, std::size_t n) {
  sim::ScenarioOptions so;
  so.duration_s = duration_s;
  sim::SimConfig cfg;
  cfg.rate_hz = rate_hz;
  cfg.seed = seed;
  sim::Simulator s(sim::builtin_scenario(scenario, so), sim::named_model("mpu6050"), cfg);
  std::vector<imulab::mpu6050::RawWords> out;
  while (out.size() < n) {
    auto x = s.next();
    if (!x) break;
    out.push_back(x->raw);
  }
  return out;
}

double meta_number(const imulab::host::Recording& r, const std::string& key) {
  const auto v = r.meta.get_number(key);
  EXPECT_TRUE(v.has_value()) << "no metadata " << key;
  return v.value_or(-1.0);
}

void expect_values_as_sent(const imulab::host::Recording& rec,
                           const std::vector<imulab::mpu6050::RawWords>& sent) {
  for (const auto& s : rec.samples) {
    ASSERT_LT(s.sequence, sent.size());
    const auto ref = imulab::mpu6050::to_si<double>(sent[s.sequence], imulab::mpu6050::AccelRange::G2,
                                                    imulab::mpu6050::GyroRange::Dps250);
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(s.acc_sensor_mps2[k], ref.acc_sensor_mps2[k]) << "seq " << s.sequence;
      ASSERT_EQ(s.gyr_sensor_radps[k], ref.gyr_sensor_radps[k]) << "seq " << s.sequence;
    }
    ASSERT_EQ(s.temperature_c, ref.temperature_c) << "seq " << s.sequence;
  }
}

// The first criterion, in honest real time (60 s; label: the longest test of the suite).
TEST(RecordPty, SixtySecondsAt1kHzAllSamplesInOrderAsSent) {
  imulab::test::TempDir dir;
  Board board({"--scenario", "random-motion", "--duration", "62", "--rate", "1000", "--seed", "3"});
  ASSERT_FALSE(board.pty.empty());
  const std::string out = dir.file("rec.csv");
  const auto r = imulab("record --quiet --port " + quote(board.pty) + " --duration 60 --out " + quote(out));
  ASSERT_EQ(r.status, 0) << r.out;
  board.stop();
  const auto rec = imulab::host::read_csv(out);
  ASSERT_EQ(rec.size(), 60000U);
  for (std::size_t i = 0; i < rec.size(); ++i) {
    ASSERT_EQ(rec.samples[i].sequence, i);
    ASSERT_EQ(rec.samples[i].device_time_us - rec.samples[0].device_time_us, i * 1000U);  // 1 kHz, µs clock
  }
  EXPECT_EQ(meta_number(rec, "link_samples_lost"), 0.0);
  EXPECT_EQ(meta_number(rec, "link_crc_errors"), 0.0);
  EXPECT_EQ(rec.meta.get("recording_status").value_or(""), "complete");
  EXPECT_EQ(meta_number(rec, "sample_rate_hz"), 1000.0);
  expect_values_as_sent(rec, board_words("random-motion", 62, 1000, 3, 60000));
}

// --corrupt 0.01: nothing damaged is accepted, and the losses counted are exactly the frames the
// board's damage destroyed (its own account, by sequence number).
TEST(RecordPty, CorruptionIsCountedExactlyAndNeverAccepted) {
  imulab::test::TempDir dir;
  Board board({"--scenario", "random-motion", "--duration", "12", "--rate", "1000", "--seed", "4",
               "--corrupt", "0.01", "--corrupt-seed", "9"});
  ASSERT_FALSE(board.pty.empty());
  const std::string out = dir.file("rec.csv");
  const auto r = imulab("record --quiet --port " + quote(board.pty) + " --duration 8 --out " + quote(out));
  ASSERT_EQ(r.status, 0) << r.out;
  const auto stats = board.stop();
  ASSERT_TRUE(stats.contains("samples_destroyed")) << stats.dump();
  const auto rec = imulab::host::read_csv(out);
  ASSERT_GT(rec.size(), 5000U);
  const std::uint32_t first = rec.samples.front().sequence, last = rec.samples.back().sequence;
  std::size_t destroyed = 0;
  for (const auto& s : stats["samples_destroyed"])
    if (s.get<std::uint32_t>() > first && s.get<std::uint32_t>() < last) ++destroyed;
  // A frame survives when its 25 bytes and the delimiter before it do: 0.99^26 = 77 %.
  EXPECT_NEAR(double(destroyed) / double(last - first + 1), 1.0 - std::pow(0.99, 26), 0.02);
  EXPECT_EQ(meta_number(rec, "link_samples_lost"), double(destroyed));
  EXPECT_EQ(double(rec.size()) + meta_number(rec, "link_samples_lost"), double(last - first + 1));
  EXPECT_GT(meta_number(rec, "link_crc_errors"), 0.0);
  std::set<std::uint32_t> seen;
  for (const auto& s : rec.samples) EXPECT_TRUE(seen.insert(s.sequence).second) << "duplicate " << s.sequence;
  expect_values_as_sent(rec, board_words("random-motion", 12, 1000, 4, last + 1));
}

// SIGKILL mid-run: the file reads, and it misses at most 0.25 s of what the board had streamed.
TEST(RecordPty, SigkillLeavesAReadableFileMissingAtMostAQuarterSecond) {
  imulab::test::TempDir dir;
  Board board({"--scenario", "random-motion", "--duration", "20", "--rate", "1000", "--seed", "5"});
  ASSERT_FALSE(board.pty.empty());
  const std::string out = dir.file("rec.csv");
  Child rec_proc({imulab_binary(), "record", "--quiet", "--port", board.pty, "--out", out});
  std::this_thread::sleep_for(std::chrono::milliseconds(3000));
  rec_proc.signal(SIGKILL);
  const auto killed_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                             std::chrono::steady_clock::now().time_since_epoch())
                             .count();
  rec_proc.wait();
  const auto stats = board.stop();
  const auto info = imulab("info " + quote(out));
  ASSERT_EQ(info.status, 0) << info.out;
  const auto rec = imulab::host::read_csv(out);
  ASSERT_GT(rec.size(), 1000U);
  const double streamed_s = double(killed_ns - stats["first_stream_start_ns"].get<std::int64_t>()) * 1e-9;
  const double recorded_s = rec.samples.back().time_s + 0.001;
  std::printf("kill -9 after %.2f s of streaming: %.3f s lost\n", streamed_s, streamed_s - recorded_s);
  EXPECT_LE(streamed_s - recorded_s, 0.25)
      << "streamed " << streamed_s << " s, file holds " << recorded_s << " s";
  EXPECT_EQ(rec.meta.get("recording_status").value_or(""), "recording (a crash leaves this)");
  EXPECT_EQ(meta_number(rec, "link_samples_lost"), 0.0);
  // The counters of the last flush count its rows (they were one batch behind: rows − 1).
  EXPECT_EQ(meta_number(rec, "link_samples"), double(rec.size()));
}

// A link that damages one byte in five delivers almost no whole frame (0.8^26 = 0.3 %) and never the
// board's device info. The recorder said "is the baud rate right?"; a wrong baud rate makes no frame
// at all, so it names the damage.
TEST(RecordPty, AHeavilyCorruptedLinkIsNamedAsSuch) {
  imulab::test::TempDir dir;
  Board board({"--scenario", "random-motion", "--duration", "10", "--rate", "1000", "--seed", "4",
               "--corrupt", "0.2", "--corrupt-seed", "9"});
  ASSERT_FALSE(board.pty.empty());
  const auto r =
      imulab("record --quiet --port " + quote(board.pty) + " --wait 2 --out " + quote(dir.file("rec.csv")));
  board.stop();
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.out.find("no samples within 2 s"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("were damaged"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("baud rate"), std::string::npos) << r.out;
}

// The board goes away (its pty closed) and comes back behind the same link: recording resumes
// within 2 s, and the gap is in the metadata and in the sequence.
TEST(RecordPty, ReconnectsAfterThePtyClosesAndRecordsTheGap) {
  imulab::test::TempDir dir;
  const std::string link = dir.file("board");
  Board board({"--scenario", "random-motion", "--duration", "12", "--rate", "200", "--seed", "6", "--link",
               link, "--drop", "2:1"});
  ASSERT_FALSE(board.pty.empty());
  const std::string out = dir.file("rec.csv");
  const auto r = imulab("record --quiet --port " + quote(link) + " --duration 5 --out " + quote(out));
  ASSERT_EQ(r.status, 0) << r.out;
  const auto stats = board.stop();
  EXPECT_EQ(stats["drops_done"], 1);
  const auto rec = imulab::host::read_csv(out);
  EXPECT_EQ(meta_number(rec, "link_reconnects"), 1.0);
  const std::string gaps = rec.meta.get("link_gaps").value_or("");
  double at = 0, away = 0;
  unsigned long long lost = 0;
  ASSERT_EQ(std::sscanf(gaps.c_str(), "t=%lfs lost=%llu away=%lfs", &at, &lost, &away), 3) << gaps;
  EXPECT_LE(away, 1.0 + 2.0) << "resumed " << away - 1.0 << " s after the board came back";
  EXPECT_GE(away, 1.0);
  EXPECT_NEAR(at, 3.0, 0.2);  // streamed 2 s, away 1 s
  const double while_away = stats["lost_while_away"].get<double>();
  EXPECT_GE(double(lost), while_away);              // taken while the pty was gone
  EXPECT_LE(double(lost), while_away + 0.1 * 200);  // plus what the closed pty still held
  EXPECT_EQ(meta_number(rec, "link_samples_lost"), double(lost));
  std::size_t jumps = 0;
  for (std::size_t i = 1; i < rec.size(); ++i) {
    const auto d = rec.samples[i].sequence - rec.samples[i - 1].sequence;
    if (d != 1) {
      ++jumps;
      EXPECT_EQ(d, lost + 1);
    }
  }
  EXPECT_EQ(jumps, 1U);
  EXPECT_EQ(double(rec.size() + lost), 5.0 * 200);
}

// At 115200 baud (the RN-41's default) the binary frame carries ≥ 400 samples/s: the board's emulated
// UART sends at 11520 bytes/s, and 450 samples/s of 25-byte frames go through without a loss.
TEST(RecordPty, At115200Baud450SamplesPerSecondGetThrough) {
  imulab::test::TempDir dir;
  Board board(
      {"--scenario", "random-motion", "--duration", "6", "--rate", "450", "--seed", "7", "--baud", "115200"});
  ASSERT_FALSE(board.pty.empty());
  const std::string out = dir.file("rec.csv");
  const auto t0 = std::chrono::steady_clock::now();
  const auto r =
      imulab("record --quiet --port " + quote(board.pty) + " --baud 115200 --duration 3 --out " + quote(out));
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(r.status, 0) << r.out;
  const auto stats = board.stop();
  const auto rec = imulab::host::read_csv(out);
  EXPECT_EQ(rec.size(), 1350U);
  EXPECT_EQ(meta_number(rec, "link_samples_lost"), 0.0);
  EXPECT_GE(double(rec.size()) / rec.samples.back().time_s, 400.0);
  EXPECT_LT(wall_s, 3.0 + 2.0);
}

// Past the link's capacity the board must drop, and the loss shows: 600 samples/s × 25 bytes is more
// than 11520 bytes/s, so at most 460.8 samples/s arrive.
TEST(RecordPty, Above115200BaudCapacityTheLossIsCounted) {
  imulab::test::TempDir dir;
  Board board(
      {"--scenario", "random-motion", "--duration", "5", "--rate", "600", "--seed", "7", "--baud", "115200"});
  ASSERT_FALSE(board.pty.empty());
  const std::string out = dir.file("rec.csv");
  const auto r = imulab("record --quiet --port " + quote(board.pty) + " --duration 2 --out " + quote(out));
  ASSERT_EQ(r.status, 0) << r.out;
  board.stop();
  const auto rec = imulab::host::read_csv(out);
  const double rate = double(rec.size()) / rec.samples.back().time_s;
  EXPECT_LE(rate, 460.8 * 1.02);
  EXPECT_GE(rate, 400.0);
  // Every sample of the 2 s arrived or is counted lost, but for one the board dropped after the last
  // that arrived: no later sample shows its gap (the drops at the link's capacity put one there on a
  // quiet machine, under the sanitizers too).
  const double seen = double(rec.size()) + meta_number(rec, "link_samples_lost");
  EXPECT_LE(seen, 1200.0);
  EXPECT_GE(seen, 1199.0);
}

// A pseudo-terminal a test writes a sketch's lines into, standing for the board's serial port.
struct SketchPty {
  int master = -1, slave = -1;
  char name[256] = {};
  SketchPty() {
    termios t{};
    cfmakeraw(&t);
    if (openpty(&master, &slave, name, &t, nullptr) != 0) name[0] = '\0';
  }
  ~SketchPty() {
    ::close(master);
    ::close(slave);
  }
  SketchPty(const SketchPty&) = delete;
  SketchPty& operator=(const SketchPty&) = delete;
  void write_line(const std::string& l) const {
    ASSERT_EQ(write(master, l.data(), l.size()), ssize_t(l.size()));
  }
};

// Text mode: lines as common example sketches print them, written by the test into its own pty.
TEST(RecordPty, TextModeReadsExampleSketchLines) {
  imulab::test::TempDir dir;
  const SketchPty pty;
  ASSERT_NE(pty.name[0], '\0');
  const std::string out = dir.file("text.csv");
  Child rec_proc(
      {imulab_binary(), "record", "--quiet", "--port", pty.name, "--duration", "1.5", "--out", out});
  // I2Cdev MPU6050_raw (tabs), the Arduino Playground short example ("AcX = ... | "), plain CSV with
  // temperature and millis(); a banner line first.
  auto write_line = [&](const std::string& l) { pty.write_line(l); };
  write_line("Initializing I2C devices...\r\n");
  for (int i = 0; i < 200; ++i) {
    const int ax = -1234 + i, az = 16384;
    if (i % 3 == 0)
      write_line("a/g:\t" + std::to_string(ax) + "\t567\t" + std::to_string(az) + "\t-12\t34\t5\r\n");
    else if (i % 3 == 1)
      write_line("AcX = " + std::to_string(ax) + " | AcY = 567 | AcZ = " + std::to_string(az) +
                 " | Tmp = -521 | GyX = -12 | GyY = 34 | GyZ = 5\r\n");
    else
      write_line(std::to_string(ax) + ",567," + std::to_string(az) + ",-12,34,5\n");
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const int rc = rec_proc.wait();
  ASSERT_EQ(rc, 0);
  const auto rec = imulab::host::read_csv(out);
  ASSERT_GT(rec.size(), 100U);
  EXPECT_EQ(rec.meta.get("link_mode").value_or(""), "text");
  const double g = 9.80665;
  for (const auto& s : rec.samples) {
    ASSERT_NEAR(s.acc_sensor_mps2.y(), 567.0 / 16384.0 * g, 1e-12);
    ASSERT_NEAR(s.acc_sensor_mps2.z(), g, 1e-12);
    ASSERT_NEAR(s.gyr_sensor_radps.x(), -12.0 / 131.0 * 3.141592653589793 / 180.0, 1e-12);
    ASSERT_NEAR(s.gyr_sensor_radps.z(), 5.0 / 131.0 * 3.141592653589793 / 180.0, 1e-12);
    const double ax_lsb = s.acc_sensor_mps2.x() / g * 16384.0;
    ASSERT_NEAR(ax_lsb, std::round(ax_lsb), 1e-6);
    ASSERT_GE(ax_lsb, -1234.0 - 0.5);
    ASSERT_LE(ax_lsb, -1234.0 + 200.0);
  }
  for (std::size_t i = 1; i < rec.size(); ++i) ASSERT_GE(rec.samples[i].time_s, rec.samples[i - 1].time_s);
}

// A named line dialect: MotionCal's counts (1/8192 g, 1/16 °/s), into the raw log in SI.
TEST(RecordPty, TextModeWithANamedDialect) {
  imulab::test::TempDir dir;
  const SketchPty pty;
  ASSERT_NE(pty.name[0], '\0');
  const std::string out = dir.file("motioncal.csv");
  Child rec_proc({imulab_binary(), "record", "--quiet", "--port", pty.name, "--dialect", "motioncal",
                  "--duration", "1.5", "--out", out});
  for (int i = 0; i < 250; ++i) {
    if (i % 10 == 0) pty.write_line("Uni:0.00,0.00,1.00\r\n");
    pty.write_line("Raw:0,4096,8192,16,0,-32," + std::to_string(i) + ",0,0\r\n");
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(rec_proc.wait(), 0);
  const auto rec = imulab::host::read_csv(out);
  ASSERT_GT(rec.size(), 40U);  // how many fall within --duration depends on the load: a floor
  EXPECT_EQ(rec.meta.get("text_dialect").value_or(""), "motioncal");
  EXPECT_GT(meta_number(rec, "link_text_lines_skipped"), 0.0);  // the Uni: lines
  for (const auto& s : rec.samples) {
    ASSERT_NEAR(s.acc_sensor_mps2.y(), 0.5 * 9.80665, 1e-12);
    ASSERT_NEAR(s.acc_sensor_mps2.z(), 9.80665, 1e-12);
    ASSERT_NEAR(s.gyr_sensor_radps.x(), 3.141592653589793 / 180.0, 1e-14);
    ASSERT_NEAR(s.gyr_sensor_radps.z(), -2.0 * 3.141592653589793 / 180.0, 1e-14);
  }
}

}  // namespace
