#pragma once
// Small, fast CSV primitives for the interchange formats of SPEC §8: comma-separated, no quoting
// of commas inside fields, UTF-8, LF or CRLF line ends. Numbers are parsed with std::from_chars
// and written with a fixed-point formatter, never through iostreams.
#include <cstddef>
#include <istream>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace handlab::api::io {

// Reads a stream in large blocks and hands out one line at a time, without its line end. A line
// view stays valid until the next call. A UTF-8 byte-order mark at the start is skipped.
class LineReader {
 public:
  explicit LineReader(std::istream& in, std::size_t block_size = 1 << 20);
  // False at the end of the input.
  bool next(std::string_view& line);
  // 1-based number of the line last returned.
  std::size_t line_number() const { return line_; }

 private:
  bool fill();
  std::istream& in_;
  std::vector<char> buf_;
  std::size_t begin_ = 0, end_ = 0, line_ = 0;
  bool eof_ = false;
};

// Splits a line at commas into `fields` (cleared first; reuses its capacity). Surrounding
// ASCII spaces and one pair of surrounding double quotes are removed from each field.
void split(std::string_view line, std::vector<std::string_view>& fields);

// Whole-field parses: nullopt unless the entire field is a finite number (a leading '+' is
// accepted; "nan", "inf" and empty fields are not).
std::optional<double> parse_double(std::string_view s);
std::optional<long long> parse_int(std::string_view s);

// Appends x rounded to `decimals` places (≤ 12), trailing zeros trimmed: "0.25", "-3", "0".
// Non-finite values are written as "nan", "inf" or "-inf".
void append_fixed(std::string& out, double x, int decimals);

}  // namespace handlab::api::io
