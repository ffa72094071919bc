// libFuzzer target for the text-line parser (text_stream.hpp): one line at a time, as a live link
// reads them, and a whole file of lines. The first byte picks the line formats (every detected dialect,
// as a live link without --dialect, or one dialect with command-line overrides), the second whether a
// sample rate is given, the rest is the text. Besides not crashing it checks what the parser promises:
// a line is taken by the first format that fits it; an accepted sample has finite values in SI units,
// raw words within 16 bits, a time only where its line has one; a file's samples are its accepted
// lines, in order, with the others counted in `text_lines_skipped`; a refused file is an InputError
// naming the file.
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz_checks.hpp"
#include "imulab/io/text_stream.hpp"

namespace {

using namespace imulab;
using namespace imulab::host;
using imulab::fuzz::check;
using imulab::fuzz::check_located;

std::vector<TextFormat> formats_for(unsigned pick) {
  std::vector<const Dialect*> lines;
  for (const Dialect& d : dialects())
    if (d.kind == DialectKind::Lines) lines.push_back(&d);
  const unsigned k = pick & 7U;
  if (k == 0 || k > lines.size()) return auto_text_formats();
  TextOverrides o;
  if ((pick & 8U) != 0) o.acc_unit = "g";
  if ((pick & 16U) != 0) o.gyr_unit = "dps";
  if ((pick & 32U) != 0) o.columns = "ax,ay,az,temp,gx,gy,gz,time";
  if ((pick & 64U) != 0) {
    o.accel_range = imulab::mpu6050::AccelRange::G16;
    o.gyro_range = imulab::mpu6050::GyroRange::Dps2000;
  }
  if ((pick & 128U) != 0) {
    o.time_unit = "us";
    o.temp_unit = "lsb";
  }
  return {text_format(*lines[k - 1], o)};
}

// |x| within what a 16-bit word in unit u can say (u counts 1/divisor of a unit).
bool within_word(double x, const Unit& u) {
  if (u.divisor == 1.0) return true;
  const double lo = u.to_si(-32768.0), hi = u.to_si(32767.0);
  const double slack = 1e-12 * std::max(std::fabs(lo), std::fabs(hi));
  return x >= std::min(lo, hi) - slack && x <= std::max(lo, hi) + slack;
}

bool same(double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); }

bool same(const TextSample& a, const TextSample& b, bool with_time) {
  for (int i = 0; i < 3; ++i) {
    if (!same(a.sample.acc_sensor_mps2[i], b.sample.acc_sensor_mps2[i]) ||
        !same(a.sample.gyr_sensor_radps[i], b.sample.gyr_sensor_radps[i]) ||
        !same(a.sample.mag_sensor_uT[i], b.sample.mag_sensor_uT[i]))
      return false;
  }
  return (!with_time || same(a.sample.time_s, b.sample.time_s)) &&
         same(a.sample.temperature_c, b.sample.temperature_c);
}

void check_sample(const TextSample& t, const TextFormat& f, std::string_view line) {
  const ImuSampled& s = t.sample;
  check(s.acc_sensor_mps2.allFinite() && s.gyr_sensor_radps.allFinite(),
        "an accepted line has a finite acceleration and rate");
  check(t.has_time ? std::isfinite(s.time_s) : std::isnan(s.time_s),
        "a line's time is finite, or NaN without one");
  check(t.has_temperature ? std::isfinite(s.temperature_c) : std::isnan(s.temperature_c),
        "a line's temperature is finite, or NaN without one");
  check(s.has_mag() ? s.mag_sensor_uT.allFinite() : s.mag_sensor_uT.array().isNaN().all(),
        "a line's magnetometer values are finite, or all NaN without them");
  for (int i = 0; i < 3; ++i) {
    check(within_word(s.acc_sensor_mps2[i], f.acc) && within_word(s.gyr_sensor_radps[i], f.gyr),
          "a raw accelerometer or gyroscope word lies within 16 bits");
    check(!s.has_mag() || within_word(s.mag_sensor_uT[i], f.mag),
          "a raw magnetometer word lies within 16 bits");
  }
  check(!t.has_temperature || within_word(s.temperature_c, f.temp),
        "a raw temperature word lies within 16 bits");
  for (const TextField r : f.required) {
    check(r != TextField::Time || t.has_time, "a format that requires a time gives one");
    check(r != TextField::Temp || t.has_temperature, "a format that requires a temperature gives one");
  }
  check(f.prefix.empty() || line.find(f.prefix) != std::string_view::npos,
        "a line of a prefixed format has it");
}

}  // namespace

