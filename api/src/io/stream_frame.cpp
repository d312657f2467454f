#include <handlab/api/errors.h>
#include <handlab/api/io/stream_frame.h>
#include <handlab/api/schema.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

namespace handlab::api::io {

using json = nlohmann::json;

TrackerFrame parse_stream_frame(std::string_view line, std::size_t number) {
  const auto bad = [&](const std::string& field, const std::string& what) {
    return InputError("stream", number, field, what);
  };
  json j;
  try {
    j = parse_json(line, "stream");
  } catch (const InputError& e) {
    throw bad(e.field(), "not JSON: " + e.message());
  }
  if (!j.is_object()) throw bad("", "a frame is a JSON object");
  TrackerFrame f;
  const auto frame = j.find("frame");
  if (frame == j.end() || !frame->is_number_unsigned() || frame->get<std::uint64_t>() > 0xFFFFFFFF)
    throw bad("frame", "must be the frame counter, an integer 0..4294967295");
  f.frame_counter = frame->get<std::uint32_t>();
  const auto t = j.find("t");
  if (t == j.end() || !t->is_number() || !std::isfinite(t->get<double>()))
    throw bad("t", "must be the device time in seconds");
  f.device_time_s = t->get<double>();
  const auto q = j.find("q");
  if (q == j.end() || !q->is_array() || q->size() != 16)
    throw bad("q", "must be 16 quaternions [w, x, y, z] (null for a station without a sample)");
  for (std::size_t s = 0; s < 16; ++s) {
    const json& v = (*q)[s];
    if (v.is_null()) continue;
    const std::string field = "q/" + std::to_string(s);
    if (!v.is_array() || v.size() != 4 || !std::all_of(v.begin(), v.end(), [](const json& x) {
          return x.is_number() && std::isfinite(x.get<double>());
        }))
      throw bad(field, "must be [w, x, y, z] or null");
    const analysis::Quat raw(v[0], v[1], v[2], v[3]);
    if (!analysis::checked_unit(raw))
      throw bad(field, "is not a unit quaternion (norm " + std::to_string(raw.norm()) + ")");
    f.present[s] = true;
    f.q[s] = raw;
  }
  if (const auto p = j.find("p"); p != j.end()) {
    if (!p->is_array() || p->size() != 16) throw bad("p", "must be 16 positions [x, y, z] or null");
    f.has_position = true;
    for (std::size_t s = 0; s < 16; ++s) {
      const json& v = (*p)[s];
      if (v.is_null()) continue;
      if (!v.is_array() || v.size() != 3 || !std::all_of(v.begin(), v.end(), [](const json& x) {
            return x.is_number() && std::isfinite(x.get<double>());
          }))
        throw bad("p/" + std::to_string(s), "must be [x, y, z] in cm or null");
      for (std::size_t k = 0; k < 3; ++k) f.position[s][k] = v[k];
    }
  }
  return f;
}

}  // namespace handlab::api::io
