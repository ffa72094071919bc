// The CSV reader (csv_log.hpp). It makes one pass over the file's bytes (read a window at a time), parsing
// numbers in place with std::from_chars and never allocating per field; large files are cut at line
// boundaries and the pieces parsed on several threads. Anything unusual (quotes, spaces, '+', errors)
// drops to a slow per-field path, so the common case pays nothing for it. A dialect (dialects.hpp)
// says where the header is and which column is which; a line dialect goes to the text-line parser.
#include "imulab/io/csv_log.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <exception>
#include <fstream>
#include <limits>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <thread>

#include <fmt/format.h>

#include "imulab/io/csv_number.hpp"
#include "imulab/io/csv_schema.hpp"
#include "imulab/io/dialects.hpp"
#include "imulab/io/text_stream.hpp"

namespace imulab::host {
namespace {

using namespace csv_detail;

// ---------------------------------------------------------------------------------------------
// Splitting lines into fields (header and the slow path)

// Reads one field starting at p (quoted or not); returns its text (quotes removed, "" unescaped into
// `scratch` if needed) and leaves p at the delimiter, the line end or `end`.
std::string_view read_field(const char*& p, const char* end, char delim, std::string& scratch) {
  const char* q = p;
  while (q < end && *q == ' ') ++q;
  if (q < end && *q == '"') {
    p = q;
    ++p;
    scratch.clear();
    while (p < end) {
      if (*p == '"') {
        if (p + 1 < end && p[1] == '"') {
          scratch += '"';
          p += 2;
          continue;
        }
        ++p;
        break;
      }
      if (*p == '\n') break;
      scratch += *p++;
    }
    while (p < end && *p != delim && *p != '\n' && *p != '\r') ++p;  // junk after the closing quote
    return scratch;
  }
  const char* b = p;
  while (p < end && *p != delim && *p != '\n' && *p != '\r') ++p;
  return {b, static_cast<std::size_t>(p - b)};
}

bool at_line_end(const char* p, const char* end) {
  return p == end || *p == '\n' || (*p == '\r' && (p + 1 == end || p[1] == '\n'));
}

const char* skip_line_end(const char* p, const char* end) {
  if (p < end && *p == '\r') ++p;
  if (p < end && *p == '\n') ++p;
  return p;
}

const char* line_end(const char* p, const char* end) {
  const void* nl = std::memchr(p, '\n', static_cast<std::size_t>(end - p));
  return nl ? static_cast<const char*>(nl) : end;
}

std::vector<std::string> split_line(const char* p, const char* end, char delim) {
  std::vector<std::string> fields;
  std::string scratch;
  for (;;) {
    fields.emplace_back(read_field(p, end, delim, scratch));
    if (p < end && *p == delim) {
      ++p;
      continue;
    }
    break;
  }
  return fields;
}

char detect_delimiter(std::string_view header) {
  std::size_t comma = 0, semi = 0, tab = 0;
  bool quoted = false;
  for (char c : header) {
    if (c == '"') quoted = !quoted;
    if (quoted) continue;
    comma += c == ',';
    semi += c == ';';
    tab += c == '\t';
  }
  if (tab > 0 && tab >= comma && tab >= semi) return '\t';
  if (semi > comma) return ';';
  return ',';
}

// ---------------------------------------------------------------------------------------------
// The column plan and the row parser

enum class SlotKind : std::uint8_t {
  Real,
  Nullable,
  Sequence,
  DeviceTimeInt,
  DeviceTimeReal,
  Movement,
  Extra,
  Skip
};

struct Slot {
  SlotKind kind = SlotKind::Skip;
  std::uint8_t target = 0;  // CsvField index
  bool convert = false;     // false: the file's unit is SI, the value is taken as it is (bit exact)
  Unit unit;                // the file's unit
  std::uint32_t extra = 0;  // index into the extra columns
};

struct Plan {
  std::string file;
  char delim = ',';
  std::vector<Slot> slots;
  std::vector<std::string> names;  // header names, one per column
  std::array<bool, kFieldCount> present{};
  std::size_t extra_count = 0;
  bool has_mag = false, has_truth_q = false, has_truth_pos = false, has_movement = false;
};

struct Failure {
  const char* field_begin = nullptr;  // where the offending field starts (line start for short rows)
  const char* line_begin = nullptr;
  std::size_t column = 0;  // 1-based
  std::string message;
  std::string value;
  bool short_row = false;
  bool last_field_of_line = false;
};

// Where a field's values go: row 0's address and the bytes from one row's to the next's, so that the
// one parser fills a Recording's samples (a struct per row) and separate arrays (CsvColumns) alike.
struct Column {
  std::byte* data = nullptr;
  std::size_t stride = 0;  // bytes
  template <typename T>
  void put(std::size_t row, T v) const {
    std::memcpy(data + row * stride, &v, sizeof v);
  }
  template <typename T>
  T get(std::size_t row) const {
    T v;
    std::memcpy(&v, data + row * stride, sizeof v);
    return v;
  }
  Column from(std::size_t row) const { return {data + row * stride, stride}; }
};

struct Columns {
  // double, but Sequence std::uint32_t, DeviceTime std::uint64_t, Movement std::uint8_t; Time always.
  std::array<Column, kFieldCount> field{};
  std::vector<Column> extra;  // double, one per Extra slot
};

// One thread's share: its rows go to the final columns from row `first` on, at most `capacity` rows
// (the piece's line count, so it cannot run out).
struct Chunk {
  std::size_t first = 0;
  std::size_t capacity = 0;
  std::size_t rows = 0;  // written so far
  Columns cols;          // from row `first` on
  std::optional<Failure> failure;
  std::size_t failure_offset = 0;  // where the failing line starts in the input
  bool dropped_partial = false;
  // Time going backwards within the piece, counted while its rows are in the cache (a serial pass
  // afterwards read every 104-byte sample again), and its first and last time for the seams.
  std::size_t backwards = 0;
  double first_time_s = 0.0, last_time_s = 0.0;
  bool overflow = false;  // more rows than `capacity`: the estimate was wrong, parse again
  std::exception_ptr exception;
};

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool looks_like_decimal_comma(std::string_view t) {
  const auto c = t.find(',');
  if (c == std::string_view::npos || c == 0 || c + 1 >= t.size()) return false;
  auto digit = [](char ch) { return ch >= '0' && ch <= '9'; };
  return digit(t[c - 1]) && digit(t[c + 1]);
}

// Parses one field the careful way: quotes, surrounding spaces, a leading '+', and every error with
// its message. Returns false with `fail` filled in.
bool slow_field(const Plan& plan, const Slot& slot, std::size_t c, const char*& p, const char* end,
                const char* line_begin, Chunk& out, std::string& scratch, Failure& fail) {
  const Column& col = out.cols.field[slot.target];
  const std::size_t n = plan.slots.size();
  const char* field_begin = p;
  std::string_view text = trim(read_field(p, end, plan.delim, scratch));
  const bool ends_line = at_line_end(p, end);
  auto failed = [&](std::string message, std::string_view value) {
    fail.field_begin = field_begin;
    fail.line_begin = line_begin;
    fail.column = c + 1;
    fail.message = std::move(message);
    fail.value = std::string(value);
    fail.last_field_of_line = ends_line;
    return false;
  };
  if (!text.empty() && text.front() == '+') text.remove_prefix(1);
  const char* tb = text.data();
  const char* te = tb + text.size();
  auto number_error = [&](std::errc ec) {
    if (ec == std::errc::result_out_of_range) return failed("number out of range", text);
    if (plan.delim != ',' && looks_like_decimal_comma(text))
      return failed(
          "decimal comma in a number: this reader needs '.' as the decimal separator; convert the file "
          "(e.g. export with '.' decimals, or replace ',' with '.' in the numbers)",
          text);
    return failed(text.empty() ? "empty field where a number is needed" : "not a number", text);
  };
  switch (slot.kind) {
    case SlotKind::Real:
    case SlotKind::Nullable:
    case SlotKind::Extra:
    case SlotKind::DeviceTimeReal: {
      double v = kNaN;
      if (!text.empty() || slot.kind == SlotKind::Real || slot.kind == SlotKind::DeviceTimeReal) {
        const auto [q, ec] = csv_detail::parse_double(tb, te, v);
        if (ec != std::errc{} || q != te)
          return number_error(ec == std::errc{} ? std::errc::invalid_argument : ec);
      }
      if (slot.kind == SlotKind::Real) {
        if (!std::isfinite(v)) return failed("NaN or infinity in a sensor or time field", text);
        const double si = slot.convert ? slot.unit.to_si(v) : v;
        if (!std::isfinite(si)) return failed("number out of range once converted to SI units", text);
        col.put(out.rows, si);
      } else if (slot.kind == SlotKind::Nullable) {
        col.put(out.rows, slot.convert ? slot.unit.to_si(v) : v);
      } else if (slot.kind == SlotKind::Extra) {
        out.cols.extra[slot.extra].put(out.rows, v);
      } else {
        const double us = slot.unit.to_si(v) * 1e6;
        if (!(us >= 0.0 && us < 9e18)) return failed("device time out of range", text);
        col.put(out.rows, static_cast<std::uint64_t>(std::llround(us)));
      }
      break;
    }
    case SlotKind::Sequence:
    case SlotKind::DeviceTimeInt:
    case SlotKind::Movement: {
      std::uint64_t v = 0;
      const auto [q, ec] = std::from_chars(tb, te, v);
      if (ec != std::errc{} || q != te) {
        if (ec == std::errc::result_out_of_range) return failed("integer out of range", text);
        return failed(text.empty() ? "empty field where an integer is needed" : "not a non-negative integer",
                      text);
      }
      if (slot.kind == SlotKind::Sequence && v > std::numeric_limits<std::uint32_t>::max())
        return failed("sequence number out of range (32 bits)", text);
      if (slot.kind == SlotKind::Movement && v > 1) return failed("movement flag must be 0 or 1", text);
      if (slot.kind == SlotKind::DeviceTimeInt) {
        col.put(out.rows, v);
      } else if (slot.kind == SlotKind::Sequence) {
        col.put(out.rows, static_cast<std::uint32_t>(v));
      } else {
        col.put(out.rows, static_cast<std::uint8_t>(v));
      }
      break;
    }
    case SlotKind::Skip:
      break;
  }
  if (c + 1 < n) {
    if (p < end && *p == plan.delim) {
      ++p;
      return true;
    }
    fail.field_begin = line_begin;
    fail.line_begin = line_begin;
    fail.column = c + 2;
    fail.message = fmt::format("short row: {} fields, the header has {}", c + 1, n);
    fail.value = std::string(trim(std::string_view(line_begin, static_cast<std::size_t>(p - line_begin))));
    fail.short_row = true;
    fail.last_field_of_line = true;
    return false;
  }
  if (ends_line) {
    p = skip_line_end(p, end);
    return true;
  }
  ++p;  // the delimiter
  const char* extra_begin = p;
  std::string extra_text(trim(read_field(p, end, plan.delim, scratch)));
  fail.field_begin = extra_begin;
  fail.line_begin = line_begin;
  fail.column = n + 1;
  std::size_t fields = n + 1;
  while (p < end && *p == plan.delim) {
    ++p;
    read_field(p, end, plan.delim, scratch);
    ++fields;
  }
  fail.message = fmt::format("long row: {} fields, the header has {}", fields, n);
  fail.value = std::move(extra_text);
  fail.last_field_of_line = false;
  return false;
}

// Asks for transparent huge pages on freshly allocated memory: at 4 KiB, the page faults of filling
// 300 MB of samples cost as much as parsing them.
void advise_huge(const void* data, std::size_t bytes) {
  constexpr std::uintptr_t kHuge = 2U << 20U;
  const auto b = reinterpret_cast<std::uintptr_t>(data);
  const std::uintptr_t e = b + bytes;
  const std::uintptr_t hb = (b + kHuge - 1) & ~(kHuge - 1);
  const std::uintptr_t he = e & ~(kHuge - 1);
  // madvise takes page-aligned addresses, which only integer arithmetic can make.
  if (he > hb)
    ::madvise(reinterpret_cast<void*>(hb), he - hb, MADV_HUGEPAGE);  // NOLINT(performance-no-int-to-ptr)
}

template <typename T>
void advise_huge(const std::vector<T>& v) {
  advise_huge(v.data(), v.capacity() * sizeof(T));
}

// Faults in the allocated bytes [offset, offset + bytes) of `base` (MADV_POPULATE_WRITE, Linux 5.14; a
// no-op where it is missing).
void prefault(const std::byte* base, std::size_t offset, std::size_t bytes) {
#ifdef MADV_POPULATE_WRITE
  constexpr std::uintptr_t kPage = 4096;
  const auto at = reinterpret_cast<std::uintptr_t>(base);
  const std::uintptr_t b = (at + offset) & ~(kPage - 1);
  const std::uintptr_t e = (at + offset + bytes) & ~(kPage - 1);
  if (e > b)
    ::madvise(reinterpret_cast<void*>(b), e - b, MADV_POPULATE_WRITE);  // NOLINT(performance-no-int-to-ptr)
#else
  (void)base, (void)offset, (void)bytes;
#endif
}

template <typename T>
void size_for_rows(std::vector<T>& v, std::size_t rows) {
  v.reserve(rows);
  advise_huge(v);
  v.resize(rows);
}

// Parses whole lines in [p, end) into the chunk's rows. Stops at the first failure.
void parse_rows(const Plan& plan, const char* p, const char* end, Chunk& out) {
  const std::size_t n = plan.slots.size();
  const char delim = plan.delim;
  std::string scratch;
  const Slot* slots = plan.slots.data();
  const Column* cols = out.cols.field.data();
  const Column* extra = out.cols.extra.data();
  const bool has_time = plan.present[idx(CsvField::Time)];
  const Column time_col = cols[idx(CsvField::Time)];
  double last_time_s = 0.0;

  while (p < end) {
    // Blank and comment lines between rows.
    if (*p == '\n') {
      ++p;
      continue;
    }
    if (*p == '\r' && p + 1 < end && p[1] == '\n') {
      p += 2;
      continue;
    }
    if (*p == '#') {
      p = skip_line_end(line_end(p, end), end);
      continue;
    }
    if (out.rows == out.capacity) {
      out.overflow = true;
      return;
    }
    const std::size_t row = out.rows;
    const char* line_begin = p;
    for (std::size_t c = 0; c < n; ++c) {
      const Slot& s = slots[c];
      const char* field_begin = p;
      bool ok = false;
      switch (s.kind) {
        case SlotKind::Real: {
          double v;
          const auto [q, ec] = csv_detail::parse_double(p, end, v);
          if (ec == std::errc{}) {
            const double si = s.convert ? s.unit.to_si(v) : v;
            if (std::isfinite(si)) {
              p = q;
              cols[s.target].put(row, si);
              ok = true;
            }
          }
          break;
        }
        case SlotKind::Nullable:
        case SlotKind::Extra: {
          double v = kNaN;
          if (p < end && (*p == delim || *p == '\n' || *p == '\r')) {
            ok = true;
          } else {
            const auto [q, ec] = csv_detail::parse_double(p, end, v);
            if (ec == std::errc{}) {
              p = q;
              ok = true;
            }
          }
          if (s.kind == SlotKind::Extra) {
            extra[s.extra].put(row, v);
          } else {
            cols[s.target].put(row, s.convert ? s.unit.to_si(v) : v);
          }
          break;
        }
        case SlotKind::Sequence:
        case SlotKind::Movement: {
          std::uint32_t v;
          const auto [q, ec] = std::from_chars(p, end, v);
          if (ec == std::errc{} && (s.kind == SlotKind::Sequence || v <= 1)) {
            p = q;
            if (s.kind == SlotKind::Sequence)
              cols[s.target].put(row, v);
            else
              cols[s.target].put(row, static_cast<std::uint8_t>(v));
            ok = true;
          }
          break;
        }
        case SlotKind::DeviceTimeInt: {
          std::uint64_t v;
          const auto [q, ec] = std::from_chars(p, end, v);
          if (ec == std::errc{}) {
            p = q;
            cols[s.target].put(row, v);
            ok = true;
          }
          break;
        }
        case SlotKind::DeviceTimeReal:
        case SlotKind::Skip:
          break;  // always the careful path
      }
      if (ok) {
        if (c + 1 < n) {
          if (p < end && *p == delim) {
            ++p;
            continue;
          }
        } else if (p < end && *p == '\n') {
          ++p;
          continue;
        } else if (at_line_end(p, end)) {
          p = skip_line_end(p, end);
          continue;
        }
      }
      // Something unusual after or instead of the number: the careful path decides.
      p = field_begin;
      Failure fail;
      if (!slow_field(plan, s, c, p, end, line_begin, out, scratch, fail)) {
        // A recorder killed mid-write leaves a last line without its newline: drop it, don't fail.
        if (line_end(line_begin, end) == end && (fail.short_row || fail.last_field_of_line)) {
          out.dropped_partial = true;
          return;
        }
        out.failure = std::move(fail);
        return;
      }
    }
    if (has_time) {
      const double t = time_col.get<double>(row);
      if (row == 0) out.first_time_s = t;
      out.backwards += row > 0 && t < last_time_s;
      last_time_s = t;
      out.last_time_s = t;
    }
    out.rows = row + 1;
  }
}

std::string list_fields(const std::vector<CsvField>& fields) {
  std::string out;
  for (CsvField f : fields) {
    if (!out.empty()) out += ", ";
    out += kFieldNames[idx(f)];
  }
  return out;
}

std::string list_names(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) {
    if (!out.empty()) out += ", ";
    out += "'" + n + "'";
  }
  return out;
}

std::optional<std::size_t> find_column(const std::vector<std::string>& names, std::string_view wanted) {
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (names[i] == wanted) return i;
  }
  const std::string lw = ascii_lower(trim(wanted));
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (ascii_lower(trim(names[i])) == lw) return i;
  }
  auto squash = [](std::string_view s) {
    std::string out;
    for (char c : ascii_lower(s)) {
      if (c != ' ' && c != '_' && c != '-' && c != '.') out += c;
    }
    return out;
  };
  const std::string sw = squash(wanted);
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (squash(names[i]) == sw) return i;
  }
  return std::nullopt;
}

