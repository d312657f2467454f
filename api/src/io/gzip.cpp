#include <handlab/api/errors.h>
#include <handlab/api/io/gzip.h>
#include <zlib.h>

#include <fstream>
#include <memory>
#include <sstream>

namespace handlab::api::io {

std::string read_gzip_file(const std::string& path) {
  const std::unique_ptr<gzFile_s, int (*)(gzFile)> f(gzopen(path.c_str(), "rb"), gzclose);
  if (!f) throw InputError(path, 0, "", "cannot open the file");
  gzbuffer(f.get(), 1 << 17);
  std::string out;
  char buf[1 << 16];
  for (;;) {
    const int n = gzread(f.get(), buf, sizeof buf);
    if (n < 0) {
      int code = 0;
      throw InputError(path, 0, "", std::string("not valid gzip: ") + gzerror(f.get(), &code));
    }
    if (n == 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  return out;
}

std::unique_ptr<std::istream> open_input(const std::string& path) {
  if (path.ends_with(".gz")) return std::make_unique<std::istringstream>(read_gzip_file(path));
  auto in = std::make_unique<std::ifstream>(path, std::ios::binary);
  if (!*in) throw InputError(path, 0, "", "cannot open the file");
  return in;
}

}  // namespace handlab::api::io
