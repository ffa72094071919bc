// Raw-log CSV: round trips, foreign headers and units, errors with their place, and the streaming
// writer's crash guarantee. Expected values come from the definitions (1 g = 9.80665 m/s², 90 °/s =
// π/2 rad/s, MPU6050 datasheet sensitivities), not from the code under test.
#include "imulab/io/csv_log.hpp"

#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <bit>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "imulab/io/csv_number.hpp"

namespace fs = std::filesystem;
using imulab::ImuSampled;
using imulab::host::CsvColumnMapping;
using imulab::host::CsvField;
using imulab::host::CsvLogWriter;
using imulab::host::CsvReadOptions;
using imulab::host::CsvRecordingWriter;
using imulab::host::InputError;
using imulab::host::Metadata;
using imulab::host::parse_column_mapping;
using imulab::host::read_csv;
using imulab::host::read_csv_text;
using imulab::host::Recording;
using imulab::host::write_csv;

namespace {

constexpr double kG = 9.80665;  // m/s² per g, CGPM 1901
constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

class TempDir {
 public:
  TempDir() {
    path_ = fs::temp_directory_path() /
            ("imulab_csv_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter_++));
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  static inline int counter_ = 0;
  fs::path path_;
};

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

bool same_bits(double a, double b) {
  if (std::isnan(a) && std::isnan(b)) return true;
  return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}

#define EXPECT_SAME_BITS(a, b) \
  EXPECT_TRUE(same_bits((a), (b))) << #a << " = " << (a) << " vs " << #b << " = " << (b)

// Doubles that stress shortest round-trip formatting and parsing: random bit patterns, subnormals,
// the extremes, integers, short decimals.
double tricky_double(std::mt19937_64& rng, std::size_t i) {
  static const double special[] = {0.0,
                                   -0.0,
                                   std::numeric_limits<double>::min(),
                                   std::numeric_limits<double>::denorm_min(),
                                   -std::numeric_limits<double>::denorm_min(),
                                   std::numeric_limits<double>::max(),
                                   std::numeric_limits<double>::lowest(),
                                   std::numeric_limits<double>::epsilon(),
                                   1e-310,
                                   2.2250738585072009e-308,
                                   9.80665,
                                   0.1,
                                   1e23,
                                   5e-324,
                                   123456789012345678.0,
                                   9007199254740993.0};
  switch (i % 5) {
    case 0:
      return special[(i / 5) % std::size(special)];
    case 1: {  // any finite bit pattern
      for (;;) {
        const double d = std::bit_cast<double>(rng());
        if (std::isfinite(d)) return d;
      }
    }
    case 2:
      return std::bit_cast<double>(rng() & 0x000FFFFFFFFFFFFFULL);  // subnormal
    case 3:
      return std::uniform_real_distribution<double>(-20.0, 20.0)(rng);
    default:
      return static_cast<double>(static_cast<std::int64_t>(rng() % 2000001) - 1000000) / 1000.0;
  }
}

Recording random_recording(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Recording r;
  r.meta.set("sensor", "MPU6050");
  r.meta.set("sample_rate_hz", "1000");
  r.meta.set("note", "values: with spaces, commas and colons");
  r.has_sequence = r.has_device_time = r.has_temperature = r.has_mag = true;
  r.samples.resize(n);
  r.truth_q_earth_sensor.resize(n);
  r.truth_pos_m.resize(n);
  r.movement.resize(n);
  r.extra = {{"wall_s", std::vector<double>(n)}, {"raw word", std::vector<double>(n)}};
  std::size_t k = 0;
  for (std::size_t i = 0; i < n; ++i) {
    auto& s = r.samples[i];
    s.time_s = tricky_double(rng, k++);
    s.sequence = static_cast<std::uint32_t>(rng());
    s.device_time_us = rng();
    for (int a = 0; a < 3; ++a) {
      s.acc_sensor_mps2[a] = tricky_double(rng, k++);
      s.gyr_sensor_radps[a] = tricky_double(rng, k++);
      s.mag_sensor_uT[a] = tricky_double(rng, k++);
      r.truth_pos_m[i][a] = i % 7 == 3 ? kNaN : tricky_double(rng, k++);
    }
    s.temperature_c = tricky_double(rng, k++);
    r.truth_q_earth_sensor[i] = i % 5 == 2 ? imulab::Quatd{kNaN, kNaN, kNaN, kNaN}
                                           : imulab::Quatd{tricky_double(rng, k++), tricky_double(rng, k++),
                                                           tricky_double(rng, k++), tricky_double(rng, k++)};
    r.movement[i] = static_cast<std::uint8_t>(rng() & 1U);
    r.extra[0].values[i] = tricky_double(rng, k++);
    r.extra[1].values[i] = i % 3 == 0 ? kNaN : static_cast<double>(rng() % 65536) - 32768.0;
  }
  return r;
}

void expect_same_recording(const Recording& a, const Recording& b) {
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.has_sequence, b.has_sequence);
  EXPECT_EQ(a.has_device_time, b.has_device_time);
  EXPECT_EQ(a.has_temperature, b.has_temperature);
  ASSERT_EQ(a.has_mag, b.has_mag);
  ASSERT_EQ(a.truth_q_earth_sensor.size(), b.truth_q_earth_sensor.size());
  ASSERT_EQ(a.truth_pos_m.size(), b.truth_pos_m.size());
  ASSERT_EQ(a.movement.size(), b.movement.size());
  ASSERT_EQ(a.extra.size(), b.extra.size());
  std::size_t bad = 0;
  for (std::size_t i = 0; i < a.size() && bad < 10; ++i) {
    const auto& x = a.samples[i];
    const auto& y = b.samples[i];
    bool ok =
        same_bits(x.time_s, y.time_s) && (!a.has_temperature || same_bits(x.temperature_c, y.temperature_c));
    ok = ok && (!a.has_sequence || x.sequence == y.sequence) &&
         (!a.has_device_time || x.device_time_us == y.device_time_us);
    for (int k = 0; k < 3; ++k) {
      ok = ok && same_bits(x.acc_sensor_mps2[k], y.acc_sensor_mps2[k]) &&
           same_bits(x.gyr_sensor_radps[k], y.gyr_sensor_radps[k]);
      ok = ok && same_bits(x.mag_sensor_uT[k], y.mag_sensor_uT[k]);
      if (!a.truth_pos_m.empty()) ok = ok && same_bits(a.truth_pos_m[i][k], b.truth_pos_m[i][k]);
    }
    if (!a.truth_q_earth_sensor.empty()) {
      const auto& p = a.truth_q_earth_sensor[i];
      const auto& q = b.truth_q_earth_sensor[i];
      ok = ok && same_bits(p.w, q.w) && same_bits(p.x, q.x) && same_bits(p.y, q.y) && same_bits(p.z, q.z);
    }
    if (!a.movement.empty()) ok = ok && a.movement[i] == b.movement[i];
    for (std::size_t e = 0; e < a.extra.size(); ++e)
      ok = ok && same_bits(a.extra[e].values[i], b.extra[e].values[i]);
    if (!ok) {
      ADD_FAILURE() << "row " << i << " differs";
      ++bad;
    }
  }
  for (std::size_t e = 0; e < a.extra.size(); ++e) EXPECT_EQ(a.extra[e].name, b.extra[e].name);
}

// The slow, obvious reader the fast one is compared with: imulab raw logs only, ',' only,
// std::getline + std::from_chars (libstdc++'s, not the reader's own number parser).
Recording reference_read(const std::string& text) {
  Recording r;
  std::istringstream in(text);
  std::string line;
  std::vector<std::string> header;
  auto split = [](const std::string& l) {
    std::vector<std::string> out;
    std::string cur;
    for (char c : l) {
      if (c == ',') {
        out.push_back(cur);
        cur.clear();
      } else {
        cur += c;
      }
    }
    out.push_back(cur);
    return out;
  };
  auto num = [](const std::string& f) {
    if (f.empty()) return kNaN;
    double v = 0;
    const auto [p, ec] = std::from_chars(f.data(), f.data() + f.size(), v);
    if (ec != std::errc{} || p != f.data() + f.size()) throw std::runtime_error("reference: bad number " + f);
    return v;
  };
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    if (line[0] == '#') {
      if (header.empty()) {
        const auto colon = line.find(':');
        if (colon != std::string::npos) r.meta.set(line.substr(2, colon - 2), line.substr(colon + 2));
      }
      continue;
    }
    if (header.empty()) {
      header = split(line);
      for (const auto& h : header) {
        if (h == "seq") r.has_sequence = true;
        if (h == "device_time_us") r.has_device_time = true;
        if (h == "temp_c") r.has_temperature = true;
        if (h != "time_s" && h != "seq" && h != "device_time_us" && h != "temp_c" &&
            h.rfind("acc_", 0) != 0 && h.rfind("gyr_", 0) != 0 && h.rfind("mag_", 0) != 0 &&
            h.rfind("true_", 0) != 0 && h != "movement")
          r.extra.push_back({h, {}});
      }
      continue;
    }
    const auto f = split(line);
    if (f.size() != header.size()) throw std::runtime_error("reference: row length");
    ImuSampled s;
    Eigen::Vector3d mag, pos;
    imulab::Quatd q;
    bool has_mag = false, has_q = false, has_pos = false, has_mov = false;
    std::uint8_t mov = 0;
    std::size_t e = 0;
    for (std::size_t c = 0; c < f.size(); ++c) {
      const std::string& h = header[c];
      if (h == "time_s")
        s.time_s = num(f[c]);
      else if (h == "seq")
        s.sequence = static_cast<std::uint32_t>(std::stoul(f[c]));
      else if (h == "device_time_us")
        s.device_time_us = std::stoull(f[c]);
      else if (h == "acc_x_mps2")
        s.acc_sensor_mps2.x() = num(f[c]);
      else if (h == "acc_y_mps2")
        s.acc_sensor_mps2.y() = num(f[c]);
      else if (h == "acc_z_mps2")
        s.acc_sensor_mps2.z() = num(f[c]);
      else if (h == "gyr_x_radps")
        s.gyr_sensor_radps.x() = num(f[c]);
      else if (h == "gyr_y_radps")
        s.gyr_sensor_radps.y() = num(f[c]);
      else if (h == "gyr_z_radps")
        s.gyr_sensor_radps.z() = num(f[c]);
      else if (h == "temp_c")
        s.temperature_c = num(f[c]);
      else if (h.rfind("mag_", 0) == 0)
        has_mag = true, mag[h[4] - 'x'] = num(f[c]);
      else if (h == "true_qw")
        has_q = true, q.w = num(f[c]);
      else if (h == "true_qx")
        q.x = num(f[c]);
      else if (h == "true_qy")
        q.y = num(f[c]);
      else if (h == "true_qz")
        q.z = num(f[c]);
      else if (h.rfind("true_pos_", 0) == 0)
        has_pos = true, pos[h[9] - 'x'] = num(f[c]);
      else if (h == "movement")
        has_mov = true, mov = static_cast<std::uint8_t>(std::stoi(f[c]));
      else
        r.extra[e++].values.push_back(num(f[c]));
    }
    if (has_mag) s.mag_sensor_uT = mag;
    r.has_mag = has_mag;
    r.samples.push_back(s);
    if (has_q) r.truth_q_earth_sensor.push_back(q);
    if (has_pos) r.truth_pos_m.push_back(pos);
    if (has_mov) r.movement.push_back(mov);
  }
  return r;
}

// Runs `fn`, which must throw InputError; returns its message.
template <typename Fn>
std::string input_error(Fn fn) {
  try {
    fn();
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError";
  return {};
}

Recording read_text(const std::string& text, const CsvReadOptions& o = {}) {
  return read_csv_text(text, "t.csv", o);
}

const std::string kRawHeader =
    "time_s,seq,device_time_us,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_radps,gyr_y_radps,gyr_z_radps,temp_c\n";

}  // namespace

// ----------------------------------------------------------------------------------------------
// Numbers

TEST(CsvNumber, FastParserMatchesFromCharsBitForBit) {
  std::mt19937_64 rng(7);
  std::vector<std::string> texts = {"0",
                                    "-0",
                                    "1",
                                    "0.1",
                                    "9.80665",
                                    "1e23",
                                    "8.98846567431158e307",
                                    "5e-324",
                                    "2.2250738585072014e-308",
                                    "2.2250738585072011e-308",
                                    "1.7976931348623157e308",
                                    "0.30000000000000004",
                                    "123456789012345678",
                                    "1234567890123456789",
                                    "12345678901234567890",
                                    "9007199254740993",
                                    "1.",
                                    ".5",
                                    "-.5e-3",
                                    "1e",
                                    "1e+",
                                    "00000000000000000000000001.5",
                                    "0.000000000000000000000000000001234",
                                    "4.35E+02",
                                    "nan",
                                    "inf",
                                    "-infinity",
                                    "1e400",
                                    "1e-400",
                                    "-",
                                    "+1",
                                    "",
                                    "0.0002664624812205083",
                                    "-2.664624812205083e-05",
                                    "7.000000000000000444"};
  char buf[64];
  for (int i = 0; i < 200000; ++i) {  // shortest forms of random doubles, and 1-19 digit decimals
    double d = 0;
    if (i % 2 == 0) {
      do d = std::bit_cast<double>(rng());
      while (!std::isfinite(d));
    } else {
      const auto digits = 1 + static_cast<int>(rng() % 19);
      std::uint64_t m = rng() % 10000000000000000000ULL;
      std::string s = std::to_string(m).substr(0, static_cast<std::size_t>(digits));
      const auto point = rng() % (s.size() + 1);
      s.insert(point, ".");
      texts.push_back((rng() & 1U ? "-" : "") + s +
                      (rng() % 4 == 0 ? "e" + std::to_string(int(rng() % 60) - 30) : ""));
      continue;
    }
    const auto r = std::to_chars(buf, buf + sizeof buf, d);
    texts.emplace_back(buf, r.ptr);
  }
  // Decimals exactly halfway between two doubles, where rounding must go to the even one (IEEE 754
  // roundTiesToEven): an odd 54-bit integer x is halfway at every scale, written as x / 2^e (e <= 4:
  // e exact decimal places) or x * 10^j, all within 19 significant digits.
  for (int i = 0; i < 30000; ++i) {
    const std::uint64_t x = (rng() >> 10U) | (std::uint64_t{1} << 53U) | 1U;
    const auto e = static_cast<unsigned>(rng() % 5);
    std::string s = std::to_string(x >> e);
    if (e > 0) {
      const std::uint64_t frac = (x & ((std::uint64_t{1} << e) - 1U)) * 10000U >> e;  // e digits of 4
      s += "." + std::to_string(10000U + frac).substr(1, e);
    }
    texts.push_back(i % 2 == 0 ? s : std::to_string(x) + "e" + std::to_string(rng() % 4));
  }
  std::size_t mismatches = 0;
  for (const auto& t : texts) {
    double a = -1.0, b = -1.0;
    const auto ra = imulab::host::csv_detail::parse_double(t.data(), t.data() + t.size(), a);
    const auto rb = std::from_chars(t.data(), t.data() + t.size(), b);
    const bool same = ra.ec == rb.ec && ra.ptr == rb.ptr && (rb.ec != std::errc{} || same_bits(a, b));
    if (!same && ++mismatches < 10) ADD_FAILURE() << "'" << t << "': " << a << " vs from_chars " << b;
  }
  EXPECT_EQ(mismatches, 0U);
}

// ----------------------------------------------------------------------------------------------
// Round trips and the fast path against the reference

TEST(CsvLog, RoundTripIsBitExact) {
  TempDir dir;
  const Recording r = random_recording(3000, 42);
  write_csv(dir.file("a.csv"), r);
  const Recording back = read_csv(dir.file("a.csv"));
  expect_same_recording(r, back);
  EXPECT_EQ(back.meta.get("format"), "imulab-raw-log");
  EXPECT_EQ(back.meta.get("format_version"), "1");
  EXPECT_EQ(back.meta.entries()[0].first, "format");
  EXPECT_EQ(back.meta.entries()[1].first, "format_version");
  EXPECT_EQ(back.meta.get("sensor"), "MPU6050");
  EXPECT_EQ(back.meta.get("note"), "values: with spaces, commas and colons");
  EXPECT_EQ(back.source, dir.file("a.csv"));
  // Truth dropouts are empty fields.
  const std::string text = slurp(dir.file("a.csv"));
  EXPECT_NE(text.find(",,,,"), std::string::npos);
  EXPECT_NE(
      text.find(
          "true_qw,true_qx,true_qy,true_qz,true_pos_x_m,true_pos_y_m,true_pos_z_m,movement,wall_s,raw word"),
      std::string::npos);
}

// Rows [lo, hi) of `r`, every column kept; metadata only on the first.
Recording rows_of(const Recording& r, std::size_t lo, std::size_t hi) {
  Recording c;
  if (lo == 0) c.meta = r.meta;
  c.has_sequence = r.has_sequence;
  c.has_device_time = r.has_device_time;
  c.has_temperature = r.has_temperature;
  c.has_mag = r.has_mag;
  const auto part = [&](const auto& v) {
    return std::vector(v.begin() + std::ptrdiff_t(lo), v.begin() + std::ptrdiff_t(hi));
  };
  c.samples = part(r.samples);
  if (!r.truth_q_earth_sensor.empty()) c.truth_q_earth_sensor = part(r.truth_q_earth_sensor);
  if (!r.truth_pos_m.empty()) c.truth_pos_m = part(r.truth_pos_m);
  if (!r.movement.empty()) c.movement = part(r.movement);
  for (const auto& e : r.extra) c.extra.push_back({e.name, part(e.values)});
  return c;
}

TEST(CsvLog, ChunkedWritingEqualsTheWholeAndTakesTheFinalMetadata) {
  TempDir dir;
  const Recording r = random_recording(3000, 7);
  write_csv(dir.file("whole.csv"), r);
  {
    // A first chunk without rows (an empty block of a reader) tells the metadata, not the columns.
    Recording empty = rows_of(r, 0, 0);
    empty.truth_q_earth_sensor.clear();
    CsvRecordingWriter w(dir.file("chunks.csv"));
    w.append(empty);
    w.append(rows_of(r, 0, 1000));
    w.append(rows_of(r, 1000, 1000));
    w.append(rows_of(r, 1000, 3000));
    EXPECT_FALSE(std::filesystem::exists(dir.file("chunks.csv")));  // only at commit
    w.commit(&r.meta);
    EXPECT_EQ(w.rows(), 3000U);
  }
  EXPECT_EQ(slurp(dir.file("chunks.csv")), slurp(dir.file("whole.csv")));

  // Counters known only at the end go into the header; the rows follow it unchanged.
  Metadata final_meta = r.meta;
  final_meta.set("rows_counted", "3000");
  {
    CsvRecordingWriter w(dir.file("counted.csv"));
    w.append(rows_of(r, 0, 2000));
    w.append(rows_of(r, 2000, 3000));
    w.commit(&final_meta);
  }
  const Recording back = read_csv(dir.file("counted.csv"));
  EXPECT_EQ(back.meta.get("rows_counted"), "3000");
  expect_same_recording(r, back);

  // A chunk with other columns is a caller's error; nothing appears at the target.
  {
    CsvRecordingWriter w(dir.file("mixed.csv"));
    w.append(rows_of(r, 0, 10));
    Recording other = rows_of(r, 10, 20);
    other.movement.clear();
    EXPECT_THROW(w.append(other), std::logic_error);
  }
  EXPECT_FALSE(std::filesystem::exists(dir.file("mixed.csv")));
}

TEST(CsvLog, MinimalRecordingRoundTripsWithoutOptionalColumns) {
  TempDir dir;
  Recording r;
  for (int i = 0; i < 10; ++i) {
    ImuSampled s;
    s.time_s = i * 0.01;
    s.acc_sensor_mps2 = {0.0, 0.0, kG};
    s.gyr_sensor_radps = {0.1 * i, 0.0, -0.0};
    r.samples.push_back(s);
  }
  write_csv(dir.file("m.csv"), r);
  const std::string text = slurp(dir.file("m.csv"));
  EXPECT_NE(text.find("\ntime_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_radps,gyr_y_radps,gyr_z_radps\n"),
            std::string::npos);
  const Recording back = read_csv(dir.file("m.csv"));
  EXPECT_FALSE(back.has_sequence || back.has_device_time || back.has_temperature);
  EXPECT_TRUE(std::isnan(back.samples[0].temperature_c));
  expect_same_recording(r, back);
}

TEST(CsvLog, FastPathMatchesReferenceOnAnyThreadCount) {
  TempDir dir;
  const Recording r = random_recording(20000, 3);
  write_csv(dir.file("r.csv"), r);
  const std::string text = slurp(dir.file("r.csv"));
  const Recording ref = reference_read(text);
  for (unsigned threads : {1U, 2U, 3U, 7U, 0U}) {
    SCOPED_TRACE(threads);
    CsvReadOptions o;
    o.threads = threads;
    expect_same_recording(ref, read_text(text, o));
  }
}

TEST(CsvLog, FastPathMatchesReferenceOnEdgeCases) {
  // Blank lines, comments between rows, CRLF, no final newline: same numbers as the reference.
  const std::string text =
      "# format: imulab-raw-log\r\n# format_version: 1\r\n#free comment\r\n\r\n" + std::string("time_s,") +
      "acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_radps,gyr_y_radps,gyr_z_radps,temp_c,extra_1\r\n"
      "0,1e-3,-2.5E+1,9.80665,0,-0,5e-324,21.5,\r\n"
      "\r\n"
      "# a comment row\r\n"
      "0.001,0.1,0.2,0.30000000000000004,1.7976931348623157e308,-2.2250738585072014e-308,1,22,7\r\n"
      "\n"
      "0.002,1,2,3,4,5,6,23,-1e-300";
  const Recording ref = reference_read(text);
  ASSERT_EQ(ref.size(), 3U);
  for (unsigned threads : {1U, 2U, 5U}) {
    CsvReadOptions o;
    o.threads = threads;
    const Recording got = read_text(text, o);
    expect_same_recording(ref, got);
    EXPECT_FALSE(got.meta.get("csv_dropped_partial_rows").has_value());
    EXPECT_TRUE(std::isnan(got.extra[0].values[0]));
  }
}

// ----------------------------------------------------------------------------------------------
// Other people's CSVs

TEST(CsvLog, ForeignHeaderWithUnitsInParentheses) {
  const std::string text =
      "Time (s),Accelerometer X (g),Accelerometer Y (g),Accelerometer Z (g),Gyroscope X (deg/s),"
      "Gyroscope Y (°/s),Gyroscope Z (rad/s),Temperature (°C)\n"
      "0.5,0,-0.5,1,90,-180,1.5,25.25\n";
  const Recording r = read_text(text);
  ASSERT_EQ(r.size(), 1U);
  const auto& s = r.samples[0];
  EXPECT_DOUBLE_EQ(s.time_s, 0.5);
  EXPECT_NEAR(s.acc_sensor_mps2.x(), 0.0, 1e-15);
  EXPECT_NEAR(s.acc_sensor_mps2.y(), -0.5 * kG, 1e-12);
  EXPECT_NEAR(s.acc_sensor_mps2.z(), kG, 1e-12);
  EXPECT_NEAR(s.gyr_sensor_radps.x(), std::numbers::pi / 2, 1e-12);
  EXPECT_NEAR(s.gyr_sensor_radps.y(), -std::numbers::pi, 1e-12);
  EXPECT_NEAR(s.gyr_sensor_radps.z(), 1.5, 1e-15);
  EXPECT_TRUE(r.has_temperature);
  EXPECT_NEAR(s.temperature_c, 25.25, 1e-12);
  EXPECT_TRUE(r.extra.empty());
}

TEST(CsvLog, ForeignTabSeparatedQuotedNamesCrlfAndMillis) {
  const std::string text =
      "\"millis\"\t\"Accel X (m/s²)\"\t\"Accel Y (m/s^2)\"\t\"Accel Z (m/s2)\"\t\"Gyro X (dps)\"\t\"Gyro Y "
      "(dps)\"\t"
      "\"Gyro Z (dps)\"\t\"label\"\r\n"
      "1000\t0.1\t0.2\t9.8\t-45\t0\t360\tstill\r\n"
      "1010\t0.1\t0.2\t9.8\t-45\t0\t360\tstill\r\n";
  const Recording r = read_text(text);
  ASSERT_EQ(r.size(), 2U);
  EXPECT_NEAR(r.samples[0].time_s, 1.0, 1e-12);
  EXPECT_NEAR(r.samples[1].time_s, 1.010, 1e-12);
  EXPECT_NEAR(r.samples[1].acc_sensor_mps2.z(), 9.8, 1e-12);
  EXPECT_NEAR(r.samples[1].gyr_sensor_radps.x(), -std::numbers::pi / 4, 1e-12);
  EXPECT_NEAR(r.samples[1].gyr_sensor_radps.z(), 2 * std::numbers::pi, 1e-12);
  EXPECT_TRUE(r.extra.empty());  // the text column is skipped, and said so
  EXPECT_EQ(r.meta.get("csv_skipped_text_columns"), "label");
}

TEST(CsvLog, ForeignSemicolonsCompactNamesAndExtras) {
  const std::string text =
      "timestamp_us;ax_g;ay_g;az_g;gx_radps;gy_radps;gz_radps;tmp_c;counter;mag_x_uT;mag_y_uT;mag_z_uT;"
      "true_gyr_x_radps;pressure\n"
      "2000000;0;0;-1;0.5;0;0;30;7;20;-5;40.5;0.25;1013.25\n"
      "2001000;0;0;-1;0.5;0;0;30;8;20;-5;;0.25;1013.5\n";
  const Recording r = read_text(text);
  ASSERT_EQ(r.size(), 2U);
  EXPECT_NEAR(r.samples[1].time_s, 2.001, 1e-12);
  EXPECT_NEAR(r.samples[0].acc_sensor_mps2.z(), -kG, 1e-12);
  EXPECT_TRUE(r.has_sequence);
  EXPECT_EQ(r.samples[1].sequence, 8U);
  ASSERT_TRUE(r.has_mag);
  EXPECT_DOUBLE_EQ(r.samples[0].mag_sensor_uT.z(), 40.5);
  EXPECT_TRUE(std::isnan(r.samples[1].mag_sensor_uT.z()));
  ASSERT_EQ(r.extra.size(), 2U);
  EXPECT_EQ(r.extra[0].name, "true_gyr_x_radps");
  EXPECT_EQ(r.extra[1].name, "pressure");
  EXPECT_DOUBLE_EQ(r.extra[1].values[1], 1013.5);
}

TEST(CsvLog, ArduinoSketchHeaderNeedsMappingWithUnit) {
  const std::string text = "AcX,AcY,AcZ,Tmp,GyX,GyY,GyZ\n16384,-8192,0,-521,131,0,-262\n";
  const std::string msg = input_error([&] { read_text(text); });
  EXPECT_NE(msg.find("t.csv:1:1:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("--column acc_x=AcX:lsb2g"), std::string::npos) << msg;

  CsvReadOptions o;
  for (const char* spec : {"acc_x=AcX:lsb2g", "acc_y=AcY:lsb2g", "acc_z=AcZ:lsb2g", "temp=Tmp:lsbtemp",
                           "gyr_x=GyX:lsb250dps", "gyr_y=GyY:lsb250dps", "gyr_z=GyZ:lsb250dps"})
    o.mappings.push_back(parse_column_mapping(spec));
  EXPECT_NE(input_error([&] { read_text(text, o); }).find("no time column"), std::string::npos);
  o.rate_hz = 200.0;
  const Recording r = read_text(text + "0,0,16384,0,0,0,0\n", o);
  ASSERT_EQ(r.size(), 2U);
  // Datasheet: ±2 g is 16384 LSB/g, ±250 °/s is 131 LSB/(°/s), T = LSB/340 + 36.53 °C.
  EXPECT_NEAR(r.samples[0].acc_sensor_mps2.x(), kG, 1e-12);
  EXPECT_NEAR(r.samples[0].acc_sensor_mps2.y(), -0.5 * kG, 1e-12);
  EXPECT_NEAR(r.samples[0].temperature_c, 36.53 - 521.0 / 340.0, 1e-12);
  EXPECT_NEAR(r.samples[0].gyr_sensor_radps.x(), 1.0 * kDeg, 1e-14);
  EXPECT_NEAR(r.samples[0].gyr_sensor_radps.z(), -2.0 * kDeg, 1e-14);
  EXPECT_NEAR(r.samples[1].acc_sensor_mps2.z(), kG, 1e-12);
  EXPECT_DOUBLE_EQ(r.samples[1].time_s, 1.0 / 200.0);
  EXPECT_DOUBLE_EQ(r.samples[0].time_s, 0.0);
}

TEST(CsvLog, MappingOverridesNameMatching) {
  const std::string text =
      "t_ms,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_radps,gyr_y_radps,gyr_z_radps,my_gz\n"
      "10,0,0,9.81,0,0,0.1,1000\n";
  CsvReadOptions o;
  o.mappings.push_back(parse_column_mapping("gyr_z=my_gz:lsb2000dps"));
  const Recording r = read_text(text, o);
  EXPECT_NEAR(r.samples[0].time_s, 0.010, 1e-15);
  EXPECT_NEAR(r.samples[0].gyr_sensor_radps.z(), 1000.0 / 16.4 * kDeg, 1e-12);  // 16.4 LSB/(°/s)
  ASSERT_EQ(r.extra.size(), 1U);  // the column the mapping displaced
  EXPECT_EQ(r.extra[0].name, "gyr_z_radps");
  EXPECT_DOUBLE_EQ(r.extra[0].values[0], 0.1);
}

TEST(CsvLog, ParseColumnMapping) {
  CsvColumnMapping m = parse_column_mapping("acc_x=AcX:lsb2g");
  EXPECT_EQ(m.field, CsvField::AccX);
  EXPECT_EQ(m.column, "AcX");
  EXPECT_EQ(m.unit, "lsb2g");
  m = parse_column_mapping("gyr_z=Gyro Z:dps");
  EXPECT_EQ(m.field, CsvField::GyrZ);
  EXPECT_EQ(m.column, "Gyro Z");
  m = parse_column_mapping("time=clock:a:b");  // not a unit after the last ':': part of the name
  EXPECT_EQ(m.column, "clock:a:b");
  EXPECT_TRUE(m.unit.empty());
  EXPECT_NE(input_error([] { parse_column_mapping("accx=AcX"); }).find("unknown field"), std::string::npos);
  EXPECT_NE(input_error([] { parse_column_mapping("acc_x"); }).find("FIELD=COLUMN"), std::string::npos);
  EXPECT_NE(input_error([] { parse_column_mapping("acc_x=AcX:dps"); }).find("does not fit"),
            std::string::npos);
}

// ----------------------------------------------------------------------------------------------
// Errors: file:line:column, field and value

TEST(CsvLog, TextInNumberField) {
  const std::string text =
      "# meta: 1\n" + kRawHeader + "0,0,0,1,2,3,4,5,6,20\n0.001,1,1000,1,2,x3,4,5,6,20\n";
  const std::string msg = input_error([&] { read_text(text); });
  EXPECT_NE(msg.find("t.csv:4:6:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'acc_z_mps2'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'x3'"), std::string::npos) << msg;
}

TEST(CsvLog, ErrorsAreFoundInEveryPieceWithTheRightLine) {
  std::string text = kRawHeader;
  for (int i = 0; i < 50000; ++i) text += std::to_string(i) + ",0,0,1,2,3,4,5,6,20\n";
  text += "50000,0,0,1,2,3,4,5,6,hot\n";  // line 50002
  for (int i = 0; i < 1000; ++i) text += "1,0,0,1,2,3,4,5,6,20\n";
  for (unsigned threads : {1U, 2U, 4U}) {
    CsvReadOptions o;
    o.threads = threads;
    const std::string msg = input_error([&] { read_text(text, o); });
    EXPECT_NE(msg.find("t.csv:50002:10:"), std::string::npos) << msg;
    EXPECT_NE(msg.find("'hot'"), std::string::npos) << msg;
  }
}

TEST(CsvLog, ShortRow) {
  const std::string text =
      kRawHeader + "0,0,0,1,2,3,4,5,6,20\n0.001,1,1000,1,2,3,4\n0.002,2,2000,1,2,3,4,5,6,20\n";
  InputError::Where w;
  try {
    read_text(text);
    ADD_FAILURE();
  } catch (const InputError& e) {
    w = e.where();
    EXPECT_NE(std::string(e.what()).find("t.csv:3:8:"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("short row"), std::string::npos) << e.what();
  }
  EXPECT_EQ(w.line, 3U);
  EXPECT_EQ(w.column, 8U);  // the first missing field
  EXPECT_EQ(w.field, "gyr_y_radps");
  EXPECT_EQ(w.value, "0.001,1,1000,1,2,3,4");
}

TEST(CsvLog, LongRow) {
  const std::string text = kRawHeader + "0,0,0,1,2,3,4,5,6,20,99\n";
  const std::string msg = input_error([&] { read_text(text); });
  EXPECT_NE(msg.find("t.csv:2:11:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("long row"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'99'"), std::string::npos) << msg;
}

TEST(CsvLog, NaNOrInfInSensorField) {
  for (const char* bad : {"nan", "NaN", "inf", "-Infinity", ""}) {
    SCOPED_TRACE(bad);
    const std::string text = kRawHeader + "0,0,0,1,2,3,4," + bad + ",6,20\n";
    const std::string msg = input_error([&] { read_text(text); });
    EXPECT_NE(msg.find("t.csv:2:8:"), std::string::npos) << msg;
    EXPECT_NE(msg.find("'gyr_y_radps'"), std::string::npos) << msg;
    if (*bad) {
      EXPECT_NE(msg.find(std::string("'") + bad + "'"), std::string::npos) << msg;
    }
  }
  // NaN in time is refused too; in truth and extra columns it is a dropout.
  EXPECT_NE(input_error([&] { read_text(kRawHeader + "nan,0,0,1,2,3,4,5,6,20\n"); }).find("t.csv:2:1:"),
            std::string::npos);
  const Recording r = read_text(
      "time_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_radps,gyr_y_radps,gyr_z_radps,true_qw,true_qx,true_qy,"
      "true_qz,"
      "other\n0,1,2,3,4,5,6,nan,,,NaN,nan\n");
  EXPECT_TRUE(std::isnan(r.truth_q_earth_sensor[0].w) && std::isnan(r.truth_q_earth_sensor[0].y));
  EXPECT_TRUE(std::isnan(r.extra[0].values[0]));
}

// A number finite in its unit but not in SI (1e308 g is 9.8e308 m/s²) is refused like an infinity,
// naming the place and the value (it was read as inf; found by the csv fuzz target).
TEST(CsvLog, ANumberBeyondADoubleInSiUnitsIsRefused) {
  const std::string header = "time_s,acc_x_g,acc_y_g,acc_z_g,gyr_x_radps,gyr_y_radps,gyr_z_radps\n";
  const std::string msg = input_error([&] { read_text(header + "0,0,1e308,1,0,0,0\n"); });
  EXPECT_NE(msg.find("t.csv:2:3:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'1e308'"), std::string::npos) << msg;
  EXPECT_EQ(read_text(header + "0,0,1e307,1,0,0,0\n").samples[0].acc_sensor_mps2.y(), 1e307 * kG);
}

TEST(CsvLog, MissingGyroColumnsAreListed) {
  const std::string text = "time_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_y_radps\n0,1,2,3,4\n";
  const std::string msg = input_error([&] { read_text(text); });
  EXPECT_NE(msg.find("t.csv:1:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("gyr_x, gyr_z"), std::string::npos) << msg;
  EXPECT_EQ(msg.find("acc_x,"), std::string::npos) << msg;
}

TEST(CsvLog, DuplicatedColumn) {
  const std::string text =
      "time_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_radps,gyr_y_radps,gyr_z_radps,Accelerometer Y (g)\n";
  const std::string msg = input_error([&] { read_text(text); });
  EXPECT_NE(msg.find("t.csv:1:8:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("duplicated"), std::string::npos) << msg;
}

TEST(CsvLog, DecimalCommaGetsAClearMessage) {
  const std::string text = "time_s;acc_x_g;acc_y_g;acc_z_g;gyr_x_dps;gyr_y_dps;gyr_z_dps\n0;0;0,5;1;0;0;0\n";
  const std::string msg = input_error([&] { read_text(text); });
  EXPECT_NE(msg.find("t.csv:2:3:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("decimal comma"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'0,5'"), std::string::npos) << msg;
}

TEST(CsvLog, UnitThatDoesNotFitIsRefused) {
  const std::string text = "time_s,acc_x_dps,acc_y_mps2,acc_z_mps2,gyr_x_radps,gyr_y_radps,gyr_z_radps\n";
  EXPECT_NE(input_error([&] { read_text(text); }).find("t.csv:1:2:"), std::string::npos);
  EXPECT_NE(input_error([&] {
              read_text("Time (fortnights),ax_g,ay_g,az_g,gx_dps,gy_dps,gz_dps\n");
            }).find("t.csv:1:1:"),
            std::string::npos);
}

TEST(CsvLog, MissingFileIsAnInputError) {
  const std::string msg = input_error([] { read_csv("/nonexistent/dir/x.csv"); });
  EXPECT_NE(msg.find("/nonexistent/dir/x.csv"), std::string::npos) << msg;
  EXPECT_NE(msg.find("No such file"), std::string::npos) << msg;
}

// ----------------------------------------------------------------------------------------------
// What is tolerated

TEST(CsvLog, TruncatedLastRowIsDroppedAndCounted) {
  const std::string whole = kRawHeader + "0,0,0,1,2,3,4,5,6,20\n0.001,1,1000,1,2,3,4,5,6,20\n";
  for (const std::string tail : {"0.002,2,2000,1,2,3", "0.002,2,2000,1,2,3,4,5,6,2e", "0.002,2,200"}) {
    SCOPED_TRACE(tail);
    const Recording r = read_text(whole + tail);
    EXPECT_EQ(r.size(), 2U);
    EXPECT_EQ(r.meta.get("csv_dropped_partial_rows"), "1");
  }
  // The same short row with its newline is an error: the writer never leaves one.
  EXPECT_NE(input_error([&] { read_text(whole + "0.002,2,2000,1,2,3\n"); }).find("t.csv:4:"),
            std::string::npos);
  // A complete last row without newline is a row.
  EXPECT_EQ(read_text(whole + "0.002,2,2000,1,2,3,4,5,6,20").size(), 3U);
}

TEST(CsvLog, TimeGoingBackwardsIsRecordedNotRefused) {
  const std::string text =
      kRawHeader + "0.002,0,0,1,2,3,4,5,6,20\n0.001,1,0,1,2,3,4,5,6,20\n0.003,2,0,1,2,3,4,5,6,20\n";
  const Recording r = read_text(text);
  EXPECT_EQ(r.size(), 3U);
  EXPECT_EQ(r.meta.get("csv_time_backwards"), "1");
}

TEST(CsvLog, TimeGoingBackwardsIsCountedAcrossThePiecesSeams) {
  // Every third row steps back in time, comment and blank lines here and there: wherever the threads
  // cut the text, each step is counted once (the count is over consecutive rows of the file).
  std::string text = kRawHeader;
  std::vector<double> t;
  for (int i = 0; i < 3000; ++i) {
    t.push_back(i * 0.001 - (i % 3 == 0 ? 0.0025 : 0.0));
    char buf[32];
    const auto end = std::to_chars(buf, buf + sizeof buf, t.back()).ptr;  // reads back as t exactly
    text += std::string(buf, end) + "," + std::to_string(i) + ",0,1,2,3,4,5,6,20\n";
    if (i % 97 == 0) text += "# a remark\n\n";
  }
  std::size_t expected = 0;
  for (std::size_t i = 1; i < t.size(); ++i) expected += t[i] < t[i - 1];
  ASSERT_EQ(expected, 999U);
  for (unsigned threads : {1U, 2U, 3U, 4U, 7U, 16U}) {
    SCOPED_TRACE(threads);
    CsvReadOptions o;
    o.threads = threads;
    EXPECT_EQ(read_text(text, o).meta.get("csv_time_backwards"), std::to_string(expected));
  }
}

TEST(CsvLog, MetadataLinesAndSpacesAroundNumbers) {
  const std::string text =
      "\xEF\xBB\xBF# sensor: MPU6050\n# just a remark\n#sample_rate_hz:   500\n"
      "time_s , acc_x_mps2 , acc_y_mps2 , acc_z_mps2 , gyr_x_radps , gyr_y_radps , gyr_z_radps\n"
      " 0 , +1 , \"2\" , 3 , 4 , 5 , 6 \n";
  const Recording r = read_text(text);
  EXPECT_EQ(r.meta.get("sensor"), "MPU6050");
  EXPECT_EQ(r.meta.get_number("sample_rate_hz"), 500.0);
  EXPECT_EQ(r.meta.entries().size(), 2U);
  ASSERT_EQ(r.size(), 1U);
  EXPECT_DOUBLE_EQ(r.samples[0].acc_sensor_mps2.x(), 1.0);
  EXPECT_DOUBLE_EQ(r.samples[0].acc_sensor_mps2.y(), 2.0);
  EXPECT_DOUBLE_EQ(r.samples[0].gyr_sensor_radps.z(), 6.0);
}

TEST(CsvLog, NewerFormatVersionIsRefused) {
  const std::string text = "# format: imulab-raw-log\n# format_version: 2\n" + kRawHeader;
  EXPECT_NE(input_error([&] { read_text(text); }).find("format_version"), std::string::npos);
}

// A header of 100 000 columns (a 0.7 MB file) is refused at the header, naming the count and the
// first column too many; it used to be planned column by column (1.96 GB, 8–15 s) before a refusal.
TEST(CsvLog, AHeaderOfTooManyColumnsIsRefusedAtTheHeader) {
  std::string header = kRawHeader.substr(0, kRawHeader.size() - 1);
  std::string row = "0,0,0,0,0,9.8,0,0,0,25";
  for (int i = 0; i < 100'000; ++i) {
    header += ",x" + std::to_string(i);
    row += ",1";
  }
  const std::string text = header + "\n" + row + "\n";
  const std::string e = input_error([&] { read_text(text); });
  EXPECT_NE(e.find("100010 columns in the header row; a log has at most 4096"), std::string::npos)
      << e.substr(0, 200);
  EXPECT_NE(e.find("t.csv:1:4097"), std::string::npos) << e.substr(0, 200);
}

// ----------------------------------------------------------------------------------------------
// Writers

TEST(CsvLogWriter, RefusesWhatItCouldNotReadBack) {
  TempDir dir;
  Recording r;
  r.samples.resize(1);
  r.samples[0].acc_sensor_mps2.x() = kNaN;
  EXPECT_THROW(write_csv(dir.file("nan.csv"), r), std::invalid_argument);
  r.samples[0].acc_sensor_mps2.x() = 0.0;
  r.meta.set("bad", "  padded");  // the reader trims values, so this could not come back
  EXPECT_THROW(write_csv(dir.file("meta.csv"), r), std::invalid_argument);
  Recording e;
  e.samples.resize(1);
  e.extra = {{"acc_x_mps2", {1.0}}};  // would read back as the accelerometer
  EXPECT_THROW(write_csv(dir.file("extra.csv"), e), std::invalid_argument);
}

TEST(CsvLogWriter, MultiLineMetadataTravelsEscaped) {
  // BROAD's `info` attribute spans lines; in the raw log it is one line with \n, \r and \\ escaped.
  TempDir dir;
  Recording r;
  r.samples.resize(1);
  const std::string info = "Trial: 02\nline two\r\nback\\slash \\n literal";
  r.meta.set("info", info);
  write_csv(dir.file("m.csv"), r);
  std::ifstream in(dir.file("m.csv"));
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("# info: Trial: 02\\nline two\\r\\nback\\\\slash \\\\n literal\n"), std::string::npos)
      << text;
  EXPECT_EQ(read_csv(dir.file("m.csv")).meta.get("info").value_or(""), info);
}

TEST(CsvLogWriter, OpenErrorNamesPathAndReason) {
  try {
    write_csv("/nonexistent/dir/out.csv", Recording{});
    ADD_FAILURE();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/out.csv"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("No such file"), std::string::npos) << e.what();
  }
  EXPECT_THROW(CsvLogWriter("/nonexistent/dir/live.csv", {}, {}), std::runtime_error);
}

TEST(CsvLogWriter, RowsReachTheFileWithinTheFlushIntervalWithoutClose) {
  TempDir dir;
  const std::string path = dir.file("live.csv");
  imulab::host::Metadata meta;
  meta.set("sensor", "MPU6050");
  CsvLogWriter::Layout layout;
  layout.columns.extra = {"wall_s"};
  CsvLogWriter w(path, meta, layout, std::chrono::milliseconds(50));
  // The header is there at once.
  EXPECT_EQ(read_csv(path).size(), 0U);
  auto sample = [](std::size_t i) {
    ImuSampled s;
    s.time_s = static_cast<double>(i) * 1e-3;
    s.sequence = static_cast<std::uint32_t>(i);
    s.device_time_us = 1000U * i;
    s.acc_sensor_mps2 = {0.01 * static_cast<double>(i), 0.0, kG};
    s.gyr_sensor_radps = {0.0, 1e-3, -2e-3};
    s.temperature_c = 25.0;
    return s;
  };
  for (std::size_t i = 0; i < 100; ++i) {
    const double extra[] = {static_cast<double>(i)};
    w.append(sample(i), extra);
    w.flush_if_due();  // within the interval: nothing goes out yet
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(80));
  const double extra[] = {100.0};
  w.append(sample(100), extra);
  w.flush_if_due();  // later than the interval: everything goes out
  const Recording r = read_csv(path);
  ASSERT_EQ(r.size(), 101U);
  EXPECT_EQ(r.meta.get("sensor"), "MPU6050");
  EXPECT_NEAR(r.samples[100].acc_sensor_mps2.x(), 1.0, 1e-12);
  EXPECT_EQ(r.samples[100].device_time_us, 100000U);
  EXPECT_DOUBLE_EQ(r.extra[0].values[37], 37.0);
  EXPECT_EQ(slurp(path).back(), '\n');  // only whole rows
  EXPECT_EQ(w.rows(), 101U);

  w.append(sample(101), extra);
  w.flush();
  EXPECT_EQ(read_csv(path).size(), 102U);
  w.close();
  EXPECT_THROW(w.append(sample(102), extra), std::logic_error);
  EXPECT_THROW(CsvLogWriter(dir.file("x.csv"), {}, layout).append(sample(0), {}), std::invalid_argument);
}

// A 9-D board's live log: its magnetometer runs at a fifth of the IMU's rate (the AK8963's 100 Hz
// beside 500 Hz), so four rows of five have no reading; they come back without one, not as zeros.
TEST(CsvLogWriter, ALiveLogKeepsAMagnetometerSlowerThanTheImu) {
  TempDir dir;
  const std::string path = dir.file("live9.csv");
  CsvLogWriter::Layout layout;
  layout.columns.mag = true;
  {
    CsvLogWriter w(path, {}, layout);
    for (std::size_t i = 0; i < 10; ++i) {
      ImuSampled s;
      s.time_s = static_cast<double>(i) * 2e-3;
      s.acc_sensor_mps2 = {0.0, 0.0, kG};
      s.temperature_c = 25.0;
      if (i % 5 == 0) s.mag_sensor_uT = {21.5, -3.25, -44.0 - static_cast<double>(i)};
      w.append(s);
    }
  }
  const Recording r = read_csv(path);
  ASSERT_EQ(r.size(), 10U);
  ASSERT_TRUE(r.has_mag);
  for (std::size_t i = 0; i < 10; ++i) EXPECT_EQ(r.samples[i].has_mag(), i % 5 == 0) << i;
  EXPECT_EQ(r.samples[5].mag_sensor_uT, imulab::Vec3<double>(21.5, -3.25, -49.0));
  EXPECT_TRUE(r.samples[3].mag_sensor_uT.array().isNaN().all());
}

// A live log's time is written to the µs a device's clock counts in: a time stamp a multiplication
// left a bit off its µs (i · 0.001 gives 69.10000000000001 for i = 69100) is written as that µs and
// reads back as the double nearest to it; negative and whole seconds too.
TEST(CsvLogWriter, TimeIsWrittenToTheMicrosecondWithoutFloatNoise) {
  TempDir dir;
  const std::string path = dir.file("time.csv");
  CsvLogWriter::Layout layout;
  layout.columns = {};
  CsvLogWriter w(path, {}, layout);
  ASSERT_NE(69100 * 0.001, 69.1);  // the noise this is about
  std::vector<double> times;
  for (int i = 69095; i <= 69105; ++i) times.push_back(i * 0.001);
  times.push_back(-0.0025);
  times.push_back(12.0);
  times.push_back(3.0000004);  // below the µs: 3 s
  for (const double t : times) {
    ImuSampled s;
    s.time_s = t;
    s.acc_sensor_mps2 = {0.0, 0.0, kG};
    w.append(s);
  }
  w.close();
  const std::string text = slurp(path);
  EXPECT_NE(text.find("\n69.1,"), std::string::npos) << text;
  EXPECT_EQ(text.find("0000000"), std::string::npos) << text;
  EXPECT_NE(text.find("\n-0.0025,"), std::string::npos) << text;
  EXPECT_NE(text.find("\n12,"), std::string::npos) << text;
  const Recording r = read_csv(path);
  ASSERT_EQ(r.size(), times.size());
  for (int i = 69095; i <= 69105; ++i) EXPECT_EQ(r.samples[std::size_t(i - 69095)].time_s, i / 1000.0) << i;
  EXPECT_EQ(r.samples[13].time_s, 3.0);
}

TEST(CsvLogWriter, KilledWriterLeavesAReadableFileUpToTheLastFlush) {
  TempDir dir;
  const std::string path = dir.file("killed.csv");
  auto wall = [] {
    return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  };
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {  // the recorder: 1 kHz until killed
    try {
      CsvLogWriter::Layout layout;
      layout.columns.extra = {"wall_s"};
      CsvLogWriter w(path, {}, layout);
      for (std::uint32_t i = 0;; ++i) {
        ImuSampled s;
        s.time_s = i * 1e-3;
        s.sequence = i;
        s.device_time_us = i * 1000ULL;
        s.acc_sensor_mps2 = {0.0, 0.0, kG};
        s.temperature_c = 24.5;
        const double extra[] = {wall()};
        w.append(s, extra);
        w.flush_if_due();  // a batch of one row, as a recorder's at 1 kHz
        std::this_thread::sleep_for(std::chrono::microseconds(1000));
      }
    } catch (...) {
    }
    ::_exit(1);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(700));
  const double killed_at = wall();
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));
  const Recording r = read_csv(path);
  ASSERT_GT(r.size(), 50U);
  ASSERT_EQ(r.extra.size(), 1U);
  const double last = r.extra[0].values.back();
  EXPECT_LE(last, killed_at);
  EXPECT_GE(last, killed_at - 0.25) << "rows lost: " << killed_at - last << " s";
  for (std::size_t i = 0; i < r.size(); ++i) ASSERT_EQ(r.samples[i].sequence, i);
}

// ----------------------------------------------------------------------------------------------
// Columns (read_csv_columns): the same parser into arrays instead of samples

namespace {

// Every value of `c` against the Recording read_csv made of the same text, bit for bit.
void expect_columns_match(const imulab::host::CsvColumns& c, const Recording& r) {
  ASSERT_EQ(c.rows, r.size());
  EXPECT_EQ(c.meta.entries(), r.meta.entries());
  EXPECT_EQ(c.temperature_c.empty(), !r.has_temperature);
  EXPECT_EQ(c.sequence.empty(), !r.has_sequence);
  EXPECT_EQ(c.device_time_us.empty(), !r.has_device_time);
  EXPECT_EQ(c.mag_uT.empty(), !r.has_mag);
  EXPECT_EQ(c.truth_q.empty(), r.truth_q_earth_sensor.empty());
  EXPECT_EQ(c.truth_pos_m.empty(), r.truth_pos_m.empty());
  EXPECT_EQ(c.movement.empty(), r.movement.empty());
  ASSERT_EQ(c.extra.size(), r.extra.size());
  std::size_t bad = 0;
  for (std::size_t i = 0; i < c.rows && bad < 10; ++i) {
    const ImuSampled& s = r.samples[i];
    bool ok = same_bits(c.time_s.as<double>()[i], s.time_s);
    for (int k = 0; k < 3; ++k) {
      const std::size_t j = 3 * i + static_cast<std::size_t>(k);
      ok = ok && same_bits(c.acc_mps2.as<double>()[j], s.acc_sensor_mps2[k]) &&
           same_bits(c.gyr_radps.as<double>()[j], s.gyr_sensor_radps[k]);
      if (r.has_mag) ok = ok && same_bits(c.mag_uT.as<double>()[j], s.mag_sensor_uT[k]);
      if (!r.truth_pos_m.empty()) ok = ok && same_bits(c.truth_pos_m.as<double>()[j], r.truth_pos_m[i][k]);
    }
    if (r.has_temperature) ok = ok && same_bits(c.temperature_c.as<double>()[i], s.temperature_c);
    if (r.has_sequence) ok = ok && c.sequence.as<std::uint32_t>()[i] == s.sequence;
    if (r.has_device_time) ok = ok && c.device_time_us.as<std::uint64_t>()[i] == s.device_time_us;
    if (!r.truth_q_earth_sensor.empty()) {
      const imulab::Quatd& q = r.truth_q_earth_sensor[i];
      const double* p = c.truth_q.as<double>() + 4 * i;
      ok = ok && same_bits(p[0], q.w) && same_bits(p[1], q.x) && same_bits(p[2], q.y) && same_bits(p[3], q.z);
    }
    if (!r.movement.empty()) ok = ok && c.movement.as<std::uint8_t>()[i] == r.movement[i];
    for (std::size_t e = 0; e < c.extra.size(); ++e)
      ok = ok && same_bits(c.extra[e].second.as<double>()[i], r.extra[e].values[i]);
    if (!ok) {
      ADD_FAILURE() << "row " << i << " differs";
      ++bad;
    }
  }
  for (std::size_t e = 0; e < c.extra.size(); ++e) EXPECT_EQ(c.extra[e].first, r.extra[e].name);
}

}  // namespace

TEST(CsvColumns, MatchTheSamplesAndTheReferenceOnVariedFiles) {
  TempDir dir;
  // Every column, tricky numbers (subnormals, 17 digits, exponents, -0), magnetometer rows without a
  // reading, NaN references; then CRLF, blank and comment lines, spaces and a '+' (the careful path),
  // and a last line without its newline.
  Recording r = random_recording(6000, 11);
  for (std::size_t i = 0; i < r.size(); ++i) {
    if (i % 4 == 1) r.samples[i].mag_sensor_uT.setConstant(kNaN);
    if (i % 9 == 0) r.samples[i].gyr_sensor_radps.y() = -0.0;
  }
  write_csv(dir.file("r.csv"), r);
  std::string text = slurp(dir.file("r.csv"));
  std::string varied;
  std::size_t line = 0;
  for (std::size_t b = 0; b < text.size();) {
    const std::size_t e = text.find('\n', b);
    std::string l = text.substr(b, e - b);
    b = e + 1;
    ++line;
    if (line > 20 && line % 97 == 0) varied += "# a comment between rows\n\n";
    if (line > 20 && line % 89 == 0) {
      const auto comma = l.find(',');
      l = " +" + l.substr(0, comma) + " " + l.substr(comma);
    }
    varied += l + (line % 3 == 0 ? "\r\n" : "\n");
  }
  varied.pop_back();  // no final newline
  const Recording ref = reference_read(text);
  for (const std::string* t : {&text, &varied}) {
    for (unsigned threads : {1U, 2U, 3U, 7U, 0U}) {
      SCOPED_TRACE(threads);
      CsvReadOptions o;
      o.threads = threads;
      const Recording samples = read_text(*t, o);
      expect_same_recording(ref, samples);
      expect_columns_match(imulab::host::read_csv_text_columns(*t, "t.csv", o), samples);
    }
  }
  expect_columns_match(imulab::host::read_csv_columns(dir.file("r.csv")), read_csv(dir.file("r.csv")));

  // Other people's CSVs: units converted (g, °/s, ms, device time in ms: the careful path), ';',
  // tab and quotes, skipped text columns, no time column (times from the rate), two header rows with
  // 0;0;0;0 reference gaps, and no rows at all.
  std::vector<std::pair<std::string, CsvReadOptions>> foreign = {
      {"Time (ms),Accelerometer X (g),Accelerometer Y (g),Accelerometer Z (g),Gyroscope X (deg/s),"
       "Gyroscope Y (deg/s),Gyroscope Z (rad/s),Temperature (°C),device_time_ms\n"
       "0.5,0,-0.5,1,90,-180,1.5,25.25,1.5\n1.5,1e-3,-2.5E+1,0.1,1,2,3,26,2.75\n",
       {}},
      {"\"millis\"\t\"Accel X (m/s²)\"\t\"Accel Y (m/s^2)\"\t\"Accel Z (m/s2)\"\t\"Gyro X (dps)\"\t\"Gyro Y "
       "(dps)\"\t\"Gyro Z (dps)\"\t\"label\"\r\n1000\t0.1\t0.2\t9.8\t-45\t0\t360\tstill\r\n"
       "1010\t0.1\t0.2\t9.8\t-45\t0\t360\tstill\r\n",
       {}},
      {"timestamp_us;ax_g;ay_g;az_g;gx_radps;gy_radps;gz_radps;tmp_c;counter;mag_x_uT;mag_y_uT;mag_z_uT;"
       "pressure\n2000000;0;0;-1;0.5;0;0;30;7;20;-5;40.5;1013.25\n2001000;0;0;-1;0.5;0;0;30;8;;;;1013.5\n",
       {}},
      {"acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_radps,gyr_y_radps,gyr_z_radps\n1,2,3,4,5,6\n7,8,9,10,11,12\n",
       [] {
         CsvReadOptions o;
         o.rate_hz = 400.0;
         o.first_row = 5;
         return o;
       }()},
      {"Time (s);Vicon Orientation;;;;IMU Acceleration;;;IMU Gyroscope;;;IMU Magnetometer;;;\n"
       ";W;X;Y;Z;X;Y;Z;X;Y;Z;X;Y;Z;\n"
       "0.01;0;0;0;0;-0.008888;0.18545;9.7905;0.008604;0.002842;0.005299;-0.027895;0.39902;-0.89274\n"
       "0.02;0.70710678;0;0;0.70710678;-0.00911;0.20225;9.7882;0.005574;-0.006817;-0.005211;-0.024792;"
       "0.40099;-0.90127\n",
       {}},
      {kRawHeader, {}},
  };
  for (const auto& [t, o] : foreign) {
    SCOPED_TRACE(t.substr(0, 40));
    expect_columns_match(imulab::host::read_csv_text_columns(t, "t.csv", o), read_text(t, o));
  }
}

TEST(CsvColumns, ErrorsAreTheSamplesReadersToTheLetter) {
  const std::string good = "0,0,0,0,0,9.8,0,0,0,20\n";
  const std::vector<std::string> bad = {
      kRawHeader + good + "0.001,1,1000,0,0,abc,0,0,0,20\n" + good,  // text in a number
      kRawHeader + good + "0.001,1,1000,0,0\n" + good,               // short row
      kRawHeader + good + "0.001,1,1000,0,0,9.8,0,0,0,20,7\n",       // long row
      kRawHeader + "0.001,1,1000,0,nan,9.8,0,0,0,20\n",              // NaN in a sensor field
      "time_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_radps,gyr_y_radps\n0,0,0,0,0,0\n",  // no gyr_z
  };
  for (const std::string& t : bad) {
    for (unsigned threads : {1U, 2U}) {
      CsvReadOptions o;
      o.threads = threads;
      const std::string expected = input_error([&] { read_text(t, o); });
      EXPECT_FALSE(expected.empty());
      EXPECT_EQ(input_error([&] { imulab::host::read_csv_text_columns(t, "t.csv", o); }), expected);
    }
  }
  // A line dialect is no table: said so, not misread.
  CsvReadOptions lines;
  lines.dialect = "i2cdev";
  EXPECT_THROW(imulab::host::read_csv_text_columns("a\n", "t.csv", lines), std::invalid_argument);
}

// A file is read a window of 256 KiB at a time, cut at line ends: a head longer than the first window
// (1 MiB of metadata), a row longer than a window, rows across many windows and the pieces' seams,
// CRLF and comments, and a last line without its newline: the file reads as its text does, and an
// error several windows in names its line.
TEST(CsvLog, AFileReadAWindowAtATimeIsItsTextRead) {
  TempDir dir;
  const Recording r = random_recording(12000, 5);
  write_csv(dir.file("r.csv"), r);
  const std::string written = slurp(dir.file("r.csv"));
  const std::size_t header = written.find("time_s,");
  ASSERT_NE(header, std::string::npos);
  std::string text = written.substr(0, header);
  for (int i = 0; i < 300; ++i) text += "# note_" + std::to_string(i) + ": " + std::string(4000, 'x') + "\n";
  ASSERT_GT(text.size(), std::size_t{1} << 20U);
  std::size_t line = 0;
  for (std::size_t b = header; b < written.size();) {
    const std::size_t e = written.find('\n', b);
    const std::string l = written.substr(b, e - b);
    b = e + 1;
    ++line;
    text += l;
    if (line == 1)
      text += ",label";
    else if (line == 7000)
      text += "," + std::string(600000, 'y');  // longer than two windows
    else
      text += ",still";
    text += line % 5 == 0 ? "\r\n" : "\n";
    if (line % 1001 == 0) text += "# between rows\n";
  }
  text.pop_back();  // no final newline
  {
    std::ofstream out(dir.file("w.csv"), std::ios::binary);
    out << text;
  }
  for (unsigned threads : {1U, 2U, 3U}) {
    SCOPED_TRACE(threads);
    CsvReadOptions o;
    o.threads = threads;
    const Recording from_text = read_text(text, o);
    ASSERT_EQ(from_text.size(), r.size());
    EXPECT_EQ(from_text.meta.get("note_299"), std::string(4000, 'x'));
    EXPECT_EQ(from_text.meta.get("csv_skipped_text_columns"), "label");
    const Recording from_file = read_csv(dir.file("w.csv"), o);
    expect_same_recording(from_text, from_file);
    EXPECT_EQ(from_file.meta.get("note_299"), std::string(4000, 'x'));
    expect_columns_match(imulab::host::read_csv_columns(dir.file("w.csv"), o), from_file);
  }
  // Text in a number some 2.5 MB in, past the notes, the long row and comments.
  std::string bad = text;
  std::size_t at = bad.find("time_s,");
  for (int i = 0; i < 9000 || bad[at] == '#'; ++i) at = bad.find('\n', at) + 1;
  bad.insert(bad.find(',', at) + 1, "z");
  const auto bad_line = 1 + std::count(bad.begin(), bad.begin() + static_cast<std::ptrdiff_t>(at), '\n');
  {
    std::ofstream out(dir.file("bad.csv"), std::ios::binary);
    out << bad;
  }
  for (unsigned threads : {1U, 2U}) {
    CsvReadOptions o;
    o.threads = threads;
    const std::string msg = input_error([&] { read_csv(dir.file("bad.csv"), o); });
    EXPECT_NE(msg.find("bad.csv:" + std::to_string(bad_line) + ":2:"), std::string::npos) << msg;
  }
}
