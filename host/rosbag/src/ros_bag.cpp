#include "imulab/rosbag/ros_bag.hpp"

#include <sqlite3.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "imulab/io/output_file.hpp"
#include "imulab/rosbag/cdr.hpp"

namespace imulab::host {
namespace {

// ---------------------------------------------------------------------------------------------
// The messages: their ros2msg definitions (the message, then each type it uses after a line of 80
// '=' and "MSG: package/Type", as rosbag2 and Foxglove store them) and their CDR layouts.

constexpr std::string_view kImuType = "sensor_msgs/msg/Imu";
constexpr std::string_view kMagType = "sensor_msgs/msg/MagneticField";
constexpr std::string_view kTemperatureType = "sensor_msgs/msg/Temperature";
constexpr std::string_view kQuaternionType = "geometry_msgs/msg/QuaternionStamped";
constexpr std::string_view kPointType = "geometry_msgs/msg/PointStamped";
constexpr std::string_view kSampleInfoType = "imulab_msgs/msg/SampleInfo";
constexpr std::string_view kTruthOrientationTopic = "/truth/orientation";
constexpr std::string_view kTruthPositionTopic = "/truth/position";

std::string definition(std::string_view body, std::initializer_list<std::string_view> uses) {
  static const std::map<std::string_view, std::string_view> types{
      {"std_msgs/Header", "builtin_interfaces/Time stamp\nstring frame_id\n"},
      {"builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n"},
      {"geometry_msgs/Quaternion", "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"},
      {"geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"},
      {"geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n"},
  };
  std::string s(body);
  for (std::string_view u : uses) s += fmt::format("{:=<80}\nMSG: {}\n{}", "", u, types.at(u));
  return s;
}

std::string schema_text(std::string_view type) {
  if (type == kImuType)
    return definition(
        "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n"
        "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n"
        "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
        {"std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Quaternion", "geometry_msgs/Vector3"});
  if (type == kMagType)
    return definition(
        "std_msgs/Header header\ngeometry_msgs/Vector3 magnetic_field\nfloat64[9] "
        "magnetic_field_covariance\n",
        {"std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Vector3"});
  if (type == kTemperatureType)
    return definition("std_msgs/Header header\nfloat64 temperature\nfloat64 variance\n",
                      {"std_msgs/Header", "builtin_interfaces/Time"});
  if (type == kQuaternionType)
    return definition("std_msgs/Header header\ngeometry_msgs/Quaternion quaternion\n",
                      {"std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Quaternion"});
  if (type == kPointType)
    return definition("std_msgs/Header header\ngeometry_msgs/Point point\n",
                      {"std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Point"});
  // imulab's own: what a raw log carries per sample beyond the standard messages.
  return definition(
      "# The device's sample number and clock, the evaluation's movement flag and the log's extra columns\n"
      "# (named, in order, by the MCAP metadata record imulab.recording, key extra_columns).\n"
      "std_msgs/Header header\nuint32 sequence\nuint64 device_time_us\nuint8 movement\nfloat64[] extra\n",
      {"std_msgs/Header", "builtin_interfaces/Time"});
}

void put_header(cdr::Writer& w, std::int64_t stamp_ns, std::string_view frame_id) {
  // builtin_interfaces/Time: sec rounds down, 0 ≤ nanosec < 1e9.
  std::int64_t sec = stamp_ns / 1000000000;
  std::int64_t nsec = stamp_ns % 1000000000;
  if (nsec < 0) {
    nsec += 1000000000;
    --sec;
  }
  w.i32(static_cast<std::int32_t>(sec));
  w.u32(static_cast<std::uint32_t>(nsec));
  w.str(frame_id);
}

std::int64_t get_header(cdr::Reader& r) {
  const std::int64_t sec = r.i32();
  const std::int64_t nsec = r.u32();
  r.str();  // frame_id
  return sec * 1000000000 + nsec;
}

void put_vec(cdr::Writer& w, const Vec3d& v) {
  w.f64(v.x());
  w.f64(v.y());
  w.f64(v.z());
}

Vec3d get_vec(cdr::Reader& r) {
  const double x = r.f64();
  const double y = r.f64();
  return {x, y, r.f64()};
}

void put_cov(cdr::Writer& w, double first) {
  w.f64(first);
  for (int i = 1; i < 9; ++i) w.f64(0.0);
}

void skip_f64(cdr::Reader& r, int n) {
  for (int i = 0; i < n; ++i) r.f64();
}

std::int64_t stamp_of(std::int64_t origin_ns, double time_s) {
  if (!std::isfinite(time_s) || std::abs(time_s) > 9.2e9)
    throw std::invalid_argument(fmt::format("time {} s does not fit a ROS stamp", time_s));
  return origin_ns + std::llround(time_s * 1e9);
}

// MCAP's log time is unsigned: a stamp before the epoch is logged at 0 (its header keeps it).
std::uint64_t log_time_of(std::int64_t stamp_ns) {
  return static_cast<std::uint64_t>(std::max<std::int64_t>(stamp_ns, 0));
}

std::string quaternion_stamped(std::int64_t stamp_ns, const Quatd& q) {
  cdr::Writer w;
  put_header(w, stamp_ns, "enu");
  w.f64(q.x);
  w.f64(q.y);
  w.f64(q.z);
  w.f64(q.w);
  return w.bytes();
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kTeslaPerMicrotesla = 1e-6;

// ---------------------------------------------------------------------------------------------
// Reading: every message of a known type decoded by topic, then one Imu topic chosen and the
// others joined to it by stamp.

template <typename T>
struct Stamped {
  std::int64_t stamp_ns;
  T value;
};
struct ImuValue {
  Vec3d gyr, acc;
};
struct InfoValue {
  std::uint32_t sequence;
  std::uint64_t device_time_us;
  std::uint8_t movement;
  std::vector<double> extra;
};

struct TopicData {
  std::string type;
  std::uint64_t count = 0;
  std::vector<Stamped<ImuValue>> imu;
  std::vector<Stamped<Vec3d>> vec;      // MagneticField (T), PointStamped (m)
  std::vector<Stamped<double>> scalar;  // Temperature (°C)
  std::vector<Stamped<Quatd>> quat;     // QuaternionStamped
  std::vector<Stamped<InfoValue>> info;
};

class Collector {
 public:
  // Decodes one message; throws cdr::CdrError.
  void add(const std::string& topic, std::string_view type, std::string_view encoding,
           std::span<const std::uint8_t> data) {
    TopicData& t = topics_[topic];
    if (t.type.empty()) t.type = type;
    ++t.count;
    if (encoding != "cdr") return;  // not decodable here: counted as not read
    if (type == kImuType) {
      cdr::Reader r(data);
      const std::int64_t s = get_header(r);
      skip_f64(r, 4 + 9);
      const Vec3d gyr = get_vec(r);
      skip_f64(r, 9);
      const Vec3d acc = get_vec(r);
      skip_f64(r, 9);
      t.imu.push_back({s, {gyr, acc}});
    } else if (type == kMagType || type == kPointType) {
      cdr::Reader r(data);
      const std::int64_t s = get_header(r);
      t.vec.push_back({s, get_vec(r)});
    } else if (type == kTemperatureType) {
      cdr::Reader r(data);
      const std::int64_t s = get_header(r);
      t.scalar.push_back({s, r.f64()});
    } else if (type == kQuaternionType) {
      cdr::Reader r(data);
      const std::int64_t s = get_header(r);
      Quatd q;
      q.x = r.f64();
      q.y = r.f64();
      q.z = r.f64();
      q.w = r.f64();
      t.quat.push_back({s, q});
    } else if (type == kSampleInfoType) {
      cdr::Reader r(data);
      const std::int64_t s = get_header(r);
      InfoValue v{};
      v.sequence = r.u32();
      v.device_time_us = r.u64();
      v.movement = r.u8();
      v.extra = r.f64_sequence();
      t.info.push_back({s, std::move(v)});
    }
  }

  Recording build(const std::string& path, std::string_view format, std::string_view wanted_topic,
                  const std::vector<std::pair<std::string, mcap::KeyValues>>& records) const;

 private:
  std::map<std::string, TopicData> topics_;
};

std::string topic_list(const std::map<std::string, TopicData>& topics, std::optional<std::string_view> type) {
  std::string s;
  for (const auto& [name, t] : topics) {
    if (type && t.type != *type) continue;
    s += fmt::format("{}{} ({}, {} messages)", s.empty() ? "" : ", ", name, t.type, t.count);
  }
  return s.empty() ? "none" : s;
}

// The one topic of `type`, or the one named `preferred`; nullptr when there is none or several.
const TopicData* companion(const std::map<std::string, TopicData>& topics, std::string_view type,
                           const std::string& preferred, std::string* chosen) {
  const TopicData* found = nullptr;
  int n = 0;
  for (const auto& [name, t] : topics) {
    if (t.type != type) continue;
    if (name == preferred) {
      *chosen = name;
      return &t;
    }
    found = &t;
    *chosen = name;
    ++n;
  }
  return n == 1 ? found : nullptr;
}

// For each sample stamp, the index of the last message at or before it (hold) or of the one at it
// (exact), or npos.
template <typename T>
std::vector<std::size_t> join(const std::vector<std::int64_t>& stamps, const std::vector<Stamped<T>>& msgs,
                              bool exact) {
  std::vector<std::size_t> idx(stamps.size(), std::string::npos);
  std::vector<std::size_t> order(msgs.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return msgs[a].stamp_ns < msgs[b].stamp_ns; });
  for (std::size_t i = 0; i < stamps.size(); ++i) {
    // Stamps usually increase, so a search from the start each time is avoided only by sorting.
    const auto it = std::upper_bound(order.begin(), order.end(), stamps[i],
                                     [&](std::int64_t s, std::size_t k) { return s < msgs[k].stamp_ns; });
    if (it == order.begin()) continue;
    const std::size_t k = *(it - 1);
    if (!exact || msgs[k].stamp_ns == stamps[i]) idx[i] = k;
  }
  return idx;
}

const mcap::KeyValues* record_named(const std::vector<std::pair<std::string, mcap::KeyValues>>& records,
                                    std::string_view name) {
  for (const auto& [n, kv] : records)
    if (n == name) return &kv;
  return nullptr;
}

std::optional<std::string> value_of(const mcap::KeyValues* kv, std::string_view key) {
  if (kv == nullptr) return std::nullopt;
  for (const auto& [k, v] : *kv)
    if (k == key) return v;
  return std::nullopt;
}

Recording Collector::build(const std::string& path, std::string_view format, std::string_view wanted_topic,
                           const std::vector<std::pair<std::string, mcap::KeyValues>>& records) const {
  const InputError::Where where{path, 0, 0, "topic", std::string(wanted_topic)};
  std::string imu_topic;
  if (!wanted_topic.empty()) {
    const auto it = topics_.find(std::string(wanted_topic));
    if (it == topics_.end() || it->second.type != kImuType)
      throw InputError(where, fmt::format("no {} topic '{}' in the bag; its Imu topics: {}", kImuType,
                                          wanted_topic, topic_list(topics_, kImuType)));
    imu_topic = it->first;
  } else {
    int n = 0;
    for (const auto& [name, t] : topics_)
      if (t.type == kImuType) {
        imu_topic = name;
        ++n;
      }
    if (n == 0)
      throw InputError(
          where, fmt::format("no {} topic in the bag; its topics: {}", kImuType, topic_list(topics_, {})));
    if (n > 1)
      throw InputError(where, fmt::format("{} {} topics, choose one with --topic: {}", n, kImuType,
                                          topic_list(topics_, kImuType)));
  }
  const TopicData& imu = topics_.at(imu_topic);
  if (imu.imu.size() != imu.count)
    throw InputError(
        where, fmt::format("topic {}: {} of its {} messages are not CDR, which is the only encoding read",
                           imu_topic, imu.count - imu.imu.size(), imu.count));

  const auto* meta_record = record_named(records, "imulab.meta");
  const auto* rec_record = record_named(records, "imulab.recording");
  Recording rec;
  rec.source = path;
  if (meta_record != nullptr)
    for (const auto& [k, v] : *meta_record) rec.meta.set(k, v);

  std::vector<std::int64_t> stamps;
  stamps.reserve(imu.imu.size());
  for (const auto& m : imu.imu) stamps.push_back(m.stamp_ns);
  std::int64_t origin = stamps.empty() ? 0 : stamps.front();
  if (const auto o = value_of(rec_record, "time_origin_ns")) origin = std::stoll(*o);
  std::uint64_t backwards = 0;
  for (std::size_t i = 1; i < stamps.size(); ++i)
    if (stamps[i] < stamps[i - 1]) ++backwards;

  rec.samples.resize(stamps.size());
  for (std::size_t i = 0; i < stamps.size(); ++i) {
    auto& s = rec.samples[i];
    // A correctly rounded division: a time on the nanosecond grid comes back bit for bit.
    s.time_s = static_cast<double>(stamps[i] - origin) / 1e9;
    s.gyr_sensor_radps = imu.imu[i].value.gyr;
    s.acc_sensor_mps2 = imu.imu[i].value.acc;
  }
  std::uint64_t read = imu.count;

  std::string mag_topic, temp_topic, ignored;
  if (const TopicData* mag = companion(topics_, kMagType, imu_topic + "/mag", &mag_topic)) {
    // A reading goes with the first sample at or after its stamp, once (of two between samples, the
    // later): NaN on the others is the road's "no new reading with this sample", so a 20 Hz
    // magnetometer reaches a 9-D filter 20 times a second, not at the IMU's rate.
    const auto idx = join(stamps, mag->vec, false);
    rec.has_mag = true;
    for (std::size_t i = 0; i < idx.size(); ++i)
      if (idx[i] != std::string::npos && (i == 0 || idx[i] != idx[i - 1]))
        rec.samples[i].mag_sensor_uT = mag->vec[idx[i]].value / kTeslaPerMicrotesla;
    read += mag->count;
    rec.meta.set("bag_mag_topic", mag_topic);
  }
  if (const TopicData* temp = companion(topics_, kTemperatureType, imu_topic + "/temperature", &temp_topic)) {
    const auto idx = join(stamps, temp->scalar, false);
    rec.has_temperature = true;
    for (std::size_t i = 0; i < idx.size(); ++i)
      if (idx[i] != std::string::npos) rec.samples[i].temperature_c = temp->scalar[idx[i]].value;
    read += temp->count;
    rec.meta.set("bag_temperature_topic", temp_topic);
  }
  if (const auto it = topics_.find(std::string(kTruthOrientationTopic));
      it != topics_.end() && it->second.type == kQuaternionType) {
    const auto idx = join(stamps, it->second.quat, true);
    rec.truth_q_earth_sensor.assign(stamps.size(), Quatd{kNaN, kNaN, kNaN, kNaN});
    for (std::size_t i = 0; i < idx.size(); ++i)
      if (idx[i] != std::string::npos) rec.truth_q_earth_sensor[i] = it->second.quat[idx[i]].value;
    read += it->second.count;
  }
  if (const auto it = topics_.find(std::string(kTruthPositionTopic));
      it != topics_.end() && it->second.type == kPointType) {
    const auto idx = join(stamps, it->second.vec, true);
    rec.truth_pos_m.assign(stamps.size(), Vec3d::Constant(kNaN));
    for (std::size_t i = 0; i < idx.size(); ++i)
      if (idx[i] != std::string::npos) rec.truth_pos_m[i] = it->second.vec[idx[i]].value;
    read += it->second.count;
  }
  if (const TopicData* info = companion(topics_, kSampleInfoType, "/imulab/sample", &ignored)) {
    const auto idx = join(stamps, info->info, true);
    rec.has_sequence = value_of(rec_record, "has_sequence") == "1";
    rec.has_device_time = value_of(rec_record, "has_device_time") == "1";
    const bool movement = value_of(rec_record, "has_movement") == "1";
    std::vector<std::string> names;
    if (const auto e = value_of(rec_record, "extra_columns"); e && !e->empty()) {
      std::size_t a = 0;
      for (std::size_t b = e->find('\n');; b = e->find('\n', a)) {
        names.push_back(e->substr(a, b == std::string::npos ? std::string::npos : b - a));
        if (b == std::string::npos) break;
        a = b + 1;
      }
    }
    for (auto& n : names) rec.extra.push_back({std::move(n), std::vector<double>(stamps.size(), kNaN)});
    if (movement) rec.movement.assign(stamps.size(), 0);
    for (std::size_t i = 0; i < idx.size(); ++i) {
      if (idx[i] == std::string::npos) continue;
      const InfoValue& v = info->info[idx[i]].value;
      rec.samples[i].sequence = v.sequence;
      rec.samples[i].device_time_us = v.device_time_us;
      if (movement) rec.movement[i] = v.movement;
      if (v.extra.size() != rec.extra.size())
        throw InputError(where, fmt::format("sample {}: {} extra values, imulab.recording names {} columns",
                                            i, v.extra.size(), rec.extra.size()));
      for (std::size_t c = 0; c < v.extra.size(); ++c) rec.extra[c].values[i] = v.extra[c];
    }
    read += info->count;
  }

  std::uint64_t total = 0;
  for (const auto& [name, t] : topics_) total += t.count;
  rec.meta.set("bag_format", std::string(format));
  rec.meta.set("bag_topic", imu_topic);
  rec.meta.set("bag_topics", topic_list(topics_, {}));
  rec.meta.set("bag_messages_not_read", std::to_string(total - read));
  rec.meta.set("bag_time_backwards", std::to_string(backwards));
  rec.meta.set("ros_time_origin_ns", std::to_string(origin));
  return rec;
}

Recording read_mcap_bag(const std::string& path, std::string_view topic) {
  Collector c;
  const auto report = mcap::read(path, [&](const mcap::MessageView& m) {
    try {
      c.add(m.channel.topic, m.schema != nullptr ? std::string_view(m.schema->name) : std::string_view{},
            m.channel.message_encoding, m.data);
    } catch (const cdr::CdrError& e) {
      throw InputError({path, 0, 0, m.channel.topic, {}},
                       fmt::format("{} (topic {}): {}", mcap::describe(m), m.channel.topic, e.what()));
    }
  });
  return c.build(path, "mcap", topic, report.metadata);
}

// rosbag2's sqlite3 storage: tables topics(id, name, type, serialization_format, ...) and
// messages(id, topic_id, timestamp, data).
Recording read_sqlite_bag(const std::string& path, std::string_view topic) {
  sqlite3* raw = nullptr;
  const int rc = sqlite3_open_v2(path.c_str(), &raw, SQLITE_OPEN_READONLY, nullptr);
  const std::unique_ptr<sqlite3, decltype(&sqlite3_close)> db(raw, &sqlite3_close);
  auto fail = [&](const std::string& what) -> InputError {
    return InputError({path, 0, 0, {}, {}}, fmt::format("{}: {}", what, sqlite3_errmsg(db.get())));
  };
  if (rc != SQLITE_OK) throw fail("cannot open as SQLite");
  auto prepare = [&](const char* sql) {
    sqlite3_stmt* st = nullptr;
    if (sqlite3_prepare_v2(db.get(), sql, -1, &st, nullptr) != SQLITE_OK)
      throw fail(fmt::format("not a rosbag2 sqlite3 bag ({})", sql));
    return std::unique_ptr<sqlite3_stmt, decltype(&sqlite3_finalize)>(st, &sqlite3_finalize);
  };
  struct Topic {
    std::string name, type, encoding;
  };
  std::map<std::int64_t, Topic> topics;
  {
    auto st = prepare("SELECT id, name, type, serialization_format FROM topics");
    int r = 0;
    while ((r = sqlite3_step(st.get())) == SQLITE_ROW) {
      auto text = [&](int col) {
        const auto* p = sqlite3_column_text(st.get(), col);
        return p == nullptr ? std::string{}
                            : std::string(reinterpret_cast<const char*>(p));  // NOLINT(*-reinterpret-cast)
      };
      topics[sqlite3_column_int64(st.get(), 0)] = {text(1), text(2), text(3)};
    }
    if (r != SQLITE_DONE) throw fail("reading table topics");
  }
  Collector c;
  auto st = prepare("SELECT id, topic_id, data FROM messages ORDER BY timestamp, id");
  int r = 0;
  while ((r = sqlite3_step(st.get())) == SQLITE_ROW) {
    const std::int64_t id = sqlite3_column_int64(st.get(), 0);
    const std::int64_t topic_id = sqlite3_column_int64(st.get(), 1);
    const auto it = topics.find(topic_id);
    if (it == topics.end())
      throw InputError({path, 0, 0, "messages.topic_id", std::to_string(topic_id)},
                       fmt::format("message id {}: topic_id {} is not in table topics", id, topic_id));
    const auto* blob = static_cast<const std::uint8_t*>(sqlite3_column_blob(st.get(), 2));
    const auto n = static_cast<std::size_t>(sqlite3_column_bytes(st.get(), 2));
    try {
      c.add(it->second.name, it->second.type, it->second.encoding, std::span(blob, n));
    } catch (const cdr::CdrError& e) {
      throw InputError({path, 0, 0, it->second.name, {}},
                       fmt::format("message id {} (topic {}): {}", id, it->second.name, e.what()));
    }
  }
  if (r != SQLITE_DONE) throw fail("reading table messages");
  return c.build(path, "ros2-sqlite3", topic, {});
}

}  // namespace

bool is_sqlite_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::array<char, 16> sig{};
  return f.read(sig.data(), sig.size()) && std::memcmp(sig.data(), "SQLite format 3\0", 16) == 0;
}

