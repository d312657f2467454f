#include <handlab/server/acquisition/liberty_codec.h>

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

namespace handlab::server::liberty {
namespace {

static_assert(std::endian::native == std::endian::little, "the wire is little-endian");

constexpr std::size_t kHeader = 8;

template <class T>
T read_le(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof v);  // little-endian host, unaligned input
  return v;
}

// Writes v at p and advances p (the buffer is sized beforehand).
template <class T>
void write_le(std::uint8_t*& p, T v) {
  std::memcpy(p, &v, sizeof v);
  p += sizeof v;
}

template <std::size_t N>
std::array<float, N> floats(const std::uint8_t* p) {
  std::array<float, N> a;
  for (std::size_t i = 0; i < N; ++i) a[i] = read_le<float>(p + 4 * i);
  return a;
}

// Error bytes a device sends (§5): none (0, ' '), command errors 1..36, real-time letters.
bool known_error_byte(std::uint8_t e) {
  return e == 0 || e == ' ' || (e >= 1 && e <= 36) || (e >= 'a' && e <= 'g') || e == 'u' ||
         (e >= 'A' && e <= 'G') || e == 'I';
}

bool known_command(std::uint8_t c) {
  return c == kCommandContinuous || c == kCommandSingle || c == 'c' || c == 'p' ||
         c == kCommandStationMap || c == 0x16 /* ^V */;
}

int value_count(Item i) {
  switch (i) {
    case Item::position:
    case Item::position_ext:
    case Item::euler:
    case Item::euler_ext:
      return 3;
    case Item::quaternion:
      return 4;
    case Item::direction_cosines:
      return 9;
    case Item::timestamp:
    case Item::frame_count:
    case Item::stylus:
    case Item::distortion:
    case Item::sync:
      return 1;
    case Item::space:
    case Item::crlf:
      return 0;
  }
  return 0;
}

}  // namespace

std::optional<std::size_t> binary_size(int code) {
  switch (code) {
    case 0:
      return 1;
    case 1:
      return 2;
    case 2:
    case 3:
    case 4:
    case 5:
      return 12;
    case 6:
      return 36;
    case 7:
      return 16;
    case 8:
    case 9:
    case 10:
    case 11:
    case 12:
      return 4;
    default:
      return std::nullopt;
  }
}

std::optional<std::vector<Item>> parse_output_list(std::string_view list) {
  std::vector<Item> items;
  while (!list.empty()) {
    const auto comma = list.find(',');
    const std::string_view field = list.substr(0, comma);
    int code = -1;
    const auto [end, ec] = std::from_chars(field.data(), field.data() + field.size(), code);
    if (ec != std::errc() || end != field.data() + field.size() || !binary_size(code))
      return std::nullopt;
    items.push_back(static_cast<Item>(code));
    if (comma == std::string_view::npos) break;
    list.remove_prefix(comma + 1);
  }
  if (items.empty()) return std::nullopt;
  return items;
}

std::size_t payload_size(const std::vector<Item>& items) {
  std::size_t n = 0;
  for (Item i : items) n += *binary_size(static_cast<int>(i));
  return n;
}

Decoder::Decoder(Config config) : config_(std::move(config)) {}

bool Decoder::valid_header(const std::uint8_t* h) const {
  const auto preamble = read_le<std::uint16_t>(h);
  if (std::find(config_.preambles.begin(), config_.preambles.end(), preamble) ==
      config_.preambles.end())
    return false;
  const int station = h[2];
  const std::uint8_t command = h[3];
  // A reply to a refused command (codes 1..36; 0x20 = 32 is "no error" in practice).
  const bool command_error = h[4] >= 1 && h[4] <= 36 && h[4] != ' ';
  if (!known_error_byte(h[4]) || !(known_command(command) || command_error)) return false;
  if (station > config_.max_station || (station == 0 && command != kCommandStationMap))
    return false;
  return read_le<std::uint16_t>(h + 6) <= config_.max_payload;
}

