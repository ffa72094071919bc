// libFuzzer target for the CSV reader (csv_log.hpp): dialect detection, the header and its units, the
// row parser on one or several threads, the line dialects it hands to the text-line parser, and the
// chunk reader (csv_chunks.hpp). The first two bytes pick the options, the rest is the file. Besides not
// crashing it checks what the reader promises: an accepted file gives finite times, accelerations and
// rates (temperatures too where the file has them), one value per sample in every column and counters
// that match its rows; a refused one is an InputError naming the file and a line of it; a file
// detected as a line dialect has a sample; the chunk reader gives the rows and errors of the whole-file
// reader, also when rows come in a later chunk; and a table read into columns (read_csv_text_columns,
// Python's read) gives its rows bit for bit, or its error to the letter.
#include <unistd.h>

#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz_checks.hpp"
#include "imulab/io/csv_chunks.hpp"
#include "imulab/io/csv_log.hpp"
#include "imulab/io/dialects.hpp"

namespace {

using namespace imulab;
using namespace imulab::host;
using imulab::fuzz::check;
using imulab::fuzz::check_located;
using imulab::fuzz::lines_of;

bool finite(const Vec3d& v) { return v.allFinite(); }

bool same(double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); }

bool same(const ImuSampled& a, const ImuSampled& b) {
  for (int i = 0; i < 3; ++i) {
    if (!same(a.acc_sensor_mps2[i], b.acc_sensor_mps2[i]) ||
        !same(a.gyr_sensor_radps[i], b.gyr_sensor_radps[i]))
      return false;
  }
  return same(a.time_s, b.time_s) && same(a.temperature_c, b.temperature_c) && a.sequence == b.sequence &&
         a.device_time_us == b.device_time_us;
}

void check_recording(const Recording& rec, std::string_view text, const Dialect& dialect) {
  const std::size_t n = rec.samples.size();
  check(n <= lines_of(text), "no more samples than lines");
  std::size_t backwards = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const ImuSampled& s = rec.samples[i];
    check(std::isfinite(s.time_s), "an accepted sample has a finite time");
    check(finite(s.acc_sensor_mps2) && finite(s.gyr_sensor_radps),
          "an accepted sample has a finite acceleration and rate");
    check(!rec.has_temperature || std::isfinite(s.temperature_c),
          "an accepted sample of a file with temperatures has a finite one");
    if (i > 0 && s.time_s < rec.samples[i - 1].time_s) ++backwards;
  }
  for (std::size_t i = 0; i < n && !rec.has_mag; ++i)
    check(!rec.samples[i].has_mag(), "no magnetometer reading in a log without magnetometer columns");
  check(rec.truth_q_earth_sensor.empty() || rec.truth_q_earth_sensor.size() == n, "one reference per sample");
  check(rec.truth_pos_m.empty() || rec.truth_pos_m.size() == n, "one reference position per sample");
  check(rec.movement.empty() || rec.movement.size() == n, "one movement flag per sample");
  for (const std::uint8_t m : rec.movement) check(m <= 1, "a movement flag is 0 or 1");
  for (const ExtraColumn& e : rec.extra)
    check(e.values.size() == n, "one value per sample in an extra column");
  if (dialect.kind == DialectKind::Csv) {
    const auto counted = rec.meta.get_number("csv_time_backwards");
    check(counted ? *counted == static_cast<double>(backwards) && backwards > 0 : backwards == 0,
          "csv_time_backwards counts the times time decreased");
    check(!rec.meta.get("csv_dropped_partial_rows") || (!text.empty() && text.back() != '\n'),
          "only a last line without its newline is dropped as partial");
  } else {
    check(n > 0, "a file of text lines is accepted only with a sample");
  }
}

// The chunk reader on the text with a comment line of more than a block in its middle, so that the
// rows after it come in a later chunk: the rows of the whole-file reader, or an error at its line.
void check_chunks(std::string_view text, const CsvReadOptions& options) {
  constexpr std::size_t kBlock = 4096;  // the chunk reader's smallest
  std::size_t middle = text.find('\n', text.size() / 2);
  middle = middle == std::string_view::npos ? text.size() : middle + 1;
  std::string file(text.substr(0, middle));
  if (!file.empty() && file.back() != '\n') file += '\n';
  file += '#';
  file.append(kBlock, '.');
  file += '\n';
  file += text.substr(middle);

  const std::string path = "/dev/shm/imulab_csv_fuzz_" + std::to_string(::getpid()) + ".csv";
  std::FILE* f = std::fopen(path.c_str(), "wb");
  check(f != nullptr, "the fuzzer can write its file");
  check(std::fwrite(file.data(), 1, file.size(), f) == file.size() && std::fclose(f) == 0,
        "the fuzzer can write its file");
  std::optional<Recording> whole;
  std::size_t error_line = 0;
  try {
    whole = read_csv_text(file, path, options);
  } catch (const InputError& e) {
    check_located(e, path, file);
    error_line = e.where().line;
  }
  std::vector<ImuSampled> rows;
  std::optional<std::size_t> chunk_error_line;
  try {
    CsvChunkReader reader(path, options, kBlock);
    Recording chunk;
    while (reader.next(chunk)) {
      check(!whole || chunk.extra.size() == whole->extra.size(), "every chunk has the file's columns");
      rows.insert(rows.end(), chunk.samples.begin(), chunk.samples.end());
    }
    check(reader.rows_read() == rows.size(), "rows_read counts the rows of every chunk");
    check(!whole || reader.metadata().get("csv_time_backwards") == whole->meta.get("csv_time_backwards"),
          "the chunks count time going backwards as the whole file does");
  } catch (const InputError& e) {
    check_located(e, path, file);
    chunk_error_line = e.where().line;
  }
  ::unlink(path.c_str());
  if (whole) {
    check(!chunk_error_line, "the chunk reader accepts a file the whole-file reader accepts");
    check(rows.size() == whole->samples.size(), "the chunk reader gives as many rows as the whole file");
    for (std::size_t i = 0; i < rows.size(); ++i)
      check(same(rows[i], whole->samples[i]), "the chunk reader gives the rows of the whole file");
  } else {
    check(chunk_error_line.has_value(), "the chunk reader refuses a file the whole-file reader refuses");
    check(*chunk_error_line == error_line, "the chunk reader names the line the whole-file reader names");
  }
}