// A parser per first byte, and one per format of it, built once (building them costs more than a line).
struct Parsers {
  TextLineParser all;
  std::vector<TextLineParser> alone;
};

const Parsers& parsers_for(unsigned pick) {
  static std::array<std::optional<Parsers>, 256> cache;
  auto& p = cache.at(pick);
  if (!p) {
    std::vector<TextFormat> formats = formats_for(pick);
    std::vector<TextLineParser> alone(formats.begin(), formats.end());
    p.emplace(Parsers{TextLineParser(std::move(formats)), std::move(alone)});
  }
  return *p;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  const Parsers& parsers = parsers_for(data[0]);
  const TextLineParser& parser = parsers.all;
  const std::optional<double> rate = (data[1] & 1U) != 0 ? std::optional<double>(50.0) : std::nullopt;
  const std::string_view text(reinterpret_cast<const char*>(data + 2), size - 2);

  // Line by line, as a live link hands them over.
  std::vector<TextSample> accepted;
  std::size_t lines = 0, first_skipped = 0, line_no = 0;
  std::size_t pos = text.starts_with("\xEF\xBB\xBF") ? 3 : 0;
  while (pos < text.size()) {
    ++line_no;
    std::size_t nl = text.find('\n', pos);
    if (nl == std::string_view::npos) nl = text.size();
    std::string_view line = text.substr(pos, nl - pos);
    pos = nl + 1;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.find_first_not_of(" \t") == std::string_view::npos) continue;
    ++lines;
    const auto got = parser.parse(line);
    const TextFormat* winner = nullptr;
    std::optional<TextSample> alone;
    for (const TextLineParser& one : parsers.alone) {
      alone = one.parse(line);
      if (alone) {
        winner = &one.formats().front();
        break;
      }
    }
    check(got.has_value() == (winner != nullptr), "a line is a sample when one of the formats takes it");
    if (!got) {
      if (first_skipped == 0) first_skipped = line_no;
      continue;
    }
    check(same(*got, *alone, true) && got->has_time == alone->has_time &&
              got->has_temperature == alone->has_temperature,
          "the first format that fits a line reads it");
    check_sample(*got, *winner, line);
    accepted.push_back(*got);
  }

  // The same text as a file.
  constexpr std::string_view kName = "fuzz.txt";
  try {
    const Recording rec = read_text_lines(text, std::string(kName), parser, rate);
    check(rec.samples.size() == accepted.size(), "a file's samples are its accepted lines");
    bool times = true, temps = true, mags = true;
    for (const TextSample& t : accepted) {
      times = times && t.has_time;
      temps = temps && t.has_temperature;
      mags = mags && t.sample.has_mag();
    }
    for (std::size_t i = 0; i < accepted.size(); ++i) {
      TextSample want = accepted[i];
      if (!mags) want.sample.mag_sensor_uT.setConstant(std::numeric_limits<double>::quiet_NaN());
      check(same(TextSample{rec.samples[i]}, want, times),
            "a file's samples are its accepted lines, in order");
      check(times || rec.samples[i].time_s == static_cast<double>(i) / *rate,
            "without times in the lines, sample i is at i / rate");
    }
    check(rec.has_temperature == temps, "a file has temperatures when every sample has one");
    check(rec.has_mag == mags, "a file has a magnetometer when every sample has one");
    const std::size_t skipped = lines - accepted.size();
    const auto note = rec.meta.get("text_lines_skipped");
    check(skipped == 0 ? !note
                       : note == std::to_string(skipped) + " (the first at line " +
                                     std::to_string(first_skipped) + ")",
          "text_lines_skipped counts the lines that are not samples and names the first");
  } catch (const InputError& e) {
    check_located(e, kName, text);
    bool times = !accepted.empty();
    for (const TextSample& t : accepted) times = times && t.has_time;
    check(accepted.empty() || (!times && !rate), "a file is refused only without a sample or a time");
  }
  return 0;
}