// A log's columns: the header is refused above this before any column is planned (what a row
// costs grows with the columns, and a corrupt or hostile header can have hundreds of thousands).
constexpr std::size_t kMaxColumns = 4096;

struct Header {
  const char* data_begin = nullptr;
  std::size_t line = 0;  // 1-based line of the header row
  char delim = ',';
  std::vector<std::string> names;
};

// Builds the column plan from the header names, the dialect's column assignments and then the
// user's (which win); throws InputError for anything ambiguous.
Plan make_plan(const std::string& file, const Header& h, char delim, const Dialect& dialect,
               const CsvReadOptions& options) {
  Plan plan;
  plan.file = file;
  plan.delim = delim;
  plan.names = h.names;
  const std::size_t n = h.names.size();
  std::vector<Classified> cls(n);
  std::vector<bool> mapped(n, false);  // by the user: a second user mapping of the field is a duplicate
  for (std::size_t i = 0; i < n; ++i) cls[i] = classify(h.names[i]);

  auto header_error = [&](std::size_t col, const std::string& message) {
    return InputError({file, h.line, col + 1, h.names[col], h.names[col]}, message);
  };

  auto apply = [&](const CsvColumnMapping& m, bool by_user, bool optional) {
    const auto col = find_column(h.names, m.column);
    if (!col) {
      if (optional) return;
      throw InputError({file, h.line, 0, std::string(kFieldNames[idx(m.field)]), m.column},
                       fmt::format("mapped column '{}' is not in the header (columns: {})", m.column,
                                   list_names(h.names)));
    }
    const Quantity q = quantity_of(m.field);
    Unit unit = unit_from_name(h.names[*col], q);
    if (!m.unit.empty()) {
      const auto u = find_unit(m.unit);
      if (!u || !unit_fits(q, *u))
        throw InputError({file, 0, 0, std::string(kFieldNames[idx(m.field)]), m.unit},
                         fmt::format("unit '{}' does not fit {} (use {})", m.unit, kFieldNames[idx(m.field)],
                                     unit_hint(q)));
      unit = *u;
    }
    for (std::size_t i = 0; i < n; ++i) {  // the mapping replaces whatever name matching found
      if (cls[i].kind == Classified::Kind::Field && cls[i].field == m.field && !mapped[i]) cls[i] = {};
    }
    cls[*col].kind = Classified::Kind::Field;
    cls[*col].field = m.field;
    cls[*col].unit = unit;
    mapped[*col] = mapped[*col] || by_user;
  };
  for (std::string_view spec : dialect.columns) {
    if (spec.empty()) continue;
    const bool optional = spec.front() == '?';
    apply(parse_column_mapping(optional ? spec.substr(1) : spec), false, optional);
  }
  for (const CsvColumnMapping& m : options.mappings) apply(m, true, false);

  std::array<std::optional<std::size_t>, kFieldCount> column_of{};
  for (std::size_t i = 0; i < n; ++i) {
    const Classified& c = cls[i];
    const std::string_view fname = kFieldNames[idx(c.field)];
    switch (c.kind) {
      case Classified::Kind::NeedsUnit:
        throw header_error(i,
                           fmt::format("column '{}' looks like {} but its name gives no unit; map it with a "
                                       "unit, e.g. --column {}={}:{} (units: {})",
                                       h.names[i], fname, fname, h.names[i],
                                       quantity_of(c.field) == Quantity::Acc    ? "lsb2g"
                                       : quantity_of(c.field) == Quantity::Gyr  ? "lsb250dps"
                                       : quantity_of(c.field) == Quantity::Temp ? "lsbtemp"
                                       : quantity_of(c.field) == Quantity::Time ? "ms"
                                                                                : "uT",
                                       unit_hint(quantity_of(c.field))));
      case Classified::Kind::BadUnit:
        throw header_error(i, fmt::format("unit '{}' of column '{}' does not fit {} (use {}, or map it with "
                                          "--column)",
                                          c.unit_text, h.names[i], fname, unit_hint(quantity_of(c.field))));
      case Classified::Kind::Field:
        if (column_of[idx(c.field)])
          throw header_error(
              i, fmt::format("duplicated column: '{}' and column {} '{}' both give {}", h.names[i],
                             *column_of[idx(c.field)] + 1, h.names[*column_of[idx(c.field)]], fname));
        column_of[idx(c.field)] = i;
        break;
      case Classified::Kind::Extra:
        break;
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < i; ++j) {
      if (h.names[i] == h.names[j])
        throw header_error(i, fmt::format("duplicated column name '{}' (also column {})", h.names[i], j + 1));
    }
  }

  std::vector<CsvField> missing;
  for (CsvField f :
       {CsvField::AccX, CsvField::AccY, CsvField::AccZ, CsvField::GyrX, CsvField::GyrY, CsvField::GyrZ}) {
    if (!column_of[idx(f)]) missing.push_back(f);
  }
  if (!missing.empty())
    throw InputError({file, h.line, 0, "", ""},
                     fmt::format("no column for {}; columns are {}; name them like acc_x_mps2 / 'Gyroscope X "
                                 "(deg/s)', or map them, e.g. --column gyr_x=NAME:dps",
                                 list_fields(missing), list_names(h.names)));
  auto all_or_none = [&](CsvField first, std::size_t count, std::string_view what) {
    std::vector<CsvField> absent;
    for (std::size_t k = 0; k < count; ++k) {
      if (!column_of[idx(first) + k]) absent.push_back(offset(first, k));
    }
    if (!absent.empty() && absent.size() < count)
      throw InputError({file, h.line, 0, "", ""},
                       fmt::format("{} is incomplete: no column for {}", what, list_fields(absent)));
    return absent.empty();
  };
  plan.has_mag = all_or_none(CsvField::MagX, 3, "the magnetometer");
  plan.has_truth_q = all_or_none(CsvField::TrueQw, 4, "the reference orientation");
  plan.has_truth_pos = all_or_none(CsvField::TruePosX, 3, "the reference position");
  plan.has_movement = column_of[idx(CsvField::Movement)].has_value();
  if (!column_of[idx(CsvField::Time)]) {
    if (!options.rate_hz)
      throw InputError({file, h.line, 0, "", ""},
                       fmt::format("no time column and no sample rate: give the rate (--rate HZ) or map a "
                                   "column, e.g. --column time=NAME:ms (columns: {})",
                                   list_names(h.names)));
  }

  plan.slots.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    Slot& s = plan.slots[i];
    if (cls[i].kind != Classified::Kind::Field) {
      s.kind = SlotKind::Extra;
      s.extra = static_cast<std::uint32_t>(plan.extra_count++);
      continue;
    }
    const CsvField f = cls[i].field;
    plan.present[idx(f)] = true;
    s.target = static_cast<std::uint8_t>(idx(f));
    s.unit = cls[i].unit;
    // Units that are SI in memory need no conversion (and must not get one, for bit-exact reading).
    s.convert = !s.unit.is_si();
    switch (quantity_of(f)) {
      case Quantity::Time:
      case Quantity::Acc:
      case Quantity::Gyr:
      case Quantity::Temp:
        s.kind = SlotKind::Real;
        break;
      case Quantity::Mag:
      case Quantity::TrueQ:
      case Quantity::TruePos:
        s.kind = SlotKind::Nullable;
        break;
      case Quantity::Sequence:
        s.kind = SlotKind::Sequence;
        break;
      case Quantity::Movement:
        s.kind = SlotKind::Movement;
        break;
      case Quantity::DeviceTime:
        s.kind = s.unit.divisor == 1e6 && s.unit.factor == 1.0 ? SlotKind::DeviceTimeInt
                                                               : SlotKind::DeviceTimeReal;
        break;
    }
  }
  return plan;
}

