#include <fcntl.h>
#include <handlab/server/acquisition/liberty_driver.h>
#include <poll.h>
#include <sys/file.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace handlab::server::liberty {
namespace {

using Clock = std::chrono::steady_clock;

double host_seconds() {
  return std::chrono::duration<double>(Clock::now().time_since_epoch()).count();
}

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

const std::vector<Item> kDriverItems{Item::position, Item::quaternion, Item::timestamp,
                                     Item::frame_count};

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

LibertyDriver::LibertyDriver(DriverOptions options) : options_(std::move(options)) {
  options_.codec.items = kDriverItems;
  decoder_ = Decoder(options_.codec);
  const auto real = terminal_device(options_.device);
  if (!real)
    throw std::runtime_error("cannot open " + options_.device + ": " + std::strerror(ENOENT));
  fd_ = ::open(real->c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_NOFOLLOW);
  if (fd_ < 0) {
    const int error = errno;
    throw std::runtime_error(error == EBUSY
                                 ? in_use(options_.device)
                                 : "cannot open " + options_.device + ": " + std::strerror(error));
  }
  try {  // the descriptor is closed if configuration fails
    // Exclusive: another tracker (or program) on the same line would steal its bytes. TIOCEXCL
    // refuses further opens but not root's; the advisory lock is seen by every HandLab.
    struct stat st {};
    if (::fstat(fd_, &st) != 0 || !S_ISCHR(st.st_mode) || !::isatty(fd_))
      throw std::runtime_error(options_.device + " is not a terminal");
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0 || ::ioctl(fd_, TIOCEXCL) != 0)
      throw std::runtime_error(in_use(options_.device));
    exclusive_ = true;
    termios t{};
    if (tcgetattr(fd_, &t) == 0) {  // a serial line or pty; USB CDC nodes accept it too
      cfmakeraw(&t);
      cfsetispeed(&t, baud_constant(options_.baud.value_or(115200)));
      cfsetospeed(&t, baud_constant(options_.baud.value_or(115200)));
      t.c_cc[VMIN] = 0;
      t.c_cc[VTIME] = 0;
      tcsetattr(fd_, TCSANOW, &t);
    }
    // Mode hygiene: probe, stop continuous output, discard whatever was on the line.
    send("\r");
    send("P");
    drain(options_.drain);
    // WhoAmI in ASCII mode (its binary form is unverified), then binary configuration.
    send("F0\r");
    send("\x16\r");
    std::string whoami;
    {
      std::vector<char> buf(4096);
      const auto until = Clock::now() + options_.reply;
      while (Clock::now() < until) {
        pollfd p{fd_, POLLIN, 0};
        if (::poll(&p, 1, 100) <= 0) {
          if (!whoami.empty()) break;  // quiet after the reply
          continue;
        }
        const ssize_t n = ::read(fd_, buf.data(), buf.size());
        if (n > 0) whoami.append(buf.data(), static_cast<std::size_t>(n));
      }
    }
    while (!whoami.empty() && (whoami.back() == '\n' || whoami.back() == '\r')) whoami.pop_back();
    status_.description = whoami;
    send("F1\r");
    send("U1\r");
    send("R" + std::to_string(options_.rate_command) + "\r");
    send("O*,2,7,8,9\r");
    send(
        "\x15"
        "0\r");
    const auto until = Clock::now() + options_.reply;
    while (Clock::now() < until && status_.active_stations == 0) {
      read_some(std::chrono::milliseconds(50));
      for (; consumed_ < records_.size(); ++consumed_) {
        const Record& r = records_[consumed_];
        if (r.command == kCommandStationMap && r.payload.size() >= 4) {
          const auto detected = static_cast<std::uint16_t>(r.payload[0] | r.payload[1] << 8);
          const auto active = static_cast<std::uint16_t>(r.payload[2] | r.payload[3] << 8);
          status_.active_stations = detected & active;
        }
      }
    }
    records_.clear();
    consumed_ = 0;
    if (status_.active_stations == 0)  // the catch below closes fd_
      throw std::runtime_error(options_.device +
                               ": no station map reply to ^U (is a Liberty there?)");
    // A serial line carries baud / 10 bytes a second (a start bit, 8 data bits, a stop bit);
    // output beyond that would arrive late and be lost in the device, at a rate not the one
    // asked for.
    // Checked where the baud is known: configured, or a built-in serial port at its default.
    // Elsewhere (a USB CDC node, the emulator's pty) the line may be faster than any baud.
    if (options_.baud || real->starts_with("/dev/ttyS")) {
      const int baud = options_.baud.value_or(115200);
      const int stations = std::popcount(status_.active_stations);
      const std::size_t record = record_bytes(kDriverItems, options_.ascii);
      const double needed = static_cast<double>(record) * stations * options_.rate_hz;
      const double carried = baud / 10.0;
      if (needed > carried) {
        std::ostringstream why;
        why << options_.device << ": " << stations << " stations × " << record << " bytes × "
            << options_.rate_hz << " Hz need " << needed << " bytes/s; " << baud << " baud carries "
            << carried << " bytes/s: lower device_rate_hz, use fewer stations, or connect over USB";
        throw api::SourceRefused(why.str());
      }
    }
  } catch (...) {
    close_device();
    throw;
  }
  status_.rate_hz = options_.rate_hz;
  status_.connected = true;
  if (options_.ascii) {  // discovery was binary (the ASCII ^U reply is unverified)
    send("F0\r");
    ascii_ = true;
  }
  send("C\r");
}

