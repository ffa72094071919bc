#include "imulab/rosbag/mcap.hpp"

#include <lz4frame.h>
#include <zstd.h>

#include <array>
#include <cstring>
#include <fstream>
#include <memory>
#include <stdexcept>

#include <fmt/format.h>

#include "imulab/io/recording.hpp"

namespace imulab::host::mcap {
namespace {

constexpr std::string_view kMagic{"\x89MCAP0\r\n", 8};

enum Op : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

const char* op_name(std::uint8_t op) {
  static constexpr std::array<const char*, 16> names{
      "unknown",  "Header",         "Footer",         "Schema",     "Channel",          "Message",
      "Chunk",    "Message Index",  "Chunk Index",    "Attachment", "Attachment Index", "Statistics",
      "Metadata", "Metadata Index", "Summary Offset", "Data End"};
  return op < names.size() ? names[op] : "unknown";
}

// CRC-32 as zlib and the MCAP specification compute it (reflected, polynomial 0xEDB88320, initial
// and final XOR 0xFFFFFFFF); `crc` is the running value of what came before (0 for nothing).
constexpr std::array<std::uint32_t, 256> kCrcTable = [] {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1U) != 0 ? 0xEDB88320U ^ (c >> 1U) : c >> 1U;
    t[i] = c;
  }
  return t;
}();

std::uint32_t crc32(std::uint32_t crc, std::string_view bytes) {
  crc = ~crc;
  for (char ch : bytes) crc = kCrcTable[(crc ^ static_cast<std::uint8_t>(ch)) & 0xFFU] ^ (crc >> 8U);
  return ~crc;
}

// Little-endian record content.
class Out {
 public:
  template <typename T>
  Out& put(T v) {
    char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    s.append(b, sizeof(T));
    return *this;
  }
  Out& str(std::string_view v) {
    put(static_cast<std::uint32_t>(v.size()));
    s.append(v);
    return *this;
  }
  Out& map(const KeyValues& kv) {
    Out m;
    for (const auto& [k, v] : kv) m.str(k).str(v);
    return str(m.s);  // a map is its uint32 byte length, then the pairs
  }
  std::string s;
};

std::string record(std::uint8_t op, std::string_view content) {
  Out r;
  r.put(op).put(static_cast<std::uint64_t>(content.size()));
  r.s.append(content);
  return r.s;
}

std::string compress(Compression c, const std::string& in) {
  if (c == Compression::None) return in;
  std::string out;
  if (c == Compression::Zstd) {
    out.resize(ZSTD_compressBound(in.size()));
    const std::size_t n = ZSTD_compress(out.data(), out.size(), in.data(), in.size(), 3);
    if (ZSTD_isError(n) != 0U) throw std::runtime_error(std::string("zstd: ") + ZSTD_getErrorName(n));
    out.resize(n);
  } else {
    out.resize(LZ4F_compressFrameBound(in.size(), nullptr));
    const std::size_t n = LZ4F_compressFrame(out.data(), out.size(), in.data(), in.size(), nullptr);
    if (LZ4F_isError(n) != 0U) throw std::runtime_error(std::string("lz4: ") + LZ4F_getErrorName(n));
    out.resize(n);
  }
  return out;
}

}  // namespace

std::string_view compression_name(Compression c) {
  switch (c) {
    case Compression::Zstd:
      return "zstd";
    case Compression::Lz4:
      return "lz4";
    case Compression::None:
      break;
  }
  return "";
}

Compression parse_compression(std::string_view name) {
  if (name == "none" || name.empty()) return Compression::None;
  if (name == "zstd") return Compression::Zstd;
  if (name == "lz4") return Compression::Lz4;
  throw std::invalid_argument(fmt::format("MCAP compression '{}': not one of none, zstd, lz4", name));
}

bool is_mcap_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::string head(kMagic.size(), '\0');
  return f.read(head.data(), static_cast<std::streamsize>(head.size())) && head == kMagic;
}

// ---------------------------------------------------------------------------------------------
// Writer