// The bytes a table is parsed from: text in memory, or a file read a window at a time into a buffer
// that each thread uses again and again. A file is not mapped: on a virtual machine the first touch
// of each of a 160 MB log's 40 000 mapped pages made a number cost 16 ns to parse instead of 12, where
// copying the same bytes out of the page cache into a buffer that stays in the cache is 4 % of the
// read's CPU time (perf, imulab.read of that log).
class TextInput {
 public:
  virtual ~TextInput() = default;
  virtual std::size_t size() const = 0;
  // Bytes [offset, offset + len) (fewer at the end), valid until `scratch` is used again.
  virtual std::string_view window(std::size_t offset, std::size_t len, std::vector<char>& scratch) const = 0;
};

class MemoryInput final : public TextInput {
 public:
  explicit MemoryInput(std::string_view text) : text_(text) {}
  std::size_t size() const override { return text_.size(); }
  std::string_view window(std::size_t offset, std::size_t len,
                          std::vector<char>& /*scratch*/) const override {
    return offset < text_.size() ? text_.substr(offset, len) : std::string_view();
  }

 private:
  std::string_view text_;
};

// A regular file, read with pread (one descriptor shared by the threads: pread keeps no position).
class FileInput final : public TextInput {
 public:
  FileInput(const std::string& path, int fd, std::size_t size) : path_(path), fd_(fd), size_(size) {}
  std::size_t size() const override { return size_; }
  std::string_view window(std::size_t offset, std::size_t len, std::vector<char>& scratch) const override {
    if (offset >= size_) return {};
    len = std::min(len, size_ - offset);
    if (scratch.size() < len) scratch.resize(len);
    std::size_t got = 0;
    while (got < len) {
      const ssize_t r = ::pread(fd_, scratch.data() + got, len - got, static_cast<off_t>(offset + got));
      if (r < 0 && errno == EINTR) continue;
      if (r < 0)
        throw InputError({path_, 0, 0, "", ""}, fmt::format("cannot read: {}", std::strerror(errno)));
      if (r == 0) break;  // shorter than when it was opened: what is there
      got += static_cast<std::size_t>(r);
    }
    return {scratch.data(), got};
  }