Recording read_ros_bag(const std::string& path, std::string_view topic) {
  if (mcap::is_mcap_file(path)) return read_mcap_bag(path, topic);
  if (is_sqlite_file(path)) return read_sqlite_bag(path, topic);
  throw InputError({path, 0, 0, {}, {}}, "neither an MCAP file nor a rosbag2 sqlite3 (.db3) bag");
}

// ---------------------------------------------------------------------------------------------
// McapRecordingWriter

struct McapRecordingWriter::Impl {
  Impl(const std::string& path, mcap::Compression c)
      : file(path), writer([this](std::string_view b) { file.write(b); }, c) {}
  OutputFile file;
  mcap::Writer writer;
  bool started = false;
  Metadata first_meta;
  bool has_sequence = false, has_device_time = false, has_temperature = false, has_movement = false;
  bool has_mag = false, has_truth = false, has_pos = false;
  std::vector<std::string> extra;
  std::int64_t origin = 0;
  std::uint16_t imu = 0, mag = 0, temp = 0, truth = 0, pos = 0, info = 0;

  std::uint16_t channel(std::string_view type, std::string topic) {
    const auto schema = writer.add_schema(std::string(type), "ros2msg", schema_text(type));
    return writer.add_channel(schema, std::move(topic), "cdr");
  }
  void start(const Recording& r) {
    first_meta = r.meta;
    has_sequence = r.has_sequence;
    has_device_time = r.has_device_time;
    has_temperature = r.has_temperature;
    has_movement = !r.movement.empty();
    has_mag = r.has_mag;
    has_truth = r.has_truth();
    has_pos = !r.truth_pos_m.empty();
    for (const auto& e : r.extra) extra.push_back(e.name);
    if (const auto o = r.meta.get("ros_time_origin_ns")) origin = std::stoll(*o);
    imu = channel(kImuType, "/imu");
    if (has_mag) mag = channel(kMagType, "/imu/mag");
    if (has_temperature) temp = channel(kTemperatureType, "/imu/temperature");
    if (has_truth) truth = channel(kQuaternionType, std::string(kTruthOrientationTopic));
    if (has_pos) pos = channel(kPointType, std::string(kTruthPositionTopic));
    if (has_sequence || has_device_time || has_movement || !extra.empty())
      info = channel(kSampleInfoType, "/imulab/sample");
    started = true;
  }
  void check_same(const Recording& r) const {
    bool same = r.has_sequence == has_sequence && r.has_device_time == has_device_time &&
                r.has_temperature == has_temperature && r.movement.empty() != has_movement &&
                r.has_mag == has_mag && r.has_truth() == has_truth && r.truth_pos_m.empty() != has_pos &&
                r.extra.size() == extra.size();
    for (std::size_t i = 0; same && i < extra.size(); ++i) same = r.extra[i].name == extra[i];
    if (!same) throw std::invalid_argument("MCAP writer: a chunk with other columns than the first");
  }
};

