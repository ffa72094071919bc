// Text-line parsing (text_stream.hpp).
#include "imulab/io/text_stream.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>

namespace imulab::host {
namespace {

constexpr std::size_t kTextFields = static_cast<std::size_t>(TextField::Skip);
constexpr std::size_t at(TextField f) { return static_cast<std::size_t>(f); }

std::string lower_alnum(std::string_view s) {
  std::string out;
  for (char c : s)
    if (std::isalnum(static_cast<unsigned char>(c)) != 0)
      out += char(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// The broad label vocabulary of `any_label` dialects: what sketches print before a number.
TextField field_of_label(std::string_view label) {
  const std::string l = lower_alnum(label);
  static const std::array<std::pair<std::string_view, TextField>, 33> names{{
      {"ax", TextField::AccX},     {"ay", TextField::AccY},     {"az", TextField::AccZ},
      {"acx", TextField::AccX},    {"acy", TextField::AccY},    {"acz", TextField::AccZ},
      {"accx", TextField::AccX},   {"accy", TextField::AccY},   {"accz", TextField::AccZ},
      {"accelx", TextField::AccX}, {"accely", TextField::AccY}, {"accelz", TextField::AccZ},
      {"gx", TextField::GyrX},     {"gy", TextField::GyrY},     {"gz", TextField::GyrZ},
      {"gyx", TextField::GyrX},    {"gyy", TextField::GyrY},    {"gyz", TextField::GyrZ},
      {"gyrx", TextField::GyrX},   {"gyry", TextField::GyrY},   {"gyrz", TextField::GyrZ},
      {"gyrox", TextField::GyrX},  {"gyroy", TextField::GyrY},  {"gyroz", TextField::GyrZ},
      {"tmp", TextField::Temp},    {"temp", TextField::Temp},   {"temperature", TextField::Temp},
      {"t", TextField::Time},      {"time", TextField::Time},   {"millis", TextField::Time},
      {"ms", TextField::Time},     {"micros", TextField::Time}, {"timestamp", TextField::Time},
  }};
  for (const auto& [n, f] : names)
    if (l == n) return f;
  return TextField::Skip;
}

// A field's name in column maps and dialect entries.
std::optional<TextField> field_named(std::string_view name) {
  static const std::array<std::pair<std::string_view, TextField>, 12> names{{
      {"ax", TextField::AccX},
      {"ay", TextField::AccY},
      {"az", TextField::AccZ},
      {"gx", TextField::GyrX},
      {"gy", TextField::GyrY},
      {"gz", TextField::GyrZ},
      {"mx", TextField::MagX},
      {"my", TextField::MagY},
      {"mz", TextField::MagZ},
      {"temp", TextField::Temp},
      {"time", TextField::Time},
      {"skip", TextField::Skip},
  }};
  const std::string l = lower_alnum(name);
  for (const auto& [n, f] : names)
    if (l == n) return f;
  // The spellings column maps took before there were dialects.
  if (const TextField f = field_of_label(name); f != TextField::Skip) return f;
  if (name == "_") return TextField::Skip;
  return std::nullopt;
}

bool is_delim(char c) { return c == ',' || c == '\t' || c == ';' || c == '|' || c == ' '; }

std::optional<double> number(std::string_view s) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  double v = 0.0;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

template <typename Fn>
void for_each_entry(std::string_view list, Fn fn) {
  std::size_t pos = 0;
  while (pos <= list.size()) {
    const std::size_t comma = std::min(list.find(',', pos), list.size());
    fn(list.substr(pos, comma - pos));
    pos = comma + 1;
  }
}

Unit unit_for(std::string_view what, std::string_view name, Dimension d) {
  const auto u = find_unit(name);
  if (!u || u->dimension != d)
    throw std::invalid_argument(
        fmt::format("text {} unit '{}' is not one of the known ones ({})", what, name, unit_names(d)));
  return *u;
}

// "lsb" (and, with a range given, every raw-word unit) becomes the word at that range.
std::string at_range(std::string_view unit, std::string_view suffix, double full_scale, bool range_given) {
  const bool raw = unit == "lsb" || (range_given && unit.starts_with("lsb") && unit != "lsbtemp");
  return raw ? fmt::format("lsb{}{}", full_scale, suffix) : std::string(unit);
}

}  // namespace

std::vector<TextField> parse_text_columns(std::string_view spec) {
  std::vector<TextField> out;
  for_each_entry(spec, [&](std::string_view name) {
    const auto f = field_named(name);
    if (!f)
      throw std::invalid_argument(
          fmt::format("text column map '{}': unknown field '{}' (ax ay az gx gy gz mx my mz temp time skip)",
                      spec, name));
    out.push_back(*f);
  });
  return out;
}

TextFormat text_format(const Dialect& d, const TextOverrides& o) {
  if (d.kind != DialectKind::Lines)
    throw std::invalid_argument(
        fmt::format("dialect '{}' is a CSV layout, not text lines (line dialects: {})", d.name, [] {
          std::string names;
          for (const Dialect& x : dialects())
            if (x.kind == DialectKind::Lines) names += (names.empty() ? "" : ", ") + std::string(x.name);
          return names;
        }()));
  TextFormat f;
  f.dialect = std::string(d.name);
  f.prefix = std::string(d.prefix);
  f.any_label = d.any_label;
  for_each_entry(d.fields, [&](std::string_view entry) {
    const auto eq = entry.find('=');
    const auto field = field_named(eq == std::string_view::npos ? entry : entry.substr(eq + 1));
    if (!field) throw std::logic_error(fmt::format("dialect '{}': bad field entry '{}'", d.name, entry));
    if (eq == std::string_view::npos)
      f.columns.push_back(*field);
    else
      f.labels.emplace_back(lower_alnum(entry.substr(0, eq)), *field);
    if (*field != TextField::Skip) f.required.push_back(*field);
  });
  if (!o.columns.empty()) {
    f.columns = parse_text_columns(o.columns);
    f.required.clear();
    for (const auto& [label, field] : f.labels) f.required.push_back(field);
    for (TextField c : f.columns)
      if (c != TextField::Skip) f.required.push_back(c);
  }
  const double g = mpu6050::full_scale_g(o.accel_range.value_or(mpu6050::AccelRange::G2));
  const double dps = mpu6050::full_scale_dps(o.gyro_range.value_or(mpu6050::GyroRange::Dps250));
  const std::string acc =
      at_range(o.acc_unit.empty() ? d.acc_unit : o.acc_unit, "g", g, o.accel_range.has_value());
  const std::string gyr =
      at_range(o.gyr_unit.empty() ? d.gyr_unit : o.gyr_unit, "dps", dps, o.gyro_range.has_value());
  std::string temp(o.temp_unit.empty() ? d.temp_unit : o.temp_unit);
  if (temp == "lsb") temp = "lsbtemp";
  const std::string time(o.time_unit.empty() ? d.time_unit : o.time_unit);
  f.acc = unit_for("accelerometer", acc, Dimension::Acceleration);
  f.gyr = unit_for("gyroscope", gyr, Dimension::AngularRate);
  f.temp = unit_for("temperature", temp, Dimension::Temperature);
  f.mag = unit_for("magnetometer", d.mag_unit, Dimension::MagneticField);
  f.time = unit_for("time", time, Dimension::Time);
  f.units = fmt::format("acc {}, gyr {}, temp {}, time {}", acc, gyr, temp, time);
  f.accel_range_g = mpu6050_full_scale(f.acc);
  f.gyro_range_dps = mpu6050_full_scale(f.gyr);
  return f;
}

std::vector<TextFormat> auto_text_formats() {
  std::vector<TextFormat> out;
  for (const Dialect& d : dialects())
    if (d.kind == DialectKind::Lines && d.detected) out.push_back(text_format(d));
  return out;
}

std::vector<TextFormat> live_text_formats(std::string_view dialect, const TextOverrides& o) {
  if (!dialect.empty()) return {text_format(dialect_named(dialect), o)};
  if (!o.empty()) return {text_format(dialect_named("text"), o)};
  return auto_text_formats();
}

TextLineParser::TextLineParser(std::vector<TextFormat> formats) : formats_(std::move(formats)) {
  if (formats_.empty()) throw std::invalid_argument("a text-line parser needs at least one line format");
}

bool TextLineParser::always_has(TextField f) const {
  for (const TextFormat& t : formats_)
    if (std::find(t.required.begin(), t.required.end(), f) == t.required.end()) return false;
  return true;
}

namespace {

TextField label_field(const TextFormat& f, std::string_view label) {
  const std::string l = lower_alnum(label);
  for (const auto& [name, field] : f.labels)
    if (name == l) return field;
  return f.any_label ? field_of_label(label) : TextField::Skip;
}

// A number counted in 1/N of a unit (an MPU6050 word in LSB, MotionCal's "g/8192") is a 16-bit
// register: one outside [−32768, 32767] is line noise or digits of two values run together, and the
// line is not a sample.
bool words_in_range(const TextFormat& f, const std::array<std::optional<double>, kTextFields>& v) {
  const auto fits = [&](TextField first, std::size_t n, const Unit& u) {
    if (u.divisor == 1.0) return true;
    for (std::size_t k = 0; k < n; ++k) {
      const auto& x = v[at(first) + k];
      if (x && !(*x >= -32768.0 && *x <= 32767.0)) return false;
    }
    return true;
  };
  return fits(TextField::AccX, 3, f.acc) && fits(TextField::GyrX, 3, f.gyr) &&
         fits(TextField::MagX, 3, f.mag) && fits(TextField::Temp, 1, f.temp);
}

std::optional<TextSample> parse_with(const TextFormat& f, std::string_view line) {
  if (!f.prefix.empty()) {
    while (!line.empty() && (line.front() == ' ' || line.front() == '\t')) line.remove_prefix(1);
    if (!line.starts_with(f.prefix)) return std::nullopt;
    line.remove_prefix(f.prefix.size());
  }
  std::array<std::optional<double>, kTextFields> v{};
  std::size_t positional = 0;
  TextField pending = TextField::Skip;
  bool pending_label = false;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_delim(line[i])) ++i;
    std::size_t j = i;
    while (j < line.size() && !is_delim(line[j])) ++j;
    std::string_view tok = line.substr(i, j - i);
    i = j;
    if (tok.empty()) continue;
    if (tok == "=" || tok == ":") continue;
    // "AccelX:0.12" or "AcX=123": a label glued to its value.
    if (const auto sep = tok.find_first_of(":="); sep != std::string_view::npos && sep + 1 < tok.size()) {
      if (const auto x = number(tok.substr(sep + 1))) {
        const TextField fl = label_field(f, tok.substr(0, sep));
        if (fl != TextField::Skip) v[at(fl)] = x;
        pending_label = false;
        continue;
      }
    }
    if (const auto x = number(tok)) {
      TextField fl = TextField::Skip;
      if (pending_label) {
        fl = pending;
      } else if (positional < f.columns.size()) {
        fl = f.columns[positional++];
      } else {
        return std::nullopt;  // more numbers than the format has columns: not this format
      }
      if (fl != TextField::Skip) v[at(fl)] = x;
      pending_label = false;
      continue;
    }
    // A word: a label when it names a field ("AcX", "AcX:", "AcX ="); else decoration ("a/g:").
    if (tok.back() == ':' || tok.back() == '=') tok.remove_suffix(1);
    pending = label_field(f, tok);
    pending_label = pending != TextField::Skip;
  }
  for (TextField fl :
       {TextField::AccX, TextField::AccY, TextField::AccZ, TextField::GyrX, TextField::GyrY, TextField::GyrZ})
    if (!v[at(fl)]) return std::nullopt;
  for (TextField fl : f.required)
    if (!v[at(fl)]) return std::nullopt;
  if (!words_in_range(f, v)) return std::nullopt;
  TextSample out;
  ImuSampled& s = out.sample;
  s.time_s = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t k = 0; k < 3; ++k) {
    s.acc_sensor_mps2[static_cast<int>(k)] = f.acc.to_si(*v[at(TextField::AccX) + k]);
    s.gyr_sensor_radps[static_cast<int>(k)] = f.gyr.to_si(*v[at(TextField::GyrX) + k]);
  }
  // A number finite in its unit need not be in SI (1e308 g): such a line is no sample either.
  if (!s.acc_sensor_mps2.allFinite() || !s.gyr_sensor_radps.allFinite()) return std::nullopt;
  if (const auto t = v[at(TextField::Temp)]) {
    s.temperature_c = f.temp.to_si(*t);
    out.has_temperature = true;
  }
  if (const auto t = v[at(TextField::Time)]) {
    s.time_s = f.time.to_si(*t);
    out.has_time = true;
  }
  if (v[at(TextField::MagX)] && v[at(TextField::MagY)] && v[at(TextField::MagZ)]) {
    for (std::size_t k = 0; k < 3; ++k)
      s.mag_sensor_uT[static_cast<int>(k)] = f.mag.to_si(*v[at(TextField::MagX) + k]);
    if (!s.mag_sensor_uT.allFinite()) s.mag_sensor_uT.setConstant(std::numeric_limits<double>::quiet_NaN());
  }
  return out;
}

}  // namespace