Writer::Writer(std::function<void(std::string_view)> out, Compression compression, std::size_t chunk_bytes,
               std::string_view profile)
    : out_(std::move(out)), compression_(compression), chunk_bytes_(chunk_bytes) {
  emit(kMagic);
  Out h;
  h.str(profile).str("imulab");
  emit(record(kHeader, h.s));
}

void Writer::emit(std::string_view bytes) {
  out_(bytes);
  if (!finished_) data_crc_ = crc32(data_crc_, bytes);
  offset_ += bytes.size();
}

std::uint16_t Writer::add_schema(std::string name, std::string encoding, std::string data) {
  Schema s{static_cast<std::uint16_t>(schemas_.size() + 1), std::move(name), std::move(encoding),
           std::move(data)};
  Out o;
  o.put(s.id).str(s.name).str(s.encoding).str(s.data);
  emit(record(kSchema, o.s));
  schemas_.push_back(std::move(s));
  return schemas_.back().id;
}

std::uint16_t Writer::add_channel(std::uint16_t schema_id, std::string topic, std::string message_encoding,
                                  KeyValues metadata) {
  Channel c{static_cast<std::uint16_t>(channels_.size() + 1), schema_id, std::move(topic),
            std::move(message_encoding), std::move(metadata)};
  Out o;
  o.put(c.id).put(c.schema_id).str(c.topic).str(c.message_encoding).map(c.metadata);
  emit(record(kChannel, o.s));
  channels_.push_back(std::move(c));
  channel_counts_.push_back(0);
  return channels_.back().id;
}

void Writer::message(std::uint16_t channel_id, std::uint64_t time_ns, std::string_view data) {
  if (channel_id == 0 || channel_id > channels_.size())
    throw std::invalid_argument(fmt::format("MCAP writer: no channel {}", channel_id));
  auto& count = channel_counts_[channel_id - 1U];
  Out o;
  o.put(channel_id).put(static_cast<std::uint32_t>(count)).put(time_ns).put(time_ns);
  o.s.append(data);
  if (chunk_.empty()) chunk_start_ns_ = chunk_end_ns_ = time_ns;
  chunk_start_ns_ = std::min(chunk_start_ns_, time_ns);
  chunk_end_ns_ = std::max(chunk_end_ns_, time_ns);
  chunk_index_[channel_id].emplace_back(time_ns, chunk_.size());
  chunk_ += record(kMessage, o.s);
  if (messages_ == 0) start_ns_ = end_ns_ = time_ns;
  start_ns_ = std::min(start_ns_, time_ns);
  end_ns_ = std::max(end_ns_, time_ns);
  ++messages_;
  ++count;
  if (chunk_.size() >= chunk_bytes_) flush_chunk();
}

void Writer::flush_chunk() {
  if (chunk_.empty()) return;
  const std::string body = compress(compression_, chunk_);
  Out c;
  c.put(chunk_start_ns_).put(chunk_end_ns_).put(static_cast<std::uint64_t>(chunk_.size()));
  c.put(crc32(0, chunk_)).str(compression_name(compression_));
  c.put(static_cast<std::uint64_t>(body.size()));
  c.s.append(body);
  const std::uint64_t chunk_start = offset_;
  const std::string chunk_record = record(kChunk, c.s);
  emit(chunk_record);
  // One Message Index per channel of the chunk, right after it.
  Out offsets;
  const std::uint64_t index_start = offset_;
  for (const auto& [channel, entries] : chunk_index_) {
    Out mi;
    Out list;
    for (const auto& [t, off] : entries) list.put(t).put(off);
    mi.put(channel).str(list.s);
    offsets.put(channel).put(offset_);
    emit(record(kMessageIndex, mi.s));
  }
  Out ci;
  ci.put(chunk_start_ns_)
      .put(chunk_end_ns_)
      .put(chunk_start)
      .put(static_cast<std::uint64_t>(chunk_record.size()));
  ci.str(offsets.s).put(offset_ - index_start).str(compression_name(compression_));
  ci.put(static_cast<std::uint64_t>(body.size())).put(static_cast<std::uint64_t>(chunk_.size()));
  chunk_indexes_.push_back(record(kChunkIndex, ci.s));
  chunk_.clear();
  chunk_index_.clear();
}

