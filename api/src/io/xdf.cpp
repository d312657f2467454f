#include <handlab/api/errors.h>
#include <handlab/api/io/temp_file.h>
#include <handlab/api/io/xdf.h>
#include <unistd.h>
#include <xdf.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <iostream>
#include <map>
#include <mutex>
#include <pugixml.hpp>
#include <streambuf>

namespace handlab::api::io {
namespace {

enum Tag : std::uint16_t {
  kFileHeader = 1,
  kStreamHeader = 2,
  kSamples = 3,
  kClockOffset = 4,
  kBoundary = 5,
  kStreamFooter = 6
};

std::size_t value_bytes(const std::string& format) {
  static const std::map<std::string, std::size_t, std::less<>> sizes{
      {"int8", 1},    {"int16", 2},    {"int32", 4}, {"int64", 8},
      {"float32", 4}, {"double64", 8}, {"string", 0}};
  const auto it = sizes.find(format);
  return it == sizes.end() ? SIZE_MAX : it->second;
}

// A stream libxdf is given: numbers in 64 channels (16 stations × w, x, y, z) or markers, with
// samples (0.99.8 reads the first time stamp of a numeric stream that has none).
bool usable(const XdfStream& s) {
  return s.samples > 0 && ((s.format == "string" && s.channels == 1) ||
                           ((s.format == "float32" || s.format == "double64") && s.channels == 64));
}

// Where a chunk's content lies in the file, for the copy libxdf reads.
struct Chunk {
  std::uint16_t tag;
  std::size_t stream;  // index into the streams (not for the file header)
  std::size_t begin, end;
};

// What libxdf is given at most: its marker and clock-offset handling is quadratic in them.
constexpr std::uint64_t kMaxMarkers = 100000, kMaxClockOffsets = 100000;
// Clock offsets beyond a day are not a clock's (LSL measures milliseconds).
constexpr double kMaxOffsetS = 86400;

class Checker {
 public:
  Checker(std::string_view bytes, const std::string& source) : b_(bytes), source_(source) {}

  void run() {
    if (b_.substr(0, 4) != "XDF:") fail(0, "not an XDF file: it does not begin with \"XDF:\"");
    pos_ = 4;
    for (std::size_t n = 1; pos_ < b_.size(); ++n) {
      chunk_ = n;
      const std::size_t at = pos_;
      const std::uint64_t length = varlen(b_.size(), "its length");
      if (length < 2) fail(at, "a length of " + std::to_string(length) + " has no room for a tag");
      if (length > b_.size() - pos_)
        fail(at, "its length of " + std::to_string(length) + " bytes runs past the end of the " +
                     "file, which has " + std::to_string(b_.size() - pos_) +
                     " bytes left (a truncated file?)");
      const std::size_t end = pos_ + static_cast<std::size_t>(length);
      const auto tag = read<std::uint16_t>(end, "its tag");
      if (n == 1 && tag != kFileHeader) fail(at, "the first chunk must be the FileHeader (tag 1)");
      switch (tag) {
        case kFileHeader:
          file_header(at, end);
          break;
        case kStreamHeader:
          stream_header(end);
          break;
        case kSamples:
          samples(end);
          break;
        case kClockOffset:
          clock_offset(end);
          break;
        case kStreamFooter:
          stream_footer(end);
          break;
        default:
          pos_ = end;  // Boundary chunks and tags after XDF 1.0: nothing to check
      }
      if (pos_ != end)
        fail(pos_, std::to_string(end - pos_) + " bytes are left over at the end of the chunk");
    }
    if (chunk_ == 0) fail(4, "the file has no chunk: an XDF file begins with its FileHeader");
  }

  XdfRecording recording;
  std::vector<Chunk> chunks;  // every FileHeader, StreamHeader, Samples, ClockOffset, Footer

 private:
  [[noreturn]] void fail(std::size_t at, const std::string& what) const {
    throw InputError(source_, 0, "byte " + std::to_string(at),
                     chunk_ ? "chunk " + std::to_string(chunk_) + ": " + what : what);
  }

  template <class T>
  T read(std::size_t end, const char* what) {
    if (pos_ > end || end - pos_ < sizeof(T))
      fail(pos_, std::string(what) + " runs past the end of the chunk");
    T v;
    std::memcpy(&v, b_.data() + pos_, sizeof v);  // XDF is little-endian, as are our hosts
    pos_ += sizeof v;
    return v;
  }

