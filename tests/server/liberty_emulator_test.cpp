#include <fcntl.h>
#include <gtest/gtest.h>
#include <handlab/server/acquisition/liberty_emulator.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <map>

#include "child_process.h"

namespace handlab::server::liberty {
namespace {

std::vector<std::uint8_t> bytes(const std::string& s) { return {s.begin(), s.end()}; }

std::string text(const std::vector<std::uint8_t>& b) { return {b.begin(), b.end()}; }

const std::vector<Item> kDriverItems{Item::position, Item::quaternion, Item::timestamp,
                                     Item::frame_count};

// An emulator configured as our driver will: binary, position + quaternion + time + count.
LibertyEmulator configured(EmulatorOptions o = {}) {
  LibertyEmulator e(std::move(o));
  EXPECT_TRUE(e.receive(bytes("F1\rO*,2,7,8,9\rU1\r"), 0.0).empty());  // no replies
  EXPECT_TRUE(e.binary());
  return e;
}

std::vector<Record> decode(const std::vector<std::uint8_t>& b, Decoder* d = nullptr) {
  Decoder local{Config{kDriverItems}};
  std::vector<Record> out;
  (d ? *d : local).feed(b, out);
  return out;
}

TEST(LibertyEmulator, ContinuousModeSendsEveryStationAtTheRate) {
  LibertyEmulator e = configured();
  EXPECT_TRUE(e.receive(bytes("C\r"), 1.0).empty());
  const auto records = decode(e.advance(2.0 - 1e-9));  // one second of frames
  ASSERT_EQ(records.size(), 240u * 16u);
  for (std::size_t i = 0; i < records.size(); ++i) {
    const Record& r = records[i];
    ASSERT_TRUE(r.layout_ok);
    EXPECT_EQ(r.station, static_cast<int>(i % 16) + 1);
    EXPECT_EQ(r.frame_count, i / 16);
    EXPECT_EQ(r.command, kCommandContinuous);
  }
  // Timestamps in ms follow the frame count at 240 Hz.
  EXPECT_EQ(*records.back().timestamp_ms, static_cast<std::uint32_t>(1000.0 + 239 * 1000.0 / 240));
  EXPECT_TRUE(e.continuous());
  e.receive(bytes("P"), 2.0);  // stops continuous output
  EXPECT_FALSE(e.continuous());
  EXPECT_TRUE(e.advance(3.0).empty());
}

TEST(LibertyEmulator, SamplesAreTheSimulatorsGroundTruthInFloat32) {
  LibertyEmulator e = configured();
  e.receive(bytes("C\r"), 0.0);
  const auto records = decode(e.advance(0.1));
  ASSERT_FALSE(records.empty());
  for (const Record& r : records) {
    const auto truth = e.truth(*r.frame_count)[static_cast<std::size_t>(r.station - 1)];
    for (int k = 0; k < 4; ++k) EXPECT_EQ((*r.quaternion)[k], static_cast<float>(truth[k]));
  }
}

TEST(LibertyEmulator, RepliesToQueriesAndPolls) {
  LibertyEmulator e = configured();
  const auto map = decode(e.receive(bytes("\x15"
                                          "0\r"),
                                    0.0));  // ^U0
  ASSERT_EQ(map.size(), 1u);
  EXPECT_EQ(map[0].command, kCommandStationMap);
  EXPECT_EQ(map[0].payload, (std::vector<std::uint8_t>{0xFF, 0xFF, 0xFF, 0xFF}));
  EXPECT_EQ(text(e.receive(bytes("\x16\r"), 0.0)).substr(0, 1), "0");  // ^V WhoAmI
  const auto one = decode(e.receive(bytes("P\r"), 0.0));  // bare P + CR: one frame, no error
  ASSERT_EQ(one.size(), 16u);
  EXPECT_EQ(one[0].command, kCommandSingle);
  EXPECT_EQ(decode(e.receive(bytes("p"), 0.0))[0].frame_count, 1u);
}

TEST(LibertyEmulator, UnknownCommandsAndTheCrProbeGetErrorRecords) {
  LibertyEmulator e = configured();
  for (const char* c : {"Z\r", "\r", "F7\r", "O*,99\r"}) {
    const auto r = decode(e.receive(bytes(c), 0.0));
    ASSERT_EQ(r.size(), 1u) << c;
    EXPECT_TRUE(r[0].device_error()) << c;
    EXPECT_EQ(r[0].error, 1) << c;
  }
  LibertyEmulator ascii{EmulatorOptions{}};
  EXPECT_EQ(text(ascii.receive(bytes("\r"), 0.0)), "01 Invalid Command\r\n");
}

TEST(LibertyEmulator, AsciiOutputAndCountersReset) {
  LibertyEmulator e{EmulatorOptions{}};
  e.receive(bytes("O*,2,7,9,1\r"), 0.0);
  const std::string lines = text(e.receive(bytes("P\r"), 0.0));
  EXPECT_EQ(std::count(lines.begin(), lines.end(), '\n'), 16);
  const auto first = parse_ascii(lines.substr(0, lines.find("\r\n")),
                                 {Item::position, Item::quaternion, Item::frame_count, Item::crlf});
  ASSERT_TRUE(first);
  EXPECT_EQ(first->station, 1);
  EXPECT_EQ(first->frame_count, 0u);
  e.receive(bytes("P\r"), 0.0);
  e.receive(bytes("Q0\r"), 5.0);
  EXPECT_EQ(e.frame_count(), 0u);
  e.receive(bytes("R3\r"), 5.0);
  EXPECT_EQ(e.rate_hz(), 120.0);
}

TEST(LibertyEmulator, InjectedFaultsShowInTheStream) {
  EmulatorOptions o;
  o.faults.drop_probability = 0.05;
  o.faults.missing_station = 5;
  o.faults.missing_after_s = 0.5;
  o.faults.stall_after_s = 0.8;
  o.faults.stall_s = 0.1;
  o.faults.disconnect_after_s = 2.0;
  LibertyEmulator e = configured(o);
  e.receive(bytes("C\r"), 0.0);
  const auto records = decode(e.advance(1.5));
  std::map<std::uint32_t, int> per_frame;
  for (const Record& r : records) {
    ++per_frame[*r.frame_count];
    if (*r.timestamp_ms >= 500) {
      EXPECT_NE(r.station, 5);
    }
  }
  const std::size_t frames = static_cast<std::size_t>(1.5 * 240) + 1;
  EXPECT_LT(per_frame.size(), frames - 24);  // drops plus the 0.1 s stall (24 frames)
  EXPECT_GT(per_frame.size(), frames - 24 - 40);
  for (std::uint32_t f = static_cast<std::uint32_t>(0.8 * 240) + 1; f < 0.9 * 240; ++f)
    EXPECT_EQ(per_frame.count(f), 0u) << f;  // stalled
  EXPECT_FALSE(e.advance(1.9).empty());
  EXPECT_TRUE(e.advance(3.0).empty());  // disconnected: silent
  EXPECT_TRUE(e.receive(bytes("\x16\r"), 3.0).empty());
}

TEST(LibertyEmulator, CorruptedBytesAreResynchronisedByTheDecoder) {
  EmulatorOptions o;
  o.faults.corrupt_probability = 0.01;
  LibertyEmulator e = configured(o);
  e.receive(bytes("C\r"), 0.0);
  Decoder d{Config{kDriverItems}};
  const auto records = decode(e.advance(1.0), &d);
  EXPECT_GT(records.size(), 240u * 16u * 9 / 10);
  EXPECT_GT(d.resync_events() + d.layout_mismatches(), 0u);
}

}  // namespace
}  // namespace handlab::server::liberty

