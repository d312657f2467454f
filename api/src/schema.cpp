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

// The pointer of a value in a document being parsed: one entry per open container.
class ParsePath {
 public:
  std::size_t depth() const { return levels_.size(); }
  void open(bool array) { levels_.push_back({array, 0, {}}); }
  void key(const std::string& k) { levels_.back().key = k; }
  // A value (or a container, once closed) ended: an array moves on to its next index.
  void value_done() {
    if (!levels_.empty() && levels_.back().array) ++levels_.back().index;
  }
  void close() {
    levels_.pop_back();
    value_done();
  }
  // The pointer of the value that comes next (RFC 6901 escaping).
  std::string pointer() const {
    std::string p;
    for (const Level& l : levels_) {
      p += '/';
      if (l.array) {
        p += std::to_string(l.index);
        continue;
      }
      for (const char c : l.key) p += c == '~' ? "~0" : c == '/' ? "~1" : std::string(1, c);
    }
    return p;
  }

 private:
  struct Level {
    bool array;
    std::size_t index;
    std::string key;
  };
  std::vector<Level> levels_;
};

// nlohmann's own tree builder behind a SAX pass that refuses a container deeper than
// kMaxJsonDepth, or a value past the budget, before it is built, and keeps the byte position
// of a number out of range (which json::parse reports without one).
class BoundedParser {
 public:
  using json = nlohmann::json;
  BoundedParser(json& root, std::size_t max_values) : dom_(root, false), max_values_(max_values) {}

  bool null() { return take() && done(dom_.null()); }
  bool boolean(bool v) { return take() && done(dom_.boolean(v)); }
  bool number_integer(json::number_integer_t v) { return take() && done(dom_.number_integer(v)); }
  bool number_unsigned(json::number_unsigned_t v) {
    return take() && done(dom_.number_unsigned(v));
  }
  bool number_float(json::number_float_t v, const json::string_t& s) {
    return take() && done(dom_.number_float(v, s));
  }
  bool string(json::string_t& v) { return take() && done(dom_.string(v)); }
  bool binary(json::binary_t& v) { return take() && done(dom_.binary(v)); }
  bool start_object(std::size_t n) { return open(false) && dom_.start_object(n); }
  bool key(json::string_t& k) {
    path_.key(k);
    return dom_.key(k);
  }
  bool end_object() {
    path_.close();
    return dom_.end_object();
  }
  bool start_array(std::size_t n) { return open(true) && dom_.start_array(n); }
  bool end_array() {
    path_.close();
    return dom_.end_array();
  }
  bool parse_error(std::size_t position, const std::string&, const json::exception& e) {
    position_ = position;
    std::string what = e.what();
    what.erase(0, what.find("] ") + 2);  // the "[json.exception.parse_error.101] " id
    error_ = std::move(what);
    positioned_ = dynamic_cast<const json::parse_error*>(&e) != nullptr;
    return false;
  }

  // After a failed parse: what went wrong, and where.
  [[noreturn]] void fail(std::string_view text, const std::string& source) const {
    if (!refusal_.empty()) throw InputError(source, 0, refused_at_, refusal_);
    const std::string_view before = text.substr(0, std::min(position_, text.size()));
    const std::size_t line =
        1 + static_cast<std::size_t>(std::count(before.begin(), before.end(), '\n'));
    const std::size_t nl = before.rfind('\n');
    const std::size_t column = before.size() - (nl == std::string_view::npos ? 0 : nl + 1);
    throw InputError(source, line, "",
                     positioned_ ? error_
                                 : "parse error at line " + std::to_string(line) + ", column " +
                                       std::to_string(column) + ": " + error_);
  }

 private:
  bool done(bool ok) {
    path_.value_done();
    return ok;
  }
  bool refuse(std::string why) {
    refused_at_ = path_.pointer();
    refusal_ = std::move(why);
    return false;
  }
  // One more value.
  bool take() {
    return ++values_ <= max_values_ ||
           refuse("the document holds more than " + std::to_string(max_values_) + " values");
  }
  bool open(bool array) {
    if (!take()) return false;
    if (path_.depth() >= static_cast<std::size_t>(kMaxJsonDepth))
      return refuse("objects and arrays nest deeper than " + std::to_string(kMaxJsonDepth) +
                    " levels");
    path_.open(array);
    return true;
  }

  nlohmann::detail::json_sax_dom_parser<json> dom_;
  ParsePath path_;
  std::size_t max_values_, values_ = 0;
  std::string refusal_, refused_at_;  // why the parse stopped early, and where
  std::size_t position_ = 0;
  std::string error_;
  bool positioned_ = false;  // error_ says the line and column already
};