LibertyDriver::~LibertyDriver() {
  if (fd_ < 0) return;
  const char stop = 'P';
  [[maybe_unused]] const ssize_t n = ::write(fd_, &stop, 1);
  close_device();
}

void LibertyDriver::close_device() {
  if (exclusive_) ::ioctl(fd_, TIOCNXCL);  // a pty keeps the flag for the next open otherwise
  ::close(fd_);
  fd_ = -1;
}

void LibertyDriver::send(const std::string& command) {
  std::size_t done = 0;
  while (done < command.size()) {
    const ssize_t n = ::write(fd_, command.data() + done, command.size() - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
    } else if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
      pollfd p{fd_, POLLOUT, 0};
      ::poll(&p, 1, 100);
    } else {
      throw std::runtime_error(options_.device + ": write failed: " + std::strerror(errno));
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(5));  // devices want a pause per command
}

void LibertyDriver::drain(std::chrono::milliseconds for_how_long) {
  std::vector<char> buf(65536);
  const auto until = Clock::now() + for_how_long;
  while (Clock::now() < until) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, 20) > 0 && ::read(fd_, buf.data(), buf.size()) <= 0) break;
  }
}

std::size_t LibertyDriver::read_some(std::chrono::milliseconds timeout) {
  pollfd p{fd_, POLLIN, 0};
  const int ready = ::poll(&p, 1, static_cast<int>(timeout.count()));
  if (ready <= 0) return 0;
  const bool hangup = p.revents & (POLLHUP | POLLERR);
  if (hangup && !(p.revents & POLLIN)) {
    status_.connected = false;
    throw std::runtime_error(options_.device + ": device disconnected");
  }
  std::uint8_t buf[65536];
  const ssize_t n = ::read(fd_, buf, sizeof buf);
  if (n < 0 && errno != EAGAIN && errno != EINTR) {
    status_.connected = false;
    throw std::runtime_error(options_.device + ": read failed: " + std::strerror(errno));
  }
  // A tty that poll calls readable but that reads nothing has hung up (a USB adapter unplugged).
  if (n == 0 || (n < 0 && hangup)) {
    status_.connected = false;
    throw std::runtime_error(options_.device + ": device disconnected");
  }
  if (n < 0) return 0;
  if (!ascii_) {
    decoder_.feed(std::span(buf, static_cast<std::size_t>(n)), records_);
    status_.resync_events = decoder_.resync_events();
    return static_cast<std::size_t>(n);
  }
  for (ssize_t i = 0; i < n; ++i) {  // CR LF ends a record line
    const char c = static_cast<char>(buf[i]);
    if (c != '\n') {
      line_ += c;
      continue;
    }
    if (!line_.empty() && line_.back() == '\r') line_.pop_back();
    if (auto r = parse_ascii(line_, kDriverItems)) {
      r->command = kCommandContinuous;
      records_.push_back(std::move(*r));
    } else if (!line_.empty()) {
      ++status_.resync_events;  // a line that is not a record: skipped
    }
    line_.clear();
  }
  return static_cast<std::size_t>(n);
}