McapRecordingWriter::McapRecordingWriter(const std::string& path, mcap::Compression compression)
    : impl_(std::make_unique<Impl>(path, compression)) {}

McapRecordingWriter::~McapRecordingWriter() = default;

void McapRecordingWriter::append(const Recording& chunk) {
  Impl& m = *impl_;
  if (!m.started)
    m.start(chunk);
  else
    m.check_same(chunk);
  constexpr std::string_view frame = "imu";
  for (std::size_t i = 0; i < chunk.size(); ++i) {
    const auto& s = chunk.samples[i];
    const std::int64_t stamp = stamp_of(m.origin, s.time_s);
    const auto log_time = log_time_of(stamp);
    {
      cdr::Writer w;
      put_header(w, stamp, frame);
      w.f64(0.0);  // orientation: none (its covariance[0] = -1 says so)
      w.f64(0.0);
      w.f64(0.0);
      w.f64(1.0);
      put_cov(w, -1.0);
      put_vec(w, s.gyr_sensor_radps);
      put_cov(w, 0.0);  // all zero: covariance unknown
      put_vec(w, s.acc_sensor_mps2);
      put_cov(w, 0.0);
      m.writer.message(m.imu, log_time, w.bytes());
    }
    if (m.has_mag && s.has_mag()) {  // a magnetometer slower than the IMU: a message per reading
      cdr::Writer w;
      put_header(w, stamp, frame);
      put_vec(w, s.mag_sensor_uT * kTeslaPerMicrotesla);
      put_cov(w, 0.0);
      m.writer.message(m.mag, log_time, w.bytes());
    }
    if (m.has_temperature) {
      cdr::Writer w;
      put_header(w, stamp, frame);
      w.f64(s.temperature_c);
      w.f64(0.0);
      m.writer.message(m.temp, log_time, w.bytes());
    }
    if (m.has_truth)
      m.writer.message(m.truth, log_time, quaternion_stamped(stamp, chunk.truth_q_earth_sensor[i]));
    if (m.has_pos) {
      cdr::Writer w;
      put_header(w, stamp, "enu");
      put_vec(w, chunk.truth_pos_m[i]);
      m.writer.message(m.pos, log_time, w.bytes());
    }
    if (m.info != 0) {
      cdr::Writer w;
      put_header(w, stamp, frame);
      w.u32(s.sequence);
      w.u64(s.device_time_us);
      w.u8(m.has_movement ? chunk.movement[i] : 0);
      std::vector<double> extra(chunk.extra.size());
      for (std::size_t c = 0; c < extra.size(); ++c) extra[c] = chunk.extra[c].values[i];
      w.f64_sequence(extra);
      m.writer.message(m.info, log_time, w.bytes());
    }
  }
  rows_ += chunk.size();
}

