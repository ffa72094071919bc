// The dialects of dialects.hpp, each on a file written here from the format's published description
// (the reference is in the table entry), detected and named; the line dialects also live, through a
// pseudo-terminal, by the same parser. Expected values come from the formats' definitions: counts
// per unit, g = 9.80665 m/s², 1 G = 100 µT, ns = 1e-9 s.
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "imulab/io/csv_log.hpp"
#include "imulab/io/dialects.hpp"
#include "imulab/io/text_stream.hpp"
#include "imulab/io/units.hpp"
#include "imulab/live/live_source.hpp"

namespace imulab::host {
namespace {

constexpr double kG = 9.80665;
constexpr double kDeg = std::numbers::pi / 180.0;

Recording read(const std::string& text, const CsvReadOptions& o = {}) {
  return read_csv_text(text, "d.csv", o);
}

std::string detected(const std::string& text) { return std::string(detect_dialect(text).name); }

std::string input_error(const std::string& text, const CsvReadOptions& o = {}) {
  try {
    read(text, o);
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError";
  return {};
}

TEST(Units, OneTableForEveryUnitWithItsSiConversion) {
  EXPECT_DOUBLE_EQ(find_unit("deg/s")->to_si(180.0), std::numbers::pi);
  EXPECT_DOUBLE_EQ(find_unit("m s^-2")->to_si(9.5), 9.5);
  EXPECT_DOUBLE_EQ(find_unit("G")->to_si(2.0), 2.0 * kG);  // case-blind: "(G)" in a header is gravity
  EXPECT_DOUBLE_EQ(find_unit("gauss")->to_si(0.5), 50.0);
  EXPECT_DOUBLE_EQ(find_unit("ns")->to_si(1.5e9), 1.5);
  EXPECT_DOUBLE_EQ(find_unit("lsbtemp")->to_si(-521.0), -521.0 / 340.0 + 36.53);  // datasheet formula
  // Raw words convert as core/mpu6050.hpp does, bit for bit.
  EXPECT_EQ(find_unit("lsb2g")->to_si(-1234.0), mpu6050::accel_lsb_to_mps2(-1234.0, mpu6050::AccelRange::G2));
  EXPECT_EQ(find_unit("lsb500dps")->to_si(77.0),
            mpu6050::gyro_lsb_to_radps(77.0, mpu6050::GyroRange::Dps500));
  // Counts of a fraction of a unit (MotionCal).
  EXPECT_DOUBLE_EQ(find_unit("g/8192")->to_si(8192.0), kG);
  EXPECT_DOUBLE_EQ(find_unit("dps/16")->to_si(16.0), kDeg);
  EXPECT_FALSE(find_unit("fortnights"));
  EXPECT_FALSE(find_unit("lsbtemp/2"));  // an offset unit has no fractions
  EXPECT_FALSE(find_unit("m/s"));        // a speed: 'm' before the '/' does not make it a count of metres
}

TEST(Dialects, NamesAreUniqueAndEveryEntryHasAReference) {
  for (const Dialect& d : dialects()) {
    EXPECT_EQ(find_dialect(d.name), &d) << d.name;
    EXPECT_FALSE(d.reference.empty()) << d.name;
    if (d.kind == DialectKind::Lines) {
      EXPECT_NO_THROW(text_format(d)) << d.name;
    }
  }
  EXPECT_THROW(dialect_named("nope"), InputError);
}

TEST(Dialects, ImulabRawLogIsDetected) {
  const std::string text =
      "# format: imulab-raw-log\n# format_version: 1\n"
      "time_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_radps,gyr_y_radps,gyr_z_radps\n0,0,0,9.81,0,0,0\n";
  EXPECT_EQ(detected(text), "imulab");
  EXPECT_EQ(read(text).size(), 1U);
  EXPECT_EQ(detected("Gyro X (dps),Gyro Y (dps)\n"), "csv");
}

// x-IMU GUI CalInertialAndMag.csv: packet counter, °/s, g, gauss; no time column.
TEST(Dialects, XioXImuGuiExport) {
  const std::string text =
      "Packet number,Gyroscope X (deg/s),Gyroscope Y (deg/s),Gyroscope Z (deg/s),Accelerometer X (g),"
      "Accelerometer Y (g),Accelerometer Z (g),Magnetometer X (G),Magnetometer Y (G),Magnetometer Z (G)\n"
      "17,90,-45,0.5,0.01,-0.02,0.99,0.2,-0.05,0.41\n"
      "18,90,-45,0.5,0.01,-0.02,0.99,0.2,-0.05,0.41\n";
  EXPECT_EQ(detected(text), "xio");
  EXPECT_NE(input_error(text).find("no time column"), std::string::npos);
  CsvReadOptions o;
  o.rate_hz = 256.0;
  const Recording r = read(text, o);
  ASSERT_EQ(r.size(), 2U);
  EXPECT_TRUE(r.has_sequence);
  EXPECT_EQ(r.samples[1].sequence, 18U);
  EXPECT_NEAR(r.samples[0].gyr_sensor_radps.x(), std::numbers::pi / 2, 1e-12);
  EXPECT_NEAR(r.samples[0].acc_sensor_mps2.z(), 0.99 * kG, 1e-12);
  ASSERT_TRUE(r.has_mag);
  EXPECT_NEAR(r.samples[0].mag_sensor_uT.z(), 41.0, 1e-12);  // 0.41 G
  EXPECT_DOUBLE_EQ(r.samples[1].time_s, 1.0 / 256.0);
}

// Fusion's "Examples/Sensor Data.csv": time in s, magnetometer in µT.
TEST(Dialects, XioFusionExample) {
  const std::string text =
      "Time (s),Gyroscope X (deg/s),Gyroscope Y (deg/s),Gyroscope Z (deg/s),Accelerometer X (g),"
      "Accelerometer Y (g),Accelerometer Z (g),Magnetometer X (uT),Magnetometer Y (uT),Magnetometer Z (uT)\n"
      "0,0.0164,-0.1517,0.1081,0.0010,-0.0205,0.9971,15.30,0.43,-41.06\n"
      "0.010078907,0.0165,-0.3309,0.0470,0.0015,-0.0180,0.9990,15.31,-0.31,-41.07\n";
  EXPECT_EQ(detected(text), "xio");
  const Recording r = read(text);
  ASSERT_EQ(r.size(), 2U);
  EXPECT_DOUBLE_EQ(r.samples[1].time_s, 0.010078907);
  EXPECT_NEAR(r.samples[1].gyr_sensor_radps.y(), -0.3309 * kDeg, 1e-15);
  EXPECT_DOUBLE_EQ(r.samples[1].mag_sensor_uT.z(), -41.07);
}

// mav0/imu0/data.csv: a '#' header row, nanosecond timestamps, rad/s and m/s².
TEST(Dialects, EurocImuFile) {
  const std::string text =
      "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],a_RS_S_x [m s^-2],"
      "a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n"
      "1403636579758555392,-0.0991,0.1403,0.0251,8.1477,-0.3759,-2.4026\n"
      "1403636579763555584,-0.0998,0.1410,0.0244,8.0333,-0.4004,-2.4189\n";
  EXPECT_EQ(detected(text), "euroc");
  const Recording r = read(text);
  ASSERT_EQ(r.size(), 2U);
  // 1.4e18 ns carries ~256 ns of double rounding; the 5 ms step survives it.
  EXPECT_NEAR(r.samples[0].time_s, 1403636579.758555392, 1e-6);
  EXPECT_NEAR(r.samples[1].time_s - r.samples[0].time_s, 0.005000192, 1e-6);
  EXPECT_DOUBLE_EQ(r.samples[0].gyr_sensor_radps.x(), -0.0991);
  EXPECT_DOUBLE_EQ(r.samples[1].acc_sensor_mps2.z(), -2.4189);
  EXPECT_TRUE(r.extra.empty());
}

// Two ';' header rows (group names over axis names, both ending in ';'), data rows without it.
TEST(Dialects, RepoImuTwoHeaderRows) {
  const std::string text =
      "Time (s);Vicon Orientation;;;;IMU Acceleration;;;IMU Gyroscope;;;IMU Magnetometer;;;\n"
      ";W;X;Y;Z;X;Y;Z;X;Y;Z;X;Y;Z;\n"
      "0.01;0;0;0;0;-0.008888;0.18545;9.7905;0.008604;0.002842;0.005299;-0.027895;0.39902;-0.89274\n"
      "0.02;0.70710678;0;0;0.70710678;-0.00911;0.20225;9.7882;0.005574;-0.006817;-0.005211;-0.024792;0.40099;"
      "-0.90127\n";
  EXPECT_EQ(detected(text), "repoimu");
  const Recording r = read(text);
  ASSERT_EQ(r.size(), 2U);
  EXPECT_DOUBLE_EQ(r.samples[1].time_s, 0.02);
  EXPECT_DOUBLE_EQ(r.samples[0].acc_sensor_mps2.z(), 9.7905);
  EXPECT_DOUBLE_EQ(r.samples[1].gyr_sensor_radps.z(), -0.005211);
  ASSERT_EQ(r.truth_q_earth_sensor.size(), 2U);
  EXPECT_TRUE(std::isnan(r.truth_q_earth_sensor[0].w));  // 0;0;0;0: no reference in that row
  EXPECT_DOUBLE_EQ(r.truth_q_earth_sensor[1].z, 0.70710678);
  ASSERT_EQ(r.extra.size(), 3U);  // normalised units, not µT
  EXPECT_EQ(r.extra[0].name, "IMU Magnetometer X");
  EXPECT_DOUBLE_EQ(r.extra[2].values[1], -0.90127);
  // Named instead of detected, the same.
  CsvReadOptions o;
  o.dialect = "repoimu";
  EXPECT_EQ(read(text, o).size(), 2U);
}

// Six raw words per line, no header, no time.
TEST(Dialects, HeaderlessRawMpu6050Csv) {
  const std::string text = "16384,-8192,0,131,0,-262\n0,0,16384,-131,262,0\n";
  EXPECT_EQ(detected(text), "mpu6050-csv");
  EXPECT_NE(input_error(text).find("--rate"), std::string::npos);
  CsvReadOptions o;
  o.rate_hz = 100.0;
  const Recording r = read(text, o);
  ASSERT_EQ(r.size(), 2U);
  EXPECT_NEAR(r.samples[0].acc_sensor_mps2.x(), kG, 1e-12);  // 16384 LSB/g at ±2 g
  EXPECT_NEAR(r.samples[0].acc_sensor_mps2.y(), -0.5 * kG, 1e-12);
  EXPECT_NEAR(r.samples[0].gyr_sensor_radps.x(), kDeg, 1e-14);  // 131 LSB/(°/s) at ±250 °/s
  EXPECT_NEAR(r.samples[0].gyr_sensor_radps.z(), -2.0 * kDeg, 1e-14);
  EXPECT_DOUBLE_EQ(r.samples[1].time_s, 0.01);
  EXPECT_FALSE(r.has_temperature);
}

// MotionCal: counts of 1/8192 g, 1/16 °/s, 0.1 µT.
TEST(Dialects, MotionCalRawLines) {
  const std::string text =
      "Raw:8192,-4096,0,16,-32,0,100,-50,4000\nUni:1,2,3\nRaw:0,0,8192,0,0,160,0,0,-10\n";
  EXPECT_EQ(detected(text), "motioncal");
  CsvReadOptions o;
  o.rate_hz = 50.0;
  const Recording r = read(text, o);
  ASSERT_EQ(r.size(), 2U);
  EXPECT_NEAR(r.samples[0].acc_sensor_mps2.x(), kG, 1e-12);
  EXPECT_NEAR(r.samples[0].acc_sensor_mps2.y(), -0.5 * kG, 1e-12);
  EXPECT_NEAR(r.samples[0].gyr_sensor_radps.y(), -2.0 * kDeg, 1e-14);
  EXPECT_NEAR(r.samples[1].gyr_sensor_radps.z(), 10.0 * kDeg, 1e-14);
  ASSERT_TRUE(r.has_mag);
  EXPECT_NEAR(r.samples[0].mag_sensor_uT.x(), 10.0, 1e-12);
  EXPECT_NEAR(r.samples[0].mag_sensor_uT.z(), 400.0, 1e-12);
  EXPECT_EQ(r.meta.get("text_lines_skipped").value_or(""), "1 (the first at line 2)");
}

// Raw words are 16-bit registers: a value outside [−32768, 32767] (line noise, two numbers run
// together) makes the line no sample, skipped and counted, in every raw-word dialect; a unit that
// is not a count (°/s, g) has no such limit.
TEST(Dialects, ARawWordOutsideSixteenBitsIsNoSample) {
  CsvReadOptions o;
  o.rate_hz = 100.0;
  const std::string i2cdev =
      "a/g:\t16384\t-8192\t0\t131\t0\t-262\n"
      "a/g:\t16384\t-8192\t0\t131131\t0\t-262\n"  // two gyro words glued
      "a/g:\t0\t0\t-32769\t0\t0\t0\n"             // one below the register's range
      "a/g:\t-32768\t32767\t16384\t0\t0\t0\n";    // the range's ends are words
  const Recording r = read(i2cdev, o);
  ASSERT_EQ(r.size(), 2U);
  EXPECT_NEAR(r.samples[1].acc_sensor_mps2.x(), -2.0 * kG, 1e-12);
  EXPECT_EQ(r.meta.get("text_lines_skipped").value_or(""), "2 (the first at line 2)");
  const auto motioncal = TextLineParser(text_format(dialect_named("motioncal")));
  EXPECT_TRUE(motioncal.parse("Raw:8192,-4096,0,16,-32,0,100,-50,4000"));
  EXPECT_FALSE(motioncal.parse("Raw:8192,-4096,0,16,-32,0,100,-50,400000"));  // the magnetometer too
  const auto playground = TextLineParser(text_format(dialect_named("playground")));
  EXPECT_FALSE(playground.parse("AcX = 1e21 | AcY = 0 | AcZ = 0 | Tmp = 24.5 | GyX = 0 | GyY = 0 | GyZ = 0"));
}

// A number finite in the line's unit but not in SI (1e308 g) makes the line no sample, not an
// infinite acceleration (found by the text_line fuzz target).
TEST(Dialects, ANumberBeyondADoubleInSiUnitsIsNoSample) {
  TextOverrides o;
  o.acc_unit = "g";
  const TextLineParser text(text_format(dialect_named("text"), o));
  EXPECT_FALSE(text.parse("ax=1e308 ay=0 az=1 gx=0 gy=0 gz=0"));
  const auto ok = text.parse("ax=1e307 ay=0 az=1 gx=0 gy=0 gz=0");
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->sample.acc_sensor_mps2.x(), 1e307 * kG);
}

// The Playground sketch prints the temperature already in °C (Tmp/340.00+36.53).
TEST(Dialects, ArduinoPlaygroundLines) {
  const std::string text =
      "AcX = 16384 | AcY = -8192 | AcZ = 0 | Tmp = 24.53 | GyX = 131 | GyY = 0 | GyZ = -262\n"
      "AcX = 0 | AcY = 0 | AcZ = 16384 | Tmp = 24.55 | GyX = 0 | GyY = 0 | GyZ = 0\n";
  EXPECT_EQ(detected(text), "playground");
  CsvReadOptions o;
  o.rate_hz = 3.0;  // the sketch's delay(333)
  const Recording r = read(text, o);
  ASSERT_EQ(r.size(), 2U);
  EXPECT_TRUE(r.has_temperature);
  EXPECT_DOUBLE_EQ(r.samples[0].temperature_c, 24.53);
  EXPECT_NEAR(r.samples[0].acc_sensor_mps2.x(), kG, 1e-12);
  EXPECT_NEAR(r.samples[0].gyr_sensor_radps.z(), -2.0 * kDeg, 1e-14);
  // A line without the temperature is not a Playground line.
  EXPECT_FALSE(TextLineParser(text_format(dialect_named("playground")))
                   .parse("AcX = 1 | AcY = 2 | AcZ = 3 | GyX = 4 | GyY = 5 | GyZ = 6"));
}

// MPU6050_raw: banners, then "a/g:" and six tab-separated raw words.
TEST(Dialects, I2cdevLinesAfterTheSketchBanners) {
  const std::string text =
      "Initializing I2C devices...\nTesting device connections...\nMPU6050 connection successful\n"
      "a/g:\t16384\t-8192\t0\t131\t0\t-262\n"
      "a/g:\t0\t0\t16384\t0\t0\t0\n";
  EXPECT_EQ(detected(text), "i2cdev");
  CsvReadOptions o;
  o.rate_hz = 100.0;
  const Recording r = read(text, o);
  ASSERT_EQ(r.size(), 2U);
  EXPECT_NEAR(r.samples[0].acc_sensor_mps2.y(), -0.5 * kG, 1e-12);
  EXPECT_NEAR(r.samples[1].acc_sensor_mps2.z(), kG, 1e-12);
  EXPECT_NEAR(r.samples[0].gyr_sensor_radps.x(), kDeg, 1e-14);
  EXPECT_EQ(r.meta.get("text_lines_skipped").value_or(""), "3 (the first at line 1)");
  o.dialect = "i2cdev";
  EXPECT_NE(input_error("Initializing I2C devices...\n", o).find("d.csv:1:"), std::string::npos);
}

// ---------------------------------------------------------------------------------------------
// Live: the same lines through a pseudo-terminal, read by LiveSource in text mode.

struct Pty {
  int master = -1, slave = -1;
  std::string name;
  Pty() {
    char n[256] = {};
    termios t{};
    cfmakeraw(&t);
    if (openpty(&master, &slave, n, &t, nullptr) == 0) name = n;
  }
  ~Pty() {
    if (master >= 0) ::close(master);
    if (slave >= 0) ::close(slave);
  }
  Pty(const Pty&) = delete;
  Pty& operator=(const Pty&) = delete;
  void write(const std::string& s) const {
    ASSERT_EQ(::write(master, s.data(), s.size()), ssize_t(s.size()));
  }
};

// Writes `lines` into a pty and returns what LiveSource, given `formats`, made of them.
std::vector<ImuSampled> live(const std::vector<TextFormat>& formats, const std::string& lines,
                             std::size_t want) {
  Pty pty;
  EXPECT_FALSE(pty.name.empty());
  LiveOptions o;
  o.port = pty.name;
  o.mode = LinkMode::Text;
  o.text = formats;
  LiveSource src(o);
  src.open();
  pty.write(lines);
  std::vector<ImuSampled> got;
  const auto t0 = std::chrono::steady_clock::now();
  while (got.size() < want && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(5))
    src.poll(std::chrono::milliseconds(50), got);
  src.close();
  return got;
}

TEST(DialectsLive, EachLineDialectNamedReadsItsLines) {
  struct Case {
    const char* dialect;
    std::string lines;
    double acc_x_mps2, gyr_z_radps;
  };
  const std::vector<Case> cases{
      {"motioncal", "Raw:8192,0,0,0,0,-32,1,2,3\r\n", kG, -2.0 * kDeg},
      {"i2cdev", "Initializing I2C devices...\r\na/g:\t16384\t0\t0\t0\t0\t-262\r\n", kG, -2.0 * kDeg},
      {"playground", "AcX = 16384 | AcY = 0 | AcZ = 0 | Tmp = 24.53 | GyX = 0 | GyY = 0 | GyZ = -262\r\n", kG,
       -2.0 * kDeg},
      {"mpu6050-csv", "16384,0,0,0,0,-262\r\n", kG, -2.0 * kDeg},
  };
  for (const Case& c : cases) {
    std::string lines;
    for (int i = 0; i < 5; ++i) lines += c.lines;
    const auto got = live({text_format(dialect_named(c.dialect))}, lines, 5);
    ASSERT_EQ(got.size(), 5U) << c.dialect;
    for (const auto& s : got) {
      EXPECT_NEAR(s.acc_sensor_mps2.x(), c.acc_x_mps2, 1e-12) << c.dialect;
      EXPECT_NEAR(s.gyr_sensor_radps.z(), c.gyr_z_radps, 1e-14) << c.dialect;
    }
  }
  const auto play = live({text_format(dialect_named("playground"))},
                         "AcX = 0 | AcY = 0 | AcZ = 0 | Tmp = 24.53 | GyX = 0 | GyY = 0 | GyZ = 0\n", 1);
  ASSERT_EQ(play.size(), 1U);
  EXPECT_DOUBLE_EQ(play[0].temperature_c, 24.53);
}

TEST(DialectsLive, WithoutADialectEachLineGoesByItsLook) {
  const std::string lines =
      "Raw:8192,0,0,0,0,16,0,0,0\n"
      "a/g:\t16384\t0\t0\t0\t0\t131\n"
      "AcX = 16384 | AcY = 0 | AcZ = 0 | Tmp = 24.53 | GyX = 0 | GyY = 0 | GyZ = 131\n"
      "16384,0,0,0,0,131\n";
  const auto got = live(auto_text_formats(), lines, 4);
  ASSERT_EQ(got.size(), 4U);
  for (const auto& s : got) {
    EXPECT_NEAR(s.acc_sensor_mps2.x(), kG, 1e-12);
    EXPECT_NEAR(s.gyr_sensor_radps.z(), kDeg, 1e-14);
  }
}

}  // namespace
}  // namespace imulab::host