 private:
  std::string path_;
  int fd_;
  std::size_t size_;
};

constexpr std::size_t kWindowBytes = std::size_t{256} << 10U;  // stays in a core's L2 cache

// The offset just past the line end at or after `offset` (the input's size when there is none).
std::size_t next_line_start(const TextInput& in, std::size_t offset, std::vector<char>& scratch) {
  for (;;) {
    const std::string_view w = in.window(offset, kWindowBytes, scratch);
    if (w.empty()) return in.size();
    if (const auto nl = w.find('\n'); nl != std::string_view::npos) return offset + nl + 1;
    offset += w.size();
  }
}

// Line endings in [from, to).
std::size_t count_lines(const TextInput& in, std::size_t from, std::size_t to, std::vector<char>& scratch) {
  std::size_t n = 0;
  while (from < to) {
    const std::string_view w = in.window(from, std::min(kWindowBytes, to - from), scratch);
    if (w.empty()) break;
    n += static_cast<std::size_t>(std::count(w.begin(), w.end(), '\n'));
    from += w.size();
  }
  return n;
}

// Parses the whole lines of [from, to) a window at a time, each window ending at a line end (the
// last may not), into the chunk's rows; a failure's line start becomes an offset in the input.
void parse_piece(const Plan& plan, const TextInput& in, std::size_t from, std::size_t to, Chunk& out) {
  std::vector<char> scratch;
  std::size_t want = kWindowBytes;
  while (from < to && !out.failure && !out.overflow && !out.dropped_partial) {
    const std::string_view w = in.window(from, std::min(want, to - from), scratch);
    if (w.empty()) break;
    std::size_t used = w.size();
    if (from + w.size() < to) {
      const auto nl = w.rfind('\n');
      if (nl == std::string_view::npos) {  // a line longer than the window
        want *= 2;
        continue;
      }
      used = nl + 1;
    }
    parse_rows(plan, w.data(), w.data() + used, out);
    if (out.failure) out.failure_offset = from + static_cast<std::size_t>(out.failure->line_begin - w.data());
    from += used;
  }
}