void McapRecordingWriter::commit(const Metadata* final_meta) {
  Impl& m = *impl_;
  if (!m.started) m.start(Recording{});
  const Metadata& meta = final_meta != nullptr ? *final_meta : m.first_meta;
  m.writer.add_metadata("imulab.meta", meta.entries());
  std::string names;
  for (const auto& n : m.extra) names += (names.empty() ? "" : "\n") + n;
  m.writer.add_metadata("imulab.recording", {{"time_origin_ns", std::to_string(m.origin)},
                                             {"has_sequence", m.has_sequence ? "1" : "0"},
                                             {"has_device_time", m.has_device_time ? "1" : "0"},
                                             {"has_movement", m.has_movement ? "1" : "0"},
                                             {"extra_columns", names}});
  m.writer.finish();
  m.file.commit();
}

// ---------------------------------------------------------------------------------------------
// McapOrientationWriter

struct McapOrientationWriter::Impl {
  Impl(const std::string& path, std::int64_t origin_ns, std::string topic, mcap::Compression c)
      : file(path), writer([this](std::string_view b) { file.write(b); }, c), origin(origin_ns) {
    const auto schema =
        writer.add_schema(std::string(kQuaternionType), "ros2msg", schema_text(kQuaternionType));
    channel = writer.add_channel(schema, std::move(topic), "cdr");
  }
  OutputFile file;
  mcap::Writer writer;
  std::int64_t origin;
  std::uint16_t channel = 0;
};

McapOrientationWriter::McapOrientationWriter(const std::string& path, std::int64_t time_origin_ns,
                                             std::string topic, mcap::Compression compression)
    : impl_(std::make_unique<Impl>(path, time_origin_ns, std::move(topic), compression)) {}

McapOrientationWriter::~McapOrientationWriter() = default;

void McapOrientationWriter::add(double time_s, const Quatd& q) {
  const std::int64_t stamp = stamp_of(impl_->origin, time_s);
  impl_->writer.message(impl_->channel, log_time_of(stamp), quaternion_stamped(stamp, q));
}

void McapOrientationWriter::commit() {
  impl_->writer.finish();
  impl_->file.commit();
}

}  // namespace imulab::host
