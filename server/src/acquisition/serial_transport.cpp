// A Liberty's serial line: a terminal under /dev, opened exclusively, raw.
#include <dirent.h>
#include <fcntl.h>
#include <handlab/api/tracker.h>
#include <handlab/server/acquisition/liberty_transport.h>
#include <poll.h>
#include <sys/file.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <vector>

namespace handlab::server::liberty {
namespace {

// The rates a Liberty's serial port takes (PDI enumerates 1200…115200).
speed_t baud_constant(int baud) {
  switch (baud) {
    case 1200:
      return B1200;
    case 2400:
      return B2400;
    case 4800:
      return B4800;
    case 9600:
      return B9600;
    case 19200:
      return B19200;
    case 38400:
      return B38400;
    case 57600:
      return B57600;
    case 115200:
      return B115200;
    default:
      throw api::SourceRefused("unsupported baud rate " + std::to_string(baud) +
                               " (a Liberty takes 1200 to 115200)");
  }
}

std::string in_use(const std::string& device) {
  return device + " is in use by another tracker or program (trackers open it exclusively)";
}

class SerialTransport final : public Transport {
 public:
  SerialTransport(const std::string& device, std::optional<int> baud) : device_(device) {
    const speed_t speed = baud_constant(baud.value_or(115200));
    const auto real = terminal_device(device);
    if (!real) throw api::SourceGone("cannot open " + device + ": " + std::strerror(ENOENT));
    if (baud || real->starts_with("/dev/ttyS")) bytes_per_second_ = baud.value_or(115200) / 10.0;
    fd_ = ::open(real->c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_NOFOLLOW);
    if (fd_ < 0) {
      const int error = errno;
      if (error == ENOENT || error == ENODEV || error == ENXIO)  // not plugged in
        throw api::SourceGone("cannot open " + device + ": " + std::strerror(error));
      throw std::runtime_error(
          error == EBUSY ? in_use(device) : "cannot open " + device + ": " + std::strerror(error));
    }
    try {  // the descriptor is closed if configuration fails
      // Exclusive: another tracker (or program) on the same line would steal its bytes. TIOCEXCL
      // refuses further opens but not root's; the advisory lock is seen by every HandLab.
      struct stat st {};
      if (::fstat(fd_, &st) != 0 || !S_ISCHR(st.st_mode) || !::isatty(fd_))
        throw std::runtime_error(device + " is not a terminal");
      if (::flock(fd_, LOCK_EX | LOCK_NB) != 0 || ::ioctl(fd_, TIOCEXCL) != 0)
        throw std::runtime_error(in_use(device));
      exclusive_ = true;
      termios t{};
      if (tcgetattr(fd_, &t) == 0) {  // a serial line or pty; USB CDC nodes accept it too
        cfmakeraw(&t);
        cfsetispeed(&t, speed);
        cfsetospeed(&t, speed);
        t.c_cc[VMIN] = 0;
        t.c_cc[VTIME] = 0;
        tcsetattr(fd_, TCSANOW, &t);
      }
    } catch (...) {
      close_device();
      throw;
    }
  }
  ~SerialTransport() override { close_device(); }

  // Within a second: a line that takes nothing (flow control held, a stuck adapter) is an error,
  // not a thread blocked for good.
  void write(std::span<const std::uint8_t> bytes) override {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(1);
    std::size_t done = 0;
    while (done < bytes.size()) {
      if (std::chrono::steady_clock::now() >= until)
        throw std::runtime_error(device_ + ": write timed out (the line takes nothing)");
      const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
      if (n > 0) {
        done += static_cast<std::size_t>(n);
      } else if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
        pollfd p{fd_, POLLOUT, 0};
        ::poll(&p, 1, 100);
      } else {
        throw std::runtime_error(device_ + ": write failed: " + std::strerror(errno));
      }
    }
  }

  std::size_t read(std::span<std::uint8_t> buffer, std::chrono::milliseconds timeout) override {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(timeout.count())) <= 0) return 0;
    const bool hangup = p.revents & (POLLHUP | POLLERR);
    if (hangup && !(p.revents & POLLIN)) throw api::SourceGone(device_ + ": device disconnected");
    const ssize_t n = ::read(fd_, buffer.data(), buffer.size());
    if (n < 0 && errno != EAGAIN && errno != EINTR)
      throw std::runtime_error(device_ + ": read failed: " + std::strerror(errno));
    // A tty that poll calls readable but that reads nothing has hung up (a USB adapter unplugged).
    if (n == 0 || (n < 0 && hangup)) throw api::SourceGone(device_ + ": device disconnected");
    return n < 0 ? 0 : static_cast<std::size_t>(n);
  }

  std::optional<double> bytes_per_second() const override { return bytes_per_second_; }
  std::string name() const override { return device_; }
  const char* kind() const override { return "serial"; }

 private:
  void close_device() noexcept {
    if (fd_ < 0) return;
    if (exclusive_) ::ioctl(fd_, TIOCNXCL);  // a pty keeps the flag for the next open otherwise
    ::close(fd_);
    fd_ = -1;
  }
  const std::string device_;
  int fd_ = -1;
  bool exclusive_ = false;  // TIOCEXCL set by this transport
  std::optional<double> bytes_per_second_;
};