void Decoder::feed(std::span<const std::uint8_t> bytes, std::vector<Record>& out) {
  buffer_.insert(buffer_.end(), bytes.begin(), bytes.end());
  for (;;) {
    if (buffer_.size() - start_ < kHeader) break;
    const std::uint8_t* h = buffer_.data() + start_;
    if (!valid_header(h)) {
      if (!skipping_) ++resync_events_;
      skipping_ = true;
      ++skipped_bytes_;
      ++start_;
      continue;
    }
    const std::size_t size = read_le<std::uint16_t>(h + 6);
    if (buffer_.size() - start_ < kHeader + size) break;  // wait for the rest
    skipping_ = false;
    Record r;
    r.preamble = read_le<std::uint16_t>(h);
    r.station = h[2];
    r.command = h[3];
    r.error = h[4];
    r.payload.assign(h + kHeader, h + kHeader + size);
    const bool pno = r.command == kCommandContinuous || r.command == kCommandSingle ||
                     r.command == 'c' || r.command == 'p';
    if (pno && !r.device_error()) {
      r.layout_ok = decode_payload(config_.items, r);
      if (!r.layout_ok) ++layout_mismatches_;
    }
    out.push_back(std::move(r));
    start_ += kHeader + size;
  }
  if (start_ > 0 && (start_ > 4096 || start_ == buffer_.size())) {  // compact now and then
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(start_));
    start_ = 0;
  }
}

bool decode_payload(const std::vector<Item>& items, Record& r) {
  if (r.payload.size() != payload_size(items)) return false;
  const std::uint8_t* p = r.payload.data();
  for (Item i : items) {
    switch (i) {
      case Item::position:
      case Item::position_ext:
        r.position = floats<3>(p);
        break;
      case Item::euler:
      case Item::euler_ext:
        r.euler = floats<3>(p);
        break;
      case Item::quaternion:
        r.quaternion = floats<4>(p);
        break;
      case Item::timestamp:
        r.timestamp_ms = read_le<std::uint32_t>(p);
        break;
      case Item::frame_count:
        r.frame_count = read_le<std::uint32_t>(p);
        break;
      case Item::stylus:
        r.stylus = read_le<std::uint32_t>(p);
        break;
      case Item::distortion:
        r.distortion = read_le<std::int32_t>(p);
        break;
      default:
        break;  // space, CR LF, direction cosines, sync: carried in the payload only
    }
    p += *binary_size(static_cast<int>(i));
  }
  return true;
}

std::vector<std::uint8_t> encode(const Record& r, const std::vector<Item>& items) {
  const std::size_t size = payload_size(items);
  std::vector<std::uint8_t> out(kHeader + size);
  std::uint8_t* p = out.data();
  write_le<std::uint16_t>(p, r.preamble);
  write_le<std::uint8_t>(p, static_cast<std::uint8_t>(r.station));
  write_le<std::uint8_t>(p, r.command);
  write_le<std::uint8_t>(p, r.error);
  write_le<std::uint8_t>(p, 0);
  write_le<std::uint16_t>(p, static_cast<std::uint16_t>(size));
  const auto put = [&](const auto& values, std::size_t n) {
    for (std::size_t k = 0; k < n; ++k) write_le<float>(p, values ? (*values)[k] : 0.0f);
  };
  for (Item i : items) {
    switch (i) {
      case Item::space:
        write_le<std::uint8_t>(p, ' ');
        break;
      case Item::crlf:
        write_le<std::uint8_t>(p, '\r');
        write_le<std::uint8_t>(p, '\n');
        break;
      case Item::position:
      case Item::position_ext:
        put(r.position, 3);
        break;
      case Item::euler:
      case Item::euler_ext:
        put(r.euler, 3);
        break;
      case Item::quaternion:
        put(r.quaternion, 4);
        break;
      case Item::direction_cosines:
        p += 36;  // zeros
        break;
      case Item::timestamp:
        write_le<std::uint32_t>(p, r.timestamp_ms.value_or(0));
        break;
      case Item::frame_count:
        write_le<std::uint32_t>(p, r.frame_count.value_or(0));
        break;
      case Item::stylus:
        write_le<std::uint32_t>(p, r.stylus.value_or(0));
        break;
      case Item::distortion:
        write_le<std::int32_t>(p, r.distortion.value_or(0));
        break;
      case Item::sync:
        p += 4;  // zeros
        break;
    }
  }
  return out;
}

