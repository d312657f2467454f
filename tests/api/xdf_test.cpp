// XDF import (issue 16 item 4): files made here by test::XdfWriter (from the XDF 1.0
// specification), read through our chunk check and Debian's libxdf. The expected samples are
// the writer's own float32 values, and the expected times the specification's rules applied here.
#include <gtest/gtest.h>
#include <handlab/api/errors.h>
#include <handlab/api/import.h>
#include <handlab/api/io/xdf.h>

#include <cmath>
#include <limits>

#include "test_data.h"
#include "test_database.h"
#include "xdf_writer.h"

namespace handlab::api {
namespace {

constexpr double kRate = 100.0;
constexpr int kSamples = 2600;  // raw stream time 9 s … 35 s
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// A study as LabRecorder would write it: a tracker stream of 64 float32 channels, labelled
// station by station in the order 16 … 1 and x, y, z, w within each (so only the labels tell),
// sent in chunks of 100 samples, some without a time stamp; a marker stream cutting two
// movements × three trials; two clock offsets of the tracker stream.
struct Study {
  std::vector<std::string> labels;
  std::vector<int> channel;              // of station s (0-based), component c at s * 4 + c
  std::vector<double> raw;               // each sample's time on the stream's clock
  std::vector<std::vector<float>> rows;  // each sample's 64 values, in channel order
  std::vector<std::pair<double, double>> offsets{{0.0, 0.25}, {20.0, 0.5}};
  struct Trial {
    std::string movement;
    int repetition;
    double start, end;
  };
  std::vector<Trial> trials;

  Study() {
    channel.assign(64, -1);
    for (int station = 16; station >= 1; --station)
      for (const int c : {1, 2, 3, 0}) {
        channel[static_cast<std::size_t>((station - 1) * 4 + c)] = static_cast<int>(labels.size());
        labels.push_back("s" + std::to_string(station) + "_q" + "wxyz"[c]);
      }
    for (int i = 0; i < kSamples; ++i) {
      std::vector<float> row(64);
      for (int s = 0; s < 16; ++s) {
        const double angle = 0.003 * i + 0.2 * s, ax = 1, ay = 0.1 * s, az = 0.01 * (i % 7);
        const double n = std::sqrt(ax * ax + ay * ay + az * az), h = std::sin(angle / 2) / n;
        const double q[4] = {std::cos(angle / 2), h * ax, h * ay, h * az};
        for (int c = 0; c < 4; ++c)
          row[static_cast<std::size_t>(channel[static_cast<std::size_t>(s * 4 + c)])] =
              static_cast<float>(q[c]);
      }
      rows.push_back(row);
    }
    for (int c = 0; c < 4; ++c)  // station 5 missing in sample 150
      rows[149][static_cast<std::size_t>(channel[static_cast<std::size_t>(4 * 4 + c)])] = kNaN;
    const char* movements[] = {"P1", "O2"};
    for (int k = 0; k < 6; ++k)
      trials.push_back({movements[k % 2], k / 2 + 1, 10.0 + 4 * k, 12.0 + 4 * k});
  }

  bool stamped(int i) const { return i % 10 != 3; }  // every tenth sample goes without

  // The file, its samples sent as the recording goes, the markers between them.
  std::string file(const std::string& desc_extra = "<subject><id>P07</id></subject>",
                   bool with_labels = true) {
    test::XdfWriter w;
    w.stream_header(1, test::XdfWriter::numeric_info(
                           "Liberty", with_labels ? labels : std::vector<std::string>(64), kRate,
                           "float32", desc_extra));
    w.stream_header(2, test::XdfWriter::marker_info("HandLab markers"));
    w.clock_offset(1, offsets[0].first, offsets[0].second);
    raw.clear();
    std::size_t marker = 0;
    for (int first = 0; first < kSamples; first += 100) {
      std::vector<double> t;
      std::vector<bool> stamp;
      std::vector<std::vector<float>> chunk;
      for (int i = first; i < first + 100; ++i) {
        // The specification: a sample without a stamp is the previous one's plus 1/rate.
        raw.push_back(stamped(i) || i == 0 ? 9.0 + i / kRate : raw.back() + 1.0 / kRate);
        t.push_back(raw.back());
        stamp.push_back(stamped(i) || i == 0);
        chunk.push_back(rows[static_cast<std::size_t>(i)]);
      }
      w.float_samples(1, t, chunk, stamp);
      for (; marker < 2 * trials.size() && marker_time(marker) < raw.back(); ++marker)
        w.string_samples(2, {marker_time(marker)}, {marker_text(marker)});
      if (first == 1000) w.clock_offset(1, offsets[1].first, offsets[1].second);
    }
    w.stream_footer(1, raw.front(), raw.back(), kSamples);
    return w.bytes();
  }