// valijson checks every keyword of a value even after one failed, so a `pattern` would still run
// on a string its `maxLength` refuses (libstdc++'s std::regex recurses per character: 100 kB
// overflow the stack), and `uniqueItems` on an array its `maxItems` refuses (every pair compared,
// each duplicate pair an error). In the compiled schema each of those keywords therefore applies
// only "if" its bound holds: {"maxLength": N, "if": {"maxLength": N}, "then": {"pattern": P}}.
void guard_costly_keywords(nlohmann::json& node) {
  static constexpr std::pair<const char*, const char*> kBoundOf[] = {{"pattern", "maxLength"},
                                                                     {"uniqueItems", "maxItems"}};
  if (node.is_structured())
    for (nlohmann::json& child : node) guard_costly_keywords(child);
  if (node.is_object()) {
    nlohmann::json bounds = nlohmann::json::object(), guarded = nlohmann::json::object();
    for (const auto& [keyword, bound] : kBoundOf) {
      const auto it = node.find(keyword);
      if (it == node.end() || it->is_object()) continue;  // an object is a property's schema
      if (!node.contains(bound) || node.contains("if"))
        throw std::logic_error(std::string("a schema's ") + keyword + " needs a " + bound +
                               " beside it (and no if)");
      bounds[bound] = node.at(bound);
      guarded[keyword] = std::move(*it);
      node.erase(keyword);
    }
    if (!guarded.empty()) {
      node["if"] = std::move(bounds);
      node["then"] = std::move(guarded);
    }
  }
}

// The note valijson adds when a guard's "then" fails: the keyword's own message says it all.
constexpr std::string_view kConditionalNote =
    "Failed to validate against a conditional schema set by if-then-else constraints.";

// Parsed schemas, built once per name; valijson schemas are read-only during validation.
const valijson::Schema& parsed(std::string_view name) {
  static std::mutex mutex;
  static std::map<std::string, std::unique_ptr<valijson::Schema>, std::less<>> cache;
  std::lock_guard lock(mutex);
  if (auto it = cache.find(name); it != cache.end()) return *it->second;
  // "file#/definitions/D": that definition, its file's other definitions beside it.
  const std::string_view file = name.substr(0, name.find('#'));
  const auto text = schema_text(file);
  if (!text) throw std::invalid_argument("unknown schema " + std::string(name));
  nlohmann::json doc = nlohmann::json::parse(*text);
  if (file.size() < name.size()) {
    const std::string ref(name.substr(file.size()));
    if (!ref.starts_with("#/definitions/") ||
        !doc.value("definitions", nlohmann::json::object()).contains(ref.substr(14)))
      throw std::invalid_argument("unknown schema " + std::string(name));
    doc = {{"$ref", ref}, {"definitions", doc.at("definitions")}};
  }
  guard_costly_keywords(doc);
  auto schema = std::make_unique<valijson::Schema>();
  valijson::SchemaParser parser;
  const valijson::adapters::NlohmannJsonAdapter adapter(doc);
  parser.populateSchema(adapter, *schema);
  return *cache.emplace(std::string(name), std::move(schema)).first->second;
}

}  // namespace

nlohmann::json parse_json(std::string_view text, const std::string& source,
                          std::size_t max_values) {
  nlohmann::json root;
  BoundedParser parser(root, max_values);
  if (!nlohmann::json::sax_parse(text, &parser)) parser.fail(text, source);
  return root;
}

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
  while (results.popError(e))
    if (e.description != kConditionalNote) out.push_back({pointer(e.context), tidy(e.description)});
  // Deepest first reads best: the specific cause, then the enclosing "failed to validate" notes.
  std::stable_sort(out.begin(), out.end(), [](const auto& a, const auto& b) {
    return a.pointer.size() > b.pointer.size();
  });
  return out;
}

void validate_or_throw(std::string_view schema_name, const nlohmann::json& doc,
                       const std::string& source) {
  auto violations = validate(schema_name, doc);
  const std::size_t total = violations.size();
  if (total == 0) return;
  // A huge array of bad items has as many violations: the first ones tell what is wrong, the
  // message the first few of those.
  constexpr std::size_t kMaxCauses = 100, kMaxInMessage = 10;
  violations.resize(std::min(violations.size(), kMaxCauses));
  std::string message;
  for (std::size_t i = 0; i < std::min(violations.size(), kMaxInMessage); ++i) {
    const SchemaViolation& v = violations[i];
    if (!message.empty()) message += "; ";
    message += (v.pointer.empty() ? "(document)" : excerpt(v.pointer)) + ": " + v.message;
  }
  if (total > kMaxInMessage) message += "; and " + std::to_string(total - kMaxInMessage) + " more";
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
