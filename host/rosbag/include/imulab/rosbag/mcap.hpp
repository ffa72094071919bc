// MCAP files (the mcap.dev format specification, major version 0): a writer that produces what
// Foxglove and PlotJuggler open quickly — chunks (uncompressed, zstd or lz4 frames) each followed by
// its message indexes, then a summary section (schemas, channels, statistics, chunk and metadata
// indexes), summary offsets, and the footer, with the data-section, chunk and summary CRC-32s — and a
// reader that walks the data section front to back (no index needed: a file cut short by a crash
// still reads up to the damage, which it reports), checking every CRC a file carries.
//
// Layout, all integers little-endian: magic 0x89 "MCAP0\r\n"; records of opcode (uint8), content
// length (uint64), content; strings and byte arrays with a uint32 length, maps and arrays with a
// uint32 byte length; magic again at the end.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace imulab::host::mcap {

enum class Compression { None, Zstd, Lz4 };
// "" (none), "zstd", "lz4": the chunk record's compression field.
std::string_view compression_name(Compression c);
// "none", "zstd" or "lz4"; throws std::invalid_argument naming the value.
Compression parse_compression(std::string_view name);

using KeyValues = std::vector<std::pair<std::string, std::string>>;

struct Schema {
  std::uint16_t id = 0;
  std::string name;      // e.g. sensor_msgs/msg/Imu
  std::string encoding;  // e.g. ros2msg
  std::string data;      // the definition text
};

struct Channel {
  std::uint16_t id = 0;
  std::uint16_t schema_id = 0;  // 0: no schema
  std::string topic;
  std::string message_encoding;  // e.g. cdr
  KeyValues metadata;
};

// True when the file starts with the MCAP magic.
bool is_mcap_file(const std::string& path);

// Writes an MCAP stream to `out` (called with the bytes in file order). Schemas and channels go into
// the data section before the first chunk, so declare them before the first message.
class Writer {
 public:
  Writer(std::function<void(std::string_view)> out, Compression compression,
         std::size_t chunk_bytes = std::size_t{1} << 20U, std::string_view profile = "ros2");
  std::uint16_t add_schema(std::string name, std::string encoding, std::string data);
  std::uint16_t add_channel(std::uint16_t schema_id, std::string topic, std::string message_encoding,
                            KeyValues metadata = {});
  // A message with log and publish time `time_ns` (ns since the epoch); its sequence is the count of
  // the channel's messages before it.
  void message(std::uint16_t channel_id, std::uint64_t time_ns, std::string_view data);
  // A Metadata record (written at finish(), indexed in the summary).
  void add_metadata(std::string name, KeyValues entries);
  // Closes the last chunk and writes the data end, the summary, the footer and the closing magic.
  void finish();

 private:
  struct ChunkIndex;
  void emit(std::string_view bytes);
  void flush_chunk();
  std::function<void(std::string_view)> out_;
  Compression compression_;
  std::size_t chunk_bytes_;
  std::uint64_t offset_ = 0;    // bytes written so far
  std::uint32_t data_crc_ = 0;  // running CRC-32 state of the data section
  std::vector<Schema> schemas_;
  std::vector<Channel> channels_;
  std::vector<std::pair<std::string, KeyValues>> metadata_;
  std::vector<std::uint64_t> channel_counts_;
  std::string chunk_;  // the open chunk's records, uncompressed
  std::uint64_t chunk_start_ns_ = 0, chunk_end_ns_ = 0;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_index_;
  std::vector<std::string> chunk_indexes_;  // serialised Chunk Index records
  std::uint64_t messages_ = 0, start_ns_ = 0, end_ns_ = 0;
  bool finished_ = false;
};

// One message as the reader meets it. `record_offset` is the byte of its Message record: in the file,
// or, inside a chunk, in that chunk's uncompressed records (then `chunk_offset` is the Chunk record's
// byte in the file, else 0).
struct MessageView {
  const Channel& channel;
  const Schema* schema;  // nullptr: the channel has none
  std::uint32_t sequence;
  std::uint64_t log_time_ns;
  std::uint64_t publish_time_ns;
  std::span<const std::uint8_t> data;
  std::uint64_t record_offset;
  std::uint64_t chunk_offset;
};
// "Message record at byte N" or "Message record at byte K of the Chunk record at byte N".
std::string describe(const MessageView& m);

struct ReadReport {
  std::uint64_t messages = 0;
  std::uint64_t chunks = 0;
  bool data_crc_checked = false;     // the Data End record carried a CRC, and it matched
  bool summary_crc_checked = false;  // the footer carried a summary CRC, and it matched
  std::vector<std::pair<std::string, KeyValues>> metadata;  // the Metadata records, in file order
};

// Reads `path` front to back, handing every message (in file order) to `on_message`. Throws
// InputError (imulab/io/recording.hpp) naming the file, the byte offset and the record for a file
// that is not MCAP, a record cut short (a truncated file), a bad CRC (chunk, data section or
// summary), a chunk that does not decompress to its stated size, or a message on an undeclared
// channel. What on_message throws passes through.
ReadReport read(const std::string& path, const std::function<void(const MessageView&)>& on_message);

}  // namespace imulab::host::mcap
