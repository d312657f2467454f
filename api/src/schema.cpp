#include <handlab/api/errors.h>
#include <handlab/api/schema.h>

#include <algorithm>
#include <cctype>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <valijson/adapters/nlohmann_json_adapter.hpp>
#include <valijson/schema.hpp>
#include <valijson/schema_parser.hpp>
#include <valijson/validator.hpp>

namespace handlab::api {
namespace detail {
extern const std::pair<std::string_view, std::string_view> kEmbeddedFiles[];
extern const std::size_t kEmbeddedFileCount;
}  // namespace detail

namespace {

std::span<const std::pair<std::string_view, std::string_view>> files() {
  return {detail::kEmbeddedFiles, detail::kEmbeddedFileCount};
}

bool is_schema(std::string_view name) { return name.ends_with(".schema.json"); }

// valijson context ["<root>", "[movements]", "[3]"] → "/movements/3" (RFC 6901 escaping).
std::string pointer(const std::vector<std::string>& context) {
  std::string p;
  for (const std::string& c : context) {
    if (c == "<root>" || c.size() < 2) continue;
    p += '/';
    for (char ch : std::string_view(c).substr(1, c.size() - 2)) {
      if (ch == '~')
        p += "~0";
      else if (ch == '/')
        p += "~1";
      else
        p += ch;
    }
  }
  return p;
}

// valijson prints limits with std::to_string ("less than or equal to 180.000000"): the zeros
// of those six-digit fractions that say nothing go ("180", "0.5").
std::string tidy(const std::string& message) {
  const auto digit = [&](std::size_t i) {
    return i < message.size() && std::isdigit(static_cast<unsigned char>(message[i]));
  };
  std::string out;
  for (std::size_t i = 0; i < message.size(); ++i) {
    out += message[i];
    // a '.' after a digit, then exactly six digits
    if (message[i] != '.' || i == 0 || !digit(i - 1) || digit(i + 7)) continue;
    std::size_t n = 0;
    while (n < 6 && digit(i + 1 + n)) ++n;
    if (n != 6) continue;
    std::string frac = message.substr(i + 1, 6);
    while (!frac.empty() && frac.back() == '0') frac.pop_back();
    if (frac.empty()) out.pop_back();  // the '.' too
    out += frac;
    i += 6;
  }
  return out;
}

// Parsed schemas, built once per name; valijson schemas are read-only during validation.
const valijson::Schema& parsed(std::string_view name) {
  static std::mutex mutex;
  static std::map<std::string, std::unique_ptr<valijson::Schema>, std::less<>> cache;
  std::lock_guard lock(mutex);
  if (auto it = cache.find(name); it != cache.end()) return *it->second;
  const auto text = schema_text(name);
  if (!text) throw std::invalid_argument("unknown schema " + std::string(name));
  const nlohmann::json doc = nlohmann::json::parse(*text);
  auto schema = std::make_unique<valijson::Schema>();
  valijson::SchemaParser parser;
  const valijson::adapters::NlohmannJsonAdapter adapter(doc);
  parser.populateSchema(adapter, *schema);
  return *cache.emplace(std::string(name), std::move(schema)).first->second;
}

}  // namespace

std::vector<std::string_view> schema_names() {
  std::vector<std::string_view> names;
  for (const auto& [name, text] : files())
    if (is_schema(name)) names.push_back(name);
  return names;
}

std::optional<std::string_view> schema_text(std::string_view name) {
  if (!is_schema(name)) return std::nullopt;
  return embedded_file(name);
}

std::optional<std::string_view> embedded_file(std::string_view name) {
  for (const auto& [n, text] : files())
    if (n == name) return text;
  return std::nullopt;
}

std::vector<SchemaViolation> validate(std::string_view schema_name, const nlohmann::json& doc) {
  const valijson::Schema& schema = parsed(schema_name);
  valijson::Validator validator;
  valijson::ValidationResults results;
  const valijson::adapters::NlohmannJsonAdapter target(doc);
  std::vector<SchemaViolation> out;
  if (validator.validate(schema, target, &results)) return out;
  valijson::ValidationResults::Error e;
  while (results.popError(e)) out.push_back({pointer(e.context), tidy(e.description)});
  // Deepest first reads best: the specific cause, then the enclosing "failed to validate" notes.
  std::stable_sort(out.begin(), out.end(), [](const auto& a, const auto& b) {
    return a.pointer.size() > b.pointer.size();
  });
  return out;
}

void validate_or_throw(std::string_view schema_name, const nlohmann::json& doc,
                       const std::string& source) {
  const auto violations = validate(schema_name, doc);
  if (violations.empty()) return;
  std::string message;
  for (const auto& v : violations) {
    if (!message.empty()) message += "; ";
    message += (v.pointer.empty() ? "(document)" : v.pointer) + ": " + v.message;
  }
  // The causes, for a form to show beside each field: not the notes that only say a value
  // below failed.
  std::vector<FieldProblem> causes;
  for (const auto& v : violations) {
    const std::string below = v.pointer + "/";
    const bool encloses = std::any_of(violations.begin(), violations.end(), [&](const auto& w) {
      return w.pointer.compare(0, below.size(), below) == 0;
    });
    if (!encloses || v.message.rfind("Failed to validate", 0) != 0)
      causes.push_back({v.pointer.empty() ? "/" : v.pointer, v.message});
  }
  throw InputError(source, 0, violations.front().pointer.empty() ? "/" : violations.front().pointer,
                   message, std::move(causes));
}

}  // namespace handlab::api