// The storage the rows of a table go to: the parser asks for room, faults its pages in on its threads,
// then writes every row's fields through the columns.
class RowStore {
 public:
  virtual ~RowStore() = default;
  // Room for `rows` rows of the plan's fields: the blocks of memory, each with its bytes per row (what
  // the parser faults in and moves when it closes the gaps between pieces). Called again, afresh, when
  // a first estimate of the rows was short.
  virtual std::vector<Column> allocate(std::size_t rows, const Plan& plan) = 0;
  // Where each field of row 0 goes, once the blocks are faulted in.
  virtual Columns columns() = 0;
  virtual void finish(std::size_t rows) = 0;  // the first `rows` rows are the table's
};

// The first line from q on that is not blank or a comment (end when there is none).
const char* first_data_row(const char* q, const char* end) {
  while (q < end && (*q == '\n' || *q == '\r' || *q == '#' ||
                     trim(std::string_view(q, static_cast<std::size_t>(line_end(q, end) - q))).empty()))
    q = skip_line_end(line_end(q, end), end);
  return q;
}

// Reads the metadata and header lines from p on; false when the window [p, end) ends before the
// dialect's header rows are all in it (`whole`: it is the whole input, and what is there is all).
bool read_header(const char* p, const char* end, bool whole, const Dialect& dialect,
                 const CsvReadOptions& options, Metadata& meta, Header& h,
                 std::vector<std::vector<std::string>>& header_rows) {
  for (std::size_t line = 1; p < end; ++line) {
    const char* le = line_end(p, end);
    if (le == end && !whole) return false;  // a line the window cuts off
    std::string_view l(p, static_cast<std::size_t>(le - p));
    if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
    const char* next = le < end ? le + 1 : end;
    if (trim(l).empty()) {
      p = next;
      continue;
    }
    if (l.front() == '#' && header_rows.empty()) {
      std::string key, value;
      const bool is_meta = parse_meta_line(l, key, value);
      if (is_meta) meta.set(std::move(key), std::move(value));
      if (is_meta || !dialect.hash_header) {
        p = next;
        continue;
      }
    }
    if (header_rows.empty()) {
      h.delim = options.delimiter != '\0'   ? options.delimiter
                : dialect.delimiter != '\0' ? dialect.delimiter
                                            : detect_delimiter(l);
      h.line = line;
    }
    header_rows.push_back(split_line(l.data(), l.data() + l.size(), h.delim));
    for (auto& name : header_rows.back()) name = std::string(trim(name));
    p = next;
    h.data_begin = next;
    if (header_rows.size() == dialect.header_rows) return true;
  }
  return false;
}

