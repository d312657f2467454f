#pragma once
// JSON Schemas (schemas/*.schema.json, draft 07), embedded at build time, and validation against
// them with valijson. Names are file names, e.g. "protocol.schema.json".
#include <cstddef>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace handlab::api {

// How deep objects and arrays may nest in JSON from a client, and how many values (each number,
// string, object, ...) it may hold: the largest a client sends, a boresight capture of 100 000
// samples, holds 8.1 million; a tree takes 16 to 80 bytes a value.
inline constexpr int kMaxJsonDepth = 64;
inline constexpr std::size_t kMaxJsonValues = 10'000'000;

// JSON from a client (a request body, an NDJSON line, a parameters file), parsed within bounds,
// checked as the parser goes: a deeper document never becomes a tree (whose destructor,
// validation and dump() recurse), nor a larger one a tree of gigabytes. Throws InputError(source,
// line, field, message): not JSON or a number beyond a double's range ("parse error at line L,
// column C: ..."), nesting deeper than kMaxJsonDepth or more than max_values values (field =
// the pointer of the first value refused).
// `max_values`: less for documents known to be smaller (and for tests).
nlohmann::json parse_json(std::string_view text, const std::string& source,
                          std::size_t max_values = kMaxJsonValues);

std::vector<std::string_view> schema_names();
std::optional<std::string_view> schema_text(std::string_view name);

struct SchemaViolation {
  std::string pointer;  // RFC 6901 JSON pointer to the failing value ("" = the document)
  std::string message;
};

// Every violation of `doc` against the named schema (a file, or one of its definitions as
// "answers.schema.json#/definitions/trial"), the most specific (deepest) first; empty when valid.
// Thread-safe. Throws std::invalid_argument for an unknown schema name.
// Each `pattern` of a schema is matched only on strings within its `maxLength` (std::regex
// recurses per character and overflows the stack on long input); every schema has a maxLength
// beside each pattern (tests/api/schema_test.cpp).
std::vector<SchemaViolation> validate(std::string_view schema_name, const nlohmann::json& doc);

// validate(), throwing an InputError (source, line 0, field = the first violation's pointer)
// that lists the violations: the first 10 in its message, the first 100 as its problems.
void validate_or_throw(std::string_view schema_name, const nlohmann::json& doc,
                       const std::string& source);

// Embedded data files other than schemas (e.g. "shenoy2022.json").
std::optional<std::string_view> embedded_file(std::string_view name);

}  // namespace handlab::api
