#include <gtest/gtest.h>
#include <handlab/api/errors.h>
#include <handlab/api/export.h>
#include <handlab/api/import.h>
#include <handlab/storage/access.h>

#include <fstream>
#include <map>
#include <sstream>

#include "test_data.h"
#include "test_database.h"

namespace handlab::api {
namespace {

const char* const kLongFixture = "vectors/pipeline_small/recording.long.csv";

class ImportExport : public ::testing::Test {
 protected:
  storage::Database db = storage::Database::open(test::fresh_database());
  std::string long_text = test::read_file(test::data_path(kLongFixture));

  ImportSummary import_text(storage::Database& into, const std::string& text,
                            ImportOptions options = {}) {
    std::istringstream in(text);
    return import_recording(into, in, "upload.csv", options);
  }
  std::string export_text(storage::Database& from, io::CsvLayout layout,
                          ExportSelection selection = {}) {
    std::ostringstream out;
    export_csv(from, selection, layout, out);
    return out.str();
  }
  std::size_t count_participants(storage::Database& from) {
    return storage::list_participants(from, {0, 1000}).size();
  }
};

TEST_F(ImportExport, ImportStoresEveryTrialWithItsSamplesExactly) {
  const ImportSummary s = import_text(db, long_text);
  EXPECT_EQ(s.participants_created, 2u);
  EXPECT_EQ(s.trials, 4u);
  EXPECT_EQ(s.frames, 160u);
  ASSERT_EQ(s.session_ids.size(), 2u);

  std::istringstream in(long_text);
  const io::Recording file = io::read_recording_csv(in, "file");
  const auto trials = storage::list_trials(db, {}, {});
  ASSERT_EQ(trials.size(), 4u);
  for (std::size_t i = 0; i < trials.size(); ++i) {
    EXPECT_EQ(trials[i].movement, file.trials[i].id.movement);
    EXPECT_EQ(trials[i].status, storage::TrialStatus::done);
    EXPECT_EQ(trials[i].attempt, 1);
    EXPECT_EQ(trials[i].frame_count, 40);
    EXPECT_NEAR(*trials[i].measured_rate_hz, 100.0, 1e-9);
    const storage::SampleChunk c = storage::read_samples(db, trials[i].id);
    ASSERT_EQ(c.frames(), 40u);
    const std::vector<double> want(file.trials[i].raw.data(),
                                   file.trials[i].raw.data() + file.trials[i].raw.size());
    EXPECT_EQ(c.quaternions, want);  // bit-exact, as recorded
    EXPECT_EQ(c.device_time, file.trials[i].t);
  }
  EXPECT_FALSE(storage::list_audit(db, {}).empty());
}

TEST_F(ImportExport, ImportExportImportGivesIdenticalSamplesInBothLayouts) {
  import_text(db, long_text);
  const std::string exported = export_text(db, io::CsvLayout::long_form);
  ASSERT_GT(exported.size(), 1000u);

  for (const auto layout : {io::CsvLayout::long_form, io::CsvLayout::wide_form}) {
    storage::Database again = storage::Database::open(test::fresh_database());
    import_text(again, export_text(db, layout));
    EXPECT_EQ(export_text(again, io::CsvLayout::long_form), exported);
  }
  // The original file's numbers survive: every sample equals the parsed input.
  std::istringstream a(long_text), b(exported);
  const auto original = io::read_recording_csv(a, "a"), round = io::read_recording_csv(b, "b");
  ASSERT_EQ(original.trials.size(), round.trials.size());
  for (std::size_t i = 0; i < original.trials.size(); ++i)
    EXPECT_EQ(original.trials[i].raw, round.trials[i].raw);
}

TEST_F(ImportExport, RepeatedImportMakesNewSessionsNotOverwrites) {
  import_text(db, long_text);
  const ImportSummary second = import_text(db, long_text);
  EXPECT_EQ(second.participants_created, 0u);
  EXPECT_EQ(storage::list_sessions(db, std::nullopt, {}).size(), 4u);
  EXPECT_EQ(storage::list_trials(db, {}, {}).size(), 8u);
  EXPECT_THROW(export_text(db, io::CsvLayout::long_form), InputError);  // ambiguous as one CSV
  ExportSelection one;
  one.session_id = second.session_ids[0];
  EXPECT_FALSE(export_text(db, io::CsvLayout::long_form, one).empty());
}

// Each damaged file imports nothing, and its error names line and field.
struct Damage {
  const char* name;
  std::string (*apply)(const std::string&);
  std::size_t line;
  const char* field;
};

// The text with field `field` (0-based) of line `line` (1-based) replaced.
std::string replace_field(std::string text, int line, int field, const std::string& with) {
  std::size_t start = 0;
  for (int i = 1; i < line; ++i) start = text.find('\n', start) + 1;
  for (int i = 0; i < field; ++i) start = text.find(',', start) + 1;
  const std::size_t end = text.find_first_of(",\n", start);
  return text.replace(start, end - start, with);
}

// Line `line` (1-based) with its newline.
std::size_t line_start(const std::string& text, int line) {
  std::size_t start = 0;
  for (int i = 1; i < line; ++i) start = text.find('\n', start) + 1;
  return start;
}

class ImportDamaged : public ImportExport, public ::testing::WithParamInterface<Damage> {};

TEST_P(ImportDamaged, ImportsNothingAndSaysWhere) {
  import_text(db, long_text);  // data already there must stay intact
  const auto before = export_text(db, io::CsvLayout::long_form);
  const auto audit_before = storage::list_audit(db, {0, 10000}).size();
  try {
    import_text(db, GetParam().apply(long_text));
    FAIL() << "imported";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), GetParam().line) << e.what();
    EXPECT_EQ(e.field(), GetParam().field) << e.what();
  }
  EXPECT_EQ(export_text(db, io::CsvLayout::long_form), before);
  EXPECT_EQ(storage::list_sessions(db, std::nullopt, {}).size(), 2u);
  EXPECT_EQ(storage::list_audit(db, {0, 10000}).size(), audit_before);
}