std::optional<Record> parse_ascii(std::string_view line, const std::vector<Item>& items) {
  std::vector<std::string_view> tokens;
  for (std::size_t i = 0; i < line.size();) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
    const std::size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t' && line[i] != '\r') ++i;
    if (i > start) tokens.push_back(line.substr(start, i - start));
  }
  if (tokens.empty()) return std::nullopt;
  Record r;
  std::string_view head = tokens[0];
  std::size_t next = 1;
  if (!head.empty() && std::isalpha(static_cast<unsigned char>(head.back()))) {  // "01A"
    r.error = static_cast<std::uint8_t>(head.back());
    head.remove_suffix(1);
  } else if (tokens.size() > 1 && tokens[1].size() == 1 &&
             std::isalpha(static_cast<unsigned char>(tokens[1][0]))) {  // "01 A"
    r.error = static_cast<std::uint8_t>(tokens[1][0]);
    next = 2;
  }
  const auto [end, ec] = std::from_chars(head.data(), head.data() + head.size(), r.station);
  if (ec != std::errc() || end != head.data() + head.size() || r.station < 1 || r.station > 16)
    return std::nullopt;
  r.command = kCommandSingle;
  std::vector<double> values;
  for (std::size_t t = next; t < tokens.size(); ++t) {
    double v = 0;
    std::string_view s = tokens[t];
    if (!s.empty() && s.front() == '+') s.remove_prefix(1);
    const auto res = std::from_chars(s.data(), s.data() + s.size(), v);
    if (res.ec != std::errc() || res.ptr != s.data() + s.size()) return std::nullopt;
    values.push_back(v);
  }
  std::size_t want = 0;
  for (Item i : items) want += static_cast<std::size_t>(value_count(i));
  if (values.size() != want) return std::nullopt;
  // A value that does not fit its field (a float beyond float's range, a counter that is not a
  // whole number of its type) makes the line damaged, not a converted value.
  for (const double v : values)
    if (!(std::abs(v) <= std::numeric_limits<float>::max())) return std::nullopt;
  std::size_t k = 0;
  bool fits = true;
  const auto take = [&](auto& field, std::size_t n) {
    std::remove_reference_t<decltype(*field)> a{};
    for (std::size_t j = 0; j < n; ++j) a[j] = static_cast<float>(values[k++]);
    field = a;
  };
  const auto whole = [&](auto& field) {
    using T = std::remove_reference_t<decltype(*field)>;
    const double v = values[k++];
    if (v < static_cast<double>(std::numeric_limits<T>::min()) ||
        v > static_cast<double>(std::numeric_limits<T>::max()) || v != std::floor(v)) {
      fits = false;
      return;
    }
    field = static_cast<T>(v);
  };
  for (Item i : items) {
    switch (i) {
      case Item::position:
      case Item::position_ext:
        take(r.position, 3);
        break;
      case Item::euler:
      case Item::euler_ext:
        take(r.euler, 3);
        break;
      case Item::quaternion:
        take(r.quaternion, 4);
        break;
      case Item::timestamp:
        whole(r.timestamp_ms);
        break;
      case Item::frame_count:
        whole(r.frame_count);
        break;
      case Item::stylus:
        whole(r.stylus);
        break;
      case Item::distortion:
        whole(r.distortion);
        break;
      default:
        k += static_cast<std::size_t>(value_count(i));
    }
  }
  if (!fits) return std::nullopt;
  return r;
}

std::string format_ascii(const Record& r, const std::vector<Item>& items) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%02d %c", r.station, r.error == 0 ? ' ' : r.error);
  std::string line = buf;
  const auto put = [&](const auto& values, std::size_t n, const char* fmt) {
    for (std::size_t k = 0; k < n; ++k) {
      std::snprintf(buf, sizeof buf, fmt, values ? static_cast<double>((*values)[k]) : 0.0);
      line += buf;
    }
  };
  for (Item i : items) {
    switch (i) {
      case Item::position:
      case Item::position_ext:
        put(r.position, 3, "%9.3f");
        break;
      case Item::euler:
      case Item::euler_ext:
        put(r.euler, 3, "%9.3f");
        break;
      case Item::quaternion:
        put(r.quaternion, 4, "%9.4f");
        break;
      case Item::timestamp:
        line += " " + std::to_string(r.timestamp_ms.value_or(0));
        break;
      case Item::frame_count:
        line += " " + std::to_string(r.frame_count.value_or(0));
        break;
      case Item::stylus:
        line += " " + std::to_string(r.stylus.value_or(0));
        break;
      case Item::distortion:
        line += " " + std::to_string(r.distortion.value_or(0));
        break;
      case Item::direction_cosines:
        for (int k = 0; k < 9; ++k) line += "    0.000";
        break;
      case Item::sync:
        line += " 0";
        break;
      case Item::space:
      case Item::crlf:
        break;
    }
  }
  return line + "\r\n";
}

std::size_t record_bytes(const std::vector<Item>& items, bool ascii) {
  Record r;
  r.station = 16;
  r.position = {-99.999f, -99.999f, -99.999f};
  r.euler = {-179.999f, -179.999f, -179.999f};
  r.quaternion = {-0.9999f, -0.9999f, -0.9999f, -0.9999f};
  r.timestamp_ms = r.frame_count = r.stylus = 99'999'999;
  r.distortion = 99'999'999;
  return ascii ? format_ascii(r, items).size() : encode(r, items).size();
}

}  // namespace handlab::server::liberty
