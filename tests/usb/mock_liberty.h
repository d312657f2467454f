#pragma once
// A Polhemus Liberty HS on a umockdev testbed: its descriptors in a mocked sysfs and a device node
// whose usbdevfs ioctls (what libusb's Linux backend sends) are answered by HandLab's emulator,
// so the real libusb code path runs: enumeration, open, claim, bulk transfers, an unplug.
// Runs under umockdev's preload library (ctest sets LD_PRELOAD=libumockdev-preload.so.0).
#include <handlab/server/acquisition/liberty_emulator.h>
#include <pthread.h>
#include <umockdev.h>

#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <optional>
#include <string>

namespace handlab::test {

class MockLiberty {
 public:
  // `product`: 0xFF20 (Liberty HS after its firmware), 0xFF21 (its loader) …; `chunk`: the most
  // bytes one bulk IN transfer completes with (the device's packets: 64 splits every record);
  // `port`: its place is 1-PORT. Units of one process share one testbed (umockdev's is global).
  MockLiberty(server::liberty::EmulatorOptions options, std::uint16_t product = 0xFF20,
              std::size_t chunk = 512, int port = 1);
  ~MockLiberty();
  MockLiberty(const MockLiberty&) = delete;
  MockLiberty& operator=(const MockLiberty&) = delete;

  void unplug();  // the cable pulled: every later ioctl fails with ENODEV, the device leaves sysfs
  void plug();    // back at the same place, powered up anew
  // Other devices on the same testbed, in umockdev's record format (a serial adapter, a UART).
  void add(const std::string& record);
  // Called on umockdev's thread when the last byte of frame `counter` is in a completed URB.
  void on_delivered(std::function<void(std::uint32_t counter)> delivered);
  // umockdev's thread that answers this unit's ioctls (the emulated kernel and device), once it
  // has answered one.
  std::optional<pthread_t> handler_thread() const;
  // Reaps answered "nothing yet" (EAGAIN): a kernel's usbdevfs wakes poll() only on a completion,
  // while umockdev's node is a socket that always polls writable, so libusb asks again at once.
  std::uint64_t empty_reaps() const;

 private:
  static gboolean on_ioctl(UMockdevIoctlBase*, UMockdevIoctlClient* client, gpointer self);
  gboolean handle(UMockdevIoctlClient* client);
  double now() const;
  void add_device();

  const server::liberty::EmulatorOptions options_;
  server::liberty::LibertyEmulator device_;
  const std::uint16_t product_;
  const std::size_t chunk_;
  const int port_;
  const std::string sys_path_, node_;  // /sys/devices/usb1/1-PORT, /dev/bus/usb/001/NNN
  std::chrono::steady_clock::time_point t0_ = std::chrono::steady_clock::now();  // power-on
  UMockdevTestbed* testbed_ = nullptr;
  UMockdevIoctlBase* handler_ = nullptr;
  mutable std::mutex mutex_;  // the handler runs on umockdev's thread
  bool gone_ = false;
  std::deque<std::uint8_t> inbox_;        // device bytes not yet sent
  std::deque<UMockdevIoctlData*> done_;   // URBs ready to be reaped
  std::deque<UMockdevIoctlData*> reads_;  // bulk IN URBs waiting for bytes
  std::function<void(std::uint32_t)> delivered_;
  std::uint64_t sent_ = 0;  // bytes completed in IN URBs since power-on
  std::deque<std::pair<std::uint64_t, std::uint32_t>> frame_ends_;  // (stream offset, counter)
  std::uint64_t queued_ = 0;                                        // bytes put in the inbox
  std::optional<pthread_t> handler_thread_;
  std::uint64_t empty_reaps_ = 0;
};

}  // namespace handlab::test
