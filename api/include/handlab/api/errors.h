#pragma once
// Error kinds that cross the api boundary, thrown by use cases and the acquisition behind them;
// the router renders each as problem+json: InputError 422 (bad input, saying where: source
// (file name or "request"), line (1-based, 0 when not about one line) and field (column or JSON
// pointer; may be empty)), NotFound 404, Conflict 409 (not now, in this state), Unavailable 503
// (a device or resource that is not there now).
#include <cstddef>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace handlab::api {

// A value as error messages show it: whole up to `max` bytes, else its first `max` bytes (not
// splitting a UTF-8 character), an ellipsis and its length ("abc… (52428800 bytes)"), so a
// 50 MiB field does not become a 50 MiB error.
inline constexpr std::size_t kMaxShownValue = 200;
std::string excerpt(std::string_view value, std::size_t max = kMaxShownValue);

// One cause of a bad document: where (an RFC 6901 JSON pointer) and what is wrong there.
struct FieldProblem {
  std::string pointer;
  std::string message;
};

// The field, message and each problem are cut with excerpt() (messages to kMaxMessage bytes), so
// an error never holds much more than its explanation.
class InputError : public std::runtime_error {
 public:
  static constexpr std::size_t kMaxMessage = 4000;
  InputError(std::string source, std::size_t line, std::string field, std::string message,
             std::vector<FieldProblem> problems = {});
  const std::string& source() const { return source_; }
  std::size_t line() const { return line_; }
  const std::string& field() const { return field_; }
  const std::string& message() const { return message_; }
  // Every cause when there are several (a document against its schema); else empty.
  const std::vector<FieldProblem>& problems() const { return problems_; }
  // The same error about a part of a larger document: `prefix` (a pointer) before each pointer.
  InputError within(std::string source, const std::string& prefix) const;

 private:
  std::string source_;
  std::size_t line_;
  std::string field_;
  std::string message_;
  std::vector<FieldProblem> problems_;
};

struct NotFound : std::runtime_error {
  using std::runtime_error::runtime_error;
};
// What a lookup found, or NotFound("no " + what), e.g. found(find_session(db, 3), "session 3").
template <class T>
T found(std::optional<T> v, const std::string& what) {
  if (!v) throw NotFound("no " + what);
  return std::move(*v);
}
struct Conflict : std::runtime_error {
  using std::runtime_error::runtime_error;
};
struct Unavailable : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace handlab::api
