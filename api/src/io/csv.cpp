#include <handlab/api/io/csv.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>

namespace handlab::api::io {

LineReader::LineReader(std::istream& in, std::size_t block_size) : in_(in), buf_(block_size) {}

// Moves the unread tail to the front and reads more; grows the buffer for very long lines.
bool LineReader::fill() {
  if (eof_) return false;
  if (begin_ > 0) {
    std::memmove(buf_.data(), buf_.data() + begin_, end_ - begin_);
    end_ -= begin_;
    begin_ = 0;
  }
  if (end_ == buf_.size()) buf_.resize(buf_.size() * 2);
  in_.read(buf_.data() + end_, static_cast<std::streamsize>(buf_.size() - end_));
  const auto got = static_cast<std::size_t>(in_.gcount());
  if (got == 0) eof_ = true;
  end_ += got;
  return got > 0;
}

bool LineReader::next(std::string_view& line) {
  std::size_t scanned = begin_;
  for (;;) {
    const void* nl = std::memchr(buf_.data() + scanned, '\n', end_ - scanned);
    if (nl) {
      const auto pos = static_cast<std::size_t>(static_cast<const char*>(nl) - buf_.data());
      line = std::string_view(buf_.data() + begin_, pos - begin_);
      begin_ = pos + 1;
      break;
    }
    const std::size_t offset = end_ - begin_;
    if (!fill()) {
      if (begin_ == end_) return false;
      line = std::string_view(buf_.data() + begin_, end_ - begin_);  // last line, no newline
      begin_ = end_;
      break;
    }
    scanned = begin_ + offset;
  }
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  if (++line_ == 1 && line.substr(0, 3) == "\xEF\xBB\xBF") line.remove_prefix(3);
  return true;
}

void split(std::string_view line, std::vector<std::string_view>& fields) {
  fields.clear();
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    std::string_view f =
        line.substr(start, comma == std::string_view::npos ? line.npos : comma - start);
    while (!f.empty() && f.front() == ' ') f.remove_prefix(1);
    while (!f.empty() && f.back() == ' ') f.remove_suffix(1);
    if (f.size() >= 2 && f.front() == '"' && f.back() == '"') f = f.substr(1, f.size() - 2);
    fields.push_back(f);
    if (comma == std::string_view::npos) return;
    start = comma + 1;
  }
}

std::optional<double> parse_double(std::string_view s) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  double v = 0.0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size() || s.empty() || !std::isfinite(v))
    return std::nullopt;
  return v;
}

std::optional<long long> parse_int(std::string_view s) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  long long v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size() || s.empty()) return std::nullopt;
  return v;
}

void append_fixed(std::string& out, double x, int decimals) {
  static constexpr double kScale[] = {1e0, 1e1, 1e2, 1e3,  1e4,  1e5, 1e6,
                                      1e7, 1e8, 1e9, 1e10, 1e11, 1e12};
  if (!std::isfinite(x) || std::abs(x) >= 1e6 || decimals > 12 || decimals < 0) {
    char buf[400];  // fixed notation of the largest double with 12 decimals fits
    const auto r = std::isfinite(x)
                       ? std::to_chars(buf, buf + sizeof buf, x, std::chars_format::fixed,
                                       std::clamp(decimals, 0, 12))
                       : std::to_chars(buf, buf + sizeof buf, x);
    std::string_view s(buf, static_cast<std::size_t>(r.ptr - buf));
    if (std::isfinite(x) && s.find('.') != s.npos) {
      while (s.back() == '0') s.remove_suffix(1);
      if (s.back() == '.') s.remove_suffix(1);
    }
    out.append(s);
    return;
  }
  // |x|·10^decimals < 10^18 fits an integer exactly; round half away from zero.
  const long long scaled = std::llround(x * kScale[decimals]);
  unsigned long long u = static_cast<unsigned long long>(scaled < 0 ? -scaled : scaled);
  char digits[24];
  int n = 0;
  do {
    digits[n++] = static_cast<char>('0' + u % 10);
    u /= 10;
  } while (u > 0);
  while (n <= decimals) digits[n++] = '0';  // at least one digit before the point
  int keep = 0;                             // trailing zeros of the fraction to drop
  while (keep < decimals && digits[keep] == '0') ++keep;
  if (scaled < 0) out.push_back('-');
  for (int i = n - 1; i >= decimals; --i) out.push_back(digits[i]);
  if (keep < decimals) {
    out.push_back('.');
    for (int i = decimals - 1; i >= keep; --i) out.push_back(digits[i]);
  }
}

}  // namespace handlab::api::io
