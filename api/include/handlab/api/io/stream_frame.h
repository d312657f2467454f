#pragma once
// Frames from a network bridge: NDJSON, one frame a line, posted to /sessions/{id}/stream.
#include <handlab/api/tracker.h>

#include <cstddef>
#include <string_view>

namespace handlab::api::io {

// A frame's line is about 2 kB (16 quaternions and positions); a longer one is not a frame.
inline constexpr std::size_t kMaxStreamLine = 64 << 10;

// One line: {"frame": N, "t": s, "q": [[w,x,y,z] | null × 16], "p": [[x,y,z] | null × 16]}.
// Throws InputError (source "stream", line `number`, the failing field) when it is not such a
// frame: not JSON, a counter out of 0..2^32−1, a time or value not finite, a quaternion not of
// unit norm within 1e-3.
TrackerFrame parse_stream_frame(std::string_view line, std::size_t number);

}  // namespace handlab::api::io