// One line of a sysfs attribute, without its newline; "" when absent.
std::string attribute(const std::string& path) {
  std::string line;
  if (std::FILE* f = std::fopen(path.c_str(), "re")) {
    char text[256];
    if (std::fgets(text, sizeof text, f)) line = text;
    std::fclose(f);
  }
  while (!line.empty() && (line.back() == '\n' || line.back() == ' ')) line.pop_back();
  return line;
}

// Names under a directory (plain POSIX calls: umockdev's preload redirects them to a testbed).
std::vector<std::string> entries(const std::string& dir) {
  std::vector<std::string> names;
  if (DIR* d = ::opendir(dir.c_str())) {
    while (const dirent* e = ::readdir(d))
      if (e->d_name[0] != '.') names.emplace_back(e->d_name);
    ::closedir(d);
  }
  std::sort(names.begin(), names.end());
  return names;
}

// Where the link `path` points, resolved lexically from the link's folder ("" if not a link).
// Not realpath(): umockdev 0.17's wrapper of it overruns on some paths.
std::string link_target(const std::string& path) {
  char target[PATH_MAX];
  const ssize_t n = ::readlink(path.c_str(), target, sizeof target - 1);
  if (n <= 0) return "";
  const std::filesystem::path to(std::string(target, static_cast<std::size_t>(n)));
  return (to.is_absolute() ? to : std::filesystem::path(path).parent_path() / to)
      .lexically_normal()
      .string();
}

// A serial adapter's USB device: the nearest sysfs folder above the tty's with an idVendor.
void describe_usb_parent(const std::string& tty, SeenDevice& seen) {
  for (std::string dir = link_target(tty); dir.size() > 1; dir = dir.substr(0, dir.rfind('/'))) {
    const std::string vendor = attribute(dir + "/idVendor");
    if (vendor.empty()) continue;
    seen.usb_id = vendor + ":" + attribute(dir + "/idProduct");
    seen.place = dir.substr(dir.rfind('/') + 1);
    seen.model = attribute(dir + "/product");
    seen.serial = attribute(dir + "/serial");
    return;
  }
}

std::string access_of(const std::string& device) {
  if (::access(device.c_str(), R_OK | W_OK) == 0) return "yes";
  const int error = errno;
  return std::string("no: ") + std::strerror(error) +
         (error == EACCES ? " (add the user to the group that owns it, e.g. dialout)" : "");
}

}  // namespace

std::optional<std::string> terminal_device(const std::string& device) {
  namespace fs = std::filesystem;
  const auto refused = [&](const std::string& why) {
    return std::runtime_error("device " + device + " " + why +
                              ": a tracker opens a terminal under /dev (a tty or a pts, e.g. "
                              "/dev/ttyUSB0)");
  };
  const fs::path given(device);
  std::error_code error;
  const fs::path real = fs::canonical(given, error);
  if (error == std::errc::no_such_file_or_directory) {
    if (!given.is_absolute() || !given.lexically_normal().string().starts_with("/dev/"))
      throw refused("is outside /dev");
    return std::nullopt;
  }
  if (error) throw refused("cannot be resolved (" + error.message() + ")");
  const std::string path = real.string();
  struct stat st {};
  if (!(path.starts_with("/dev/tty") || path.starts_with("/dev/pts/")) ||
      ::stat(path.c_str(), &st) != 0 || !S_ISCHR(st.st_mode))
    throw refused(path == device ? "is not a terminal" : "is " + path + ", not a terminal");
  return path;
}

std::vector<SeenDevice> serial_devices() {
  // A stable name for each line, where udev made one.
  std::vector<std::pair<std::string, std::string>> by_id;  // (tty name, /dev/serial/by-id/…)
  for (const auto& link : entries("/dev/serial/by-id")) {
    const std::string tty = link_target("/dev/serial/by-id/" + link);
    by_id.emplace_back(tty.substr(tty.rfind('/') + 1), "/dev/serial/by-id/" + link);
  }
  std::vector<SeenDevice> seen;
  for (const auto& name : entries("/sys/class/tty")) {
    const bool uart = name.starts_with("ttyS");
    if (!uart && !name.starts_with("ttyUSB") && !name.starts_with("ttyACM")) continue;
    const std::string sys = "/sys/class/tty/" + name;
    // A built-in port the kernel reserved but found no UART at has type 0 (PORT_UNKNOWN).
    const std::string type = uart ? attribute(sys + "/type") : "";
    if (uart && (type.empty() || type == "0")) continue;
    SeenDevice s;
    s.kind = "serial";
    s.device = "/dev/" + name;
    for (const auto& [tty, link] : by_id)
      if (tty == name) s.device = link;
    if (uart)
      s.model = "built-in serial port";
    else
      describe_usb_parent(sys, s);
    s.access = access_of("/dev/" + name);
    seen.push_back(std::move(s));
  }
  return seen;
}

std::unique_ptr<Transport> open_serial(const std::string& device, std::optional<int> baud) {
  return std::make_unique<SerialTransport>(device, baud);
}

std::unique_ptr<Transport> open_transport(const std::string& device, std::optional<int> baud) {
  if (device == "usb" || device.starts_with("usb:")) return open_usb(device);
  return open_serial(device, baud);
}

}  // namespace handlab::server::liberty
