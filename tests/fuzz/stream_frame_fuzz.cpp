// libFuzzer target: NDJSON frame lines of a network bridge's stream. Each line of the input must
// give a frame or an InputError; a frame must hold only finite, unit quaternions.
#include <handlab/api/errors.h>
#include <handlab/api/io/stream_frame.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  std::size_t number = 0;
  for (std::size_t start = 0; start <= text.size();) {
    const std::size_t end = std::min(text.find('\n', start), text.size());
    ++number;
    try {
      const auto frame =
          handlab::api::io::parse_stream_frame(text.substr(start, end - start), number);
      for (std::size_t s = 0; s < 16; ++s)
        if (frame.present[s] && !(std::abs(frame.q[s].norm() - 1.0) <= 1e-3)) std::abort();
    } catch (const handlab::api::InputError&) {
    }
    start = end + 1;
  }
  return 0;
}
