#pragma once
// XDF files (the Lab Streaming Layer's LabRecorder): their chunk structure checked here, their
// samples decoded by Debian's libxdf.
//
// libxdf 0.99.8 trusts the file: a truncated file loads with half its samples, a corrupted
// sample count hangs or aborts it, and it reads each XML chunk as a C string past its end. So
// every chunk is checked first (XDF 1.0: lengths, tags, stream ids, each sample's time stamp and
// values against its stream's header), and libxdf reads a copy that holds only the streams HandLab
// can use (numeric streams of 64 channels, marker streams of one string channel), each XML chunk
// ending in a NUL; what it prints to std::cout is discarded.
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace handlab::api::io {

struct XdfStream {
  std::uint32_t id = 0;  // the file's stream id
  std::string name, type, source_id;
  std::string format;  // channel_format: float32, double64, string, int8, int16, int32, int64
  int channels = 0;
  double nominal_rate_hz = 0.0;     // 0: irregular
  std::vector<std::string> labels;  // desc/channels/channel/label in order (may be empty)
  std::string subject;              // desc/subject/id, when the header names one
  std::uint64_t samples = 0;        // in the file's Samples chunks
  // Decoded by libxdf (read_xdf; numeric streams of 64 channels only):
  std::vector<double> time_stamps;  // with the stream's clock offsets applied (libxdf: each plus
                                    // the last offset measured before it, or the first one)
  std::vector<float> values;        // sample-major: sample i, channel c at i * channels + c
  std::vector<std::pair<double, double>> clock_offsets;  // (collection time, offset) as stored
};

struct XdfMarker {
  std::string text;
  double time = 0.0;       // with its stream's clock offsets applied
  std::size_t stream = 0;  // index into XdfRecording::streams
};

struct XdfRecording {
  std::vector<XdfStream> streams;  // in the order of their headers
  std::vector<XdfMarker> markers;  // of the string streams of one channel, in the file's order
};

// The largest file read_xdf takes (its decoded samples stay within a few times this).
inline constexpr std::size_t kMaxXdfBytes = std::size_t{1} << 30;

// Checks `bytes` against the XDF 1.0 chunk structure and returns every stream's header and sample
// count (no values). Throws InputError(source, 0, "byte N", what is wrong) at the first fault.
XdfRecording check_xdf(std::string_view bytes, const std::string& source);

// check_xdf, then libxdf's decoding of the streams HandLab can use (see above). Not reentrant
// with other users of std::cout's buffer: calls are serialised.
XdfRecording read_xdf(std::string_view bytes, const std::string& source);

}  // namespace handlab::api::io