  // [NumLengthBytes: 1, 4 or 8][that many bytes]
  std::uint64_t varlen(std::size_t end, const std::string& what) {
    const std::size_t at = pos_;
    switch (read<std::uint8_t>(end, what.c_str())) {
      case 1:
        return read<std::uint8_t>(end, what.c_str());
      case 4:
        return read<std::uint32_t>(end, what.c_str());
      case 8:
        return read<std::uint64_t>(end, what.c_str());
      default:
        fail(at, what + " is a variable-length integer of " +
                     std::to_string(static_cast<unsigned char>(b_[at])) +
                     " bytes; XDF allows 1, 4 or 8");
    }
  }

  pugi::xml_node xml(std::size_t begin, std::size_t end, pugi::xml_document& doc) {
    const pugi::xml_parse_result r = doc.load_buffer(b_.data() + begin, end - begin);
    if (!r)
      fail(begin + static_cast<std::size_t>(r.offset),
           std::string("its XML does not parse: ") + r.description());
    const pugi::xml_node info = doc.child("info");
    if (!info) fail(begin, "its XML has no <info> element");
    return info;
  }

  void file_header(std::size_t at, std::size_t end) {
    if (seen_header_) fail(at, "a second FileHeader");
    seen_header_ = true;
    pugi::xml_document doc;
    const std::string version = xml(pos_, end, doc).child_value("version");
    if (!version.starts_with("1."))
      fail(pos_, "XDF version '" + excerpt(version) + "'; this reader knows 1.x");
    chunks.push_back({kFileHeader, 0, pos_, end});
    pos_ = end;
  }

  // The chunk's stream id and the stream's index (a new one for a header).
  std::pair<std::uint32_t, std::size_t> stream_of(std::size_t end, bool header) {
    const std::size_t at = pos_;
    const auto id = read<std::uint32_t>(end, "its stream id");
    const auto it = index_.find(id);
    if (header && it != index_.end()) fail(at, "a second header for stream " + std::to_string(id));
    if (!header && it == index_.end())
      fail(at, "stream " + std::to_string(id) + " has no StreamHeader before this chunk");
    return {id, header ? recording.streams.size() : it->second};
  }

  void stream_header(std::size_t end) {
    const auto [id, index] = stream_of(end, true);
    pugi::xml_document doc;
    const pugi::xml_node info = xml(pos_, end, doc);
    XdfStream s;
    s.id = id;
    s.name = info.child_value("name");
    s.type = info.child_value("type");
    s.source_id = info.child_value("source_id");
    s.format = info.child_value("channel_format");
    if (value_bytes(s.format) == SIZE_MAX)
      fail(pos_, "stream " + std::to_string(id) + ": channel_format '" + excerpt(s.format) +
                     "' is none of int8, int16, int32, int64, float32, double64, string");
    const std::string count = info.child_value("channel_count");
    char* count_end = nullptr;
    const long channels = std::strtol(count.c_str(), &count_end, 10);
    if (count.empty() || *count_end != '\0' || channels < 1 || channels > 65535)
      fail(pos_, "stream " + std::to_string(id) + ": channel_count '" + excerpt(count) +
                     "' is not a whole number from 1 to 65535");
    s.channels = static_cast<int>(channels);
    const std::string rate = info.child_value("nominal_srate");
    char* rate_end = nullptr;
    s.nominal_rate_hz = std::strtod(rate.c_str(), &rate_end);
    if (rate.empty() || *rate_end != '\0' || !(s.nominal_rate_hz >= 0 && s.nominal_rate_hz <= 1e6))
      fail(pos_, "stream " + std::to_string(id) + ": nominal_srate '" + excerpt(rate) +
                     "' is not a rate in Hz from 0 (an irregular stream) to 1000000");
    const pugi::xml_node desc = info.child("desc");
    for (pugi::xml_node c = desc.child("channels").child("channel"); c;
         c = c.next_sibling("channel"))
      s.labels.emplace_back(c.child_value("label"));
    s.subject = desc.child("subject").child_value("id");
    index_[id] = index;
    recording.streams.push_back(std::move(s));
    chunks.push_back({kStreamHeader, index, pos_, end});
    pos_ = end;
  }