std::string bad_last_line(const std::string& t) { return replace_field(t, 2561, 9, "x"); }
std::string nan_field(const std::string& t) { return replace_field(t, 700, 6, "nan"); }
std::string non_unit(const std::string& t) { return replace_field(t, 1500, 6, "5"); }
std::string duplicate_frame(const std::string& t) {  // line 2 again as line 3
  const std::size_t a = line_start(t, 2), b = line_start(t, 3);
  return t.substr(0, b) + t.substr(a, b - a) + t.substr(b);
}
std::string missing_station(const std::string& t) {  // frame 0, station 1 of the first trial
  return t.substr(0, line_start(t, 2)) + t.substr(line_start(t, 3));
}
std::string truncated(const std::string& t) { return t.substr(0, t.size() - 30); }
std::string unknown_movement(const std::string& t) {
  std::string out = t;
  for (std::size_t p = out.find("P01,O2,"); p != std::string::npos; p = out.find("P01,O2,", p))
    out.replace(p, 7, "P01,Z9,");
  return out;
}
std::string not_contiguous(const std::string& t) {  // the first trial's last frame moved to the end
  const std::size_t a = line_start(t, 626), b = line_start(t, 642);
  return t.substr(0, a) + t.substr(b) + t.substr(a, b - a);
}

INSTANTIATE_TEST_SUITE_P(
    Files, ImportDamaged,
    ::testing::Values(Damage{"bad_last_line", bad_last_line, 2561, "qz"},
                      Damage{"nan", nan_field, 700, "qw"}, Damage{"non_unit", non_unit, 1500, "qw"},
                      Damage{"duplicate_frame", duplicate_frame, 3, "station"},
                      Damage{"missing_station", missing_station, 16, "station"},
                      Damage{"truncated", truncated, 2561, ""},
                      Damage{"unknown_movement", unknown_movement, 642, "movement"},
                      Damage{"not_contiguous", not_contiguous, 2546, "participant"}),
    [](const auto& i) { return std::string(i.param.name); });

TEST_F(ImportExport, BomAndCrlfImport) {
  std::string crlf = "\xEF\xBB\xBF";
  for (char c : long_text) crlf += c == '\n' ? std::string("\r\n") : std::string(1, c);
  EXPECT_EQ(import_text(db, crlf).frames, 160u);
}