  double marker_time(std::size_t m) const {
    return m % 2 ? trials[m / 2].end : trials[m / 2].start;
  }
  std::string marker_text(std::size_t m) const {
    const Trial& t = trials[m / 2];
    return m % 2 ? "trial_end" : "trial_start " + t.movement + " " + std::to_string(t.repetition);
  }

  // The recorder's time of sample i: its own plus the last offset measured before it (or the
  // first before any), as the XDF readers apply ClockOffset chunks.
  double synced(std::size_t i) const {
    std::size_t k = 0;
    while (k + 1 < offsets.size() && offsets[k + 1].first < raw[i]) ++k;
    return raw[i] + offsets[k].second;
  }
};

class Xdf : public ::testing::Test {
 protected:
  storage::Database db = storage::Database::open(test::fresh_database());
  Study study;

  std::size_t sessions() { return storage::list_sessions(db, std::nullopt, {0, 100}).size(); }
};

TEST_F(Xdf, TwoMovementsTimesThreeTrialsImportAsSixTrialsOfTheSourcesFloat32Values) {
  const std::string bytes = study.file();
  const ImportSummary s = import_xdf(db, bytes, "study.xdf", {});
  EXPECT_EQ(s.trials, 6u);
  EXPECT_EQ(s.participants_created, 1u);
  ASSERT_EQ(s.session_ids.size(), 1u);
  const auto participant = storage::find_participant_by_code(db, "P07");  // the stream's subject
  ASSERT_TRUE(participant);
  EXPECT_EQ(storage::find_session(db, s.session_ids[0])->participant_id, participant->id);

  const auto trials = storage::list_trials(db, {}, {0, 100});
  ASSERT_EQ(trials.size(), 6u);
  std::size_t frames = 0;
  for (std::size_t k = 0; k < 6; ++k) {
    const Study::Trial& want = study.trials[k];
    const storage::Trial& t = trials[k];
    SCOPED_TRACE(want.movement + " " + std::to_string(want.repetition));
    EXPECT_EQ(t.movement, want.movement);
    EXPECT_EQ(t.repetition, want.repetition);
    EXPECT_EQ(t.status, storage::TrialStatus::done);
    EXPECT_EQ(*t.nominal_rate_hz, kRate);  // the stream's
    std::vector<std::size_t> inside;       // the samples stamped from its start to its end
    for (std::size_t i = 0; i < study.raw.size(); ++i)
      if (study.synced(i) >= want.start && study.synced(i) <= want.end) inside.push_back(i);
    ASSERT_GT(inside.size(), 190u);
    EXPECT_EQ(t.frame_count, static_cast<std::int64_t>(inside.size()));
    const storage::SampleChunk c = storage::read_samples(db, t.id);
    ASSERT_EQ(c.frames(), inside.size());
    for (std::size_t f = 0; f < inside.size(); ++f) {
      const std::size_t i = inside[f];
      EXPECT_EQ(c.frame_counter[f], i);
      EXPECT_DOUBLE_EQ(c.device_time[f], study.synced(i) - want.start);
      for (std::size_t v = 0; v < 64; ++v) {
        const float source = study.rows[i][static_cast<std::size_t>(study.channel[v])];
        const double got = c.quaternions[f * 64 + v];
        if (std::isnan(source))
          EXPECT_TRUE(std::isnan(got)) << "sample " << i << " value " << v;
        else
          ASSERT_EQ(got, static_cast<double>(source)) << "sample " << i << " value " << v;
      }
    }
    frames += inside.size();
    // The offsets are kept; the trial's clock is the one applied to its first sample (device
    // − host time: the offset's negative).
    const auto acquisition = nlohmann::json::parse(t.acquisition);
    EXPECT_EQ(acquisition.at("source"), "xdf");
    EXPECT_EQ(acquisition.at("stream").at("name"), "Liberty");
    EXPECT_EQ(acquisition.at("clock_offsets"), (nlohmann::json{{0.0, 0.25}, {20.0, 0.5}}));
    EXPECT_EQ(*t.clock_offset_s, want.start < 20 ? -0.25 : -0.5);
    ASSERT_TRUE(t.clock_drift_ppm);
    EXPECT_NEAR(*t.clock_drift_ppm, -0.25 / 20.0 * 1e6, 1e-6);
  }
  EXPECT_EQ(s.frames, frames);
}

TEST_F(Xdf, TheParticipantAndAOneTrialFileComeFromTheOptions) {
  ImportOptions options;
  options.participant = "P09";
  options.movement = "O2";
  options.repetition = 2;
  const ImportSummary s = import_xdf(db, study.file(""), "one.xdf", options);
  ASSERT_EQ(s.trials, 1u);
  const auto t = storage::list_trials(db, {}, {0, 10}).at(0);
  EXPECT_EQ(t.movement, "O2");
  EXPECT_EQ(t.repetition, 2);
  EXPECT_EQ(t.frame_count, kSamples);  // the whole stream
  EXPECT_TRUE(storage::find_participant_by_code(db, "P09"));
  EXPECT_DOUBLE_EQ(storage::read_samples(db, t.id).device_time.back(),
                   study.synced(kSamples - 1) - study.synced(0));
}

TEST_F(Xdf, UnlabelledChannelsNeedTheStationMajorOrder) {
  const std::string bytes = study.file("<subject><id>P07</id></subject>", false);
  try {
    import_xdf(db, bytes, "bare.xdf", {});
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "channel 1");
    EXPECT_NE(e.message().find("station-major"), std::string::npos) << e.message();
  }
  EXPECT_EQ(sessions(), 0u);
  ImportOptions options;
  options.channel_order = "station-major";
  const ImportSummary s = import_xdf(db, bytes, "bare.xdf", options);
  EXPECT_EQ(s.trials, 6u);
  // Channel k is now station k / 4 + 1's component k % 4: value k of a frame is channel k.
  const auto t = storage::list_trials(db, {}, {0, 10}).at(0);
  const storage::SampleChunk c = storage::read_samples(db, t.id);
  for (std::size_t v = 0; v < 64; ++v)
    EXPECT_EQ(c.quaternions[v], static_cast<double>(study.rows[c.frame_counter[0]][v]));
}

// Each bad file: an InputError saying where, and nothing stored.
struct BadXdf {
  std::string name, bytes, field, says;
};

std::string patched(std::string s, std::size_t at, const std::string& with) {
  return s.replace(at, with.size(), with);
}

TEST_F(Xdf, BadFilesAreRefusedWithWhereAndWhatAndNothingIsStored) {
  const std::string good = study.file();
  // The first Samples chunk: after "XDF:", the file header and two stream headers.
  test::XdfWriter head;
  head.stream_header(1, test::XdfWriter::numeric_info("Liberty", study.labels, kRate, "float32",
                                                      "<subject><id>P07</id></subject>"));
  head.stream_header(2, test::XdfWriter::marker_info("HandLab markers"));
  head.clock_offset(1, 0.0, 0.25);
  const std::size_t samples = head.bytes().size();  // [1 byte: 4][length: 4][tag][id][count]
  const std::size_t count = samples + 1 + 4 + 2 + 4, first_stamp = count + 2;

  test::XdfWriter short_chunk;  // a Samples chunk that says 1000 and holds one
  short_chunk.stream_header(1, test::XdfWriter::numeric_info("Liberty", study.labels, kRate));
  std::string one =
      test::XdfWriter::raw(1u) + test::XdfWriter::length(1000) + '\x08' + test::XdfWriter::raw(1.0);
  for (const float v : study.rows[0]) one += test::XdfWriter::raw(v);
  short_chunk.chunk(3, one);

  test::XdfWriter no_end;  // a trial_start with no trial_end
  no_end.stream_header(1, test::XdfWriter::numeric_info("Liberty", study.labels, kRate));
  no_end.stream_header(2, test::XdfWriter::marker_info("m"));
  no_end.float_samples(1, {1.0}, {study.rows[0]});
  no_end.string_samples(2, {0.5}, {"trial_start P1 1"});

  test::XdfWriter unknown;  // a movement the protocol does not have
  unknown.stream_header(1, test::XdfWriter::numeric_info("Liberty", study.labels, kRate));
  unknown.stream_header(2, test::XdfWriter::marker_info("m"));
  unknown.float_samples(1, {1.0}, {study.rows[0]});
  unknown.string_samples(2, {0.5, 1.5}, {"trial_start X99 1", "trial_end"});

  std::vector<std::vector<float>> bent{study.rows[0]};
  bent[0][static_cast<std::size_t>(study.channel[8])] = 2.0f;  // station 3's w
  test::XdfWriter not_unit;
  not_unit.stream_header(1, test::XdfWriter::numeric_info("Liberty", study.labels, kRate));
  not_unit.float_samples(1, {1.0}, bent);

  test::XdfWriter empty;  // a tracker stream without samples (libxdf 0.99.8 crashed on it)
  empty.stream_header(1, test::XdfWriter::numeric_info("Liberty", study.labels, kRate));

  test::XdfWriter backwards;  // time stamps that go back
  backwards.stream_header(1, test::XdfWriter::numeric_info("Liberty", study.labels, kRate));
  backwards.float_samples(1, {1.0, 0.99}, {study.rows[0], study.rows[1]});

  test::XdfWriter far;  // a clock offset of a year
  far.stream_header(1, test::XdfWriter::numeric_info("Liberty", study.labels, kRate));
  far.clock_offset(1, 0.0, 3.2e7);

  test::XdfWriter early;  // samples before their stream's header
  early.float_samples(3, {1.0}, {study.rows[0]});

  const std::vector<BadXdf> cases{
      {"not XDF", "participant,movement\n", "byte 0", "does not begin with \"XDF:\""},
      {"truncated", good.substr(0, good.size() / 2), "byte ", "runs past the end of the file"},
      {"a sample count of 1000 in a chunk of one", short_chunk.bytes(), "byte ",
       "sample 2 of 1000 (stream 1) runs past the end of the chunk"},
      {"a time stamp of 5 bytes", patched(good, first_stamp, "\x05"),
       "byte " + std::to_string(first_stamp), "a time stamp of 5 bytes"},
      {"a chunk length of 1", patched(good, samples, std::string("\x01\x01", 2)), "byte ",
       "no room for a tag"},
      {"samples before their header", early.bytes(), "byte ", "no StreamHeader"},
      {"a stream without samples", empty.bytes(), "stream", "has no samples"},
      {"time stamps that go back", backwards.bytes(), "sample 2", "is before the one before it"},
      {"a clock offset of a year", far.bytes(), "byte ", "not a finite number of at most a day"},
      {"a participant code with a space", study.file("<subject><id>P 7</id></subject>"),
       "participant", "is not 1 to 32 letters"},
      {"no trial_end", no_end.bytes(), "markers", "has no trial_end"},
      {"an unknown movement", unknown.bytes(), "markers", "not in protocol"},
      {"not a unit quaternion", not_unit.bytes(), "sample 1", "station 3"},
  };
  for (const BadXdf& b : cases) {
    SCOPED_TRACE(b.name);
    ImportOptions options;
    if (b.field != "participant") options.participant = "P07";
    try {
      import_xdf(db, b.bytes, "bad.xdf", options);
      ADD_FAILURE() << "no error";
    } catch (const InputError& e) {
      EXPECT_EQ(e.source(), "bad.xdf");
      EXPECT_TRUE(e.field().starts_with(b.field)) << e.field();
      EXPECT_NE(e.message().find(b.says), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(sessions(), 0u);
  EXPECT_FALSE(storage::find_participant_by_code(db, "P07"));
}

TEST_F(Xdf, TheCheckCountsEveryStreamAndLibxdfDecodesOnlyWhatHandLabUses) {
  test::XdfWriter w;  // beside the tracker: an EEG stream of 8 int16 channels, never decoded
  w.stream_header(1, test::XdfWriter::numeric_info("Liberty", study.labels, kRate));
  w.stream_header(
      7, test::XdfWriter::numeric_info("EEG", std::vector<std::string>(8, "C"), 500, "int16"));
  w.float_samples(1, {1.0, 1.01}, {study.rows[0], study.rows[1]});
  std::string eeg = test::XdfWriter::raw(7u) + test::XdfWriter::length(1) + '\0';
  for (int c = 0; c < 8; ++c) eeg += test::XdfWriter::raw(static_cast<std::int16_t>(c));
  w.chunk(3, eeg);
  w.boundary();
  const io::XdfRecording checked = io::check_xdf(w.bytes(), "two.xdf");
  ASSERT_EQ(checked.streams.size(), 2u);
  EXPECT_EQ(checked.streams[1].name, "EEG");
  EXPECT_EQ(checked.streams[1].samples, 1u);
  EXPECT_EQ(checked.streams[1].channels, 8);
  const io::XdfRecording read = io::read_xdf(w.bytes(), "two.xdf");
  EXPECT_EQ(read.streams[0].time_stamps, (std::vector<double>{1.0, 1.01}));
  EXPECT_EQ(read.streams[0].values[64], study.rows[1][0]);
  EXPECT_TRUE(read.streams[1].values.empty());
}

}  // namespace
}  // namespace handlab::api