void Writer::add_metadata(std::string name, KeyValues entries) {
  metadata_.emplace_back(std::move(name), std::move(entries));
}

void Writer::finish() {
  if (finished_) return;
  flush_chunk();
  std::vector<std::string> metadata_indexes;
  for (const auto& [name, kv] : metadata_) {
    Out m;
    m.str(name).map(kv);
    const std::string r = record(kMetadata, m.s);
    Out mi;
    mi.put(offset_).put(static_cast<std::uint64_t>(r.size())).str(name);
    metadata_indexes.push_back(record(kMetadataIndex, mi.s));
    emit(r);
  }
  Out de;
  de.put(data_crc_);
  finished_ = true;  // from here on, bytes are the summary's, not the data section's
  emit(record(kDataEnd, de.s));

  // The summary: groups of one record type each, then one Summary Offset per group.
  const std::uint64_t summary_start = offset_;
  std::string summary;
  Out groups;
  auto group = [&](std::uint8_t op, const std::vector<std::string>& records) {
    if (records.empty()) return;
    groups.put(op).put(summary_start + summary.size());
    std::uint64_t n = 0;
    for (const auto& r : records) n += r.size();
    groups.put(n);
    for (const auto& r : records) summary += r;
  };
  std::vector<std::string> schemas, channels;
  for (const auto& s : schemas_) {
    Out o;
    o.put(s.id).str(s.name).str(s.encoding).str(s.data);
    schemas.push_back(record(kSchema, o.s));
  }
  for (const auto& c : channels_) {
    Out o;
    o.put(c.id).put(c.schema_id).str(c.topic).str(c.message_encoding).map(c.metadata);
    channels.push_back(record(kChannel, o.s));
  }
  Out st;
  st.put(messages_)
      .put(static_cast<std::uint16_t>(schemas_.size()))
      .put(static_cast<std::uint32_t>(channels_.size()));
  st.put(std::uint32_t{0}).put(static_cast<std::uint32_t>(metadata_.size()));
  st.put(static_cast<std::uint32_t>(chunk_indexes_.size())).put(start_ns_).put(end_ns_);
  Out counts;
  for (std::size_t i = 0; i < channels_.size(); ++i) counts.put(channels_[i].id).put(channel_counts_[i]);
  st.str(counts.s);
  group(kSchema, schemas);
  group(kChannel, channels);
  group(kStatistics, {record(kStatistics, st.s)});
  group(kChunkIndex, chunk_indexes_);
  group(kMetadataIndex, metadata_indexes);
  const std::uint64_t summary_offset_start = summary_start + summary.size();
  std::string offsets;
  for (std::size_t i = 0; i < groups.s.size(); i += 17)
    offsets += record(kSummaryOffset, groups.s.substr(i, 17));
  // The footer's CRC covers the summary, the summary offsets and the footer up to the CRC itself.
  Out footer_head;
  footer_head.put(kFooter).put(std::uint64_t{20}).put(summary_start).put(summary_offset_start);
  Out crc;
  crc.put(crc32(crc32(crc32(0, summary), offsets), footer_head.s));
  emit(summary);
  emit(offsets);
  emit(footer_head.s);
  emit(crc.s);
  emit(kMagic);
}

// ---------------------------------------------------------------------------------------------
// Reader