bool same_bits(double a, double b) {
  return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}

// The columns reader on the same text as the samples reader: the same rows, values and metadata bit for
// bit, or the same error.
void check_columns(std::string_view text, std::string_view name, const CsvReadOptions& options,
                   const std::optional<Recording>& rec, const std::string& error) {
  std::optional<CsvColumns> cols;
  std::string cols_error;
  try {
    cols = read_csv_text_columns(text, name, options);
  } catch (const InputError& e) {
    cols_error = e.what();
  }
  check(cols.has_value() == rec.has_value(), "the columns reader accepts what the samples reader accepts");
  if (!rec) {
    check(cols_error == error, "the columns reader's error is the samples reader's");
    return;
  }
  const std::size_t n = rec->size();
  check(cols->rows == n && cols->meta.entries() == rec->meta.entries(),
        "the columns reader gives the samples reader's rows and metadata");
  check(cols->temperature_c.empty() != rec->has_temperature && cols->sequence.empty() != rec->has_sequence &&
            cols->device_time_us.empty() != rec->has_device_time && cols->mag_uT.empty() != rec->has_mag &&
            // A Recording has its references and movement flags as vectors of its rows: with no rows
            // (the only data line cut off) they are empty whether or not the header names them.
            (n == 0 || (cols->truth_q.empty() == rec->truth_q_earth_sensor.empty() &&
                        cols->truth_pos_m.empty() == rec->truth_pos_m.empty() &&
                        cols->movement.empty() == rec->movement.empty())) &&
            cols->extra.size() == rec->extra.size(),
        "the columns reader gives the samples reader's columns");
  for (std::size_t i = 0; i < n; ++i) {
    const ImuSampled& s = rec->samples[i];
    bool ok = same_bits(cols->time_s.as<double>()[i], s.time_s);
    for (std::size_t k = 0; k < 3; ++k) {
      const auto e = static_cast<Eigen::Index>(k);
      ok = ok && same_bits(cols->acc_mps2.as<double>()[3 * i + k], s.acc_sensor_mps2[e]) &&
           same_bits(cols->gyr_radps.as<double>()[3 * i + k], s.gyr_sensor_radps[e]);
      ok = ok && (!rec->has_mag || same_bits(cols->mag_uT.as<double>()[3 * i + k], s.mag_sensor_uT[e]));
      ok = ok && (rec->truth_pos_m.empty() ||
                  same_bits(cols->truth_pos_m.as<double>()[3 * i + k], rec->truth_pos_m[i][e]));
    }
    ok = ok && (!rec->has_temperature || same_bits(cols->temperature_c.as<double>()[i], s.temperature_c));
    ok = ok && (!rec->has_sequence || cols->sequence.as<std::uint32_t>()[i] == s.sequence);
    ok = ok && (!rec->has_device_time || cols->device_time_us.as<std::uint64_t>()[i] == s.device_time_us);
    if (!rec->truth_q_earth_sensor.empty()) {
      const Quatd& q = rec->truth_q_earth_sensor[i];
      const double* c = cols->truth_q.as<double>() + 4 * i;
      ok = ok && same_bits(c[0], q.w) && same_bits(c[1], q.x) && same_bits(c[2], q.y) && same_bits(c[3], q.z);
    }
    ok = ok && (rec->movement.empty() || cols->movement.as<std::uint8_t>()[i] == rec->movement[i]);
    for (std::size_t e = 0; e < rec->extra.size(); ++e)
      ok = ok && same_bits(cols->extra[e].second.as<double>()[i], rec->extra[e].values[i]);
    check(ok, "the columns reader gives the samples reader's values, bit for bit");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  const std::string_view text(reinterpret_cast<const char*>(data + 2), size - 2);
  CsvReadOptions options;
  const auto all = dialects();
  if ((data[0] & 3U) == 3) options.dialect = all[(data[0] >> 2U) % all.size()].name;
  if ((data[1] & 1U) != 0) options.rate_hz = 100.0;
  // Three parser threads however short the file, or the chunk reader too, for a sixteenth of the
  // inputs each (a chunk reader costs several plain reads).
  const unsigned mode = (data[1] >> 1U) & 15U;
  options.threads = mode == 14 ? 3 : 1;
  constexpr std::string_view kName = "fuzz.csv";
  std::optional<Recording> rec;
  std::string error;
  try {
    rec = read_csv_text(text, kName, options);
  } catch (const InputError& e) {
    check_located(e, kName, text);
    error = e.what();
  }
  const Dialect& read_as = options.dialect.empty() ? detect_dialect(text) : dialect_named(options.dialect);
  if (read_as.kind == DialectKind::Csv) check_columns(text, kName, options, rec, error);
  if (rec || (options.dialect.empty() && options.rate_hz)) {
    const Dialect& dialect = options.dialect.empty() ? detect_dialect(text) : dialect_named(options.dialect);
    if (rec) check_recording(*rec, text, dialect);
    check(rec || dialect.kind == DialectKind::Csv, "a file detected as a line dialect has a sample");
  }
  if (mode == 15) check_chunks(text, options);
  return 0;
}
