#pragma once
// JSON Schemas (schemas/*.schema.json, draft 07), embedded at build time, and validation against
// them with valijson. Names are file names, e.g. "protocol.schema.json".
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace handlab::api {

std::vector<std::string_view> schema_names();
std::optional<std::string_view> schema_text(std::string_view name);

struct SchemaViolation {
  std::string pointer;  // RFC 6901 JSON pointer to the failing value ("" = the document)
  std::string message;
};

// Every violation of `doc` against the named schema, the most specific (deepest) first; empty
// when valid.
// Thread-safe. Throws std::invalid_argument for an unknown schema name.
std::vector<SchemaViolation> validate(std::string_view schema_name, const nlohmann::json& doc);

// validate(), throwing an InputError (source, line 0, field = the first violation's pointer)
// that lists every violation.
void validate_or_throw(std::string_view schema_name, const nlohmann::json& doc,
                       const std::string& source);

// Embedded data files other than schemas (e.g. "shenoy2022.json").
std::optional<std::string_view> embedded_file(std::string_view name);

}  // namespace handlab::api
