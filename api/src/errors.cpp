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

}  // namespace

InputError::InputError(std::string source, std::size_t line, std::string field, std::string message,
                       std::vector<FieldProblem> problems)
    : std::runtime_error(describe(source, line, field, message)),
      source_(std::move(source)),
      line_(line),
      field_(std::move(field)),
      message_(std::move(message)),
      problems_(std::move(problems)) {}

InputError InputError::within(std::string source, const std::string& prefix) const {
  const auto under = [&](const std::string& pointer) {
    return pointer.empty() || pointer == "/" ? prefix : prefix + pointer;
  };
  std::vector<FieldProblem> problems = problems_;
  for (FieldProblem& f : problems) f.pointer = under(f.pointer);
  return {std::move(source), line_, under(field_), message_, std::move(problems)};
}

}  // namespace handlab::api