std::optional<TextSample> TextLineParser::parse(std::string_view line) const {
  for (const TextFormat& f : formats_)
    if (auto s = parse_with(f, line)) return s;
  return std::nullopt;
}

Recording read_text_lines(std::string_view text, const std::string& file, const TextLineParser& parser,
                          std::optional<double> rate_hz) {
  Recording rec;
  rec.source = file;
  std::string names;
  for (const TextFormat& f : parser.formats()) names += (names.empty() ? "" : " or ") + f.dialect;
  std::vector<TextSample> got;
  std::size_t skipped = 0, first_skipped = 0, first_line = 0, line_no = 0;
  std::string first_text;
  const char* p = text.data();
  const char* const end = p + text.size();
  if (text.starts_with("\xEF\xBB\xBF")) p += 3;
  while (p < end) {
    ++line_no;
    const void* nl = std::memchr(p, '\n', static_cast<std::size_t>(end - p));
    const char* le = nl ? static_cast<const char*>(nl) : end;
    std::string_view l(p, static_cast<std::size_t>(le - p));
    p = le < end ? le + 1 : end;
    if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
    if (l.find_first_not_of(" \t") == std::string_view::npos) continue;
    if (first_line == 0) first_line = line_no, first_text = std::string(l.substr(0, 80));
    if (auto s = parser.parse(l)) {
      got.push_back(*s);
    } else if (skipped++ == 0) {
      first_skipped = line_no;
    }
  }
  if (got.empty())
    throw InputError({file, first_line, 0, "", first_text},
                     first_line == 0 ? std::string("empty file")
                                     : fmt::format("no line of this file is a {} line", names));
  const bool times = std::all_of(got.begin(), got.end(), [](const TextSample& s) { return s.has_time; });
  if (!times && !rate_hz)
    throw InputError({file, 0, 0, "", ""},
                     fmt::format("{} lines carry no time: give the sample rate (--rate HZ)", names));
  if (rate_hz && !(std::isfinite(*rate_hz) && *rate_hz > 0.0))
    throw InputError({file, 0, 0, "rate_hz", fmt::format("{}", *rate_hz)},
                     "sample rate must be a positive number");
  rec.has_temperature =
      std::all_of(got.begin(), got.end(), [](const TextSample& s) { return s.has_temperature; });
  // A file's lines all carry the magnetometer or it has none: a reading on some lines only is dropped.
  rec.has_mag = std::all_of(got.begin(), got.end(), [](const TextSample& s) { return s.sample.has_mag(); });
  rec.samples.reserve(got.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    ImuSampled s = got[i].sample;
    if (!times) s.time_s = static_cast<double>(i) / *rate_hz;
    if (!rec.has_mag) s.mag_sensor_uT = Vec3d::Constant(std::numeric_limits<double>::quiet_NaN());
    rec.samples.push_back(s);
  }
  // The ranges the formats agree on (a file has one format).
  const auto agreed = [&parser](auto range) {
    const auto& fs = parser.formats();
    const auto first = fs.front().*range;
    return std::all_of(fs.begin(), fs.end(), [&](const TextFormat& f) { return f.*range == first; })
               ? first
               : std::nullopt;
  };
  state_word_ranges(rec.meta, agreed(&TextFormat::accel_range_g), agreed(&TextFormat::gyro_range_dps));
  if (skipped > 0)
    rec.meta.set("text_lines_skipped", fmt::format("{} (the first at line {})", skipped, first_skipped));
  return rec;
}

bool looks_like_text(std::string_view bytes) {
  std::size_t printable = 0, newlines = 0;
  for (char c : bytes) {
    const auto u = static_cast<unsigned char>(c);
    if (u == '\n') ++newlines;
    if (u == '\n' || u == '\r' || u == '\t' || (u >= 0x20 && u < 0x7F)) ++printable;
  }
  return newlines > 0 && printable == bytes.size();
}

}  // namespace imulab::host
