#pragma once
// Error kinds that cross the api boundary. Bad input says where: source (file name or "request"),
// line (1-based, 0 when not about one line) and field (column or JSON pointer; may be empty).
#include <cstddef>
#include <stdexcept>
#include <string>

namespace handlab::api {

class InputError : public std::runtime_error {
 public:
  InputError(std::string source, std::size_t line, std::string field, std::string message);
  const std::string& source() const { return source_; }
  std::size_t line() const { return line_; }
  const std::string& field() const { return field_; }
  const std::string& message() const { return message_; }

 private:
  std::string source_;
  std::size_t line_;
  std::string field_;
  std::string message_;
};

}  // namespace handlab::api
