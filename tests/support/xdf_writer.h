#pragma once
// A small XDF writer for the tests, written from the public XDF 1.0 specification
// (github.com/sccn/xdf/wiki/Specifications): "XDF:", then chunks of
//   [NumLengthBytes: 1, 4 or 8][Length: that many bytes, little-endian][Tag: uint16][Content]
// with tags 1 FileHeader (XML), 2 StreamHeader ([StreamId uint32][XML]), 3 Samples ([StreamId]
// [NumSampleBytes][NumSamples][samples]), 4 ClockOffset ([StreamId][CollectionTime double]
// [OffsetValue double]), 5 Boundary (16 bytes), 6 StreamFooter ([StreamId][XML]); each sample is
// [TimeStampBytes: 0 or 8][TimeStamp double][values], a string value [NumLengthBytes][Length]
// [bytes]. Every number is little-endian. Nothing here comes from HandLab's reader.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

namespace handlab::test {

class XdfWriter {
 public:
  XdfWriter() {
    bytes_ = "XDF:";
    chunk(1, "<?xml version=\"1.0\"?><info><version>1.0</version></info>");
  }

  // A stream header whose XML is `info` inside <info>…</info>.
  void stream_header(std::uint32_t stream, const std::string& info) {
    chunk(2, id(stream) + "<?xml version=\"1.0\"?><info>" + info + "</info>");
  }

  // A float32 stream of `channels` (labels may be empty) at `rate` Hz.
  static std::string numeric_info(const std::string& name, const std::vector<std::string>& labels,
                                  double rate, const std::string& format = "float32",
                                  const std::string& desc_extra = "") {
    std::string xml = "<name>" + name + "</name><type>MoCap</type><channel_count>" +
                      std::to_string(labels.size()) + "</channel_count><nominal_srate>" +
                      number(rate) + "</nominal_srate><channel_format>" + format +
                      "</channel_format><source_id>test</source_id><desc><channels>";
    for (const auto& l : labels)
      xml += "<channel><label>" + l + "</label><type>Orientation</type></channel>";
    return xml + "</channels>" + desc_extra + "</desc>";
  }

  // A marker stream: one string channel, irregular rate.
  static std::string marker_info(const std::string& name) {
    return "<name>" + name +
           "</name><type>Markers</type><channel_count>1</channel_count><nominal_srate>0"
           "</nominal_srate><channel_format>string</channel_format><source_id>markers"
           "</source_id>";
  }

  // Samples of a float32 (or double64) stream: each row one sample of every channel; a time
  // stamp per sample, or left out (deduced from the rate) where `stamp[i]` is false.
  void float_samples(std::uint32_t stream, const std::vector<double>& t,
                     const std::vector<std::vector<float>>& rows,
                     const std::vector<bool>& stamp = {}) {
    std::string content = id(stream) + length(rows.size());
    for (std::size_t i = 0; i < rows.size(); ++i) {
      if (stamp.empty() || stamp[i]) {
        content += '\x08';
        content += raw(t[i]);
      } else {
        content += '\x00';
      }
      for (const float v : rows[i]) content += raw(v);
    }
    chunk(3, content);
  }

  void double_samples(std::uint32_t stream, const std::vector<double>& t,
                      const std::vector<std::vector<double>>& rows) {
    std::string content = id(stream) + length(rows.size());
    for (std::size_t i = 0; i < rows.size(); ++i) {
      content += '\x08';
      content += raw(t[i]);
      for (const double v : rows[i]) content += raw(v);
    }
    chunk(3, content);
  }

  void string_samples(std::uint32_t stream, const std::vector<double>& t,
                      const std::vector<std::string>& values) {
    std::string content = id(stream) + length(values.size());
    for (std::size_t i = 0; i < values.size(); ++i) {
      content += '\x08';
      content += raw(t[i]);
      content += length(values[i].size()) + values[i];
    }
    chunk(3, content);
  }

