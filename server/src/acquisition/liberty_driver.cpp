#include <handlab/server/acquisition/liberty_driver.h>

#include <algorithm>
#include <bit>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace handlab::server::liberty {
namespace {

using Clock = std::chrono::steady_clock;

double host_seconds() {
  return std::chrono::duration<double>(Clock::now().time_since_epoch()).count();
}

const std::vector<Item> kDriverItems{Item::position, Item::quaternion, Item::timestamp,
                                     Item::frame_count};

}  // namespace

LibertyDriver::LibertyDriver(DriverOptions options)
    : LibertyDriver(open_transport(options.device, options.baud), options) {}

LibertyDriver::LibertyDriver(std::unique_ptr<Transport> transport, DriverOptions options)
    : options_(std::move(options)), transport_(std::move(transport)) {
  options_.codec.items = kDriverItems;
  decoder_ = Decoder(options_.codec);
  status_.transport = transport_->kind();
  status_.link = transport_->name();
  // Mode hygiene: probe, stop continuous output, discard whatever was on the line.
  send("\r");
  send("P");
  drain(options_.drain);
  // WhoAmI in ASCII mode (its binary form is unverified), then binary configuration.
  send("F0\r");
  send("\x16\r");
  std::string whoami;
  {
    std::vector<std::uint8_t> buf(4096);
    const auto until = Clock::now() + options_.reply;
    while (Clock::now() < until) {
      const std::size_t n = transport_->read(buf, std::chrono::milliseconds(100));
      if (n == 0 && !whoami.empty()) break;  // quiet after the reply
      whoami.append(reinterpret_cast<const char*>(buf.data()), n);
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
  if (status_.active_stations == 0)
    throw std::runtime_error(transport_->name() +
                             ": no station map reply to ^U (is a Liberty there?)");
  // A serial line carries baud / 10 bytes a second (a start bit, 8 data bits, a stop bit);
  // output beyond that would arrive late and be lost in the device, at a rate not the one
  // asked for. Checked where the line's rate is known (Transport::bytes_per_second).
  if (const auto carried = transport_->bytes_per_second()) {
    const int stations = std::popcount(status_.active_stations);
    const std::size_t record = record_bytes(kDriverItems, options_.ascii);
    const double needed = static_cast<double>(record) * stations * options_.rate_hz;
    if (needed > *carried) {
      std::ostringstream why;
      why << transport_->name() << ": " << stations << " stations × " << record << " bytes × "
          << options_.rate_hz << " Hz need " << needed << " bytes/s; " << *carried * 10
          << " baud carries " << *carried
          << " bytes/s: lower device_rate_hz, use fewer stations, or connect over USB";
      throw api::SourceRefused(why.str());
    }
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
  try {
    send("P");                       // stops continuous output
  } catch (const std::exception&) {  // the device is gone
  }
}

void LibertyDriver::send(const std::string& command) {
  transport_->write(
      std::span(reinterpret_cast<const std::uint8_t*>(command.data()), command.size()));
  std::this_thread::sleep_for(std::chrono::milliseconds(5));  // devices want a pause per command
}

void LibertyDriver::drain(std::chrono::milliseconds for_how_long) {
  std::vector<std::uint8_t> buf(65536);
  for (const auto until = Clock::now() + for_how_long; Clock::now() < until;)
    transport_->read(buf, std::chrono::milliseconds(20));
}

std::size_t LibertyDriver::read_some(std::chrono::milliseconds timeout) {
  std::uint8_t buf[65536];
  std::size_t n = 0;
  try {
    n = transport_->read(buf, timeout);
  } catch (const std::runtime_error&) {
    status_.connected = false;
    throw;
  }
  if (n == 0) return 0;
  if (!ascii_) {
    decoder_.feed(std::span(buf, n), records_);
    status_.resync_events = decoder_.resync_events();
    return n;
  }
  for (std::size_t i = 0; i < n; ++i) {  // CR LF ends a record line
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
  return n;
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