// Parses a table (a CSV that is not a line dialect) into `store`: the header and column plan, then
// the rows on several threads. Metadata lines and the reader's counters go to `meta`.
void parse_table(const TextInput& in, const std::string& file, const CsvReadOptions& options,
                 const Dialect& dialect, Metadata& meta, RowStore& store) {
  // The head: the metadata and header lines and the first data row, in a window that grows until
  // it holds them whole (or is the whole input).
  std::vector<char> head_buf;
  std::string_view text;
  const char* p = nullptr;
  const char* end = nullptr;
  Header h;
  std::vector<std::vector<std::string>> header_rows;  // the cells of the header rows
  for (std::size_t want = std::size_t{1} << 20U;; want *= 8) {
    text = in.window(0, want, head_buf);
    const bool whole = text.size() >= in.size();
    p = text.data();
    end = p + text.size();
    if (text.starts_with("\xEF\xBB\xBF")) p += 3;  // byte-order mark of spreadsheet exports
    h = Header{};
    header_rows.clear();
    meta = Metadata{};
    const bool complete = read_header(p, end, whole, dialect, options, meta, h, header_rows);
    if (whole) break;
    // The first data row, which decides the text columns below, must end inside the window too.
    if (complete && line_end(first_data_row(h.data_begin, end), end) < end) break;
  }
  if (header_rows.size() == 1) {
    h.names = std::move(header_rows.front());
  } else if (!header_rows.empty()) {
    // A group name covers the empty cells to its right that have an axis name below them; columns
    // empty in every row (a trailing delimiter) are dropped.
    std::size_t n = 0;
    for (const auto& r : header_rows) n = std::max(n, r.size());
    auto cell = [&](std::size_t r, std::size_t c) {
      return c < header_rows[r].size() ? header_rows[r][c] : std::string();
    };
    std::string group;
    for (std::size_t c = 0; c < n; ++c) {
      if (!cell(0, c).empty()) group = cell(0, c);
      std::string below;
      for (std::size_t r = 1; r < header_rows.size(); ++r)
        if (!cell(r, c).empty()) below += (below.empty() ? "" : " ") + cell(r, c);
      const std::string top = !cell(0, c).empty() || !below.empty() ? group : std::string();
      std::string name = top;
      if (!top.empty() && !below.empty()) name += ' ';
      name += below;
      h.names.push_back(std::move(name));
    }
    while (!h.names.empty() && h.names.back().empty()) h.names.pop_back();
  }
  if (h.names.empty())
    throw InputError({file, 0, 0, "", ""}, "no header row (the file is empty or only comments)");
  if (h.names.size() > kMaxColumns)
    throw InputError(
        {file, h.line, kMaxColumns + 1, "", ""},
        fmt::format("{} columns in the header row; a log has at most {}", h.names.size(), kMaxColumns));
  if (const auto fmt_name = meta.get("format"); fmt_name && *fmt_name == kFormatName) {
    const auto v = meta.get_number("format_version");
    if (!v || *v > kFormatVersion)
      throw InputError({file, 0, 0, "format_version", meta.get("format_version").value_or("")},
                       fmt::format("unsupported {} format_version (this reader knows 1)", kFormatName));
  }
  Plan plan = make_plan(file, h, h.delim, dialect, options);
  {
    std::array<Unit, 3> acc, gyr;
    for (const Slot& s : plan.slots) {
      if (s.kind != SlotKind::Real) continue;
      const CsvField f = field_at(s.target);
      if (quantity_of(f) == Quantity::Acc) acc[idx(f) - idx(CsvField::AccX)] = s.unit;
      if (quantity_of(f) == Quantity::Gyr) gyr[idx(f) - idx(CsvField::GyrX)] = s.unit;
    }
    state_word_ranges(meta, mpu6050_full_scale(acc), mpu6050_full_scale(gyr));
  }

  // Columns we do not know that hold text (dates, labels) are skipped rather than refused: decided on
  // the first data row, unless the caller decided already (a chunk reader, on the file's first row).
  const char* data = h.data_begin;
  {
    const auto& decided = options.numeric_extra_columns;
    const char* q = first_data_row(data, end);
    if (q < end || decided) {
      std::vector<std::string> fields;
      if (!decided) {
        const char* le = line_end(q, end);
        const char* lend = (le > q && le[-1] == '\r') ? le - 1 : le;
        fields = split_line(q, lend, plan.delim);
      }
      std::string skipped;
      std::vector<std::size_t> remap(plan.extra_count);
      std::size_t kept = 0;
      for (std::size_t i = 0; i < plan.slots.size() && (decided || i < fields.size()); ++i) {
        Slot& s = plan.slots[i];
        if (s.kind != SlotKind::Extra) continue;
        bool skip = false;
        if (decided) {
          skip = std::find(decided->begin(), decided->end(), plan.names[i]) == decided->end();
        } else {
          std::string_view t = trim(fields[i]);
          if (!t.empty() && t.front() == '+') t.remove_prefix(1);
          double v;
          const auto [r, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
          const bool number = t.empty() || (ec != std::errc::invalid_argument && r == t.data() + t.size());
          skip = !number && !(plan.delim != ',' && looks_like_decimal_comma(t));
        }
        if (skip) {
          s.kind = SlotKind::Skip;
          if (!skipped.empty()) skipped += ", ";
          skipped += plan.names[i];
        }
      }
      for (Slot& s : plan.slots) {
        if (s.kind == SlotKind::Extra) s.extra = static_cast<std::uint32_t>(kept++);
      }
      plan.extra_count = kept;
      if (!skipped.empty()) meta.set("csv_skipped_text_columns", skipped);
    }
  }

  // Cut the data at line boundaries into pieces for the threads.
  const std::size_t data_offset = static_cast<std::size_t>(data - text.data());
  const std::size_t bytes = in.size() - data_offset;
  std::size_t threads = options.threads;
  if (threads == 0) {
    threads = std::max(1U, std::thread::hardware_concurrency());
    threads = std::min<std::size_t>({threads, 8, bytes / (1U << 20U) + 1});
  }
  std::vector<std::size_t> cuts{data_offset};  // offsets in the input
  std::vector<char> cut_buf;                   // not the head's: the first rows' length is read from it below
  for (std::size_t k = 1; k < threads; ++k) {
    std::size_t c = data_offset + bytes * k / threads;
    if (c <= cuts.back()) continue;
    c = next_line_start(in, c, cut_buf);
    if (c > cuts.back() && c < in.size()) cuts.push_back(c);
  }
  cuts.push_back(in.size());
  const std::size_t pieces = cuts.size() - 1;
  std::vector<Chunk> chunks(pieces);

  // Runs fn(k) for every piece, piece 0 on this thread; exceptions come back to the caller.
  auto run_pieces = [&](auto fn) {
    std::vector<std::thread> pool;
    auto guarded = [&](std::size_t k) {
      try {
        fn(k);
      } catch (...) {
        chunks[k].exception = std::current_exception();
      }
    };
    for (std::size_t k = 1; k < pieces; ++k) pool.emplace_back(guarded, k);
    guarded(0);
    for (auto& t : pool) t.join();
    for (auto& c : chunks) {
      if (c.exception) std::rethrow_exception(c.exception);
    }
  };

  // Every thread writes straight into the final columns (one allocation each, no merge copy), piece k
  // from row `first` on. Capacities come from the length of the first rows; should a piece hold more
  // rows than that, its lines are counted and everything parsed again. The first rows are in the head.
  double bytes_per_row = 64.0;
  {
    const char* q = data;
    std::size_t lines = 0;
    while (q < end && lines < 256) {
      q = line_end(q, end);
      if (q < end) ++q;
      ++lines;
    }
    if (lines > 0) bytes_per_row = std::max(1.0, static_cast<double>(q - data) / static_cast<double>(lines));
  }
  for (std::size_t k = 0; k < pieces; ++k)
    chunks[k].capacity =
        static_cast<std::size_t>(static_cast<double>(cuts[k + 1] - cuts[k]) / bytes_per_row * 1.1) + 256;
  std::vector<Column> blocks;
  Columns cols;
  for (int attempt = 0;; ++attempt) {
    std::size_t total = 0;
    for (auto& c : chunks) {
      c.first = total;
      c.rows = 0;
      c.backwards = 0;
      c.overflow = false;
      total += c.capacity;
    }
    // Fault the pages in on all threads: the kernel clears them, and serially that costs a third of the
    // whole read on a virtual machine.
    blocks = store.allocate(total, plan);
    run_pieces([&](std::size_t k) {
      for (const Column& b : blocks)
        prefault(b.data, chunks[k].first * b.stride, chunks[k].capacity * b.stride);
    });
    cols = store.columns();
    for (auto& c : chunks) {
      for (std::size_t f = 0; f < kFieldCount; ++f) c.cols.field[f] = cols.field[f].from(c.first);
      c.cols.extra.clear();
      for (const Column& e : cols.extra) c.cols.extra.push_back(e.from(c.first));
    }
    run_pieces([&](std::size_t k) { parse_piece(plan, in, cuts[k], cuts[k + 1], chunks[k]); });
    const bool overflow =
        std::any_of(chunks.begin(), chunks.end(), [](const Chunk& c) { return c.overflow; });
    if (!overflow) break;
    if (attempt > 0) throw std::logic_error("csv reader: more rows than lines");
    run_pieces([&](std::size_t k) {  // a piece has at most as many rows as lines (+1: the last unended)
      std::vector<char> scratch;
      chunks[k].capacity = count_lines(in, cuts[k], cuts[k + 1], scratch) + 1;
    });
  }

  for (std::size_t k = 0; k < pieces; ++k) {
    if (chunks[k].failure) {
      const Failure& f = *chunks[k].failure;
      const std::size_t col = f.column;
      const std::string field = col >= 1 && col <= plan.names.size() ? plan.names[col - 1] : std::string();
      std::vector<char> scratch;
      throw InputError({file, 1 + count_lines(in, 0, chunks[k].failure_offset, scratch), col, field, f.value},
                       f.message);
    }
  }
  // Close the gaps that blank and comment lines, and the capacities' margins, left between the pieces.
  bool dropped = false;
  std::size_t rows = 0;
  for (const Chunk& c : chunks) {
    if (rows != c.first && c.rows > 0)
      for (const Column& b : blocks)
        std::memmove(b.data + rows * b.stride, b.data + c.first * b.stride, c.rows * b.stride);
    rows += c.rows;
    dropped = dropped || c.dropped_partial;
  }
  const Column time = cols.field[idx(CsvField::Time)];
  if (!plan.present[idx(CsvField::Time)]) {
    const double rate = *options.rate_hz;
    for (std::size_t i = 0; i < rows; ++i) time.put(i, static_cast<double>(options.first_row + i) / rate);
  }
  std::size_t backwards = 0;  // without a time column, the times are (first_row + i) / rate: none
  if (plan.present[idx(CsvField::Time)]) {
    const Chunk* before = nullptr;  // the last piece with rows
    for (const Chunk& c : chunks) {
      if (c.rows == 0) continue;
      backwards += c.backwards + (before != nullptr && c.first_time_s < before->last_time_s);
      before = &c;
    }
  }
  if (backwards > 0) meta.set("csv_time_backwards", std::to_string(backwards));
  if (dropped) meta.set("csv_dropped_partial_rows", "1");
  if (dialect.zero_quaternion_is_gap && plan.has_truth_q) {
    const Column* q = &cols.field[idx(CsvField::TrueQw)];
    for (std::size_t i = 0; i < rows; ++i) {
      if (q[0].get<double>(i) == 0.0 && q[1].get<double>(i) == 0.0 && q[2].get<double>(i) == 0.0 &&
          q[3].get<double>(i) == 0.0)
        for (std::size_t k = 0; k < 4; ++k) q[k].put(i, kNaN);
    }
  }
  store.finish(rows);
}

// A Recording's vectors as the parser's columns: every field of a sample in the one array of samples.
class RecordingStore final : public RowStore {
 public:
  explicit RecordingStore(Recording& rec) : rec_(rec) {}

  std::vector<Column> allocate(std::size_t rows, const Plan& plan) override {
    plan_ = &plan;
    rows_ = rows;
    rec_.samples.clear();
    rec_.samples.reserve(rows);
    advise_huge(rec_.samples);
    std::vector<Column> blocks{{bytes_of(rec_.samples.data()), sizeof(ImuSampled)}};
    // The other vectors are set up (value-initialised) here: they are small or rare.
    rec_.truth_q_earth_sensor.clear();
    rec_.truth_pos_m.clear();
    rec_.movement.clear();
    if (plan.has_truth_q) blocks.push_back(sized(rec_.truth_q_earth_sensor));
    if (plan.has_truth_pos) blocks.push_back(sized(rec_.truth_pos_m));
    if (plan.has_movement) blocks.push_back(sized(rec_.movement));
    rec_.extra.clear();
    for (std::size_t i = 0; i < plan.slots.size(); ++i) {
      if (plan.slots[i].kind != SlotKind::Extra) continue;
      rec_.extra.push_back({plan.names[i], {}});
      blocks.push_back(sized(rec_.extra.back().values));
    }
    return blocks;
  }

  Columns columns() override {
    rec_.samples.resize(rows_);  // the pages are in: the default values of the fields the file lacks
    Columns c;
    ImuSampled& s0 = rec_.samples.front();
    constexpr std::size_t stride = sizeof(ImuSampled);
    auto at = [&](auto& member) { return Column{bytes_of(&member), stride}; };
    c.field[idx(CsvField::Time)] = at(s0.time_s);
    c.field[idx(CsvField::Sequence)] = at(s0.sequence);
    c.field[idx(CsvField::DeviceTime)] = at(s0.device_time_us);
    c.field[idx(CsvField::Temperature)] = at(s0.temperature_c);
    for (std::size_t k = 0; k < 3; ++k) {
      const auto e = static_cast<Eigen::Index>(k);
      c.field[idx(CsvField::AccX) + k] = at(s0.acc_sensor_mps2[e]);
      c.field[idx(CsvField::GyrX) + k] = at(s0.gyr_sensor_radps[e]);
      c.field[idx(CsvField::MagX) + k] = at(s0.mag_sensor_uT[e]);
    }
    if (plan_->has_truth_q) {
      Quatd& q = rec_.truth_q_earth_sensor.front();
      c.field[idx(CsvField::TrueQw)] = {bytes_of(&q.w), sizeof(Quatd)};
      c.field[idx(CsvField::TrueQx)] = {bytes_of(&q.x), sizeof(Quatd)};
      c.field[idx(CsvField::TrueQy)] = {bytes_of(&q.y), sizeof(Quatd)};
      c.field[idx(CsvField::TrueQz)] = {bytes_of(&q.z), sizeof(Quatd)};
    }
    if (plan_->has_truth_pos)
      for (std::size_t k = 0; k < 3; ++k)
        c.field[idx(CsvField::TruePosX) + k] = {
            bytes_of(&rec_.truth_pos_m.front()[static_cast<Eigen::Index>(k)]), sizeof(Vec3d)};
    if (plan_->has_movement) c.field[idx(CsvField::Movement)] = {bytes_of(rec_.movement.data()), 1};
    for (auto& e : rec_.extra) c.extra.push_back({bytes_of(e.values.data()), sizeof(double)});
    return c;
  }

  void finish(std::size_t rows) override {
    rec_.samples.resize(rows);
    if (plan_->has_truth_q) rec_.truth_q_earth_sensor.resize(rows);
    if (plan_->has_truth_pos) rec_.truth_pos_m.resize(rows);
    if (plan_->has_movement) rec_.movement.resize(rows);
    for (auto& e : rec_.extra) e.values.resize(rows);
    rec_.has_sequence = plan_->present[idx(CsvField::Sequence)];
    rec_.has_device_time = plan_->present[idx(CsvField::DeviceTime)];
    rec_.has_temperature = plan_->present[idx(CsvField::Temperature)];
    rec_.has_mag = plan_->has_mag;
  }

 private:
  template <typename T>
  static std::byte* bytes_of(T* p) {
    return reinterpret_cast<std::byte*>(p);
  }
  template <typename T>
  Column sized(std::vector<T>& v) const {
    size_for_rows(v, rows_);
    return {bytes_of(v.data()), sizeof(T)};
  }

  Recording& rec_;
  const Plan* plan_ = nullptr;
  std::size_t rows_ = 0;
};

// CsvColumns' arrays as the parser's columns: one malloc'd array per quantity, never initialised (the
// parser writes every value of every row), shrunk to the rows at the end.
class ColumnStore final : public RowStore {
 public:
  explicit ColumnStore(CsvColumns& out) : out_(out) {}

  std::vector<Column> allocate(std::size_t rows, const Plan& plan) override {
    plan_ = &plan;
    buffers_.clear();
    out_.extra.clear();  // a second call (the first estimate was short) replaces every buffer
    std::vector<Column> blocks;
    auto add = [&](CsvColumnBuffer& b, std::size_t width, std::size_t value_bytes) {
      const std::size_t stride = width * value_bytes;
      void* p = std::malloc(rows * stride);  // NOLINT(cppcoreguidelines-no-malloc): handed to Python as it is
      if (p == nullptr) throw std::bad_alloc();
      b = CsvColumnBuffer(p, rows, width);
      advise_huge(p, rows * stride);
      buffers_.push_back({&b, stride});
      blocks.push_back({static_cast<std::byte*>(p), stride});
    };
    add(out_.time_s, 1, sizeof(double));
    add(out_.acc_mps2, 3, sizeof(double));
    add(out_.gyr_radps, 3, sizeof(double));
    if (plan.present[idx(CsvField::Temperature)]) add(out_.temperature_c, 1, sizeof(double));
    if (plan.present[idx(CsvField::Sequence)]) add(out_.sequence, 1, sizeof(std::uint32_t));
    if (plan.present[idx(CsvField::DeviceTime)]) add(out_.device_time_us, 1, sizeof(std::uint64_t));
    if (plan.has_mag) add(out_.mag_uT, 3, sizeof(double));
    if (plan.has_truth_q) add(out_.truth_q, 4, sizeof(double));
    if (plan.has_truth_pos) add(out_.truth_pos_m, 3, sizeof(double));
    if (plan.has_movement) add(out_.movement, 1, sizeof(std::uint8_t));
    for (std::size_t i = 0; i < plan.slots.size(); ++i)
      if (plan.slots[i].kind == SlotKind::Extra) out_.extra.emplace_back(plan.names[i], CsvColumnBuffer{});
    for (auto& e : out_.extra) add(e.second, 1, sizeof(double));
    return blocks;
  }

  Columns columns() override {
    Columns c;
    auto col = [](CsvColumnBuffer& b, std::size_t k, std::size_t value_bytes) {
      return Column{static_cast<std::byte*>(const_cast<void*>(b.as<void>())) + k * value_bytes,
                    b.width() * value_bytes};
    };
    c.field[idx(CsvField::Time)] = col(out_.time_s, 0, sizeof(double));
    for (std::size_t k = 0; k < 3; ++k) {
      c.field[idx(CsvField::AccX) + k] = col(out_.acc_mps2, k, sizeof(double));
      c.field[idx(CsvField::GyrX) + k] = col(out_.gyr_radps, k, sizeof(double));
      if (plan_->has_mag) c.field[idx(CsvField::MagX) + k] = col(out_.mag_uT, k, sizeof(double));
      if (plan_->has_truth_pos)
        c.field[idx(CsvField::TruePosX) + k] = col(out_.truth_pos_m, k, sizeof(double));
    }
    if (plan_->has_truth_q)
      for (std::size_t k = 0; k < 4; ++k)
        c.field[idx(CsvField::TrueQw) + k] = col(out_.truth_q, k, sizeof(double));
    if (!out_.temperature_c.empty())
      c.field[idx(CsvField::Temperature)] = col(out_.temperature_c, 0, sizeof(double));
    if (!out_.sequence.empty())
      c.field[idx(CsvField::Sequence)] = col(out_.sequence, 0, sizeof(std::uint32_t));
    if (!out_.device_time_us.empty())
      c.field[idx(CsvField::DeviceTime)] = col(out_.device_time_us, 0, sizeof(std::uint64_t));
    if (!out_.movement.empty())
      c.field[idx(CsvField::Movement)] = col(out_.movement, 0, sizeof(std::uint8_t));
    for (auto& e : out_.extra) c.extra.push_back(col(e.second, 0, sizeof(double)));
    return c;
  }

  void finish(std::size_t rows) override {
    for (auto& [b, stride] : buffers_) {
      const std::size_t width = b->width();
      void* p = b->release();
      // Shrinking in place (a large block is its own mapping: mremap, no copy).
      void* q =
          std::realloc(p, std::max<std::size_t>(rows, 1) * stride);  // NOLINT(cppcoreguidelines-no-malloc)
      *b = CsvColumnBuffer(q != nullptr ? q : p, rows, width);
    }
    out_.rows = rows;
  }

 private:
  CsvColumns& out_;
  const Plan* plan_ = nullptr;
  std::vector<std::pair<CsvColumnBuffer*, std::size_t>> buffers_;  // with their bytes per row
};

const Dialect& dialect_for(std::string_view text, const std::string& file, const CsvReadOptions& options) {
  if (options.rate_hz && !(std::isfinite(*options.rate_hz) && *options.rate_hz > 0.0))
    throw InputError({file, 0, 0, "rate_hz", fmt::format("{}", *options.rate_hz)},
                     "sample rate must be a positive number");
  return options.dialect.empty() ? detect_dialect(text) : dialect_named(options.dialect);
}

constexpr std::size_t kHeadBytes = std::size_t{1} << 20U;  // the dialect shows in the first 32 lines

Recording parse_input(const TextInput& in, const std::string& file, const CsvReadOptions& options) {
  std::vector<char> scratch;
  const Dialect& dialect = dialect_for(in.window(0, kHeadBytes, scratch), file, options);
  if (dialect.kind == DialectKind::Lines)
    return read_text_lines(in.window(0, in.size(), scratch), file, TextLineParser(text_format(dialect)),
                           options.rate_hz);
  Recording rec;
  rec.source = file;
  RecordingStore store(rec);
  parse_table(in, file, options, dialect, rec.meta, store);
  return rec;
}

CsvColumns parse_input_columns(const TextInput& in, const std::string& file, const CsvReadOptions& options) {
  std::vector<char> scratch;
  const Dialect& dialect = dialect_for(in.window(0, kHeadBytes, scratch), file, options);
  if (dialect.kind == DialectKind::Lines)
    throw std::invalid_argument(file + ": a file of text lines (dialect " + std::string(dialect.name) +
                                "), not a table: read it with read_csv");
  CsvColumns out;
  out.source = file;
  ColumnStore store(out);
  parse_table(in, file, options, dialect, out.meta, store);
  return out;
}

// ---------------------------------------------------------------------------------------------
// Files

// A file opened for the parser: a regular file is read a window at a time (FileInput); pipes,
// devices and the like are read whole into memory.
class OpenedFile {
 public:
  explicit OpenedFile(const std::string& path) {
    fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd_ < 0) throw InputError({path, 0, 0, "", ""}, fmt::format("cannot open: {}", std::strerror(errno)));
    struct stat st {};
    if (::fstat(fd_, &st) != 0) fail(path);
    if (S_ISREG(st.st_mode)) {
      file_.emplace(path, fd_, static_cast<std::size_t>(st.st_size));
      return;
    }
    char buf[1 << 16];
    for (;;) {
      const ssize_t r = ::read(fd_, buf, sizeof buf);
      if (r < 0) {
        if (errno == EINTR) continue;
        fail(path);
      }
      if (r == 0) break;
      copy_.append(buf, static_cast<std::size_t>(r));
    }
    memory_.emplace(copy_);
  }
  ~OpenedFile() {
    if (fd_ >= 0) ::close(fd_);
  }
  OpenedFile(const OpenedFile&) = delete;
  OpenedFile& operator=(const OpenedFile&) = delete;
  const TextInput& input() const {
    if (file_) return *file_;
    return *memory_;
  }

 private:
  [[noreturn]] void fail(const std::string& path) {
    const int e = errno;
    ::close(fd_);
    fd_ = -1;
    throw InputError({path, 0, 0, "", ""}, fmt::format("cannot read: {}", std::strerror(e)));
  }
  int fd_ = -1;
  std::optional<FileInput> file_;
  std::string copy_;
  std::optional<MemoryInput> memory_;
};

}  // namespace

