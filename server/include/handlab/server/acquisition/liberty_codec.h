#pragma once
// The Polhemus Liberty wire format (shared/liberty-protocol.md): binary records after F1, ASCII
// lines after F0, and the output list of the O command. Decoding happens here, once: byte order,
// float width and component order are converted at this edge. What public sources leave
// unverified (accepted preambles, command bytes, ASCII field widths) is configurable.
// Not thread-safe; one Decoder per device connection.
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace handlab::server::liberty {

// Output-list item codes of the O command (§4).
enum class Item : std::uint8_t {
  space = 0,
  crlf = 1,
  position = 2,
  position_ext = 3,
  euler = 4,
  euler_ext = 5,
  direction_cosines = 6,
  quaternion = 7,  // w, x, y, z
  timestamp = 8,   // uint32 ms
  frame_count = 9,
  stylus = 10,
  distortion = 11,
  sync = 12,
};

// Binary payload bytes of an item; nullopt for a code we do not know the size of.
std::optional<std::size_t> binary_size(int code);
// Parses an O-command list such as "2,7,8,9" (codes only, no station field).
std::optional<std::vector<Item>> parse_output_list(std::string_view list);
std::size_t payload_size(const std::vector<Item>& items);

inline constexpr std::uint8_t kCommandContinuous = 'C';
inline constexpr std::uint8_t kCommandSingle = 'P';
inline constexpr std::uint8_t kCommandStationMap = 0x15;  // ^U

struct Config {
  std::vector<Item> items{Item::position, Item::quaternion, Item::timestamp, Item::frame_count};
  std::vector<std::uint16_t> preambles{0x594C /* LY */, 0x4150 /* PA */, 0x554C /* LU */};
  int max_station = 16;
  std::size_t max_payload = 1024;
};

// One station's record. The P&O fields are set when the record carries them.
struct Record {
  std::uint16_t preamble = 0x594C;
  int station = 1;                            // 1-based (0 in some replies, e.g. ^U)
  std::uint8_t command = kCommandContinuous;  // the command that produced the record
  std::uint8_t error = ' ';           // 0x00 or ' ' = none; anything else is the device's code
  std::vector<std::uint8_t> payload;  // the raw payload bytes
  bool layout_ok = true;              // the payload size matched the configured output list
  std::optional<std::array<float, 3>> position;
  std::optional<std::array<float, 4>> quaternion;  // w, x, y, z
  std::optional<std::array<float, 3>> euler;
  std::optional<std::uint32_t> timestamp_ms;
  std::optional<std::uint32_t> frame_count;
  std::optional<std::uint32_t> stylus;
  std::optional<std::int32_t> distortion;

  bool device_error() const { return error != 0x00 && error != ' '; }
};

// Streaming binary decoder: feed bytes as they arrive (any split), complete records come out.
// A record is delimited by its header's size field; a header that fails validation (preamble,
// station, command byte, size) is skipped one byte at a time and counted as a resync.
class Decoder {
 public:
  explicit Decoder(Config config = {});
  void feed(std::span<const std::uint8_t> bytes, std::vector<Record>& out);

  std::uint64_t resync_events() const { return resync_events_; }  // runs of skipped bytes
  std::uint64_t skipped_bytes() const { return skipped_bytes_; }
  std::uint64_t layout_mismatches() const { return layout_mismatches_; }
  std::size_t buffered() const { return buffer_.size() - start_; }
  const Config& config() const { return config_; }

 private:
  bool valid_header(const std::uint8_t* h) const;
  Config config_;
  std::vector<std::uint8_t> buffer_;
  std::size_t start_ = 0;
  bool skipping_ = false;
  std::uint64_t resync_events_ = 0, skipped_bytes_ = 0, layout_mismatches_ = 0;
};

// Fills a record's P&O fields from its payload according to `items`; false (fields untouched)
// when the payload size does not match.
bool decode_payload(const std::vector<Item>& items, Record& r);

// Encodes a P&O record with the fields named by `items` (absent fields are zeros): the bytes a
// Liberty sends after F1. The size field is computed.
std::vector<std::uint8_t> encode(const Record& r, const std::vector<Item>& items);

// ASCII (F0) P&O line: station, an optional error letter, then the items' values separated by
// blanks; the CR LF is not part of `line`. nullopt when the line does not parse.
std::optional<Record> parse_ascii(std::string_view line, const std::vector<Item>& items);
// The line a Liberty would send in F0: "%02d" station, ' ', the error char, values ("%9.3f"
// for positions and angles, "%9.4f" for quaternions, integers for counters), then CR LF.
std::string format_ascii(const Record& r, const std::vector<Item>& items);

// The bytes one station's record takes on the line: in binary its header and payload, in ASCII
// the line format_ascii writes for values of full width (positions to ±99.999 cm, counters of
// 8 digits: 4.8 days at 240 Hz).
std::size_t record_bytes(const std::vector<Item>& items, bool ascii);

}  // namespace handlab::server::liberty
