#pragma once
// A POSIX ustar archive built in memory: how a BIDS tree travels over HTTP as one download.
#include <string>

namespace handlab::api::io {

class TarWriter {
 public:
  // Adds a regular file (mode 0644). Paths up to 255 bytes, split at a '/' into ustar's
  // prefix and name fields; throws std::invalid_argument when a path cannot be stored.
  void add(const std::string& path, const std::string& content);
  // The archive with its two closing zero blocks.
  std::string finish();

 private:
  std::string data_;
};

}  // namespace handlab::api::io
