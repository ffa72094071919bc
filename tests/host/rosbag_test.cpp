// ROS 2 bags through the one log-reading layer (load_recording, LogChunkWriter): an imulab recording
// through MCAP and back with nothing lost, in each chunk compression; a rosbag2 sqlite3 bag written
// here from rosbag2's schema, its CDR bytes laid out by hand from the CDR alignment rules; topic
// choice; and damaged files, reported with the file, the byte offset and the record.
#include <sqlite3.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "imulab/hdf5/log_io.hpp"
#include "imulab/rosbag/mcap.hpp"
#include "imulab/rosbag/ros_bag.hpp"
#include "shared_data.hpp"

namespace imulab::host {
namespace {

using imulab::test::put_file;
using imulab::test::slurp;
using imulab::test::TempDir;

std::string error_of(const std::string& path, const std::string& topic = {}) {
  try {
    CsvReadOptions o;
    o.topic = topic;
    load_recording(path, o);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Doubles with every bit pattern of the mantissa in play (not round decimals), finite.
Recording rich_recording(std::size_t n) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-30.0, 30.0);
  Recording r;
  r.meta.set("format_version", "3");
  r.meta.set("sensor", "mpu6050");
  r.meta.set("sample_rate_hz", "200");
  r.meta.set("note", "a value with: colons, commas");
  r.has_sequence = r.has_device_time = r.has_temperature = r.has_mag = true;
  r.extra.push_back({"true_gyr_x_radps", {}});
  r.extra.push_back({"raw_acc_x_lsb", {}});
  for (std::size_t i = 0; i < n; ++i) {
    ImuSampled s;
    s.time_s = 1.25 + static_cast<double>(i) / 200.0;
    s.acc_sensor_mps2 = {u(rng), u(rng), u(rng)};
    s.gyr_sensor_radps = {u(rng), u(rng), u(rng)};
    s.temperature_c = 25.0 + u(rng) / 7.0;
    s.sequence = static_cast<std::uint32_t>(4294967000U + i);  // wraps inside the log
    s.device_time_us = 123456789012ULL + 5000ULL * i;
    s.mag_sensor_uT = {u(rng), u(rng), 40.0 + u(rng)};
    r.samples.push_back(s);
    Quatd q{u(rng), u(rng), u(rng), u(rng)};
    if (i == 3) q = Quatd{std::nan(""), std::nan(""), std::nan(""), std::nan("")};  // reference dropped out
    r.truth_q_earth_sensor.push_back(q);
    r.truth_pos_m.emplace_back(u(rng), u(rng), u(rng));
    r.movement.push_back(static_cast<std::uint8_t>(i % 3 == 0));
    r.extra[0].values.push_back(u(rng));
    r.extra[1].values.push_back(std::round(u(rng) * 1000.0));
  }
  return r;
}

void expect_same(const Recording& a, const Recording& b) {
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.has_sequence, b.has_sequence);
  EXPECT_EQ(a.has_device_time, b.has_device_time);
  EXPECT_EQ(a.has_temperature, b.has_temperature);
  for (const auto& [k, v] : a.meta.entries()) EXPECT_EQ(b.meta.get(k), v) << k;
  ASSERT_EQ(b.has_mag, a.has_mag);
  ASSERT_EQ(b.truth_q_earth_sensor.size(), a.size());
  ASSERT_EQ(b.truth_pos_m.size(), a.size());
  ASSERT_EQ(b.movement, a.movement);
  ASSERT_EQ(b.extra.size(), a.extra.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    const auto& x = a.samples[i];
    const auto& y = b.samples[i];
    // Stamps are integer nanoseconds: the time comes back within half of one (plus its own rounding).
    EXPECT_NEAR(y.time_s, x.time_s, 0.5e-9 + 4e-16 * std::abs(x.time_s)) << i;
    for (int k = 0; k < 3; ++k) {
      EXPECT_TRUE(same_bits(y.acc_sensor_mps2[k], x.acc_sensor_mps2[k])) << i;
      EXPECT_TRUE(same_bits(y.gyr_sensor_radps[k], x.gyr_sensor_radps[k])) << i;
      EXPECT_TRUE(same_bits(b.truth_pos_m[i][k], a.truth_pos_m[i][k])) << i;
      // µT → T → µT: two roundings of a product, each within half an ulp.
      EXPECT_NEAR(y.mag_sensor_uT[k], x.mag_sensor_uT[k], 2.3e-16 * std::abs(x.mag_sensor_uT[k])) << i;
    }
    const Quatd& p = a.truth_q_earth_sensor[i];
    const Quatd& q = b.truth_q_earth_sensor[i];
    EXPECT_TRUE(same_bits(q.w, p.w) && same_bits(q.x, p.x) && same_bits(q.y, p.y) && same_bits(q.z, p.z))
        << i;
    EXPECT_TRUE(same_bits(y.temperature_c, x.temperature_c)) << i;
    EXPECT_EQ(y.sequence, x.sequence) << i;
    EXPECT_EQ(y.device_time_us, x.device_time_us) << i;
    for (std::size_t c = 0; c < a.extra.size(); ++c) {
      EXPECT_EQ(b.extra[c].name, a.extra[c].name);
      EXPECT_TRUE(same_bits(b.extra[c].values[i], a.extra[c].values[i])) << i;
    }
  }
}

TEST(RosBagMcap, ARecordingComesBackWithNothingLostInEachCompression) {
  TempDir dir;
  const Recording original = rich_recording(3000);  // several 1 MiB chunks
  for (const auto c : {mcap::Compression::None, mcap::Compression::Zstd, mcap::Compression::Lz4}) {
    SCOPED_TRACE(std::string(mcap::compression_name(c)));
    const std::string path = dir.file("log.mcap");
    {
      McapRecordingWriter w(path, c);
      // Two chunks of the stream, as `convert` hands them over.
      Recording first = original, second = original;
      first.samples.resize(1000);
      second.samples.erase(second.samples.begin(), second.samples.begin() + 1000);
      auto split = [](auto& v1, auto& v2) {
        v1.resize(1000);
        v2.erase(v2.begin(), v2.begin() + 1000);
      };
      split(first.truth_q_earth_sensor, second.truth_q_earth_sensor);
      split(first.truth_pos_m, second.truth_pos_m);
      split(first.movement, second.movement);
      for (std::size_t k = 0; k < original.extra.size(); ++k)
        split(first.extra[k].values, second.extra[k].values);
      w.append(first);
      w.append(second);
      w.commit(&original.meta);
    }
    EXPECT_EQ(detect_format(path), LogFormat::Mcap);
    const Recording back = load_recording(path);
    expect_same(original, back);
    EXPECT_EQ(back.meta.get("bag_topic"), "/imu");
    EXPECT_EQ(back.meta.get("bag_messages_not_read"), "0");
    // The absolute stamp of t = 0 is kept: a second trip gives the same times exactly.
    const std::string again = dir.file("again.mcap");
    save_recording(again, back);
    const Recording back2 = load_recording(again);
    for (std::size_t i = 0; i < back.size(); ++i) ASSERT_EQ(back2.samples[i].time_s, back.samples[i].time_s);
  }
}

// A log's times k / rate (a rate dividing 10⁹ ns) lie on the stamps' nanosecond grid: they come back
// bit for bit, as a CSV's shortest-form numbers do.
TEST(RosBagMcap, TimesOnTheNanosecondGridComeBackExactly) {
  TempDir dir;
  Recording r;
  for (int k = 0; k < 5000; ++k) {
    ImuSampled s;
    s.time_s = k / 200.0;
    r.samples.push_back(s);
  }
  save_recording(dir.file("t.mcap"), r);
  const Recording back = load_recording(dir.file("t.mcap"));
  ASSERT_EQ(back.size(), r.size());
  for (std::size_t i = 0; i < r.size(); ++i) ASSERT_EQ(back.samples[i].time_s, r.samples[i].time_s) << i;
}

// The records imulab writes, walked by the reader: the summary is there, CRCs are checked.
TEST(RosBagMcap, EveryCrcIsWrittenAndChecked) {
  TempDir dir;
  const std::string path = dir.file("log.mcap");
  save_recording(path, rich_recording(50));
  std::uint64_t n = 0;
  const auto report = mcap::read(path, [&](const mcap::MessageView&) { ++n; });
  EXPECT_EQ(n, 50U * 6U);  // imu, mag, temperature, truth orientation and position, sample info
  EXPECT_TRUE(report.data_crc_checked);
  EXPECT_TRUE(report.summary_crc_checked);
  EXPECT_GE(report.chunks, 1U);
}

// Hand-laid CDR of a sensor_msgs/msg/Imu, offsets counted from the message's first byte: the 4-byte
// encapsulation header, stamp sec (4) and nanosec (8), frame_id's length (12) and its 9 bytes with
// the NUL (16..24), padding to 28 (8-byte alignment counts from the end of the header: 28 - 4 = 24),
// then 37 float64: orientation x y z w, 9 covariances, angular velocity, 9, linear acceleration, 9.
std::string imu_cdr(std::int32_t sec, std::uint32_t nsec, const double gyr[3], const double acc[3]) {
  std::string b(28 + 37 * 8, '\0');
  b[1] = 0x01;  // CDR little-endian
  std::memcpy(&b[4], &sec, 4);
  std::memcpy(&b[8], &nsec, 4);
  const std::uint32_t len = 9;
  std::memcpy(&b[12], &len, 4);
  std::memcpy(&b[16], "imu_link", 9);
  auto f64 = [&](int index, double v) { std::memcpy(&b[28 + 8 * static_cast<std::size_t>(index)], &v, 8); };
  f64(3, 1.0);
  f64(4, -1.0);
  for (int k = 0; k < 3; ++k) {
    f64(13 + k, gyr[k]);
    f64(25 + k, acc[k]);
  }
  return b;
}

// sensor_msgs/msg/MagneticField, frame "" (length 1: the NUL at 16), padding to 20 (20 - 4 = 16),
// the field in tesla, 9 covariances.
std::string mag_cdr(std::int32_t sec, std::uint32_t nsec, double x_tesla) {
  std::string b(20 + 12 * 8, '\0');
  b[1] = 0x01;
  std::memcpy(&b[4], &sec, 4);
  std::memcpy(&b[8], &nsec, 4);
  const std::uint32_t len = 1;
  std::memcpy(&b[12], &len, 4);
  std::memcpy(&b[20], &x_tesla, 8);
  return b;
}

// A bag as rosbag2's sqlite3 storage lays it out (rosbag2_storage_default_plugins: tables topics and
// messages, the message's receive time in ns).
class Db3 {
 public:
  explicit Db3(const std::string& path) {
    std::filesystem::remove(path);
    EXPECT_EQ(sqlite3_open(path.c_str(), &db_), SQLITE_OK);
    exec(
        "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);"
        "INSERT INTO schema VALUES (3, 'humble');"
        "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,"
        " serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);"
        "CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, timestamp INTEGER NOT NULL,"
        " data BLOB NOT NULL);"
        "CREATE INDEX timestamp_idx ON messages (timestamp ASC);"
        "BEGIN;");  // one transaction: an fsync per message would take seconds
  }
  ~Db3() {
    exec("COMMIT;");
    sqlite3_close(db_);
  }
  Db3(const Db3&) = delete;
  Db3& operator=(const Db3&) = delete;
  void topic(int id, const std::string& name, const std::string& type) {
    exec("INSERT INTO topics VALUES (" + std::to_string(id) + ", '" + name + "', '" + type +
         "', 'cdr', '');");
  }
  void message(int topic_id, std::int64_t t_ns, const std::string& data) {
    sqlite3_stmt* st = nullptr;
    sqlite3_prepare_v2(db_, "INSERT INTO messages(topic_id, timestamp, data) VALUES (?, ?, ?)", -1, &st,
                       nullptr);
    sqlite3_bind_int(st, 1, topic_id);
    sqlite3_bind_int64(st, 2, t_ns);
    sqlite3_bind_blob(st, 3, data.data(), static_cast<int>(data.size()), SQLITE_TRANSIENT);
    EXPECT_EQ(sqlite3_step(st), SQLITE_DONE);
    sqlite3_finalize(st);
  }

