// The Liberty driver against `handlab emulate` over a pseudo-terminal, and against the emulator
// in process behind its byte-stream seam.
#include <gtest/gtest.h>
#include <handlab/server/acquisition/liberty_driver.h>
#include <handlab/server/acquisition/liberty_emulator.h>

#include <algorithm>
#include <deque>
#include <filesystem>
#include <fstream>
#include <thread>

#include "child_process.h"
#include "liberty_frames.h"
#include "test_data.h"

namespace handlab::server::liberty {
namespace {

DriverOptions options_for(const std::string& path) {
  DriverOptions o;
  o.device = path;
  o.drain = std::chrono::milliseconds(100);
  return o;
}

TEST(LibertyDriver, DiscoversConfiguresAndReadsBitExactFrames) {
  test::ChildProcess emulator({"emulate", "--seed", "5"});
  LibertyDriver driver(options_for(emulator.first_line()));
  const auto st = driver.status();
  EXPECT_TRUE(st.connected);
  EXPECT_EQ(st.active_stations, 0xFFFF);
  EXPECT_EQ(st.description.substr(0, 1), "0");  // WhoAmI

  EmulatorOptions o;
  o.seed = 5;
  o.target = analysis::default_target(5);
  ASSERT_NO_FATAL_FAILURE(test::expect_bit_exact(driver, LibertyEmulator(o), 120));
  const auto frame = driver.next(std::chrono::milliseconds(1000));
  ASSERT_TRUE(frame);
  EXPECT_NEAR(frame->position[0][0], 11 * 2.54, 1e-5);  // U1: centimetres
  EXPECT_EQ(driver.status().dropped_frames, 0u);
  EXPECT_EQ(driver.status().resync_events, 0u);
}

// The emulator in process behind the driver's byte-stream seam, handing its bytes out in reads
// of at most `packet` bytes (a USB bulk endpoint's packets: records split across them, or many
// in one).
class EmulatorTransport final : public Transport {
 public:
  EmulatorTransport(EmulatorOptions o, std::size_t packet) : device_(o), packet_(packet) {}
  void write(std::span<const std::uint8_t> bytes) override {
    const auto reply = device_.receive(bytes, now());
    inbox_.insert(inbox_.end(), reply.begin(), reply.end());
  }
  std::size_t read(std::span<std::uint8_t> buffer, std::chrono::milliseconds timeout) override {
    for (const auto until = std::chrono::steady_clock::now() + timeout;;) {
      const auto frames = device_.advance(now());
      inbox_.insert(inbox_.end(), frames.begin(), frames.end());
      if (!inbox_.empty() || std::chrono::steady_clock::now() >= until) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    const std::size_t n = std::min({buffer.size(), packet_, inbox_.size()});
    std::copy_n(inbox_.begin(), n, buffer.begin());
    inbox_.erase(inbox_.begin(), inbox_.begin() + static_cast<long>(n));
    return n;
  }
  std::optional<double> bytes_per_second() const override { return std::nullopt; }
  std::string name() const override { return "in-process emulator"; }
  const char* kind() const override { return "memory"; }

 private:
  double now() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  }
  LibertyEmulator device_;
  const std::size_t packet_;
  const std::chrono::steady_clock::time_point t0_ = std::chrono::steady_clock::now();
  std::deque<std::uint8_t> inbox_;
};

// Issue 14: the same frames whether the stream comes in 7-byte pieces (every 44-byte record split
// across reads) or in 64-byte packets (records merged and split), bit for bit the emulator's.
TEST(LibertyDriver, RecordsSplitAcrossReadsOrManyInOneGiveTheSameFrames) {
  EmulatorOptions o;
  o.seed = 8;
  o.target = analysis::default_target(8);
  const LibertyEmulator twin(o);
  for (const std::size_t packet : {std::size_t{7}, std::size_t{64}, std::size_t{65536}}) {
    LibertyDriver driver(std::make_unique<EmulatorTransport>(o, packet), options_for(""));
    EXPECT_EQ(driver.status().active_stations, 0xFFFF);
    ASSERT_NO_FATAL_FAILURE(
        test::expect_bit_exact(driver, twin, 60, "packet " + std::to_string(packet)));
    EXPECT_EQ(driver.status().resync_events, 0u) << "packet " << packet;
  }
}

TEST(LibertyDriver, ReadsAsciiRecordsToTheirFourDecimals) {
  test::ChildProcess emulator({"emulate", "--seed", "6"});
  DriverOptions o = options_for(emulator.first_line());
  o.ascii = true;
  LibertyDriver driver(o);
  EmulatorOptions e;
  e.seed = 6;
  e.target = analysis::default_target(6);
  const LibertyEmulator twin(e);
  std::optional<std::uint32_t> last;
  for (int i = 0; i < 60; ++i) {
    const auto frame = driver.next(std::chrono::milliseconds(1000));
    ASSERT_TRUE(frame) << "frame " << i;
    if (last) {
      EXPECT_EQ(frame->frame_counter, *last + 1);
    }
    last = frame->frame_counter;
    const auto truth = twin.truth(frame->frame_counter);
    for (std::size_t s = 0; s < 16; ++s) {
      ASSERT_TRUE(frame->present[s]);
      for (int k = 0; k < 4; ++k) ASSERT_NEAR(frame->q[s][k], truth[s][k], 5.1e-5);
    }
  }
  EXPECT_EQ(driver.status().dropped_frames, 0u);
}

TEST(LibertyDriver, CountsDroppedFramesResyncsAndDeviceErrors) {
  test::ChildProcess emulator({"emulate", "--faults", "drop=0.05,corrupt=0.002,error=0.002"});
  LibertyDriver driver(options_for(emulator.first_line()));
  std::uint32_t first = 0, last = 0;
  for (int i = 0; i < 240; ++i) {
    const auto f = driver.next(std::chrono::milliseconds(1000));
    ASSERT_TRUE(f);
    if (i == 0) first = f->frame_counter;
    EXPECT_GT(f->frame_counter, i == 0 ? 0u : last);
    last = f->frame_counter;
  }
  const auto st = driver.status();
  // Counts only increase, and every count is either delivered or counted as dropped.
  EXPECT_EQ(last - first + 1, st.frames + st.dropped_frames);
  EXPECT_GT(st.dropped_frames, 0u);
  EXPECT_GT(st.resync_events, 0u);
  EXPECT_GT(st.device_errors, 0u);
}

TEST(LibertyDriver, AMissingStationLeavesAHoleAndADisconnectIsAnError) {
  test::ChildProcess emulator({"emulate", "--faults", "missing=9@0,disconnect=1.5"});
  LibertyDriver driver(options_for(emulator.first_line()));
  const auto frame = driver.next(std::chrono::milliseconds(1000));
  ASSERT_TRUE(frame);
  EXPECT_FALSE(frame->present[8]);
  EXPECT_TRUE(frame->present[7]);
  // After the disconnect no frames come: next() times out rather than hanging.
  std::optional<api::TrackerFrame> f;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(3);
  do f = driver.next(std::chrono::milliseconds(200));
  while (f && std::chrono::steady_clock::now() < until);
  EXPECT_FALSE(f.has_value());
}

TEST(LibertyDriver, NoDeviceIsAClearError) {
  try {
    LibertyDriver driver(options_for("/dev/nonexistent-liberty"));
    FAIL() << "opened";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot open /dev/nonexistent-liberty"),
              std::string::npos);
  }
}

// Issue 13 item 4: a tracker writes its commands only into a terminal under /dev, judged on the
// real path.
TEST(LibertyDriver, OnlyATerminalUnderDevIsOpened) {
  test::TempDir dir;
  const std::filesystem::path file = dir / "notes.txt";
  std::ofstream(file) << "";
  const std::string escape = "/dev/.." + file.string();
  const auto refused = [](const std::string& device, const std::string& why) {
    try {
      LibertyDriver driver(options_for(device));
      ADD_FAILURE() << device << " was opened";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
    }
  };
  refused(escape, "is " + std::filesystem::canonical(file).string() + ", not a terminal");
  EXPECT_EQ(std::filesystem::file_size(file), 0u);  // nothing was written to it
  refused("/dev/null", "not a terminal");           // a character device, but no tty
  EXPECT_THROW(terminal_device("/dev/../nowhere/x"), std::runtime_error);
  EXPECT_EQ(terminal_device("/dev/ttyUSB-not-plugged-in"), std::nullopt);
  EXPECT_EQ(terminal_device("/dev/tty"), "/dev/tty");
}

// Issue 13 item 6: a second tracker on the same line is refused and the first reads on.
TEST(LibertyDriver, ADeviceIsOpenedExclusively) {
  test::ChildProcess emulator({"emulate", "--seed", "5"});
  const std::string pty = emulator.first_line();
  LibertyDriver first(options_for(pty));
  try {
    LibertyDriver second(options_for(pty));
    ADD_FAILURE() << "a second driver opened " << pty;
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(pty + " is in use"), std::string::npos) << e.what();
  }
  std::optional<std::uint32_t> last;
  for (int i = 0; i < 60; ++i) {
    const auto frame = first.next(std::chrono::milliseconds(1000));
    ASSERT_TRUE(frame) << "frame " << i;
    if (last) {
      EXPECT_EQ(frame->frame_counter, *last + 1);
    }
    last = frame->frame_counter;
  }
  EXPECT_EQ(first.status().damaged_records, 0u);
}

// Closing lets the device go: it opens again (a reconnect).
TEST(LibertyDriver, AClosedDeviceOpensAgain) {
  test::ChildProcess emulator({"emulate", "--seed", "5"});
  const std::string pty = emulator.first_line();
  { LibertyDriver first(options_for(pty)); }
  LibertyDriver again(options_for(pty));
  EXPECT_TRUE(again.next(std::chrono::milliseconds(1000)).has_value());
}

}  // namespace
}  // namespace handlab::server::liberty
