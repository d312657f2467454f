#include <fcntl.h>
#include <handlab/server/acquisition/emulator_port.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace handlab::server::liberty {

namespace {
constexpr std::size_t kDeviceBuffer = 4096;  // bytes; a Liberty's is not documented
}  // namespace

EmulatorPort::EmulatorPort(EmulatorOptions options) : device_(options), baud_(options.baud) {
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

bool EmulatorPort::queue(const std::vector<std::uint8_t>& bytes) {
  if (line_.size() + bytes.size() > kDeviceBuffer) return false;
  line_.insert(line_.end(), bytes.begin(), bytes.end());
  return true;
}

// Sends what the line has carried since the last call: baud / 10 bytes a second.
void EmulatorPort::send_paced(double now_s) {
  // The line sends all the time while bytes wait; an idle one holds only a UART FIFO's worth.
  credit_ += (now_s - credit_at_) * baud_ / 10.0;
  if (line_.empty()) credit_ = std::min(credit_, 64.0);
  credit_at_ = now_s;
  const auto n = std::min(line_.size(), static_cast<std::size_t>(credit_));
  if (n == 0) return;
  const std::vector<std::uint8_t> bytes(line_.begin(), line_.begin() + static_cast<long>(n));
  line_.erase(line_.begin(), line_.begin() + static_cast<long>(n));
  credit_ -= static_cast<double>(n);
  write_all(bytes);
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
      if (n > 0) {
        const auto reply =
            device_.receive(std::span(buf.data(), static_cast<std::size_t>(n)), now());
        if (baud_ == 0)
          write_all(reply);
        else
          queue(reply);
      }
    }
    const auto before = device_.frame_count();
    const auto bytes = device_.advance(now());
    if (baud_ != 0) {
      if (!bytes.empty() && !queue(bytes)) overrun_frames_ += device_.frame_count() - before;
      if (!bytes.empty() && sending)
        sending(device_.frame_count(), std::chrono::steady_clock::now());
      send_paced(now());
      continue;
    }
    if (bytes.empty()) continue;
    if (sending) sending(device_.frame_count(), std::chrono::steady_clock::now());
    write_all(bytes);
  }
}

}  // namespace handlab::server::liberty
