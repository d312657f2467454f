#include <handlab/api/errors.h>

namespace handlab::api {
namespace {

// "source:line: field 'f': message" — the shape compilers use, so editors can jump to it.
std::string describe(const std::string& source, std::size_t line, const std::string& field,
                     const std::string& message) {
  std::string s = source;
  if (line > 0) s.append(":").append(std::to_string(line));
  s.append(": ");
  if (!field.empty()) s.append("field '").append(field).append("': ");
  return s.append(message);
}

std::vector<FieldProblem> cut(std::vector<FieldProblem> problems) {
  for (FieldProblem& f : problems) {
    f.pointer = excerpt(f.pointer);
    f.message = excerpt(f.message, InputError::kMaxMessage);
  }
  return problems;
}

}  // namespace

std::string excerpt(std::string_view value, std::size_t max) {
  if (value.size() <= max) return std::string(value);
  std::size_t n = max;
  while (n > 0 && (static_cast<unsigned char>(value[n]) & 0xC0) == 0x80) --n;  // a continuation
  return std::string(value.substr(0, n)) + "\u2026 (" + std::to_string(value.size()) + " bytes)";
}

InputError::InputError(std::string source, std::size_t line, std::string field, std::string message,
                       std::vector<FieldProblem> problems)
    : std::runtime_error(describe(source, line, excerpt(field), excerpt(message, kMaxMessage))),
      source_(std::move(source)),
      line_(line),
      field_(excerpt(field)),
      message_(excerpt(message, kMaxMessage)),
      problems_(cut(std::move(problems))) {}

InputError InputError::within(std::string source, const std::string& prefix) const {
  const auto under = [&](const std::string& pointer) {
    return pointer.empty() || pointer == "/" ? prefix : prefix + pointer;
  };
  std::vector<FieldProblem> problems = problems_;
  for (FieldProblem& f : problems) f.pointer = under(f.pointer);
  return {std::move(source), line_, under(field_), message_, std::move(problems)};
}

}  // namespace handlab::api