TEST_F(ImportExport, UnknownProtocolOrSelectionIsAnInputError) {
  ImportOptions o;
  o.protocol = "nope";
  EXPECT_THROW(import_text(db, long_text, o), InputError);
  ExportSelection s;
  s.session_id = 99;
  EXPECT_THROW(export_text(db, io::CsvLayout::long_form, s), InputError);
  s = {};
  s.participant_code = "P99";
  EXPECT_THROW(export_text(db, io::CsvLayout::wide_form, s), InputError);
}

TEST_F(ImportExport, BidsRefusesLabelsThatWouldCollide) {
  std::string text = long_text;
  for (std::size_t p = text.find("\nP02,"); p != std::string::npos; p = text.find("\nP02,", p + 1))
    text.replace(p + 1, 3, "P_01");  // P_01 and P01 are both sub-P01
  import_text(db, text);
  try {
    export_bids(db, {}, [](const std::string&, const std::string&) { return true; });
    FAIL() << "exported";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "participant");
    EXPECT_NE(e.message().find("'P01' and 'P_01'"), std::string::npos) << e.what();
  }
}

TEST_F(ImportExport, MotionBidsTree) {
  const ImportSummary s = import_text(db, long_text);
  std::map<std::string, std::string> files;
  export_bids(db, {}, [&](const std::string& path, const std::string& content) {
    EXPECT_TRUE(files.emplace(path, content).second) << "written twice: " << path;
    return true;
  });
  EXPECT_TRUE(files.count("dataset_description.json"));
  EXPECT_NE(files.at("participants.tsv").find("sub-P01\t"), std::string::npos);
  const std::string stem = "sub-P01/ses-" + std::to_string(s.session_ids[0]) +
                           "/motion/sub-P01_ses-" + std::to_string(s.session_ids[0]) +
                           "_task-P1_run-1_tracksys-EMT";
  ASSERT_TRUE(files.count(stem + "_motion.tsv")) << stem;
  const std::string& tsv = files.at(stem + "_motion.tsv");
  EXPECT_EQ(std::count(tsv.begin(), tsv.end(), '\n'), 40);
  EXPECT_EQ(std::count(tsv.begin(), tsv.begin() + static_cast<long>(tsv.find('\n')), '\t'), 63);
  const std::string& channels = files.at(stem + "_channels.tsv");
  EXPECT_EQ(std::count(channels.begin(), channels.end(), '\n'), 1 + 64);
  EXPECT_NE(channels.find("I_PP_quat_w\tquat_w\tORNT\tI_PP\tn/a"), std::string::npos);
  const auto sidecar = nlohmann::json::parse(files.at(stem + "_motion.json"));
  EXPECT_EQ(sidecar.at("SamplingFrequency"), 100.0);
  EXPECT_EQ(sidecar.at("TaskName"), "P1");
  EXPECT_EQ(sidecar.at("TrackingSystemName"), "n/a");  // a CSV does not say what recorded it
  EXPECT_FALSE(sidecar.contains("Manufacturer"));
  const auto frame = nlohmann::json::parse(files.at(stem + "_channels.json")).at("reference_frame");
  EXPECT_EQ(frame.at("Levels").at("source").at("SpatialAxes"), "FLU");  // C is the identity
  // Each session's scans: its two trials, when they were recorded (an import does not say).
  const std::string session = "sub-P01/ses-" + std::to_string(s.session_ids[0]);
  const std::string& scans =
      files.at(session + "/sub-P01_ses-" + std::to_string(s.session_ids[0]) + "_scans.tsv");
  EXPECT_TRUE(scans.starts_with("filename\tacq_time\nmotion/sub-P01_ses-")) << scans;
  EXPECT_EQ(std::count(scans.begin(), scans.end(), '\n'), 3);
  EXPECT_NE(scans.find("_task-P1_run-1_tracksys-EMT_motion.tsv\tn/a\n"), std::string::npos);
  EXPECT_EQ(files.size(), 2u + 4u * 4u + 2u);  // no events: none marked
}

}  // namespace
}  // namespace handlab::api