CsvColumnMapping parse_column_mapping(std::string_view spec) {
  const auto eq = spec.find('=');
  if (eq == std::string_view::npos || eq == 0 || eq + 1 == spec.size())
    throw InputError({"--column", 0, 0, "", std::string(spec)},
                     "a column mapping reads FIELD=COLUMN[:UNIT], e.g. acc_x=AcX:lsb2g");
  const std::string field_text = ascii_lower(trim(spec.substr(0, eq)));
  std::optional<CsvField> field;
  for (std::size_t i = 0; i < kFieldCount; ++i) {
    if (kFieldNames[i] == field_text) field = field_at(i);
  }
  if (!field) {
    std::string known;
    for (auto n : kFieldNames) known += (known.empty() ? "" : ", ") + std::string(n);
    throw InputError({"--column", 0, 0, "", field_text}, fmt::format("unknown field (fields: {})", known));
  }
  std::string_view rest = spec.substr(eq + 1);
  CsvColumnMapping m{*field, std::string(rest), ""};
  // The unit follows the last ':' if it is one; a column name may itself contain ':'.
  if (const auto colon = rest.rfind(':'); colon != std::string_view::npos) {
    const std::string_view unit = trim(rest.substr(colon + 1));
    if (const auto u = find_unit(unit)) {
      if (!unit_fits(quantity_of(*field), *u))
        throw InputError({"--column", 0, 0, std::string(kFieldNames[idx(*field)]), std::string(unit)},
                         fmt::format("unit does not fit {} (use {})", kFieldNames[idx(*field)],
                                     unit_hint(quantity_of(*field))));
      m.column = std::string(rest.substr(0, colon));
      m.unit = std::string(unit);
    }
  }
  if (m.column.empty()) throw InputError({"--column", 0, 0, "", std::string(spec)}, "empty column name");
  return m;
}

Recording read_csv(const std::string& path, const CsvReadOptions& options) {
  const OpenedFile file(path);
  return parse_input(file.input(), path, options);
}

Recording read_csv_text(std::string_view text, std::string_view name, const CsvReadOptions& options) {
  return parse_input(MemoryInput(text), std::string(name), options);
}

CsvColumns read_csv_columns(const std::string& path, const CsvReadOptions& options) {
  const OpenedFile file(path);
  return parse_input_columns(file.input(), path, options);
}

CsvColumns read_csv_text_columns(std::string_view text, std::string_view name,
                                 const CsvReadOptions& options) {
  return parse_input_columns(MemoryInput(text), std::string(name), options);
}

const Dialect& csv_dialect_of(const std::string& path, const CsvReadOptions& options) {
  if (!options.dialect.empty()) return dialect_named(options.dialect);
  // The dialect shows in the first lines (detect_dialect reads at most 32): the file's head is enough,
  // and mapping the whole of a long log would hold all of it in memory.
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError({path, 0, 0, {}, {}}, "cannot open");
  std::string head(std::size_t{1} << 20U, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(in.gcount()));
  return detect_dialect(head);
}

}  // namespace imulab::host
