#pragma once
// A Polhemus Liberty as seen from its serial line: host command bytes in, reply and P&O record
// bytes out, driven by the simulator's hand. The byte-level device, without the pseudo-terminal
// or the clock (handlab emulate adds those), so it is tested directly. Not thread-safe.
//
// Commands (shared/liberty-protocol.md §3, the emulator minimum): CR probe, P/p (also bare),
// C/c, F0/F1, O<st>,items, U0/U1, H, B/^B, X/Y, R, Q/T, ^U, ^V, ^Y, @B. Unknown commands get an
// error record (binary: error byte 1; ASCII: an "invalid command" line).
#include <handlab/analysis/simulator.h>
#include <handlab/server/acquisition/liberty_codec.h>

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace handlab::server::liberty {

struct Faults {
  double drop_probability = 0.0;     // a frame is not sent (its frame count is used up)
  double corrupt_probability = 0.0;  // one byte of a record is replaced
  double error_probability = 0.0;    // a record carries a real-time error letter ('A')
  int missing_station = 0;           // this station stops reporting after missing_after_s
  double missing_after_s = 0.0;
  double stall_after_s = -1.0;  // no output for stall_s from then (negative: never)
  double stall_s = 0.0;
  double disconnect_after_s = -1.0;  // the device goes silent for good (negative: never)
};

struct EmulatorOptions {
  double rate_hz = 240.0;  // R4; R3 gives 120
  std::uint64_t seed = 1;
  int stations = 16;
  Faults faults;
  analysis::SimulatorSettings motion;
  analysis::Posture target{};  // the posture the simulated hand holds
  // The serial line the device sends on (EmulatorPort): baud / 10 bytes a second, 8N1; 0 for a
  // line as fast as the host reads. What the line cannot take in time fills the device's output
  // buffer (its size is not documented: 4 KiB here), and frames that find it full are lost.
  int baud = 0;
};

class LibertyEmulator {
 public:
  explicit LibertyEmulator(EmulatorOptions options);

  // Host bytes in; the device's immediate replies out (possibly none).
  std::vector<std::uint8_t> receive(std::span<const std::uint8_t> bytes, double now_s);
  // The device clock advanced to now_s (s since power-on): the records of every frame due
  // since the last call while in continuous mode.
  std::vector<std::uint8_t> advance(double now_s);

  bool continuous() const { return continuous_; }
  bool binary() const { return binary_; }
  bool disconnected(double now_s) const;
  double rate_hz() const { return rate_hz_; }
  const std::vector<Item>& output_list() const { return items_; }
  std::uint32_t frame_count() const { return frame_; }
  // The quaternions the device sends for frame `frame` (before rounding to float32 on the
  // wire), for checking a driver against ground truth: index = station − 1.
  std::array<analysis::Quat, analysis::kStations> truth(std::uint32_t frame) const;

 private:
  void command(const std::string& c, double now_s, std::vector<std::uint8_t>& out);
  void emit_frame(double now_s, std::vector<std::uint8_t>& out);
  void error_reply(const std::string& c, std::vector<std::uint8_t>& out);
  double frame_time(std::uint32_t frame) const { return frame / rate_hz_; }

  EmulatorOptions options_;
  analysis::SimulatedParticipant hand_;
  std::string line_;  // command being received, until CR
  bool swallow_cr_ = false;
  bool binary_ = false, continuous_ = false, metric_ = false;
  std::vector<Item> items_{Item::position, Item::euler, Item::crlf};  // Liberty's default list
  double rate_hz_;
  std::uint32_t frame_ = 0;  // next frame's count
  double clock_zero_ = 0.0;  // Q/T: the timestamp counts from here
  double next_frame_s_ = 0.0;
};

}  // namespace handlab::server::liberty
