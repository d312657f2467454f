// The Liberty driver over USB, through libusb's real Linux backend against a Liberty HS that
// umockdev emulates at the usbdevfs level (mock_liberty.h). Verified against umockdev only: no
// real unit was on these machines.
#include <gtest/gtest.h>
#include <handlab/server/acquisition/liberty_driver.h>
#include <handlab/server/acquisition/liberty_transport.h>

#include <optional>

#include "lab_fixture.h"
#include "liberty_frames.h"
#include "mock_liberty.h"

namespace handlab::server::liberty {
namespace {

EmulatorOptions emulator(std::uint64_t seed) {
  EmulatorOptions o;
  o.seed = seed;
  o.target = analysis::default_target(seed);
  return o;
}

DriverOptions usb(const std::string& selector = "usb") {
  DriverOptions o;
  o.device = selector;
  o.drain = std::chrono::milliseconds(100);
  return o;
}

TEST(Liberty, A16StationStreamAt240HzOverUsbIsBitExact) {
  test::MockLiberty device(emulator(9));
  LibertyDriver driver(usb());
  EXPECT_EQ(driver.status().active_stations, 0xFFFF);
  EXPECT_EQ(driver.status().transport, "usb");
  EXPECT_EQ(driver.status().link, "usb:1-1 (Liberty HS)");
  const LibertyEmulator twin(emulator(9));
  ASSERT_NO_FATAL_FAILURE(test::expect_bit_exact(
      driver, twin, 480));  // 2 s at the device's rate, every counter in turn
  EXPECT_EQ(driver.status().dropped_frames, 0u);
  EXPECT_EQ(driver.status().resync_events, 0u);
}

TEST(Liberty, RecordsSplitAcrossPacketsOrManyInOneAreDecoded) {
  for (const std::size_t chunk : {std::size_t{64}, std::size_t{16 * 44 * 3}}) {
    test::MockLiberty device(emulator(10), 0xFF20, chunk);
    LibertyDriver driver(usb("usb:1-1"));
    ASSERT_NO_FATAL_FAILURE(test::expect_bit_exact(driver, LibertyEmulator(emulator(10)), 120,
                                                   "chunk " + std::to_string(chunk)));
    EXPECT_EQ(driver.status().resync_events, 0u) << "chunk " << chunk;
  }
}

TEST(Liberty, AUnitAtItsLoaderIdSaysWhatToDo) {
  test::MockLiberty device(emulator(11), 0xFF21);
  try {
    LibertyDriver driver(usb());
    FAIL() << "opened a unit without firmware";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("Liberty HS at 1-1 has no firmware loaded"),
              std::string::npos)
        << e.what();
  }
}

TEST(Liberty, NoUnitOrTheWrongPlaceIsAClearError) {
  test::MockLiberty device(emulator(12));
  EXPECT_THROW(
      {
        try {
          LibertyDriver driver(usb("usb:2-3"));
        } catch (const std::runtime_error& e) {
          EXPECT_NE(std::string(e.what()).find("no Polhemus Liberty on USB matches (found: 1-1)"),
                    std::string::npos)
              << e.what();
          throw;
        }
      },
      std::runtime_error);
}

TEST(Liberty, AUnitPulledOutIsDisconnectedAndOpensAgainOncePluggedIn) {
  test::MockLiberty device(emulator(13));
  {
    LibertyDriver driver(usb());
    ASSERT_TRUE(driver.next(std::chrono::milliseconds(1000)));
    device.unplug();
    try {
      for (int i = 0; i < 1000; ++i) driver.next(std::chrono::milliseconds(100));
      FAIL() << "frames after the unplug";
    } catch (const api::SourceGone& e) {
      EXPECT_NE(std::string(e.what()).find("disconnected"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(driver.status().connected);
  }
  EXPECT_THROW(LibertyDriver{usb()}, api::SourceGone);
  device.plug();
  LibertyDriver again(usb());
  EXPECT_TRUE(again.next(std::chrono::milliseconds(1000)));
}

// Issue 14 item 4: what `handlab devices` lists, read through libusb and a mocked sysfs.
const SeenDevice* find(const std::vector<SeenDevice>& seen, const std::string& device) {
  for (const auto& d : seen)
    if (d.device == device) return &d;
  return nullptr;
}

TEST(Liberty, DevicesListsAUnitWithItsIdPlaceFirmwareAndAccess) {
  test::MockLiberty device(emulator(14));
  const auto seen = usb_devices();
  ASSERT_EQ(seen.size(), 1u);
  EXPECT_EQ(seen[0].device, "usb:1-1");
  EXPECT_EQ(seen[0].kind, "usb");
  EXPECT_EQ(seen[0].usb_id, "0f44:ff20");
  EXPECT_EQ(seen[0].place, "1-1");
  EXPECT_EQ(seen[0].model, "Liberty HS");
  EXPECT_EQ(seen[0].firmware, "loaded");
  EXPECT_EQ(seen[0].access, "yes");
  device.unplug();
  EXPECT_TRUE(usb_devices().empty());
}

TEST(Liberty, DevicesSaysAUnitAtItsLoaderIdHasNoFirmware) {
  test::MockLiberty device(emulator(15), 0xFF21);
  const auto seen = usb_devices();
  ASSERT_EQ(seen.size(), 1u);
  EXPECT_EQ(seen[0].usb_id, "0f44:ff21");
  EXPECT_EQ(seen[0].model, "Liberty HS");
  EXPECT_TRUE(seen[0].firmware.starts_with("not loaded")) << seen[0].firmware;
}

TEST(Liberty, DevicesListsSerialLinesWithTheirAdapterAndStableName) {
  test::MockLiberty device(emulator(16));
  // A USB serial adapter (FTDI) with its udev by-id link, a built-in UART, and a reserved port
  // with no UART behind it (type 0), which is not listed.
  device.add(
      "P: /devices/pci0000:00/usb2/2-3/2-3:1.0/ttyUSB0/tty/ttyUSB0\n"
      "N: ttyUSB0\n"
      "S: serial/by-id/usb-FTDI_FT232R_USB_UART_A50285BI-if00-port0\n"
      "E: DEVNAME=/dev/ttyUSB0\n"
      "E: SUBSYSTEM=tty\n"
      "\n"
      "P: /devices/pci0000:00/usb2/2-3/2-3:1.0/ttyUSB0\n"
      "E: SUBSYSTEM=usb-serial\n"
      "\n"
      "P: /devices/pci0000:00/usb2/2-3/2-3:1.0\n"
      "E: SUBSYSTEM=usb\n"
      "E: DEVTYPE=usb_interface\n"
      "\n"
      "P: /devices/pci0000:00/usb2/2-3\n"
      "E: SUBSYSTEM=usb\n"
      "E: DEVTYPE=usb_device\n"
      "A: idVendor=0403\\n\n"
      "A: idProduct=6001\\n\n"
      "A: product=FT232R USB UART\\n\n"
      "A: serial=A50285BI\\n\n");
  device.add(
      "P: /devices/platform/serial8250/tty/ttyS0\n"
      "N: ttyS0\n"
      "E: SUBSYSTEM=tty\n"
      "A: type=4\\n\n");
  device.add(
      "P: /devices/platform/serial8250/tty/ttyS1\n"
      "N: ttyS1\n"
      "E: SUBSYSTEM=tty\n"
      "A: type=0\\n\n");
  const auto seen = serial_devices();
  const SeenDevice* adapter =
      find(seen, "/dev/serial/by-id/usb-FTDI_FT232R_USB_UART_A50285BI-if00-port0");
  std::string listed;
  for (const auto& d : seen) listed += d.device + " (" + d.model + ") ";
  ASSERT_TRUE(adapter) << listed;
  EXPECT_EQ(adapter->kind, "serial");
  EXPECT_EQ(adapter->usb_id, "0403:6001");
  EXPECT_EQ(adapter->place, "2-3");
  EXPECT_EQ(adapter->model, "FT232R USB UART");
  EXPECT_EQ(adapter->serial, "A50285BI");
  EXPECT_EQ(adapter->access, "yes");
  const SeenDevice* uart = find(seen, "/dev/ttyS0");
  ASSERT_TRUE(uart);
  EXPECT_EQ(uart->model, "built-in serial port");
  EXPECT_EQ(uart->usb_id, "");
  EXPECT_FALSE(find(seen, "/dev/ttyS1"));
  EXPECT_EQ(seen.size(), 2u);
  // The Liberty on USB is still the one unit there: the adapter is not a Polhemus device.
  EXPECT_EQ(usb_devices().size(), 1u);
}

}  // namespace
}  // namespace handlab::server::liberty

namespace handlab::server {
namespace {

// Through the server: a session recording from a tracker configured with "device": "usb".
class UsbLab : public Lab {
 protected:
  ~UsbLab() override {  // the server's tracker threads stop before the device they read goes
    client.reset();
    server.reset();
  }
  std::optional<test::MockLiberty> device;
  std::string usb_session() {
    return session_with_posted_boresight(
        "P01", "liberty", {{"kind", "liberty"}, {"device", "usb"}, {"drain_ms", 100}});
  }
  std::string tracker_state() { return body(get("/api/v1/trackers/liberty")).at("state"); }
};

TEST_F(UsbLab, ATrialOverUsbIsBitExactAndAPullOutMidTrialIsSurvived) {
  liberty::EmulatorOptions o;
  o.seed = 5;
  o.target = analysis::default_target(5);
  device.emplace(o);
  const std::string s = usb_session();

  const int trial = start(s, {{"movement", "P1"}, {"seconds", 1.0}}).at("trial_id");
  const json t = finished(trial);
  ASSERT_EQ(t.at("status"), "review") << t.dump();
  EXPECT_EQ(t.at("frame_count"), 100);  // 240 Hz on the device, 100 Hz stored
  EXPECT_EQ(t.at("dropped_frames"), 0);
  const json status = body(get("/api/v1/trackers/liberty")).at("status");
  EXPECT_EQ(status.at("transport"), "usb");
  EXPECT_EQ(status.at("link"), "usb:1-1 (Liberty HS)");
  const json stored = samples(trial);
  const liberty::LibertyEmulator twin(o);
  const auto counters = stored.at("frame_counter").get<std::vector<std::uint32_t>>();
  ASSERT_EQ(counters.size(), 100u);
  for (std::size_t i = 0; i < counters.size(); ++i) {
    const auto truth = twin.truth(counters[i]);
    for (std::size_t st = 0; st < 16; ++st)
      for (std::size_t k = 0; k < 4; ++k)
        ASSERT_EQ(stored.at("quaternions")[i][st][k].get<double>(),
                  static_cast<double>(static_cast<float>(truth[st][k])))
            << "frame " << counters[i] << " station " << st + 1;
  }

  // Pulled out in the middle of a 5 s trial: interrupted with what came, then back.
  const int cut = start(s, {{"movement", "P2"}, {"seconds", 5.0}}).at("trial_id");
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  device->unplug();
  const json interrupted = finished(cut);
  EXPECT_EQ(interrupted.at("status"), "interrupted") << interrupted.dump();
  EXPECT_GT(interrupted.at("frame_count").get<int>(), 0);
  EXPECT_LT(interrupted.at("frame_count").get<int>(), 500);
  EXPECT_EQ(stored_frame_count(cut), interrupted.at("frame_count").get<std::size_t>());
  EXPECT_EQ(tracker_state(), "disconnected");
  EXPECT_NE(body(get("/api/v1/trackers/liberty")).at("error").get<std::string>().find("usb"),
            std::string::npos);
  device->plug();
  std::string state;
  for (int i = 0; i < 300 && (state = tracker_state()) != "connected"; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(state, "connected");
  const int again = start(s, {{"movement", "P2"}, {"seconds", 0.5}}).at("trial_id");
  const json replugged = finished(again);
  EXPECT_EQ(replugged.at("status"), "review") << replugged.dump() << "\n"
                                              << body(get("/api/v1/trackers/liberty")).dump();
}

}  // namespace
}  // namespace handlab::server
