// libFuzzer target: JSON request bodies, parsed with the server's limits and checked against a
// schema. The first byte chooses the schema; the rest is the body. Any input must give a document
// and its violations, or an InputError.
#include <handlab/api/errors.h>
#include <handlab/api/schema.h>

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const auto names = handlab::api::schema_names();
  const std::string_view schema = names[data[0] % names.size()];
  try {
    const auto doc = handlab::api::parse_json(
        std::string_view(reinterpret_cast<const char*>(data + 1), size - 1), "request body");
    handlab::api::validate_or_throw(schema, doc, "request body");
  } catch (const handlab::api::InputError&) {
  }
  return 0;
}