  void clock_offset(std::uint32_t stream, double collection_time, double offset) {
    chunk(4, id(stream) + raw(collection_time) + raw(offset));
  }

  void boundary() { chunk(5, std::string(16, '\x42')); }

  void stream_footer(std::uint32_t stream, double first, double last, std::size_t count) {
    chunk(6, id(stream) + "<?xml version=\"1.0\"?><info><first_timestamp>" + number(first) +
                 "</first_timestamp><last_timestamp>" + number(last) +
                 "</last_timestamp><sample_count>" + std::to_string(count) +
                 "</sample_count></info>");
  }

  // A chunk as the specification lays it out, its length in 4 bytes when it needs more than 1.
  void chunk(std::uint16_t tag, const std::string& content) {
    bytes_ += length(content.size() + 2);
    bytes_ += raw(tag);
    bytes_ += content;
  }

  const std::string& bytes() const { return bytes_; }

  template <class T>
  static std::string raw(T v) {
    std::string s(sizeof v, '\0');
    std::memcpy(s.data(), &v, sizeof v);  // little-endian on the machines the tests run on
    return s;
  }

  // [NumLengthBytes][Length]: 1 byte when the value fits, else 4, else 8.
  static std::string length(std::uint64_t n) {
    if (n <= 0xFF) return std::string(1, '\x01') + raw(static_cast<std::uint8_t>(n));
    if (n <= 0xFFFFFFFFu) return std::string(1, '\x04') + raw(static_cast<std::uint32_t>(n));
    return std::string(1, '\x08') + raw(n);
  }

 private:
  static std::string id(std::uint32_t stream) { return raw(stream); }
  static std::string number(double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return buf;
  }

  std::string bytes_;
};

// A small study: two movements (P1, O2) × three trials of `frames` samples at 100 Hz, one after
// the other with 0.5 s between, a marker stream cutting them (trial_start P1 1 … trial_end), 64
// channels labelled s1_qw … s16_qz in station order, each station's value a unit quaternion in
// float32 (rows[i][(s − 1) * 4 + c]), no clock offsets.
struct SmallXdf {
  std::string bytes;
  std::vector<double> t;                 // each sample's time stamp
  std::vector<std::vector<float>> rows;  // each sample's 64 values
};

inline SmallXdf small_xdf_study(int frames = 20, const std::string& desc_extra = "") {
  SmallXdf out;
  std::vector<std::string> labels;
  for (int s = 1; s <= 16; ++s)
    for (const char* c : {"qw", "qx", "qy", "qz"})
      labels.push_back("s" + std::to_string(s) + "_" + c);
  XdfWriter w;
  w.stream_header(1, XdfWriter::numeric_info("Liberty", labels, 100, "float32", desc_extra));
  w.stream_header(2, XdfWriter::marker_info("markers"));
  const char* movements[] = {"P1", "O2"};
  for (int k = 0; k < 6; ++k) {
    const double start = 1.0 + k * (frames / 100.0 + 0.5);
    std::vector<double> t;
    std::vector<std::vector<float>> rows;
    for (int i = 0; i < frames; ++i) {
      t.push_back(start + 0.001 + i / 100.0);
      std::vector<float> row;
      for (int s = 0; s < 16; ++s) {
        const double a = 0.05 * (k * frames + i) + 0.3 * s;
        for (const double v : {std::cos(a / 2), std::sin(a / 2) * 0.6, std::sin(a / 2) * 0.8, 0.0})
          row.push_back(static_cast<float>(v));
      }
      rows.push_back(row);
    }
    w.string_samples(
        2, {start},
        {std::string("trial_start ") + movements[k % 2] + " " + std::to_string(k / 2 + 1)});
    w.float_samples(1, t, rows);
    w.string_samples(2, {t.back() + 0.005}, {"trial_end"});
    out.t.insert(out.t.end(), t.begin(), t.end());
    out.rows.insert(out.rows.end(), rows.begin(), rows.end());
  }
  out.bytes = w.bytes();
  return out;
}

}  // namespace handlab::test