// Records arrive station by station, in ascending order within a frame. A frame ends when the
// station order wraps (or every active station is in). The Liberty sends no checksum: a record
// whose frame count disagrees with most of its frame's has a damaged count and is kept with its
// frame; a frame whose count does not advance, or leaps beyond max_counter_jump, is discarded as
// damaged unless the next frame runs on from it (a resync).
std::optional<api::TrackerFrame> LibertyDriver::next(std::chrono::milliseconds timeout) {
  const auto until = Clock::now() + timeout;
  const int expected = std::popcount(status_.active_stations);
  const auto finish = [&](Assembly a) -> std::optional<api::TrackerFrame> {
    api::TrackerFrame& frame = a.frame;
    // The count most of its records agree on (one damaged record is outvoted); the others are
    // damaged.
    std::sort(a.counts.begin(), a.counts.end());
    std::size_t agreed = 0;
    frame.frame_counter = last_counter_.value_or(0) + 1;  // when no record carried a count
    for (std::size_t i = 0, j = 0; i < a.counts.size(); i = j) {
      while (j < a.counts.size() && a.counts[j] == a.counts[i]) ++j;
      if (j - i > agreed) agreed = j - i, frame.frame_counter = a.counts[i];
    }
    status_.damaged_records += a.counts.size() - agreed;
    const std::uint32_t c = frame.frame_counter;
    const auto follows = [&](std::optional<std::uint32_t> from) {
      return from && c > *from && c - *from <= options_.max_counter_jump;
    };
    if (last_counter_ && !follows(last_counter_)) {
      if (!follows(suspect_)) {  // one damaged count is not believed
        ++status_.damaged_records;
        suspect_ = c;
        return std::nullopt;
      }
      ++status_.resync_events;  // the device's count moved on: no drops are counted across it
      last_counter_.reset();
    }
    suspect_.reset();
    frame.host_time_s = host_seconds();
    if (last_counter_ && c > *last_counter_ + 1) {
      frame.dropped_before = c - *last_counter_ - 1;
      status_.dropped_frames += frame.dropped_before;
    }
    last_counter_ = c;
    ++status_.frames;
    return frame;
  };
  for (;;) {
    while (consumed_ < records_.size()) {
      const Record& r = records_[consumed_++];
      const bool pno = r.command == kCommandContinuous || r.command == kCommandSingle;
      if (!pno || r.station < 1 || r.station > 16) continue;
      if (r.device_error()) ++status_.device_errors;
      if (!r.layout_ok) continue;
      const auto s = static_cast<std::size_t>(r.station - 1);
      std::optional<Assembly> done;
      if (pending_ && r.station <= last_station_) done = std::move(pending_), pending_.reset();
      if (!pending_) pending_.emplace();
      if (r.frame_count) pending_->counts.push_back(*r.frame_count);
      last_station_ = r.station;
      api::TrackerFrame& f = pending_->frame;
      if (r.device_error()) {
        f.error[s] = r.error;
      } else {
        f.present[s] = true;
        const auto& q = *r.quaternion;
        f.q[s] = analysis::Quat(q[0], q[1], q[2], q[3]);
        f.position[s] = {(*r.position)[0], (*r.position)[1], (*r.position)[2]};
        f.has_position = true;
        f.device_time_s = *r.timestamp_ms / 1000.0;
      }
      int have = 0;
      for (std::size_t k = 0; k < 16; ++k) have += f.present[k] || f.error[k];
      if (!done && have == expected) {
        done = std::move(pending_);
        pending_.reset();
        last_station_ = 0;
      }
      if (done)
        if (auto frame = finish(std::move(*done))) return frame;
    }
    records_.clear();
    consumed_ = 0;
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now());
    if (left.count() <= 0) return std::nullopt;
    read_some(left);
  }
}

api::TrackerStatus LibertyDriver::status() const { return status_; }

}  // namespace handlab::server::liberty