// `handlab emulate` over a real pseudo-terminal, read with the decoder, against the same
// emulator's ground truth.

namespace handlab::server::liberty {
namespace {

TEST(LibertyEmulatorPty, StreamsBitExactFramesOverAPseudoTerminal) {
  test::ChildProcess emulator({"emulate", "--seed", "7"});
  const std::string& path = emulator.first_line();
  ASSERT_EQ(path.rfind("/dev/pts/", 0), 0u) << path;

  const int fd = open(path.c_str(), O_RDWR | O_NOCTTY);
  ASSERT_GE(fd, 0);
  termios t{};
  tcgetattr(fd, &t);
  cfmakeraw(&t);
  tcsetattr(fd, TCSANOW, &t);
  const std::string setup = "F1\rO*,2,7,8,9\rC\r";
  ASSERT_EQ(write(fd, setup.data(), setup.size()), static_cast<ssize_t>(setup.size()));

  Decoder decoder{Config{kDriverItems}};
  std::vector<Record> records;
  std::vector<std::uint8_t> buf(65536);
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(400);
  while (std::chrono::steady_clock::now() < until) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 50) > 0) {
      const ssize_t n = read(fd, buf.data(), buf.size());
      if (n > 0) decoder.feed(std::span(buf.data(), static_cast<std::size_t>(n)), records);
    }
  }
  close(fd);
  EXPECT_EQ(emulator.stop(), 0);

  ASSERT_GT(records.size(), 16u * 48u);  // at least 0.2 s at 240 Hz came through
  EXPECT_EQ(decoder.resync_events(), 0u);
  EmulatorOptions o;
  o.seed = 7;
  o.target = analysis::default_target(7);
  const LibertyEmulator twin(o);  // same seed: the ground truth of every frame
  for (std::size_t i = 0; i < records.size(); ++i) {
    const Record& r = records[i];
    ASSERT_EQ(r.frame_count, i / 16);
    ASSERT_EQ(r.station, static_cast<int>(i % 16) + 1);
    const auto truth = twin.truth(*r.frame_count)[static_cast<std::size_t>(r.station - 1)];
    for (int k = 0; k < 4; ++k) ASSERT_EQ((*r.quaternion)[k], static_cast<float>(truth[k]));
  }
}

}  // namespace
}  // namespace handlab::server::liberty
