#pragma once
// The Polhemus Liberty driver over a byte stream (liberty_transport.h: a serial device, RS-232,
// USB-serial or the USB CDC node, or the emulator's pseudo-terminal), following
// shared/liberty-protocol.md: raw termios mode, mode
// hygiene (CR probe, P, drain), configuration (F1, O*, U1, rate), ^V WhoAmI and ^U station
// discovery, continuous output, and frames grouped by the frame-count item.
#include <handlab/api/tracker.h>
#include <handlab/server/acquisition/liberty_codec.h>
#include <handlab/server/acquisition/liberty_transport.h>

#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace handlab::server::liberty {

struct DriverOptions {
  std::string device;  // e.g. /dev/ttyUSB0 or /dev/pts/3
  // The serial line's baud (8N1): the driver refuses output the line cannot carry. Unset: 115200
  // on a built-in serial port (/dev/ttyS*), unchecked elsewhere (USB CDC nodes and adapters,
  // whose speed the host cannot tell, the emulator's pty).
  std::optional<int> baud;
  int rate_command = 4;  // R4 = 240 Hz, R3 = 120 Hz
  double rate_hz = 240.0;
  std::chrono::milliseconds drain{300};   // mode hygiene: input discarded after P
  std::chrono::milliseconds reply{1000};  // waiting for ^U / ^V replies
  Config codec;                           // accepted preambles etc.; items are set by the driver
  bool ascii = false;  // F0 output: text records (4 decimals), for links that mangle binary
  // A frame count that leaps further than this (2 s at 240 Hz, the feed's stall) or goes back is
  // damaged, not frames dropped; one that then runs on from it is a resync.
  std::uint32_t max_counter_jump = 480;
};

class LibertyDriver final : public api::TrackerSource {
 public:
  // Opens the device (open_serial: a terminal under /dev, exclusively) and configures it, then
  // starts continuous output. Throws std::runtime_error saying what failed (not a terminal, in
  // use, open, no reply to ^U, no stations), api::SourceRefused for output the line cannot carry.
  explicit LibertyDriver(DriverOptions options);
  // The same over any byte stream (options.device and options.baud are not used).
  LibertyDriver(std::unique_ptr<Transport> transport, DriverOptions options);
  ~LibertyDriver() override;  // stops continuous output (P) and closes
  LibertyDriver(const LibertyDriver&) = delete;
  LibertyDriver& operator=(const LibertyDriver&) = delete;

  std::optional<api::TrackerFrame> next(std::chrono::milliseconds timeout) override;
  api::TrackerStatus status() const override;

 private:
  void send(const std::string& command);
  std::size_t read_some(std::chrono::milliseconds timeout);  // into records_; bytes read
  void drain(std::chrono::milliseconds for_how_long);

  DriverOptions options_;
  std::unique_ptr<Transport> transport_;
  Decoder decoder_;
  std::vector<Record> records_;  // decoded, not yet grouped
  bool ascii_ = false;           // in F0 output
  std::string line_;             // ASCII mode: the record line being received
  std::size_t consumed_ = 0;
  struct Assembly {  // a frame being assembled, with the frame counts of its records
    api::TrackerFrame frame;
    std::vector<std::uint32_t> counts;
  };
  std::optional<Assembly> pending_;
  std::optional<std::uint32_t> last_counter_;
  std::optional<std::uint32_t> suspect_;  // the count of the last frame refused as implausible
  int last_station_ = 0;                  // of the frame being assembled
  api::TrackerStatus status_;
};

}  // namespace handlab::server::liberty
