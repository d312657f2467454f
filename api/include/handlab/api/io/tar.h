#pragma once
// A POSIX ustar archive, written as it is built: how a BIDS tree travels over HTTP as one
// download, holding one file at a time.
#include <functional>
#include <string>
#include <string_view>

namespace handlab::api::io {

class TarWriter {
 public:
  // Each piece of the archive goes to `sink` in order; false there stops the archive.
  explicit TarWriter(std::function<bool(std::string_view)> sink) : sink_(std::move(sink)) {}
  // Adds a regular file (mode 0644). Paths up to 255 bytes, split at a '/' into ustar's
  // prefix and name fields; throws std::invalid_argument when a path cannot be stored. False
  // when the sink stopped.
  bool add(const std::string& path, const std::string& content);
  // Writes the two closing zero blocks; false when the sink stopped.
  bool finish();

 private:
  bool put(std::string_view piece);  // empty pieces are not passed on
  std::function<bool(std::string_view)> sink_;
};

}  // namespace handlab::api::io
