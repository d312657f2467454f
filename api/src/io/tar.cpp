#include <handlab/api/io/tar.h>

#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace handlab::api::io {
namespace {

constexpr char kZeros[1024] = {};

void octal(char* field, std::size_t width, unsigned long long v) {
  std::snprintf(field, width, "%0*llo", static_cast<int>(width - 1), v);
}

}  // namespace

// POSIX.1-1988 ustar header: name[100] mode[8] uid[8] gid[8] size[12] mtime[12] chksum[8]
// typeflag[1] linkname[100] magic[6] version[2] uname[32] gname[32] devmajor[8] devminor[8]
// prefix[155].
bool TarWriter::add(const std::string& path, const std::string& content) {
  std::string name = path, prefix;
  if (name.size() > 100) {
    const auto slash = path.rfind('/', path.size() - 1 > 155 ? 155 : path.size() - 1);
    if (slash == std::string::npos || path.size() - slash - 1 > 100 || slash > 155)
      throw std::invalid_argument("path too long for a tar archive: " + path);
    prefix = path.substr(0, slash);
    name = path.substr(slash + 1);
  }
  char h[512] = {};
  std::memcpy(h, name.data(), name.size());
  octal(h + 100, 8, 0644);
  octal(h + 108, 8, 0);
  octal(h + 116, 8, 0);
  octal(h + 124, 12, content.size());
  octal(h + 136, 12, 0);
  h[156] = '0';
  std::memcpy(h + 257, "ustar", 6);
  std::memcpy(h + 263, "00", 2);
  std::memcpy(h + 345, prefix.data(), prefix.size());
  std::memset(h + 148, ' ', 8);
  unsigned sum = 0;
  for (unsigned char c : h) sum += c;
  std::snprintf(h + 148, 8, "%06o", sum);
  return put(std::string_view(h, sizeof h)) && put(content) &&
         put(std::string_view(kZeros, (512 - content.size() % 512) % 512));
}

bool TarWriter::finish() { return put(std::string_view(kZeros, sizeof kZeros)); }

bool TarWriter::put(std::string_view piece) { return piece.empty() || sink_(piece); }

}  // namespace handlab::api::io
