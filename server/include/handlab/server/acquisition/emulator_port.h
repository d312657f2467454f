#pragma once
// The Liberty emulator on a pseudo-terminal, paced by the steady clock: what `handlab emulate`
// runs, and what benchmarks run many of in one process.
#include <handlab/server/acquisition/liberty_emulator.h>

#include <atomic>
#include <chrono>
#include <deque>
#include <functional>
#include <string>

namespace handlab::server::liberty {

class EmulatorPort {
 public:
  // Opens the pseudo-terminal (its slave kept open in raw mode, so clients may come and go).
  // Throws std::runtime_error when it cannot.
  explicit EmulatorPort(EmulatorOptions options);
  ~EmulatorPort();
  EmulatorPort(const EmulatorPort&) = delete;
  EmulatorPort& operator=(const EmulatorPort&) = delete;

  const std::string& path() const { return path_; }  // e.g. /dev/pts/3
  // Serves the device until stop(). `sending(end, at)` is called when the bytes of every frame
  // before count `end` are about to go to the line, at steady-clock time `at`.
  void run(const std::function<void(std::uint32_t end, std::chrono::steady_clock::time_point at)>&
               sending = {});
  void stop() { stop_ = true; }  // async-signal-safe
  std::uint32_t frames() const { return device_.frame_count(); }
  // Frames lost because a paced line (EmulatorOptions::baud) could not carry them.
  std::uint64_t overrun_frames() const { return overrun_frames_; }

 private:
  void write_all(const std::vector<std::uint8_t>& bytes);
  // Queues bytes for a paced line; false (nothing queued) when the device's buffer is full.
  bool queue(const std::vector<std::uint8_t>& bytes);
  void send_paced(double now_s);
  LibertyEmulator device_;
  const int baud_;
  std::deque<std::uint8_t> line_;  // waiting in the device's output buffer
  double credit_ = 0, credit_at_ = 0;
  std::atomic<std::uint64_t> overrun_frames_{0};
  int master_ = -1, slave_ = -1;
  std::string path_;
  std::atomic<bool> stop_{false};
};

}  // namespace handlab::server::liberty
