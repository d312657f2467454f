#pragma once
// A Polhemus Liberty HS on a umockdev testbed: its descriptors in a mocked sysfs and a device node
// whose usbdevfs ioctls (what libusb's Linux backend sends) are answered by HandLab's emulator,
// so the real libusb code path runs: enumeration, open, claim, bulk transfers, an unplug.
// Runs under umockdev's preload library (ctest sets LD_PRELOAD=libumockdev-preload.so.0).
#include <handlab/server/acquisition/liberty_emulator.h>
#include <umockdev.h>

#include <chrono>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>

namespace handlab::test {

class MockLiberty {
 public:
  // `product`: 0xFF20 (Liberty HS after its firmware), 0xFF21 (its loader) …; `chunk`: the most
  // bytes one bulk IN transfer completes with (the device's packets: 64 splits every record).
  MockLiberty(server::liberty::EmulatorOptions options, std::uint16_t product = 0xFF20,
              std::size_t chunk = 512);
  ~MockLiberty();
  MockLiberty(const MockLiberty&) = delete;
  MockLiberty& operator=(const MockLiberty&) = delete;

  void unplug();  // the cable pulled: every later ioctl fails with ENODEV, the device leaves sysfs
  void plug();    // back at the same place, powered up anew

 private:
  static gboolean on_ioctl(UMockdevIoctlBase*, UMockdevIoctlClient* client, gpointer self);
  gboolean handle(UMockdevIoctlClient* client);
  double now() const;
  void add_device();

  const server::liberty::EmulatorOptions options_;
  server::liberty::LibertyEmulator device_;
  const std::uint16_t product_;
  const std::size_t chunk_;
  std::chrono::steady_clock::time_point t0_ = std::chrono::steady_clock::now();  // power-on
  UMockdevTestbed* testbed_ = nullptr;
  UMockdevIoctlBase* handler_ = nullptr;
  std::mutex mutex_;  // the handler runs on umockdev's thread
  bool gone_ = false;
  std::deque<std::uint8_t> inbox_;        // device bytes not yet sent
  std::deque<UMockdevIoctlData*> done_;   // URBs ready to be reaped
  std::deque<UMockdevIoctlData*> reads_;  // bulk IN URBs waiting for bytes
};

}  // namespace handlab::test