namespace {

// Fields of one record's content, with the record named in every error.
class In {
 public:
  In(std::span<const std::uint8_t> b, const std::string& file, std::uint8_t op, std::uint64_t at,
     std::uint64_t chunk_at = 0)
      : b_(b), file_(file), op_(op), at_(at), chunk_at_(chunk_at) {}
  template <typename T>
  T get(const char* field) {
    need(sizeof(T), field);
    T v;
    std::memcpy(&v, b_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  std::span<const std::uint8_t> bytes32(const char* field) { return take(get<std::uint32_t>(field), field); }
  std::span<const std::uint8_t> bytes64(const char* field) { return take(get<std::uint64_t>(field), field); }
  std::string str(const char* field) {
    const auto s = bytes32(field);
    return {reinterpret_cast<const char*>(s.data()), s.size()};  // NOLINT(*-reinterpret-cast): bytes as chars
  }
  KeyValues map(const char* field) {
    In m(bytes32(field), file_, op_, at_, chunk_at_);
    KeyValues kv;
    while (!m.done()) {
      std::string k = m.str(field);
      kv.emplace_back(std::move(k), m.str(field));
    }
    return kv;
  }
  std::span<const std::uint8_t> rest() { return take(b_.size() - pos_, "data"); }
  bool done() const { return pos_ >= b_.size(); }
  [[noreturn]] void fail(const std::string& what) const {
    throw InputError(
        {file_, 0, 0, op_name(op_), {}},
        fmt::format("{} record at byte {}{}: {}", op_name(op_), at_,
                    chunk_at_ != 0 ? fmt::format(" of the Chunk record at byte {}", chunk_at_) : "", what));
  }

 private:
  void need(std::uint64_t n, const char* field) const {
    if (b_.size() - pos_ < n)
      fail(fmt::format("field '{}' needs {} bytes, the record has {} left", field, n, b_.size() - pos_));
  }
  std::span<const std::uint8_t> take(std::uint64_t n, const char* field) {
    need(n, field);
    auto s = b_.subspan(pos_, static_cast<std::size_t>(n));
    pos_ += static_cast<std::size_t>(n);
    return s;
  }
  std::span<const std::uint8_t> b_;
  const std::string& file_;
  std::uint8_t op_;
  std::uint64_t at_;
  std::uint64_t chunk_at_;
  std::size_t pos_ = 0;
};

std::string_view as_chars(std::span<const std::uint8_t> b) {
  return {reinterpret_cast<const char*>(b.data()), b.size()};  // NOLINT(*-reinterpret-cast): bytes as chars
}

std::vector<std::uint8_t> decompress(std::string_view compression, std::span<const std::uint8_t> in,
                                     std::uint64_t size, const In& where) {
  std::vector<std::uint8_t> out(static_cast<std::size_t>(size));
  if (compression == "zstd") {
    const std::size_t n = ZSTD_decompress(out.data(), out.size(), in.data(), in.size());
    if (ZSTD_isError(n) != 0U) where.fail(std::string("zstd: ") + ZSTD_getErrorName(n));
    if (n != size) where.fail(fmt::format("zstd gave {} bytes, the chunk states {}", n, size));
  } else if (compression == "lz4") {
    LZ4F_dctx* ctx = nullptr;
    if (LZ4F_isError(LZ4F_createDecompressionContext(&ctx, LZ4F_VERSION)) != 0U)
      where.fail("lz4: no context");
    const std::unique_ptr<LZ4F_dctx, decltype(&LZ4F_freeDecompressionContext)> guard(
        ctx, &LZ4F_freeDecompressionContext);
    std::size_t done_in = 0, done_out = 0;
    while (done_in < in.size()) {
      std::size_t n_in = in.size() - done_in, n_out = out.size() - done_out;
      const std::size_t r =
          LZ4F_decompress(ctx, out.data() + done_out, &n_out, in.data() + done_in, &n_in, nullptr);
      if (LZ4F_isError(r) != 0U) where.fail(std::string("lz4: ") + LZ4F_getErrorName(r));
      done_in += n_in;
      done_out += n_out;
      if (r == 0) break;
      if (n_in == 0 && n_out == 0) where.fail("lz4: the frame is cut short");
    }
    if (done_out != size) where.fail(fmt::format("lz4 gave {} bytes, the chunk states {}", done_out, size));
  } else if (compression.empty()) {
    if (in.size() != size) where.fail(fmt::format("{} record bytes, the chunk states {}", in.size(), size));
    std::memcpy(out.data(), in.data(), in.size());
  } else {
    where.fail(fmt::format("compression '{}' is not one of '', zstd, lz4", compression));
  }
  return out;
}

struct ReadState {
  const std::string& path;
  const std::function<void(const MessageView&)>& on_message;
  std::map<std::uint16_t, Schema> schemas;
  std::map<std::uint16_t, Channel> channels;
  ReadReport report;
};

// A record of the data section or of a chunk's records.
void on_record(ReadState& st, std::uint8_t op, In& in, std::uint64_t at, std::uint64_t chunk_at);

void read_chunk(ReadState& st, In& in, std::uint64_t at) {
  in.get<std::uint64_t>("message_start_time");
  in.get<std::uint64_t>("message_end_time");
  const auto size = in.get<std::uint64_t>("uncompressed_size");
  const auto crc = in.get<std::uint32_t>("uncompressed_crc");
  const std::string compression = in.str("compression");
  const auto body = in.bytes64("records");
  const auto records = decompress(compression, body, size, in);
  if (crc != 0) {
    const std::uint32_t got = crc32(0, as_chars(records));
    if (got != crc)
      in.fail(fmt::format("bad CRC of the uncompressed records: {:08x}, the chunk states {:08x}", got, crc));
  }
  ++st.report.chunks;
  std::size_t pos = 0;
  while (pos < records.size()) {
    if (records.size() - pos < 9)
      in.fail(fmt::format("a record header cut short at byte {} of its records", pos));
    const std::uint8_t op = records[pos];
    std::uint64_t len = 0;
    std::memcpy(&len, records.data() + pos + 1, 8);
    if (len > records.size() - pos - 9)
      in.fail(fmt::format("the {} record at byte {} of its records claims {} bytes, {} are left", op_name(op),
                          pos, len, records.size() - pos - 9));
    In inner(std::span<const std::uint8_t>(records).subspan(pos + 9, static_cast<std::size_t>(len)), st.path,
             op, pos, at);
    on_record(st, op, inner, pos, at);
    pos += 9 + static_cast<std::size_t>(len);
  }
}

void on_record(ReadState& st, std::uint8_t op, In& in, std::uint64_t at, std::uint64_t chunk_at) {
  switch (op) {
    case kSchema: {
      Schema s;
      s.id = in.get<std::uint16_t>("id");
      s.name = in.str("name");
      s.encoding = in.str("encoding");
      s.data = std::string(as_chars(in.bytes32("data")));
      if (s.id == 0) in.fail("schema id 0 is reserved");
      st.schemas[s.id] = std::move(s);
      break;
    }
    case kChannel: {
      Channel c;
      c.id = in.get<std::uint16_t>("id");
      c.schema_id = in.get<std::uint16_t>("schema_id");
      c.topic = in.str("topic");
      c.message_encoding = in.str("message_encoding");
      c.metadata = in.map("metadata");
      if (c.schema_id != 0 && st.schemas.count(c.schema_id) == 0)
        in.fail(fmt::format("channel {} ('{}') names schema {}, which no Schema record declared before it",
                            c.id, c.topic, c.schema_id));
      st.channels[c.id] = std::move(c);
      break;
    }
    case kMessage: {
      const auto channel = in.get<std::uint16_t>("channel_id");
      const auto sequence = in.get<std::uint32_t>("sequence");
      const auto log_time = in.get<std::uint64_t>("log_time");
      const auto publish_time = in.get<std::uint64_t>("publish_time");
      const auto it = st.channels.find(channel);
      if (it == st.channels.end())
        in.fail(fmt::format("channel {} was not declared before its message", channel));
      const auto s = st.schemas.find(it->second.schema_id);
      const MessageView m{it->second,   s == st.schemas.end() ? nullptr : &s->second,
                          sequence,     log_time,
                          publish_time, in.rest(),
                          at,           chunk_at};
      ++st.report.messages;
      st.on_message(m);
      break;
    }
    case kChunk:
      if (chunk_at != 0) in.fail("a chunk inside a chunk");
      read_chunk(st, in, at);
      break;
    case kMetadata: {
      std::string name = in.str("name");
      st.report.metadata.emplace_back(std::move(name), in.map("metadata"));
      break;
    }
    default:
      break;  // indexes, attachments, statistics and records of later versions are not needed
  }
}

}  // namespace

std::string describe(const MessageView& m) {
  if (m.chunk_offset == 0) return fmt::format("Message record at byte {}", m.record_offset);
  return fmt::format("Message record at byte {} of the Chunk record at byte {}", m.record_offset,
                     m.chunk_offset);
}

ReadReport read(const std::string& path, const std::function<void(const MessageView&)>& on_message) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError({path, 0, 0, {}, {}}, "cannot open");
  std::string magic(kMagic.size(), '\0');
  if (!f.read(magic.data(), static_cast<std::streamsize>(magic.size())) || magic != kMagic)
    throw InputError({path, 0, 0, {}, {}}, "not an MCAP file (no MCAP magic at byte 0)");
  ReadState st{path, on_message, {}, {}, {}};
  std::uint32_t crc = crc32(0, magic);
  std::uint64_t at = magic.size();
  bool in_summary = false;
  std::uint64_t summary_start = 0;
  std::uint32_t summary_crc = 0;
  std::vector<std::uint8_t> content;
  for (;;) {
    char head[9];
    f.read(head, 9);
    if (f.gcount() == 0)
      throw InputError({path, 0, 0, {}, {}},
                       fmt::format("ends at byte {} without a Footer record (truncated?)", at));
    if (f.gcount() < 9)
      throw InputError(
          {path, 0, 0, {}, {}},
          fmt::format("truncated: a record header at byte {} is cut short after {} bytes", at, f.gcount()));
    const auto op = static_cast<std::uint8_t>(head[0]);
    std::uint64_t len = 0;
    std::memcpy(&len, head + 1, 8);
    content.resize(static_cast<std::size_t>(std::min<std::uint64_t>(len, std::uint64_t{1} << 40U)));
    f.read(reinterpret_cast<char*>(content.data()),
           static_cast<std::streamsize>(len));  // NOLINT(*-reinterpret-cast)
    if (static_cast<std::uint64_t>(f.gcount()) != len)
      throw InputError(
          {path, 0, 0, op_name(op), {}},
          fmt::format("truncated: the {} record at byte {} claims {} bytes, the file ends after {}",
                      op_name(op), at, len, f.gcount()));
    const std::string_view raw_head(head, 9);
    In in(content, path, op, at);
    if (op == kFooter) {
      summary_start = in.get<std::uint64_t>("summary_start");
      in.get<std::uint64_t>("summary_offset_start");
      const auto want = in.get<std::uint32_t>("summary_crc");
      summary_crc =
          crc32(crc32(summary_crc, raw_head), as_chars(std::span<const std::uint8_t>(content).first(16)));
      if (want != 0 && summary_start != 0) {
        if (want != summary_crc)
          in.fail(fmt::format("bad summary CRC: {:08x}, the footer states {:08x}", summary_crc, want));
        st.report.summary_crc_checked = true;
      }
      std::string tail(kMagic.size(), '\0');
      if (!f.read(tail.data(), static_cast<std::streamsize>(tail.size())) || tail != kMagic)
        throw InputError({path, 0, 0, {}, {}},
                         fmt::format("no closing MCAP magic after the Footer record at byte {}", at));
      return st.report;
    }
    if (in_summary) {
      summary_crc = crc32(crc32(summary_crc, raw_head), as_chars(content));
    } else if (op == kDataEnd) {
      const auto want = in.get<std::uint32_t>("data_section_crc");
      if (want != 0) {
        if (want != crc)
          in.fail(fmt::format("bad data section CRC: {:08x}, the record states {:08x}", crc, want));
        st.report.data_crc_checked = true;
      }
      in_summary = true;
    } else {
      crc = crc32(crc32(crc, raw_head), as_chars(content));
      if (op != kHeader) on_record(st, op, in, at, 0);
    }
    at += 9 + len;
  }
}

}  // namespace imulab::host::mcap