 private:
  void exec(const std::string& sql) {
    EXPECT_EQ(sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK);
  }
  sqlite3* db_ = nullptr;
};

TEST(RosBagDb3, TheNamedImuTopicIsReadWithTheMagnetometerJoinedByStamp) {
  TempDir dir;
  const std::string path = dir.file("bag.db3");
  {
    Db3 bag(path);
    bag.topic(1, "/imu/data", "sensor_msgs/msg/Imu");
    bag.topic(2, "/imu/mag", "sensor_msgs/msg/MagneticField");
    bag.topic(3, "/other/imu", "sensor_msgs/msg/Imu");
    bag.topic(4, "/tf", "tf2_msgs/msg/TFMessage");
    const std::int32_t sec = 1700000000;
    for (int i = 0; i < 10; ++i) {
      const double gyr[3] = {0.1 * i, -0.2, 0.3};
      const double acc[3] = {0.0, 0.0, 9.81 + i};
      const auto ns = static_cast<std::uint32_t>(10000000 * i);  // 100 Hz
      bag.message(1, std::int64_t{sec} * 1000000000 + ns + 1000, imu_cdr(sec, ns, gyr, acc));
      bag.message(3, std::int64_t{sec} * 1000000000 + ns + 2000, imu_cdr(sec, ns, gyr, acc));
      if (i % 5 == 2)
        bag.message(2, std::int64_t{sec} * 1000000000 + ns, mag_cdr(sec, ns, 20e-6 * i));  // 20 Hz
    }
    // One between two samples (45 ms): it goes with the next one.
    bag.message(2, std::int64_t{sec} * 1000000000 + 45000000, mag_cdr(sec, 45000000, 90e-6));
    bag.message(4, std::int64_t{sec} * 1000000000, std::string("\x00\x01\x00\x00", 4));
  }
  EXPECT_EQ(detect_format(path), LogFormat::Ros2Sqlite);
  // Two Imu topics: the error says which there are.
  const std::string e = error_of(path);
  EXPECT_NE(e.find("bag.db3"), std::string::npos) << e;
  EXPECT_NE(e.find("/imu/data"), std::string::npos) << e;
  EXPECT_NE(e.find("/other/imu"), std::string::npos) << e;
  EXPECT_NE(e.find("--topic"), std::string::npos) << e;

  CsvReadOptions o;
  o.topic = "/imu/data";
  const Recording r = load_recording(path, o);
  ASSERT_EQ(r.size(), 10U);
  for (int i = 0; i < 10; ++i) {
    const auto& s = r.samples[static_cast<std::size_t>(i)];
    EXPECT_DOUBLE_EQ(s.time_s, 0.01 * i);  // from the header stamps, t = 0 at the first
    EXPECT_EQ(s.gyr_sensor_radps.x(), 0.1 * i);
    EXPECT_EQ(s.gyr_sensor_radps.y(), -0.2);
    EXPECT_EQ(s.acc_sensor_mps2.z(), 9.81 + i);
    // Each magnetometer message (20 Hz against 100 Hz) with the first sample at or after its stamp, in
    // µT, and no reading (NaN) on the samples between: each reading reaches an estimator once.
    const double mag = s.mag_sensor_uT.x();
    if (i == 2 || i == 5 || i == 7)
      EXPECT_NEAR(mag, i == 5 ? 90.0 : 20.0 * i, 1e-12) << i;
    else
      EXPECT_TRUE(std::isnan(mag)) << i;
  }
  EXPECT_EQ(r.meta.get("ros_time_origin_ns"), "1700000000000000000");
  EXPECT_EQ(r.meta.get("bag_format"), "ros2-sqlite3");
  EXPECT_EQ(r.meta.get("bag_messages_not_read"), "11");  // /other/imu's 10 and /tf's 1
  EXPECT_NE(r.meta.get("bag_topics")->find("/tf (tf2_msgs/msg/TFMessage, 1 messages)"), std::string::npos);
  // The same through the chunked reader every verb uses.
  LogChunkReader reader(path, o);
  Recording chunk;
  ASSERT_TRUE(reader.next(chunk));
  EXPECT_EQ(chunk.size(), 10U);
  EXPECT_EQ(reader.format(), LogFormat::Ros2Sqlite);
}

TEST(RosBagDb3, ABadMessageIsNamedByIdAndByte) {
  TempDir dir;
  const std::string path = dir.file("bad.db3");
  {
    Db3 bag(path);
    bag.topic(1, "/imu", "sensor_msgs/msg/Imu");
    const double v[3] = {0, 0, 0};
    bag.message(1, 1, imu_cdr(0, 0, v, v));
    bag.message(1, 2, imu_cdr(0, 1, v, v).substr(0, 100));  // cut inside the covariances
  }
  const std::string e = error_of(path);
  EXPECT_NE(e.find("bad.db3"), std::string::npos) << e;
  EXPECT_NE(e.find("message id 2"), std::string::npos) << e;
  EXPECT_NE(e.find("CDR byte"), std::string::npos) << e;
}

// A .db3 cut short (a copy interrupted): SQLite finds pages missing; the error names the file.
TEST(RosBagDb3, ATruncatedBagIsRefusedNotReadShort) {
  TempDir dir;
  const std::string path = dir.file("full.db3");
  {
    Db3 bag(path);
    bag.topic(1, "/imu", "sensor_msgs/msg/Imu");
    const double v[3] = {0, 0, 0};
    for (int i = 0; i < 2000; ++i) bag.message(1, i, imu_cdr(0, static_cast<std::uint32_t>(i), v, v));
  }
  const std::string bytes = slurp(path);
  put_file(dir.file("cut.db3"), bytes.substr(0, bytes.size() / 2));
  const std::string e = error_of(dir.file("cut.db3"));
  EXPECT_NE(e.find("cut.db3"), std::string::npos) << e;
  EXPECT_NE(e.find("malformed"), std::string::npos) << e;
}

TEST(RosBagMcap, ANamedTopicThatIsNotThereListsTheImuTopics) {
  TempDir dir;
  const std::string path = dir.file("log.mcap");
  save_recording(path, rich_recording(5));
  const std::string e = error_of(path, "/camera");
  EXPECT_NE(e.find("'/camera'"), std::string::npos) << e;
  EXPECT_NE(e.find("/imu (sensor_msgs/msg/Imu, 5 messages)"), std::string::npos) << e;
}

// Damage: a flipped bit inside a chunk's compressed bytes, inside a record outside the chunks (the
// data section's CRC), and a file cut short — each named with the file, the byte and the record.
TEST(RosBagMcap, DamageIsReportedWithTheByteOffsetAndTheRecord) {
  TempDir dir;
  const std::string good = dir.file("good.mcap");
  {
    McapRecordingWriter w(good, mcap::Compression::None);
    w.append(rich_recording(20));
    w.commit();
  }
  const std::string bytes = slurp(good);
  // The first Chunk record: opcode 0x06 after the header and the schema/channel records.
  std::size_t chunk = 8;
  for (;;) {
    std::uint64_t len = 0;
    std::memcpy(&len, &bytes[chunk + 1], 8);
    if (bytes[chunk] == 0x06) break;
    chunk += 9 + len;
  }
  std::string flipped = bytes;
  flipped[chunk + 9 + 8 + 8 + 8 + 4 + 4 + 8 + 40] ^= 0x10;  // inside its first message's data
  put_file(dir.file("chunk.mcap"), flipped);
  std::string e = error_of(dir.file("chunk.mcap"));
  EXPECT_NE(e.find("chunk.mcap"), std::string::npos) << e;
  EXPECT_NE(e.find("Chunk record at byte " + std::to_string(chunk)), std::string::npos) << e;
  EXPECT_NE(e.find("bad CRC"), std::string::npos) << e;

  std::string schema = bytes;
  schema[8 + 27 + 9 + 100] ^= 0x01;  // inside the first Schema record's definition text
  put_file(dir.file("header.mcap"), schema);
  e = error_of(dir.file("header.mcap"));
  EXPECT_NE(e.find("bad data section CRC"), std::string::npos) << e;
  EXPECT_NE(e.find("Data End record at byte"), std::string::npos) << e;

  put_file(dir.file("cut.mcap"), bytes.substr(0, chunk + 100));
  e = error_of(dir.file("cut.mcap"));
  EXPECT_NE(e.find("cut.mcap"), std::string::npos) << e;
  EXPECT_NE(e.find("truncated: the Chunk record at byte " + std::to_string(chunk)), std::string::npos) << e;

  put_file(dir.file("nofooter.mcap"), bytes.substr(0, chunk));
  e = error_of(dir.file("nofooter.mcap"));
  EXPECT_NE(e.find("without a Footer record"), std::string::npos) << e;
}

}  // namespace
}  // namespace imulab::host
