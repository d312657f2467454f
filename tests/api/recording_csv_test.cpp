#include <gtest/gtest.h>
#include <handlab/api/errors.h>
#include <handlab/api/io/recording_csv.h>

#include <fstream>
#include <sstream>

#include "test_data.h"

namespace handlab::api::io {
namespace {

const char* const kLong = "vectors/pipeline_small/recording.long.csv";
const char* const kWide = "vectors/pipeline_small/recording.wide.csv";

Recording read_fixture(const char* name) {
  std::ifstream in(test::data_path(name), std::ios::binary);
  return read_recording_csv(in, name);
}

Recording read_text(const std::string& text) {
  std::istringstream in(text);
  return read_recording_csv(in, "test.csv");
}

// The error a text raises; fails the test when it raises none.
InputError error_of(const std::string& text) {
  try {
    read_text(text);
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError";
  return InputError("", 0, "", "");
}

const std::string kHeader = "participant,movement,trial,frame,t,station,qw,qx,qy,qz\n";

// A complete long-CSV frame: identity quaternions for all 16 stations.
std::string frame_rows(int frame, const std::string& trial = "P01,P1,1") {
  std::string s;
  for (int st = 1; st <= 16; ++st)
    s += trial + "," + std::to_string(frame) + "," + std::to_string(frame * 0.01) + "," +
         std::to_string(st) + ",1,0,0,0\n";
  return s;
}

TEST(RecordingCsv, LongAndWideOfTheSameRecordingAreEqual) {
  const Recording l = read_fixture(kLong), w = read_fixture(kWide);
  EXPECT_EQ(l.layout, CsvLayout::long_form);
  EXPECT_EQ(w.layout, CsvLayout::wide_form);
  ASSERT_EQ(l.trials.size(), 4u);
  ASSERT_EQ(l.trials.size(), w.trials.size());
  for (std::size_t i = 0; i < l.trials.size(); ++i) {
    EXPECT_EQ(l.trials[i].id, w.trials[i].id);
    EXPECT_EQ(l.trials[i].t, w.trials[i].t);
    EXPECT_EQ(l.trials[i].raw, w.trials[i].raw);
    EXPECT_EQ(l.trials[i].frames(), 40);
  }
  EXPECT_EQ(l.trials[0].id.participant, "P01");
  EXPECT_EQ(l.trials[0].id.movement, "P1");
  EXPECT_EQ(l.trials[0].first_line, 2u);
}

TEST(RecordingCsv, RowsInAnyOrderGiveTheSameTrials) {
  std::string text = kHeader;
  const std::string f0 = frame_rows(0), f1 = frame_rows(1, "P01,P1,1");
  std::string other = frame_rows(0, "P02,O3,2");
  text += f1 + other + f0;  // frame 1 before frame 0, another trial between
  const Recording r = read_text(text);
  ASSERT_EQ(r.trials.size(), 2u);
  EXPECT_EQ(r.trials[0].frames(), 2);
  EXPECT_EQ(r.trials[0].t[1], 0.01);
  EXPECT_EQ(r.trials[1].id, (TrialId{"P02", "O3", 2}));
}

TEST(RecordingCsv, NearUnitQuaternionsAreKeptAsRecorded) {
  std::string text = kHeader + frame_rows(0);
  text.replace(text.find(",1,0,0,0\n"), 9, ",1.0009,0,0,0\n");
  const Recording r = read_text(text);
  EXPECT_EQ(r.trials[0].raw(0, 0), 1.0009);  // raw data is never altered; users renormalise
}

TEST(RecordingCsv, PositionsAreKeptWhenPresent) {
  std::string text = "participant,movement,trial,frame,t,station,qw,qx,qy,qz,px,py,pz\n";
  for (int st = 1; st <= 16; ++st)
    text += "P01,P1,1,0,0," + std::to_string(st) + ",1,0,0,0,1.5," + std::to_string(st) + ",-2\n";
  const Recording r = read_text(text);
  ASSERT_EQ(r.trials[0].position.rows(), 16);
  EXPECT_EQ(r.trials[0].position(6, 1), 7.0);
  EXPECT_EQ(read_fixture(kLong).trials[0].position.rows(), 0);
}

struct BadCase {
  const char* name;
  std::string text;
  std::size_t line;
  const char* field;
  const char* says;  // a part of the message
};

class RecordingCsvErrors : public ::testing::TestWithParam<BadCase> {};

TEST_P(RecordingCsvErrors, NameTheLineAndField) {
  const BadCase& c = GetParam();
  const InputError e = error_of(c.text);
  EXPECT_EQ(e.line(), c.line) << e.what();
  EXPECT_EQ(e.field(), c.field) << e.what();
  EXPECT_NE(e.message().find(c.says), std::string::npos) << e.what();
  EXPECT_EQ(e.source(), "test.csv");
}

std::string with_line(std::string text, int line, const std::string& replacement) {
  std::size_t start = 0;
  for (int i = 1; i < line; ++i) start = text.find('\n', start) + 1;
  const std::size_t end = text.find('\n', start);
  return text.replace(start, end - start, replacement);
}

const std::string kTwoFrames = kHeader + frame_rows(0) + frame_rows(1);

INSTANTIATE_TEST_SUITE_P(
    Damaged, RecordingCsvErrors,
    ::testing::Values(
        BadCase{"empty", "", 0, "", "empty"},
        BadCase{"missing_column", "participant,movement,trial,frame,t,station,qw,qx,qy\n", 1, "qz",
                "missing column 'qz'"},
        BadCase{"renamed_column", "participant,movement,trial,frame,time,station,qw,qx,qy,qz\n", 1,
                "time", "must be 't'"},
        BadCase{"unknown_column", "participant,movement,trial,frame,t,station,qw,qx,qy,qz,note\n",
                1, "note", "unexpected column"},
        BadCase{"missing_station", kHeader + frame_rows(0).substr(0, frame_rows(0).rfind("P01")),
                16, "station", "station 16 is missing"},
        BadCase{"duplicate_row", kHeader + frame_rows(0) + frame_rows(0).substr(0, 30), 18,
                "station", "already given on line 2"},
        BadCase{"non_numeric", with_line(kTwoFrames, 5, "P01,P1,1,0,0,4,1,zero,0,0"), 5, "qx",
                "not a finite number: 'zero'"},
        BadCase{"nan", with_line(kTwoFrames, 5, "P01,P1,1,0,0,4,nan,0,0,0"), 5, "qw", "finite"},
        BadCase{"non_unit", with_line(kTwoFrames, 7, "P01,P1,1,0,0,6,0.9,0,0,0"), 7, "qw",
                "not within 1e-3 of 1"},
        BadCase{"station_range", with_line(kTwoFrames, 3, "P01,P1,1,0,0,17,1,0,0,0"), 3, "station",
                "1..16"},
        BadCase{"negative_frame", with_line(kTwoFrames, 3, "P01,P1,1,-1,0,2,1,0,0,0"), 3, "frame",
                "0.."},
        BadCase{"zero_trial", with_line(kTwoFrames, 3, "P01,P1,0,0,0,2,1,0,0,0"), 3, "trial",
                "1.."},
        BadCase{"empty_participant", with_line(kTwoFrames, 3, ",P1,1,0,0,2,1,0,0,0"), 3,
                "participant", "empty"},
        BadCase{"participant_with_space", with_line(kTwoFrames, 3, "P 01,P1,1,0,0,2,1,0,0,0"), 3,
                "participant", "letters, digits"},
        BadCase{"movement_with_dash", with_line(kTwoFrames, 4, "P01,P-1,1,0,0,3,1,0,0,0"), 4,
                "movement", "letters, digits"},
        BadCase{"field_count", with_line(kTwoFrames, 9, "P01,P1,1,0,0,8,1,0,0"), 9, "",
                "expected 10 fields"},
        BadCase{"gap", kHeader + frame_rows(0) + frame_rows(2), 2, "frame", "frame 1 has no rows"},
        BadCase{"absurd_frame", with_line(kTwoFrames, 3, "P01,P1,1,99999999,0,2,1,0,0,0"), 3,
                "frame", "far beyond"},
        BadCase{"absurd_time", with_line(kTwoFrames, 3, "P01,P1,1,0,1e308,2,1,0,0,0"), 3, "t",
                "must be 0..86400 seconds from the trial's start, found 1e308"},
        BadCase{"negative_time", with_line(kTwoFrames, 2, "P01,P1,1,0,-0.5,1,1,0,0,0"), 2, "t",
                "must be 0.."},
        BadCase{"time_differs_within_a_frame", with_line(kTwoFrames, 4, "P01,P1,1,0,0.5,3,1,0,0,0"),
                4, "t",
                "frame 0 of participant P01, movement P1, trial 1 has t = 0.5 here but t = 0 on "
                "line 3"}),
    [](const ::testing::TestParamInfo<BadCase>& i) { return std::string(i.param.name); });

TEST(RecordingCsv, AHugeBadFieldIsNotEchoedWhole) {
  const std::string field(1 << 20, 'z');
  const InputError e = error_of(with_line(kTwoFrames, 5, "P01,P1,1,0,0,4,1," + field + ",0,0"));
  EXPECT_EQ(e.field(), "qx");
  EXPECT_LT(std::string(e.what()).size(), 2 * kMaxShownValue);
  EXPECT_NE(e.message().find("zzz\u2026 (1048576 bytes)"), std::string::npos);
}

TEST(RecordingCsv, WideErrorsNameTheStationColumn) {
  std::string text = test::read_file(test::data_path(kWide));
  // Line 3 (second frame): make station 5's qy non-numeric.
  std::size_t start = text.find('\n', text.find('\n') + 1) + 1;
  std::size_t pos = start;
  for (int i = 0; i < 5 + 4 * 4 + 2; ++i) pos = text.find(',', pos) + 1;
  text.replace(pos, text.find(',', pos) - pos, "?");
  const InputError e = error_of(text);
  EXPECT_EQ(e.line(), 3u);
  EXPECT_EQ(e.field(), "s5_qy");
}

TEST(RecordingCsv, WideDuplicateFrame) {
  const std::string text = test::read_file(test::data_path(kWide));
  const std::size_t l2 = text.find('\n') + 1, l3 = text.find('\n', l2) + 1;
  const InputError e = error_of(text + text.substr(l2, l3 - l2));
  EXPECT_EQ(e.line(), 162u);
  EXPECT_NE(e.message().find("already given on line 2"), std::string::npos) << e.what();
}

}  // namespace
}  // namespace handlab::api::io
