// libFuzzer target: the Liberty codec. The first byte chooses how the rest is cut into reads (the
// binary decoder must give the same records whatever the split); the rest is also read as ASCII
// (F0) lines. Decoded P&O records are re-encoded: encode(decode(x)) must give the same payload.
#include <handlab/server/acquisition/liberty_codec.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <string_view>
#include <vector>

namespace liberty = handlab::server::liberty;

namespace {

bool same_fields(const liberty::Record& a, const liberty::Record& b) {
  return a.station == b.station && a.command == b.command && a.error == b.error &&
         a.payload == b.payload;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t piece = 1 + data[0] % 64;
  const std::span<const std::uint8_t> bytes(data + 1, size - 1);

  std::vector<liberty::Record> whole, split;
  liberty::Decoder().feed(bytes, whole);
  liberty::Decoder pieces;
  for (std::size_t i = 0; i < bytes.size(); i += piece)
    pieces.feed(bytes.subspan(i, std::min(piece, bytes.size() - i)), split);
  if (whole.size() != split.size()) std::abort();
  for (std::size_t i = 0; i < whole.size(); ++i)
    if (!same_fields(whole[i], split[i])) std::abort();

  const liberty::Config config;
  for (const liberty::Record& r : whole) {
    if (!r.layout_ok || r.device_error() || r.command != liberty::kCommandContinuous) continue;
    std::vector<liberty::Record> again;
    liberty::Decoder().feed(liberty::encode(r, config.items), again);
    if (again.size() != 1 || again[0].payload != r.payload) std::abort();
  }

  const std::string_view text(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  for (std::size_t start = 0; start < text.size();) {
    const std::size_t end = std::min(text.find('\n', start), text.size());
    std::string_view line = text.substr(start, end - start);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    (void)liberty::parse_ascii(line, config.items);
    start = end + 1;
  }
  return 0;
}
