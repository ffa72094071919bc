// The live path in one process: the simulated board (PtyBoard) on a real pty, read through the
// pipeline's SerialSource; the text-line parser on the formats of common example sketches; the raw
// log's live metadata rewritten in place.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <fstream>
#include <memory>
#include <numbers>
#include <sstream>
#include <string>
#include <thread>
#include <utility>

#include "flat_board.hpp"
#include "imulab/io/csv_log.hpp"
#include "imulab/io/text_stream.hpp"
#include "imulab/live/serial_source.hpp"
#include "imulab/sim/pty_board.hpp"
#include "shared_data.hpp"

namespace imulab::host {
namespace {

// The simulated board on its pty, a SerialSource reading it until `n` samples came (5 s at most), and
// `check(source, samples, wall-clock s)` while the source is open; returns the board's figures.
template <typename Check>
sim::PtyBoardStats read_board(const sim::PtyBoardOptions& o, std::size_t n, Check&& check) {
  sim::PtyBoard board(o);
  std::atomic<bool> stop{false};
  std::thread t([&] { board.run(stop); });
  {
    LiveOptions lo;
    lo.port = board.path();
    SerialSource src(lo);
    std::vector<SourceSample> got;
    const auto t0 = std::chrono::steady_clock::now();
    while (got.size() < n && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(5))
      src.read(got, std::chrono::milliseconds(100));
    check(src, got, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  stop = true;
  t.join();
  return board.stats();
}

TEST(SerialSource, ReadsTheSimulatedBoardOverAPtyInRealTime) {
  sim::PtyBoardOptions o = test::flat_board(10.0, 500.0);
  const auto stats =
      read_board(o, 500, [](SerialSource& src, const std::vector<SourceSample>& got, double wall) {
        EXPECT_EQ(src.kind(), "serial");
        ASSERT_GE(got.size(), 500U);
        EXPECT_GT(wall, 0.9);  // paced in real time: 500 samples at 500 Hz take a second
        for (std::size_t i = 0; i < got.size(); ++i) {
          ASSERT_EQ(got[i].imu.sequence, i);
          ASSERT_NEAR(got[i].imu.time_s, double(i) / 500.0, 1e-6);
          // Lying flat, face up, ideal model: +1 g on z, to the LSB of ±2 g.
          ASSERT_NEAR(got[i].imu.acc_sensor_mps2.z(), earth::kStandardGravity_mps2, 9.80665 / 16384.0);
        }
        EXPECT_EQ(src.nominal_rate_hz().value_or(0.0), 500.0);
        EXPECT_EQ(src.counters().crc_errors, 0U);
        EXPECT_EQ(src.metadata().get("device_board").value_or(""), "imulab-sim");
      });
  EXPECT_GE(stats.commands, 2U);  // get info, start (the stop may arrive after the board stopped)
}

TEST(SerialSource, TheChipItsWhoAmINamesIsInTheMetadata) {
  // 0x68 an MPU6050, 0xEA an ICM-20948 (the firmware drives both), anything else a clone's answer.
  for (const auto& [id, said] : {std::pair<std::uint8_t, std::string>{0x68, "0x68"},
                                 {0xEA, "0xEA (ICM-20948)"},
                                 {0x70, "0x70 (not 0x68: a clone?)"}}) {
    sim::PtyBoardOptions o = test::flat_board(2.0, 200.0);
    o.who_am_i = id;
    read_board(o, 20, [&](SerialSource& src, const std::vector<SourceSample>&, double) {
      EXPECT_EQ(src.metadata().get("device_who_am_i").value_or(""), said);
    });
  }
}

TEST(SerialSource, MagnetometerReadingsReachTheSampleTheyCameWith) {
  // The simulated board replays 400 samples at 500 Hz, every fourth with a field (a 125 Hz
  // magnetometer); it sends each reading just before its sample, the live source attaches it there
  // and leaves the others NaN. The board quantises to 0.01 µT a count: half a count of error.
  Recording rec;
  rec.has_sequence = rec.has_device_time = true;
  for (std::uint32_t i = 0; i < 400; ++i) {
    ImuSampled s;
    s.acc_sensor_mps2 = Vec3d(0.0, 0.0, earth::kStandardGravity_mps2);
    s.sequence = i;
    s.device_time_us = 1000 + 2000ULL * i;
    if (i % 4 == 0) s.mag_sensor_uT = Vec3d(20.0 + 0.01 * i, -5.25, 40.0 - 0.02 * i);
    rec.samples.push_back(s);
  }
  sim::PtyBoardOptions o;
  o.replay = std::make_shared<const Recording>(rec);
  o.config.rate_hz = 500.0;
  read_board(o, 400, [&](SerialSource& src, const std::vector<SourceSample>& got, double) {
    ASSERT_EQ(got.size(), 400U);
    for (std::size_t i = 0; i < got.size(); ++i) {
      const ImuSampled& s = got[i].imu;
      ASSERT_EQ(s.sequence, i);
      ASSERT_EQ(s.has_mag(), i % 4 == 0) << i;
      if (!s.has_mag()) {
        EXPECT_TRUE(s.mag_sensor_uT.array().isNaN().all()) << i;
        continue;
      }
      // The simulated board sends counts of 0.01 µT: the reading is a whole number of counts times
      // the decimal 0.01 (not the float 0.0099999998 it travelled as), within one rounding.
      for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(s.mag_sensor_uT[a], rec.samples[i].mag_sensor_uT[a], 0.005 + 1e-6);
        const double counts = std::round(s.mag_sensor_uT[a] / 0.01);
        EXPECT_NEAR(s.mag_sensor_uT[a], counts * 0.01, 1e-14 * std::abs(counts * 0.01)) << i;
      }
    }
    EXPECT_EQ(src.metadata().get("device_magnetometer").value_or(""), "unnamed");
    EXPECT_EQ(src.counters().crc_errors, 0U);
  });
}

TEST(TextLines, CommonSketchFormats) {
  const TextLineParser p{auto_text_formats()};
  const double g = earth::kStandardGravity_mps2, d2r = std::numbers::pi / 180.0;
  for (const char* line :
       {"a/g:\t-1234\t567\t16384\t-12\t34\t5", "-1234,567,16384,-12,34,5",
        "AcX = -1234 | AcY = 567 | AcZ = 16384 | Tmp = 24.5 | GyX = -12 | GyY = 34 | GyZ = 5",
        "-1234 567 16384 -12 34 5"}) {
    const auto s = p.parse(line);
    ASSERT_TRUE(s) << line;
    EXPECT_DOUBLE_EQ(s->sample.acc_sensor_mps2.x(), -1234.0 / 16384.0 * g) << line;
    EXPECT_DOUBLE_EQ(s->sample.acc_sensor_mps2.z(), g) << line;
    EXPECT_DOUBLE_EQ(s->sample.gyr_sensor_radps.y(), 34.0 / 131.0 * d2r) << line;
  }
  // The generic dialect reads a raw TEMP_OUT word by the datasheet formula.
  const TextLineParser generic{text_format(dialect_named("text"))};
  const auto raw_temp =
      generic.parse("AcX = 1 | AcY = 2 | AcZ = 3 | Tmp = -521 | GyX = 4 | GyY = 5 | GyZ = 6");
  ASSERT_TRUE(raw_temp && raw_temp->has_temperature);
  EXPECT_NEAR(raw_temp->sample.temperature_c, -521.0 / 340.0 + 36.53, 1e-12);
  // Adafruit's plotter style, scaled units, with its own unit settings.
  TextOverrides si;
  si.acc_unit = "mps2";
  si.gyr_unit = "radps";
  const auto ada = TextLineParser(text_format(dialect_named("text"), si))
                       .parse("AccelX:0.12,AccelY:-0.30,AccelZ:9.81,GyroX:0.01,GyroY:0,GyroZ:-0.02");
  ASSERT_TRUE(ada);
  EXPECT_DOUBLE_EQ(ada->sample.acc_sensor_mps2.z(), 9.81);
  EXPECT_DOUBLE_EQ(ada->sample.gyr_sensor_radps.z(), -0.02);
  // A column map with time (millis) and temperature; g and °/s.
  TextOverrides m;
  m.columns = "time,ax,ay,az,temp,gx,gy,gz";
  m.acc_unit = "g", m.gyr_unit = "dps", m.temp_unit = "c";
  const auto tm =
      TextLineParser(text_format(dialect_named("text"), m)).parse("1500\t0.5\t0\t1\t24.5\t90\t0\t0");
  ASSERT_TRUE(tm && tm->has_time);
  EXPECT_DOUBLE_EQ(tm->sample.time_s, 1.5);
  EXPECT_DOUBLE_EQ(tm->sample.acc_sensor_mps2.x(), 0.5 * g);
  EXPECT_DOUBLE_EQ(tm->sample.gyr_sensor_radps.x(), std::numbers::pi / 2);
  EXPECT_DOUBLE_EQ(tm->sample.temperature_c, 24.5);
  // Not samples: banners, header rows, partial lines, too many numbers.
  for (const char* line :
       {"Initializing I2C devices...", "ax\tay\taz\tgx\tgy\tgz", "-1234,567,16384", "1,2,3,4,5,6,7", ""})
    EXPECT_FALSE(p.parse(line)) << line;
  EXPECT_THROW(parse_text_columns("ax,ay,bogus"), std::invalid_argument);
  TextOverrides bad;
  bad.acc_unit = "dps";
  EXPECT_THROW(text_format(dialect_named("text"), bad), std::invalid_argument);
  EXPECT_THROW(text_format(dialect_named("euroc")), std::invalid_argument);
  EXPECT_TRUE(looks_like_text("1,2,3\r\n4,5,6\n"));
  EXPECT_FALSE(looks_like_text(std::string("\x05\x21\x00\x07", 4)));
}

TEST(CsvLogWriter, LiveMetadataIsRewrittenInPlaceAndReadBack) {
  test::TempDir dir;
  const std::string path = dir.file("live.csv");
  Metadata meta;
  meta.set("sensor", "MPU6050");
  CsvLogWriter::Layout layout;
  layout.live_meta = {{"link_samples_lost", 8}, {"recording_status", 30}};
  {
    CsvLogWriter w(path, meta, layout);
    w.set_live_meta("recording_status", "recording");
    ImuSampled s;
    s.temperature_c = 25.0;
    w.append(s);
    w.flush();
    EXPECT_EQ(read_csv(path).meta.get("recording_status").value_or(""), "recording");
    w.set_live_meta("link_samples_lost", "12345678");
    w.set_live_meta("recording_status", "complete");
    EXPECT_THROW(w.set_live_meta("link_samples_lost", "123456789"),
                 std::invalid_argument);  // wider than room
    EXPECT_THROW(w.set_live_meta("nope", "1"), std::invalid_argument);
    w.close();
  }
  const auto rec = read_csv(path);
  EXPECT_EQ(rec.size(), 1U);
  EXPECT_EQ(rec.meta.get("link_samples_lost").value_or(""), "12345678");
  EXPECT_EQ(rec.meta.get("recording_status").value_or(""), "complete");
  EXPECT_EQ(rec.meta.get("sensor").value_or(""), "MPU6050");
}

}  // namespace
}  // namespace imulab::host
