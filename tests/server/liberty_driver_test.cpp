// The Liberty driver against `handlab emulate` over a pseudo-terminal.
#include <gtest/gtest.h>
#include <handlab/server/acquisition/liberty_driver.h>
#include <handlab/server/acquisition/liberty_emulator.h>

#include <filesystem>
#include <fstream>

#include "child_process.h"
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
  const LibertyEmulator twin(o);
  std::optional<std::uint32_t> last;
  for (int i = 0; i < 120; ++i) {
    const auto frame = driver.next(std::chrono::milliseconds(1000));
    ASSERT_TRUE(frame) << "frame " << i;
    if (last) {
      EXPECT_EQ(frame->frame_counter, *last + 1);
    }
    last = frame->frame_counter;
    const auto truth = twin.truth(frame->frame_counter);
    for (std::size_t s = 0; s < 16; ++s) {
      ASSERT_TRUE(frame->present[s]);
      for (int k = 0; k < 4; ++k)
        ASSERT_EQ(frame->q[s][k], static_cast<double>(static_cast<float>(truth[s][k])));
    }
    EXPECT_NEAR(frame->position[0][0], 11 * 2.54, 1e-5);  // U1: centimetres
  }
  EXPECT_EQ(driver.status().dropped_frames, 0u);
  EXPECT_EQ(driver.status().resync_events, 0u);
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