  void samples(std::size_t end) {
    const std::size_t index = stream_of(end, false).second;
    XdfStream& s = recording.streams[index];
    const std::size_t begin = pos_ - 4;
    const std::uint64_t count = varlen(end, "its sample count");
    const std::size_t width = value_bytes(s.format);
    for (std::uint64_t i = 0; i < count; ++i) {
      const auto sample_name = [&] {  // for messages only: made when one is needed
        return "sample " + std::to_string(i + 1) + " of " + std::to_string(count) + " (stream " +
               std::to_string(s.id) + ")";
      };
      if (pos_ >= end)
        fail(pos_, sample_name() +
                       " runs past the end of the chunk: it holds fewer samples than it says");
      const std::size_t at = pos_;
      const auto stamp = read<std::uint8_t>(end, "a time stamp");
      if (stamp == 8) {
        const auto t = read<double>(end, "a sample's time stamp");
        if (!std::isfinite(t))
          fail(at + 1, sample_name() + ": its time stamp is not a finite number");
      } else if (stamp != 0) {
        fail(at, sample_name() + ": a time stamp of " + std::to_string(stamp) +
                     " bytes; XDF allows 0 or 8");
      }
      if (width == 0) {  // strings: [NumLengthBytes][Length][bytes] per channel
        for (int c = 0; c < s.channels; ++c) {
          const std::uint64_t n = varlen(end, "a string's length");
          if (n > end - pos_)
            fail(pos_, sample_name() + ": a string of " + std::to_string(n) +
                           " bytes runs past the end of the chunk");
          pos_ += static_cast<std::size_t>(n);
        }
      } else {
        const std::size_t n = width * static_cast<std::size_t>(s.channels);
        if (n > end - pos_)
          fail(pos_, sample_name() + ": its " + std::to_string(s.channels) + " values of " +
                         s.format + " run past the end of the chunk");
        pos_ += n;
      }
    }
    s.samples += count;
    if (s.format == "string" && s.samples > kMaxMarkers)
      fail(begin, "stream " + std::to_string(s.id) + " has more than " +
                      std::to_string(kMaxMarkers) + " markers");
    chunks.push_back({kSamples, index, begin, end});
  }

  void clock_offset(std::size_t end) {
    const std::size_t begin = pos_;
    const std::size_t index = stream_of(end, false).second;
    const auto time = read<double>(end, "its collection time");
    const auto value = read<double>(end, "its offset");
    if (!std::isfinite(time) || !(std::abs(value) <= kMaxOffsetS))
      fail(begin + 4, "a clock offset of " + std::to_string(value) + " s at " +
                          std::to_string(time) + " s: not a finite number of at most a day");
    auto& offsets = recording.streams[index].clock_offsets;
    if (offsets.size() == kMaxClockOffsets)
      fail(begin, "more than " + std::to_string(kMaxClockOffsets) + " clock offsets of stream " +
                      std::to_string(recording.streams[index].id));
    offsets.emplace_back(time, value);
    chunks.push_back({kClockOffset, index, begin, end});
  }

  void stream_footer(std::size_t end) {
    const std::size_t index = stream_of(end, false).second;
    pugi::xml_document doc;
    xml(pos_, end, doc);
    chunks.push_back({kStreamFooter, index, pos_, end});
    pos_ = end;
  }

