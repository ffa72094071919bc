#include "imulab/io/csv_chunks.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <string_view>
#include <utility>

#include <fmt/format.h>

#include "imulab/io/dialects.hpp"

namespace imulab::host {

namespace {

constexpr std::size_t kPrologueSearchBytes = 1U << 20U;  // a prologue longer than this: one chunk

bool starts_like_number(std::string_view line) {
  const auto i = line.find_first_not_of(" \t");
  if (i == std::string_view::npos) return false;
  const char c = line[i];
  return (c >= '0' && c <= '9') || c == '-' || c == '+' || c == '.';
}

std::size_t count_lines(std::string_view text) {
  return static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
}

}  // namespace

CsvChunkReader::CsvChunkReader(const std::string& path, CsvReadOptions options, std::size_t block_bytes)
    : path_(path), options_(std::move(options)), block_bytes_(std::max<std::size_t>(block_bytes, 4096)) {
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) throw InputError({path, 0, 0, "", ""}, fmt::format("cannot open: {}", std::strerror(errno)));
  // The prologue: every line before the first that starts like a number.
  std::string head(kPrologueSearchBytes, '\0');
  const ssize_t n = ::pread(fd_, head.data(), head.size(), 0);
  if (n < 0) throw InputError({path, 0, 0, "", ""}, fmt::format("cannot read: {}", std::strerror(errno)));
  head.resize(static_cast<std::size_t>(n));
  // One dialect for every chunk: the one the file's first lines show (or the caller's). A line
  // dialect (text lines) is read whole: its time and its detection look at the file as one.
  const Dialect& dialect = options_.dialect.empty() ? detect_dialect(head) : dialect_named(options_.dialect);
  options_.dialect = std::string(dialect.name);
  if (dialect.kind == DialectKind::Lines) {
    whole_ = true;
    return;
  }
  std::size_t pos = 0;
  for (;;) {
    const std::size_t end = head.find('\n', pos);
    if (end == std::string::npos) {
      // No numeric row within the search window (or a file of one line): read it whole.
      whole_ = true;
      return;
    }
    std::string_view line(head.data() + pos, end - pos);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (starts_like_number(line)) break;
    pos = end + 1;
    ++prologue_lines_;
  }
  prologue_ = head.substr(0, pos);
  offset_ = pos;
  next_line_ = prologue_lines_ + 1;
}

CsvChunkReader::~CsvChunkReader() {
  if (fd_ >= 0) ::close(fd_);
}

bool CsvChunkReader::next(Recording& chunk) {
  if (eof_) return false;
  std::string text;
  std::size_t first_line = next_line_;
  if (whole_) {
    // The one-chunk fallback: the whole file through the parser, as read_csv does.
    chunk = read_csv(path_, options_);
    eof_ = true;
  } else {
    std::string block(block_bytes_, '\0');
    const ssize_t n = ::pread(fd_, block.data(), block.size(), static_cast<off_t>(offset_));
    if (n < 0)
      throw InputError({path_, next_line_, 0, "", ""}, fmt::format("cannot read: {}", std::strerror(errno)));
    block.resize(static_cast<std::size_t>(n));
    offset_ += static_cast<std::uint64_t>(n);
    std::string body = std::move(carry_);
    carry_.clear();
    body += block;
    if (n == 0) {
      eof_ = true;  // what is left (a last line without its newline) goes to the parser as it is
    } else {
      const std::size_t last_nl = body.rfind('\n');
      if (last_nl == std::string::npos) {
        carry_ = std::move(body);  // one line longer than a block: read on
        return next(chunk);
      }
      carry_ = body.substr(last_nl + 1);
      body.resize(last_nl + 1);
    }
    if (body.empty() && !first_) return false;
    next_line_ += count_lines(body);
    text.reserve(prologue_.size() + body.size());
    text = prologue_;
    text += body;
    body = std::string();
    CsvReadOptions o = options_;
    o.first_row = rows_;
    try {
      chunk = read_csv_text(text, path_, o);
    } catch (const InputError& e) {
      InputError::Where w = e.where();
      if (w.line > prologue_lines_) w.line = first_line + (w.line - prologue_lines_ - 1);
      throw InputError(std::move(w), e.message());
    }
    chunk.source = path_;
  }
  // The file's counters: summed over chunks, with what a chunk boundary hides.
  if (const auto b = chunk.meta.get_number("csv_time_backwards")) backwards_ += static_cast<std::size_t>(*b);
  if (chunk.meta.get("csv_dropped_partial_rows")) ++dropped_partial_;
  if (last_time_s_ && !chunk.samples.empty() && chunk.samples.front().time_s < *last_time_s_) ++backwards_;
  if (!chunk.samples.empty()) last_time_s_ = chunk.samples.back().time_s;
  if (first_) {
    meta_ = chunk.meta;
    first_ = false;
    // Which unknown columns hold text is the file's first row's say, not each chunk's.
    std::vector<std::string> numeric;
    for (const ExtraColumn& e : chunk.extra) numeric.push_back(e.name);
    options_.numeric_extra_columns = std::move(numeric);
  }
  if (backwards_ > 0) meta_.set("csv_time_backwards", std::to_string(backwards_));
  if (dropped_partial_ > 0) meta_.set("csv_dropped_partial_rows", std::to_string(dropped_partial_));
  rows_ += chunk.samples.size();
  return true;
}

}  // namespace imulab::host
