#include <fcntl.h>
#include <handlab/server/acquisition/emulator_port.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <cstring>
#include <stdexcept>

namespace handlab::server::liberty {

EmulatorPort::EmulatorPort(EmulatorOptions options) : device_(std::move(options)) {
  master_ = posix_openpt(O_RDWR | O_NOCTTY);
  if (master_ < 0 || grantpt(master_) != 0 || unlockpt(master_) != 0) {
    const std::string why = std::strerror(errno);
    if (master_ >= 0) ::close(master_);
    throw std::runtime_error("cannot create a pseudo-terminal: " + why);
  }
  path_ = ptsname(master_);
  slave_ = ::open(path_.c_str(), O_RDWR | O_NOCTTY);
  termios t{};
  if (slave_ < 0 || tcgetattr(slave_, &t) != 0) {
    ::close(master_);
    if (slave_ >= 0) ::close(slave_);
    throw std::runtime_error("cannot open " + path_);
  }
  cfmakeraw(&t);
  tcsetattr(slave_, TCSANOW, &t);
  fcntl(master_, F_SETFL, fcntl(master_, F_GETFL) | O_NONBLOCK);
}

EmulatorPort::~EmulatorPort() {
  ::close(slave_);
  ::close(master_);
}

void EmulatorPort::write_all(const std::vector<std::uint8_t>& bytes) {
  std::size_t done = 0;
  while (done < bytes.size() && !stop_) {
    const ssize_t n = ::write(master_, bytes.data() + done, bytes.size() - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
    } else if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
      pollfd p{master_, POLLOUT, 0};
      ::poll(&p, 1, 50);  // the host is not reading: wait, as a serial line would
    } else {
      return;
    }
  }
}

void EmulatorPort::run(
    const std::function<void(std::uint32_t, std::chrono::steady_clock::time_point)>& sending) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto now = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  std::vector<std::uint8_t> buf(4096);
  while (!stop_) {
    pollfd p{master_, POLLIN, 0};
    ::poll(&p, 1, 2);  // wakes at least every 2 ms to keep the frame schedule
    if (p.revents & POLLIN) {
      const ssize_t n = ::read(master_, buf.data(), buf.size());
      if (n > 0)
        write_all(device_.receive(std::span(buf.data(), static_cast<std::size_t>(n)), now()));
    }
    const auto bytes = device_.advance(now());
    if (bytes.empty()) continue;
    if (sending) sending(device_.frame_count(), std::chrono::steady_clock::now());
    write_all(bytes);
  }
}

}  // namespace handlab::server::liberty