  std::string_view b_;
  const std::string& source_;
  std::size_t pos_ = 0;
  std::size_t chunk_ = 0;
  bool seen_header_ = false;
  std::map<std::uint32_t, std::size_t> index_;  // stream id → index
};

// [NumLengthBytes][Length] of a chunk as libxdf reads it.
void put_length(std::string& out, std::uint64_t n) {
  const auto put = [&](auto v) {
    out += static_cast<char>(sizeof v);
    out.append(reinterpret_cast<const char*>(&v), sizeof v);
  };
  if (n <= 0xFF)
    put(static_cast<std::uint8_t>(n));
  else if (n <= 0xFFFFFFFFu)
    put(static_cast<std::uint32_t>(n));
  else
    put(n);
}

// The file libxdf reads: the usable streams' chunks, each XML one ending in a NUL.
std::string libxdf_copy(std::string_view bytes, const Checker& c, std::vector<std::size_t>& order) {
  std::string out = "XDF:";
  std::vector<bool> first(c.recording.streams.size(), true);
  for (const Chunk& k : c.chunks) {
    if (k.tag != kFileHeader && !usable(c.recording.streams[k.stream])) continue;
    const bool text = k.tag == kFileHeader || k.tag == kStreamHeader || k.tag == kStreamFooter;
    const bool with_id = k.tag == kStreamHeader || k.tag == kStreamFooter;
    std::string content;
    if (with_id) {
      const std::uint32_t id = c.recording.streams[k.stream].id;
      content.append(reinterpret_cast<const char*>(&id), 4);
    }
    content.append(bytes.substr(k.begin, k.end - k.begin));
    if (text) content += '\0';
    put_length(out, content.size() + 2);
    const auto tag = k.tag;
    out.append(reinterpret_cast<const char*>(&tag), 2);
    out += content;
    if (k.tag != kFileHeader && first[k.stream]) {  // libxdf numbers streams by first sight
      first[k.stream] = false;
      order.push_back(k.stream);
    }
  }
  return out;
}

class NullBuffer : public std::streambuf {
 protected:
  int overflow(int c) override { return c; }
  std::streamsize xsputn(const char*, std::streamsize n) override { return n; }
};

// An unnamed file in the temporary directory holding `content`, open for reading.
int temporary_file(const std::string& content) {
  const int fd = anonymous_file();
  for (std::size_t done = 0; done < content.size();) {
    const ssize_t n = ::write(fd, content.data() + done, content.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int e = errno;
      ::close(fd);
      throw std::runtime_error("cannot write a temporary file: " + std::string(std::strerror(e)));
    }
    done += static_cast<std::size_t>(n);
  }
  return fd;
}

}  // namespace

XdfRecording check_xdf(std::string_view bytes, const std::string& source) {
  Checker c(bytes, source);
  c.run();
  return std::move(c.recording);
}

XdfRecording read_xdf(std::string_view bytes, const std::string& source) {
  if (bytes.size() > kMaxXdfBytes)
    throw InputError(source, 0, "",
                     "an XDF file of " + std::to_string(bytes.size()) +
                         " bytes is over the limit of " + std::to_string(kMaxXdfBytes));
  Checker c(bytes, source);
  c.run();
  std::vector<std::size_t> order;  // libxdf's stream k is our stream order[k]
  const int fd = temporary_file(libxdf_copy(bytes, c, order));
  Xdf xdf;
  int loaded;
  {
    static std::mutex mutex;  // one load at a time: std::cout's buffer is swapped meanwhile
    const std::lock_guard lock(mutex);
    static NullBuffer null;  // outlives a writer that took the buffer during the swap
    std::streambuf* const was = std::cout.rdbuf(&null);
    try {
      loaded = xdf.load_xdf("/proc/self/fd/" + std::to_string(fd));
    } catch (...) {
      std::cout.rdbuf(was);
      ::close(fd);
      throw;
    }
    std::cout.rdbuf(was);
  }
  ::close(fd);
  if (loaded != 0 || xdf.streams.size() != order.size())
    throw std::runtime_error("libxdf could not load " + source + " (it answered " +
                             std::to_string(loaded) + ")");
  XdfRecording out = std::move(c.recording);
  for (std::size_t k = 0; k < order.size(); ++k) {
    XdfStream& s = out.streams[order[k]];
    Xdf::Stream& x = xdf.streams[k];
    if (s.format == "string") continue;
    const std::size_t n = x.time_stamps.size(), channels = static_cast<std::size_t>(s.channels);
    if (n != s.samples || x.time_series.size() != channels)
      throw std::runtime_error("libxdf decoded " + std::to_string(n) + " samples of stream " +
                               std::to_string(s.id) + " in " + source + ", which holds " +
                               std::to_string(s.samples));
    s.time_stamps = std::move(x.time_stamps);
    s.values.resize(n * channels);
    for (std::size_t ch = 0; ch < channels; ++ch) {
      if (x.time_series[ch].size() != n)
        throw std::runtime_error("libxdf decoded channels of unequal length in " + source);
      for (std::size_t i = 0; i < n; ++i) s.values[i * channels + ch] = x.time_series[ch][i];
    }
  }
  for (const auto& [event, k] : xdf.eventMap)
    out.markers.push_back({event.first, event.second, order[static_cast<std::size_t>(k)]});
  return out;
}

}  // namespace handlab::api::io
