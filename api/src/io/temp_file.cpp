#include <fcntl.h>
#include <handlab/api/io/temp_file.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <string>

namespace handlab::api::io {

int anonymous_file() {
  const std::string dir = std::filesystem::temp_directory_path().string();
  int fd = ::open(dir.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
  if (fd < 0 && (errno == EOPNOTSUPP || errno == EISDIR)) {
    std::string path = dir + "/handlab-XXXXXX";
    fd = ::mkostemp(path.data(), O_CLOEXEC);
    if (fd >= 0) ::unlink(path.c_str());
  }
  if (fd < 0)
    throw std::runtime_error("cannot create a temporary file in " + dir + ": " +
                             std::strerror(errno));
  return fd;
}

}  // namespace handlab::api::io
