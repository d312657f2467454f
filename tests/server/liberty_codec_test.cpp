#include <gtest/gtest.h>
#include <handlab/server/acquisition/liberty_codec.h>

#include <sstream>

#include "test_data.h"

namespace handlab::server::liberty {
namespace {

struct Example {
  std::vector<Item> items;
  int station = 0;
  char command = 0;
  std::uint32_t ts = 0;
  std::optional<std::uint32_t> frame;
  std::array<float, 3> pos{};
  std::array<float, 4> quat{};
  std::vector<std::uint8_t> bytes;
};

template <std::size_t N>
std::array<float, N> float_list(const std::string& s) {
  std::array<float, N> a{};
  std::istringstream in(s);
  std::string f;
  for (std::size_t i = 0; i < N && std::getline(in, f, ','); ++i) a[i] = std::stof(f);
  return a;
}

std::vector<Example> examples() {
  std::istringstream in(test::read_file(test::data_path("liberty/worked_examples.txt")));
  std::vector<Example> out;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    Example e;
    const std::string hex = line.substr(line.find("hex=") + 4);
    std::istringstream fields(line.substr(0, line.find("hex=")));
    for (std::string kv; fields >> kv;) {
      const std::string k = kv.substr(0, kv.find('=')), v = kv.substr(kv.find('=') + 1);
      if (k == "items") e.items = *parse_output_list(v);
      if (k == "station") e.station = std::stoi(v);
      if (k == "command") e.command = v[0];
      if (k == "ts") e.ts = static_cast<std::uint32_t>(std::stoul(v));
      if (k == "frame" && v != "none") e.frame = static_cast<std::uint32_t>(std::stoul(v));
      if (k == "pos") e.pos = float_list<3>(v);
      if (k == "quat") e.quat = float_list<4>(v);
    }
    std::istringstream h(hex);
    for (std::string b; h >> b;)
      e.bytes.push_back(static_cast<std::uint8_t>(std::stoul(b, nullptr, 16)));
    out.push_back(e);
  }
  return out;
}

Config config_for(const std::vector<Item>& items) {
  Config c;
  c.items = items;
  return c;
}

std::vector<Record> decode_all(Decoder& d, const std::vector<std::uint8_t>& bytes) {
  std::vector<Record> out;
  d.feed(bytes, out);
  return out;
}

TEST(LibertyCodec, WorkedExamplesDecodeAndEncodeBitExactly) {
  const auto all = examples();
  ASSERT_EQ(all.size(), 2u);
  for (const Example& e : all) {
    Decoder d(config_for(e.items));
    const auto records = decode_all(d, e.bytes);
    ASSERT_EQ(records.size(), 1u);
    const Record& r = records[0];
    EXPECT_EQ(r.station, e.station);
    EXPECT_EQ(r.command, static_cast<std::uint8_t>(e.command));
    EXPECT_FALSE(r.device_error());
    EXPECT_TRUE(r.layout_ok);
    EXPECT_EQ(r.timestamp_ms, e.ts);
    EXPECT_EQ(r.frame_count, e.frame);
    EXPECT_EQ(r.position, e.pos);
    EXPECT_EQ(r.quaternion, e.quat);
    EXPECT_EQ(encode(r, e.items), e.bytes);
    EXPECT_EQ(d.resync_events(), 0u);
  }
}

std::vector<std::uint8_t> stream_of(int frames, const std::vector<Item>& items) {
  std::vector<std::uint8_t> s;
  for (int f = 0; f < frames; ++f)
    for (int st = 1; st <= 16; ++st) {
      Record r;
      r.station = st;
      r.frame_count = static_cast<std::uint32_t>(f);
      r.timestamp_ms = static_cast<std::uint32_t>(f * 1000 / 240);
      r.position = std::array<float, 3>{0.5f * st, -1.0f, 2.0f};
      r.quaternion = std::array<float, 4>{0.5f, 0.5f, -0.5f, 0.5f * (st % 2 ? 1 : -1)};
      const auto b = encode(r, items);
      s.insert(s.end(), b.begin(), b.end());
    }
  return s;
}

const std::vector<Item> kItems{Item::position, Item::quaternion, Item::timestamp,
                               Item::frame_count};

TEST(LibertyCodec, SplitAndMergedReadsGiveTheSameRecords) {
  const auto bytes = stream_of(5, kItems);
  Decoder whole(config_for(kItems)), split(config_for(kItems));
  const auto all = decode_all(whole, bytes);
  ASSERT_EQ(all.size(), 80u);
  std::vector<Record> one_by_one;
  for (std::uint8_t b : bytes) split.feed(std::span(&b, 1), one_by_one);
  ASSERT_EQ(one_by_one.size(), all.size());
  for (std::size_t i = 0; i < all.size(); ++i) {
    EXPECT_EQ(one_by_one[i].payload, all[i].payload);
    EXPECT_EQ(one_by_one[i].station, static_cast<int>(i % 16) + 1);
  }
  EXPECT_EQ(split.buffered(), 0u);
}

TEST(LibertyCodec, GarbageBetweenRecordsIsSkippedAndCounted) {
  const auto frame = stream_of(1, kItems);
  const std::size_t record = frame.size() / 16;
  std::vector<std::uint8_t> bytes(frame.begin(), frame.begin() + static_cast<long>(record));
  const std::vector<std::uint8_t> garbage{0x00, 0xFF, 0x13, 0x37, 'Y', 'Q'};
  for (int i = 1; i < 16; ++i) {
    bytes.insert(bytes.end(), garbage.begin(), garbage.end());
    bytes.insert(bytes.end(), frame.begin() + static_cast<long>(i * record),
                 frame.begin() + static_cast<long>((i + 1) * record));
  }
  Decoder d(config_for(kItems));
  EXPECT_EQ(decode_all(d, bytes).size(), 16u);
  EXPECT_EQ(d.resync_events(), 15u);
  EXPECT_EQ(d.skipped_bytes(), 15u * garbage.size());
}

TEST(LibertyCodec, TruncatedRecordWaitsForTheRest) {
  const auto frame = stream_of(1, kItems);
  Decoder d(config_for(kItems));
  std::vector<Record> out;
  d.feed(std::span(frame.data(), 20), out);
  EXPECT_TRUE(out.empty());
  EXPECT_EQ(d.buffered(), 20u);
  d.feed(std::span(frame.data() + 20, frame.size() - 20), out);
  EXPECT_EQ(out.size(), 16u);
}

TEST(LibertyCodec, DamagedHeadersAreResynchronised) {
  const auto frame = stream_of(1, kItems);
  const std::size_t record = frame.size() / 16;
  for (const std::size_t offset : {std::size_t{0}, std::size_t{2}, std::size_t{3}}) {
    auto bytes = frame;
    bytes[record * 3 + offset] = offset == 2 ? 17 : 'Z';  // preamble / station 17 / command 'Z'
    Decoder d(config_for(kItems));
    const auto records = decode_all(d, bytes);
    EXPECT_EQ(records.size(), 15u) << "offset " << offset;  // record 4 is lost, the rest found
    EXPECT_GE(d.resync_events(), 1u);
    EXPECT_EQ(records[3].station, 5);
  }
}

TEST(LibertyCodec, WrongLengthIsALayoutMismatchNotAWrongReading) {
  auto bytes = stream_of(1, kItems);
  const std::size_t record = bytes.size() / 16;
  bytes[6] = static_cast<std::uint8_t>(record - 8 - 4);  // station 1 claims 4 bytes less
  Decoder d(config_for(kItems));
  const auto records = decode_all(d, bytes);
  ASSERT_FALSE(records.empty());
  EXPECT_FALSE(records[0].layout_ok);
  EXPECT_FALSE(records[0].quaternion.has_value());
  EXPECT_EQ(d.layout_mismatches(), 1u);
  EXPECT_EQ(records.back().station, 16);  // found again after the 4 stray bytes
}

TEST(LibertyCodec, DeviceErrorsAreSurfacedAsData) {
  Record r;
  r.station = 7;
  r.error = 'A';
  r.quaternion = std::array<float, 4>{1, 0, 0, 0};
  Decoder d(config_for(kItems));
  const auto records = decode_all(d, encode(r, kItems));
  ASSERT_EQ(records.size(), 1u);
  EXPECT_TRUE(records[0].device_error());
  EXPECT_EQ(records[0].error, 'A');
  EXPECT_FALSE(records[0].quaternion.has_value());  // not read as a valid sample
}

TEST(LibertyCodec, StationMapReply) {
  // ^U0 reply: header (station 0, command 21) + uint16 detected + uint16 active.
  const std::vector<std::uint8_t> bytes{0x4C, 0x59, 0x00, 0x15, 0x20, 0x00,
                                        0x04, 0x00, 0xFF, 0xFF, 0xFF, 0x7F};
  Decoder d(config_for(kItems));
  const auto records = decode_all(d, bytes);
  ASSERT_EQ(records.size(), 1u);
  EXPECT_EQ(records[0].command, kCommandStationMap);
  EXPECT_EQ(records[0].payload.size(), 4u);
}

TEST(LibertyCodec, AsciiLinesRoundTripAndCarryErrors) {
  Record r;
  r.station = 12;
  r.position = std::array<float, 3>{1.25f, -2.5f, 30.125f};
  r.quaternion = std::array<float, 4>{0.7071f, 0.0f, 0.7071f, 0.0f};
  const std::vector<Item> items{Item::position, Item::quaternion, Item::crlf};
  const std::string line = format_ascii(r, items);
  EXPECT_EQ(line.substr(0, 4), "12  ");
  EXPECT_EQ(line.substr(line.size() - 2), "\r\n");
  const auto back = parse_ascii(line.substr(0, line.size() - 2), items);
  ASSERT_TRUE(back);
  EXPECT_EQ(back->station, 12);
  EXPECT_EQ(back->position, r.position);
  EXPECT_EQ(back->quaternion, r.quaternion);
  EXPECT_FALSE(back->device_error());

  const auto err =
      parse_ascii("03 A    1.000    2.000    3.000   1.0000   0.0000   0.0000   0.0000", items);
  ASSERT_TRUE(err);
  EXPECT_EQ(err->error, 'A');
  EXPECT_FALSE(parse_ascii("03    1.000    2.000", items));  // too few values
  EXPECT_FALSE(parse_ascii("xx    1 2 3 1 0 0 0", items));
  EXPECT_FALSE(parse_ascii("", items));
}

// Found by tests/fuzz (liberty_codec_fuzz): values that do not fit their fields are damage.
TEST(LibertyCodec, AsciiValuesOutsideTheirFieldsAreDamagedLines) {
  const std::vector<Item> counted{Item::position, Item::frame_count};
  EXPECT_TRUE(parse_ascii("01    1.000    2.000    3.000 4294967295", counted));
  EXPECT_FALSE(parse_ascii("01    1.000    2.000    3.000 -2", counted));
  EXPECT_FALSE(parse_ascii("01    1.000    2.000    3.000 4294967296", counted));
  EXPECT_FALSE(parse_ascii("01    1.000    2.000    3.000 1.5", counted));
  EXPECT_FALSE(parse_ascii("01    1e300    2.000    3.000 7", counted));
}

TEST(LibertyCodec, OutputLists) {
  EXPECT_EQ(parse_output_list("2,7,8,9"), (std::vector<Item>{Item::position, Item::quaternion,
                                                             Item::timestamp, Item::frame_count}));
  EXPECT_EQ(payload_size(*parse_output_list("8,9,11,3,7")), 40u);
  EXPECT_FALSE(parse_output_list("2,x"));
  EXPECT_FALSE(parse_output_list("14"));  // size unknown
  EXPECT_FALSE(parse_output_list(""));
}

// The record lengths of shared/liberty-protocol.md: O*,2,7 is 8 + 12 + 16 = 36 bytes (a
// public daemon's ENTRY_SIZE 0x24), and the driver's O*,2,7,8,9 adds two 4-byte counters.
TEST(LibertyCodec, RecordBytesAreTheHeaderAndTheListsItems) {
  EXPECT_EQ(record_bytes({Item::position, Item::quaternion}, false), 36u);
  EXPECT_EQ(
      record_bytes({Item::position, Item::quaternion, Item::timestamp, Item::frame_count}, false),
      44u);
  // ASCII: "NN E", 7 values of 9 characters, two counters of up to 8 digits, CR LF.
  EXPECT_EQ(
      record_bytes({Item::position, Item::quaternion, Item::timestamp, Item::frame_count}, true),
      4u + 7 * 9 + 2 * 9 + 2);
}

}  // namespace
}  // namespace handlab::server::liberty
