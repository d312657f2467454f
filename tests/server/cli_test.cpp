// The `handlab` executable as a user runs it: exit codes, messages, files left behind.
#include <gtest/gtest.h>
#include <handlab/analysis/hand_model.h>
#include <handlab/analysis/random.h>
#include <handlab/analysis/rotation.h>
#include <handlab/analysis/simulator.h>
#include <handlab/storage/database.h>
#include <sqlite3.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
#include <numbers>

#include "cli_run.h"
#include "test_data.h"
#include "test_database.h"
#include "xdf_writer.h"

namespace handlab::server {
namespace {

namespace fs = std::filesystem;

const std::string kLong = test::data_path("vectors/pipeline_small/recording.long.csv").string();

TEST(Cli, EveryCommandHasHelp) {
  for (const char* c : {"serve", "joints", "import", "export", "token", "backup", "check",
                        "emulate", "devices", "record", "job", "pipeline", "version"}) {
    const CliRun r = handlab(std::string(c) + " --help");
    EXPECT_EQ(r.code, 0) << c;
    EXPECT_NE(r.out.find("usage: handlab " + std::string(c)), std::string::npos) << c;
  }
  const CliRun overview = handlab("--help");
  EXPECT_EQ(overview.code, 0);
  EXPECT_NE(overview.out.find("joints"), std::string::npos);
}

TEST(Cli, UnknownCommandsAndOptionsAreUsageErrors) {
  EXPECT_EQ(handlab("frobnicate").code, 2);
  const CliRun r = handlab("joints " + quote(kLong) + " --filter 5");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("unknown option --filter"), std::string::npos) << r.err;
  EXPECT_EQ(handlab("joints " + quote(kLong) + " --rate fast").code, 2);
  EXPECT_EQ(handlab("serve --port 70000").code, 2);
}

// Issue 14 item 4: whatever this machine has (tests/usb lists mocked units), the listing exits 0
// and its JSON form is an array of devices with every field.
TEST(Cli, DevicesListsWhatThisMachineHasAndExitsZero) {
  const CliRun table = handlab("devices");
  EXPECT_EQ(table.code, 0) << table.err;
  EXPECT_TRUE(table.out.starts_with("DEVICE") || table.out.starts_with("no device found"))
      << table.out;
  const CliRun listed = handlab("devices --json");
  ASSERT_EQ(listed.code, 0) << listed.err;
  const auto devices = nlohmann::json::parse(listed.out);
  ASSERT_TRUE(devices.is_array());
  for (const auto& d : devices) {
    for (const char* field :
         {"device", "kind", "usb_id", "place", "model", "serial", "firmware", "access"})
      EXPECT_TRUE(d.contains(field)) << field << " in " << d.dump();
    EXPECT_TRUE(d.at("kind") == "usb" || d.at("kind") == "serial") << d.dump();
  }
  EXPECT_EQ(handlab("devices extra").code, 2);
}

TEST(Cli, JointsWritesTheOutputFileAndReportsWhatItDid) {
  test::TempDir dir;
  const CliRun r =
      handlab("joints " + quote(kLong) + " --filter-hz 5 -o " + quote((dir / "j.csv").string()));
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("4 trials, 160 frames"), std::string::npos) << r.err;
  const std::string out = test::read_file(dir / "j.csv");
  EXPECT_EQ(out.substr(0, out.find('\n')),
            "participant,movement,trial,frame,t,joint,qw,qx,qy,qz,rx,ry,rz,roll,yaw,pitch");
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1 + 160 * 15);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()), 1);
}

TEST(Cli, BadInputExitsTwoNamesLineAndFieldAndLeavesNoFile) {
  test::TempDir dir;
  std::string text = test::read_file(kLong);
  // Line 40: corrupt its qz field.
  std::size_t start = 0;
  for (int i = 1; i < 40; ++i) start = text.find('\n', start) + 1;
  const std::size_t end = text.find('\n', start);
  text.replace(text.rfind(',', end) + 1, end - text.rfind(',', end) - 1, "1.2.3");
  test::write_file(dir / "bad.csv", text);
  const fs::path out = dir / "j.csv";
  test::write_file(out, "previous results\n");  // an existing output is not touched either

  const CliRun r =
      handlab("joints " + quote((dir / "bad.csv").string()) + " -o " + quote(out.string()));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("bad.csv:40: field 'qz': not a finite number: '1.2.3'"), std::string::npos)
      << r.err;
  EXPECT_EQ(test::read_file(out), "previous results\n");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()), 2);
}

TEST(Cli, TooShortTrialToFilterIsBadInput) {
  test::TempDir dir;
  const std::string text = test::read_file(kLong);
  std::size_t cut = 0;
  for (int i = 0; i < 1 + 16 * 9; ++i) cut = text.find('\n', cut) + 1;  // header + 9 frames
  test::write_file(dir / "short.csv", text.substr(0, cut));
  const CliRun r = handlab("joints " + quote((dir / "short.csv").string()) + " --filter-hz 5");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("has 9 frames; filtering needs more than 9"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());  // nothing on standard output either
}

TEST(Cli, MissingInputFileIsBadInput) {
  const CliRun r = handlab("joints /nonexistent/recording.csv");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("/nonexistent/recording.csv: cannot open"), std::string::npos) << r.err;
}

TEST(Cli, BoresightFileErrorsAreBadInput) {
  test::TempDir dir;
  test::write_file(dir / "b.csv", "station,qw,qx,qy,qz\n1,1,0,0,0\n");
  const CliRun r =
      handlab("joints " + quote(kLong) + " --boresight " + quote((dir / "b.csv").string()));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("station 2 is missing"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace handlab::server

namespace handlab::server {
namespace {

TEST(CliData, ImportExportRoundTripAndBids) {
  test::TempDir dir;
  const std::string db = quote(test::shared_database(dir / "h.sqlite"));
  const CliRun imported = handlab("import " + quote(kLong) + " --db " + db);
  EXPECT_EQ(imported.code, 0) << imported.err;
  EXPECT_NE(imported.out.find("imported 4 trials (160 frames)"), std::string::npos) << imported.out;
  const CliRun exported = handlab("export --db " + db + " --format long -o -");
  EXPECT_EQ(exported.code, 0) << exported.err;
  test::write_file(dir / "again.csv", exported.out);
  const std::string db2 = quote(test::shared_database(dir / "h2.sqlite"));
  EXPECT_EQ(handlab("import " + quote((dir / "again.csv").string()) + " --db " + db2).code, 0);
  EXPECT_EQ(handlab("export --db " + db2 + " --format long -o -").out, exported.out);

  EXPECT_EQ(handlab("export --db " + db + " --participant P02 --format bids -o " +
                    quote((dir / "bids").string()))
                .code,
            0);
  EXPECT_TRUE(fs::exists(dir / "bids" / "sub-P02" / "ses-2" / "motion"));
  EXPECT_FALSE(fs::exists(dir / "bids" / "sub-P01"));
  // The directory exists now: refused, untouched.
  EXPECT_EQ(
      handlab("export --db " + db + " --format bids -o " + quote((dir / "bids").string())).code, 2);
}

TEST(CliData, BadImportStoresNothingAndNamesTheLine) {
  test::TempDir dir;
  std::string text = test::read_file(kLong);
  text += "P03,P1,1,0,0,1,1,0,0\n";  // a short last line
  test::write_file(dir / "bad.csv", text);
  const std::string db = quote((dir / "h.sqlite").string());
  const CliRun r = handlab("import " + quote((dir / "bad.csv").string()) + " --db " + db);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("bad.csv:2562: expected 10 fields"), std::string::npos) << r.err;
  const CliRun e = handlab("export --db " + db + " --format wide -o -");
  EXPECT_EQ(e.code, 0);
  EXPECT_EQ(std::count(e.out.begin(), e.out.end(), '\n'), 1);  // the header only: nothing stored
}

TEST(CliData, AnXdfFileImportsItsTrialsAndABadOneSaysWhere) {
  test::TempDir dir;
  const test::SmallXdf study = test::small_xdf_study();
  test::write_file(dir / "study.xdf", study.bytes);
  const std::string db = quote((dir / "h.sqlite").string());
  const CliRun r = handlab("import " + quote((dir / "study.xdf").string()) + " --db " + db +
                           " --participant P07");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("imported 6 trials (120 frames) into 1 new session(s)"), std::string::npos)
      << r.out;
  EXPECT_EQ(r.err, "");  // libxdf's chatter is not shown
  const CliRun one = handlab("import " + quote((dir / "study.xdf").string()) + " --db " + db +
                             " --participant P07 --movement P5 --repetition 2");
  EXPECT_NE(one.out.find("imported 1 trial (120 frames)"), std::string::npos) << one.out;

  test::write_file(dir / "bad.xdf", study.bytes.substr(0, 3000));
  const std::string before = handlab("export --db " + db + " --format long -o -").out;
  const CliRun bad =
      handlab("import " + quote((dir / "bad.xdf").string()) + " --db " + db + " --participant P08");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("bad.xdf: field 'byte "), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("runs past the end of the file"), std::string::npos) << bad.err;
  EXPECT_EQ(handlab("export --db " + db + " --format long -o -").out, before);  // nothing stored
}

TEST(CliData, ServeRefusesMoreConnectionsThanItMayOpenFiles) {
  test::TempDir d;
  const std::string db = quote((d / "h.sqlite").string());
  // The shell's ulimit -n sets the soft and the hard limit: the server cannot raise it.
  const CliRun r = handlab("serve --port 0 --db " + db, "ulimit -n 256; ");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(
                "--max-connections 512 with --threads 32 and --job-workers 1 needs 904 open files"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("(256, ulimit -Hn)"), std::string::npos) << r.err;
}

TEST(CliData, TokenIsPrintedAloneOnTheLastLine) {
  test::TempDir dir;
  const CliRun r =
      handlab("token create --role analyst --db " + quote((dir / "h.sqlite").string()));
  EXPECT_EQ(r.code, 0) << r.err;
  const std::string body = r.out.substr(0, r.out.size() - 1);
  const std::string last = body.substr(body.rfind('\n') + 1);
  EXPECT_EQ(last.size(), 3u + 64u);
  EXPECT_EQ(last.substr(0, 3), "hl_");
  EXPECT_EQ(handlab("token create --role root --db " + quote((dir / "h.sqlite").string())).code, 2);
}

TEST(CliData, TokensAreListedExpireAndAreRevoked) {
  test::TempDir dir;
  const std::string db = " --db " + quote((dir / "h.sqlite").string());
  const CliRun created =
      handlab("token create --role viewer --name 'lab laptop' --expires-days 2" + db);
  ASSERT_EQ(created.code, 0) << created.err;
  EXPECT_NE(created.out.find("token 1 'lab laptop' expiring 20"), std::string::npos) << created.out;
  const std::string token = created.out.substr(created.out.rfind("hl_"), 67);
  EXPECT_EQ(handlab("token create --role admin" + db).code, 0);

  const CliRun listed = handlab("token list" + db);
  ASSERT_EQ(listed.code, 0) << listed.err;
  EXPECT_EQ(listed.out.substr(0, listed.out.find('\n')),
            "id\tname\trole\tstate\tcreated_at\texpires_at\trevoked_at");
  EXPECT_NE(listed.out.find("\n1\tlab laptop\tviewer\tactive\t20"), std::string::npos)
      << listed.out;
  EXPECT_NE(listed.out.find("\n2\tadmin token\tadmin\tactive\t"), std::string::npos);
  EXPECT_EQ(std::count(listed.out.begin(), listed.out.end(), '\n'), 3);
  EXPECT_EQ(listed.out.find(token), std::string::npos);  // never the token itself

  const CliRun revoked = handlab("token revoke 1" + db);
  EXPECT_EQ(revoked.code, 0) << revoked.err;
  EXPECT_EQ(revoked.out, "revoked token 1 'lab laptop'\n");
  EXPECT_NE(handlab("token list" + db).out.find("\n1\tlab laptop\tviewer\trevoked\t"),
            std::string::npos);
  EXPECT_NE(handlab("token revoke 1" + db).out.find("revoked already"), std::string::npos);
  const CliRun unknown = handlab("token revoke 9" + db);
  EXPECT_EQ(unknown.code, 2);
  EXPECT_EQ(unknown.err, "handlab token: no token 9\n");
  EXPECT_EQ(handlab("token revoke x" + db).code, 2);
  EXPECT_EQ(handlab("token revoke" + db).code, 2);
  EXPECT_EQ(handlab("token create --role viewer --expires-days 0" + db).code, 2);
  EXPECT_EQ(handlab("token list --role viewer" + db).code, 2);
}

TEST(CliData, BackupIsSoundAndCheckNamesADamagedChunk) {
  test::TempDir dir;
  const std::string db = quote((dir / "h.sqlite").string());
  ASSERT_EQ(handlab("import " + quote(kLong) + " --db " + db).code, 0);
  const std::string copy = quote((dir / "copy.sqlite").string());
  const CliRun backup = handlab("backup --db " + db + " -o " + copy);
  ASSERT_EQ(backup.code, 0) << backup.err;
  EXPECT_NE(backup.err.find("wrote"), std::string::npos);
  const CliRun sound = handlab("check --db " + copy);
  EXPECT_EQ(sound.code, 0) << sound.out << sound.err;
  EXPECT_EQ(sound.out, "ok\n");
  EXPECT_EQ(handlab("export --db " + copy + " --format long -o -").out,
            handlab("export --db " + db + " --format long -o -").out);

  {  // one chunk loses bytes
    storage::Database raw = storage::Database::open((dir / "copy.sqlite").string());
    ASSERT_EQ(sqlite3_exec(raw.handle(),
                           "UPDATE sample_chunks SET device_time = zeroblob(8) WHERE trial_id = 3",
                           nullptr, nullptr, nullptr),
              SQLITE_OK);
  }
  const CliRun damaged = handlab("check --db " + copy);
  EXPECT_EQ(damaged.code, 1);
  EXPECT_EQ(damaged.out,
            "trial 3, chunk at frame 0: device_time has 8 bytes, 320 expected for 40 frames\n");
  EXPECT_NE(damaged.err.find("1 problem"), std::string::npos);

  test::write_file(dir / "not.sqlite", std::string(4096, 'x'));
  EXPECT_EQ(handlab("check --db " + quote((dir / "not.sqlite").string())).code, 1);
  EXPECT_EQ(handlab("check --db " + quote((dir / "missing.sqlite").string())).code, 2);
  EXPECT_FALSE(fs::exists(dir / "missing.sqlite"));               // not created
  EXPECT_EQ(handlab("backup --db " + db + " -o " + db).code, 2);  // not over itself
}

// The issue's "done when": a PCA job on a recording HandLab has never seen gives the reference
// pipeline's explained variance and reconstruction RMSE (scikit-learn, SPEC §9: 1e-6).
TEST(CliJob, PcaOnTheReferenceStudyMatchesScikitLearn) {
  test::TempDir out;
  const CliRun r =
      handlab("job run pca --csv " +
              quote(test::data_path("reference-2p/reference-2p.wide.csv.gz").string()) +
              " --params '{\"by\": \"both\", \"groups\": [\"combined\"]}' --out " +
              quote(out.path().string()));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto result = nlohmann::json::parse(test::read_file(out / "result.json"));
  const auto oracle = test::load_json("reference-2p/reference-2p.oracle.json");
  EXPECT_EQ(result.at("job"), "pca");
  EXPECT_EQ(result.at("params").at("filter_hz"), 5.0);  // the SPEC default, filled in
  EXPECT_EQ(result.at("provenance").at("inputs").size(), 216u);
  EXPECT_EQ(result.at("provenance").at("samples_sha256").get<std::string>().size(), 64u);
  ASSERT_EQ(result.at("results").size(), 3u);  // P01, P02, all
  for (const auto& res : result.at("results")) {
    const std::string who = res.at("participant");
    SCOPED_TRACE(who);
    const auto& ref = who == "all" ? oracle.at("pca_pooled").at("pca")
                                   : oracle.at("pca_per_participant")
                                         .at(std::to_string(std::stoi(who.substr(1)) - 1))
                                         .at("pca");
    const auto evr = res.at("explained_variance_ratio");
    ASSERT_EQ(evr.size(), 45u);
    for (std::size_t i = 0; i < 45; ++i)
      EXPECT_NEAR(evr[i].get<double>(), ref.at("explained_variance_ratio")[i].get<double>(), 1e-6);
    const auto rmse = res.at("reconstruction_rmse_deg");
    ASSERT_EQ(rmse.size(), ref.at("reconstruction").size());
    for (std::size_t k = 0; k < rmse.size(); ++k)
      EXPECT_NEAR(rmse[k].get<double>(), ref.at("reconstruction")[k].at("rmse_deg").get<double>(),
                  1e-6);
    EXPECT_NEAR(res.at("cumulative")[44].get<double>(), 1.0, 1e-12);
    EXPECT_EQ(res.at("eigenpostures").size(), 4u);
  }
  // The figures, each as SVG, PNG, PDF and the data it was drawn from.
  // Fig. 12's hands: pooled, then each participant's (by: both).
  nlohmann::json figures{"scree", "rmse_vs_k"};
  for (const std::string who : {"", "P01_", "P02_"})
    for (int pc = 1; pc <= 4; ++pc) figures.push_back("eigenposture_" + who + std::to_string(pc));
  EXPECT_EQ(result.at("figures"), figures);
  EXPECT_NE(test::read_file(out / "eigenposture_1.svg").find("<g class=\"hand\""),
            std::string::npos);
  for (const std::string name : {"scree", "rmse_vs_k"}) {
    const std::string svg = test::read_file(out / (name + ".svg"));
    EXPECT_NE(svg.find("<g class=\"series\" data-label=\"combined\""), std::string::npos);
    EXPECT_EQ(test::read_file(out / (name + ".png")).substr(1, 3), "PNG");
    EXPECT_EQ(test::read_file(out / (name + ".pdf")).substr(0, 5), "%PDF-");
    const auto data = nlohmann::json::parse(test::read_file(out / (name + ".json")));
    ASSERT_EQ(data.at("series").size(), 1u);  // one group asked for
  }
  const auto scree = nlohmann::json::parse(test::read_file(out / "scree.json"));
  const auto& pooled = oracle.at("pca_pooled").at("pca").at("explained_variance_ratio");
  for (std::size_t i = 0; i < 10; ++i)  // the figure shows the pooled PCA
    EXPECT_NEAR(scree.at("series")[0].at("y")[i].get<double>(), pooled[i].get<double>(), 1e-6);
}

// `handlab job run TYPE` on the shared reference study.
// Issue 6: the forest's accuracy within 1 point of scikit-learn's on the held-out trials, its
// five most important joints the same, importances summing to 1, and a seed that reproduces it;
// with binned splits and (issue 17) exact ones.
class JointRanking : public ::testing::TestWithParam<const char*> {};

TEST_P(JointRanking, OnTheReferenceStudyAgreesWithScikitLearn) {
  const auto run = [](const test::TempDir& out) {
    const CliRun r = reference_job("joint-ranking", {{"splits", GetParam()}},
                                   "--out " + quote(out.path().string()));
    EXPECT_EQ(r.code, 0) << r.err;
    return nlohmann::json::parse(test::read_file(out / "result.json"));
  };
  test::TempDir out, again;
  const auto result = run(out);
  EXPECT_EQ(result.at("forest").at("splits"), GetParam());
  const auto oracle = test::load_json("reference-2p/reference-2p.oracle.json");
  const auto& reference = oracle.at("random_forest");
  EXPECT_EQ(result.at("split").at("train_rows"), reference.at("train_rows"));
  for (const auto& r : reference.at("runs")) {
    EXPECT_NEAR(result.at("accuracy").get<double>(), r.at("test_accuracy").get<double>(), 0.01);
    auto ours = result.at("ranking").get<std::vector<std::string>>();
    auto theirs = r.at("joint_ranking").get<std::vector<std::string>>();
    ours.resize(5);
    theirs.resize(5);
    std::sort(ours.begin(), ours.end());
    std::sort(theirs.begin(), theirs.end());
    EXPECT_EQ(ours, theirs);
  }
  ASSERT_EQ(result.at("feature_importance").size(), 45u);
  double sum = 0;
  for (const auto& [joint, v] : result.at("joint_importance").items()) sum += v.get<double>();
  EXPECT_NEAR(sum, 1.0, 1e-9);
  EXPECT_EQ(result.at("figures"), nlohmann::json{"joint_importance"});
  const std::string svg = test::read_file(out / "joint_importance.svg");
  EXPECT_NE(svg.find("data-category=\"" + result.at("ranking")[0].get<std::string>() + "\""),
            std::string::npos);
  EXPECT_EQ(run(again).at("feature_importance"), result.at("feature_importance"));  // bit for bit
}

INSTANTIATE_TEST_SUITE_P(CliJob, JointRanking, ::testing::Values("binned", "exact"));

// Issue 6: the paper's six joints predict the other nine within 10 % of scikit-learn's
// MLPRegressor's test RMSE, on its 8 stations.
TEST(CliJob, SensorReductionOnTheReferenceStudyIsAsGoodAsScikitLearn) {
  const auto oracle = test::load_json("reference-2p/reference-2p.oracle.json");
  const nlohmann::json* reference = nullptr;
  for (const auto& n : oracle.at("sensor_net"))
    if (n.at("inputs").size() == 6 && n.at("split").get<std::string>().rfind("trial", 0) == 0)
      reference = &n;
  ASSERT_NE(reference, nullptr);
  test::TempDir out;
  const nlohmann::json params{{"input_joints", reference->at("inputs")}};
  const CliRun r = reference_job("sensor-reduction", params, "--out " + quote(out.path().string()));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto result = nlohmann::json::parse(test::read_file(out / "result.json"));
  EXPECT_EQ(result.at("predicted_joints"), reference->at("outputs"));
  EXPECT_EQ(result.at("split").at("train_rows"), reference->at("train_rows"));
  EXPECT_LT(result.at("test_rmse_deg").get<double>(),
            1.1 * reference->at("rmse_deg").get<double>());
  std::vector<int> stations;
  for (const auto& s : reference->at("sensors"))
    stations.push_back(s.get<int>() + 1);  // 0-based there
  EXPECT_EQ(result.at("stations"), nlohmann::json(stations));
  EXPECT_NEAR(result.at("vaf_percent").get<double>(), reference->at("vaf_total").get<double>(),
              2.0);
  EXPECT_EQ(result.at("rmse_by_movement_joint").size(), 36u);
  // Fig. 17 on the training rows too: every movement, every predicted joint.
  const auto& train = result.at("rmse_by_movement_joint_train");
  ASSERT_EQ(train.size(), 36u);
  for (const auto& [movement, joints] : train.items()) EXPECT_EQ(joints.size(), 9u) << movement;
  EXPECT_TRUE(fs::exists(out / "rmse_by_movement_joint_train.svg"));
  double sq = 0;  // every joint has as many test frames: the total is the RMS of the joints'
  for (const auto& [joint, rmse] : result.at("rmse_by_joint").items())
    sq += rmse.get<double>() * rmse.get<double>();
  EXPECT_EQ(result.at("rmse_by_joint").size(), 9u);
  EXPECT_NEAR(std::sqrt(sq / 9), result.at("test_rmse_deg").get<double>(), 1e-9);
  for (std::size_t k = 0; k < reference->at("outputs").size(); ++k) {  // no joint much worse
    const std::string joint = reference->at("outputs")[k];
    EXPECT_LT(result.at("rmse_by_joint").at(joint).get<double>(),
              1.2 * reference->at("per_joint_rmse_deg")[k].get<double>())
        << joint;
  }
  EXPECT_EQ(result.at("model").at("layers").size(), 2u);
  const std::string heat = test::read_file(out / "rmse_by_movement_joint.svg");
  EXPECT_NE(heat.find("data-row=\"P1\" data-category=\"T_CMC\""), std::string::npos);
  EXPECT_EQ(test::read_file(out / "rmse_by_combination.png").substr(1, 3), "PNG");
}

// The search: each candidate added to the top joints in turn, the best kept, then extended by
// the joints its stations already measure.
TEST(CliJob, SensorReductionSearchKeepsTheBestCombination) {
  test::TempDir out;
  const nlohmann::json params{
      {"ranking", {"I_MCP", "M_MCP", "T_IP", "L_PIP", "R_MCP", "I_PIP"}},
      {"top_joints", 3},
      {"candidates", 2},
      {"epochs", 15},
      {"sweep",
       {{"activations", {"sigmoid", "linear"}}, {"learning_rates", {0.001, 0.05}}, {"epochs", 5}}}};
  const CliRun r = reference_job("sensor-reduction", params, "--out " + quote(out.path().string()));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto result = nlohmann::json::parse(test::read_file(out / "result.json"));
  const auto& c = result.at("combinations");
  ASSERT_GE(c.size(), 2u);
  EXPECT_EQ(c[0].at("input_joints"), (nlohmann::json{"I_MCP", "M_MCP", "T_IP", "L_PIP"}));
  EXPECT_EQ(c[1].at("input_joints"), (nlohmann::json{"I_MCP", "M_MCP", "T_IP", "R_MCP"}));
  const double best =
      std::min(c[0].at("test_rmse_deg").get<double>(), c[1].at("test_rmse_deg").get<double>());
  if (c.size() == 2) {
    EXPECT_EQ(result.at("test_rmse_deg").get<double>(), best);
  }
  for (const auto& j : result.at("input_joints"))  // a chosen layout's joints use its stations only
    EXPECT_EQ(
        std::count(result.at("predicted_joints").begin(), result.at("predicted_joints").end(), j),
        0);
  // Fig. 15: a test VAF per epoch for each activation and learning rate; the larger rate
  // converges faster (the paper's finding).
  const auto& sweeps = result.at("sweeps");
  ASSERT_EQ(sweeps.at("activations").size(), 2u);
  ASSERT_EQ(sweeps.at("learning_rates").size(), 2u);
  for (const auto& curve : sweeps.at("activations")) {  // training and test curves (Fig. 15)
    EXPECT_EQ(curve.at("test_vaf_percent").size(), 5u);
    ASSERT_EQ(curve.at("train_vaf_percent").size(), 5u);
    EXPECT_NE(curve.at("train_vaf_percent"), curve.at("test_vaf_percent"));
    for (const auto& v : curve.at("train_vaf_percent")) EXPECT_LE(v.get<double>(), 100.0);
  }
  for (const std::string name : {"vaf_by_learning_rate_train", "vaf_by_activation_train"})
    EXPECT_EQ(nlohmann::json::parse(test::read_file(out / (name + ".json"))).at("series").size(),
              2u)
        << name;
  EXPECT_GT(sweeps.at("learning_rates")[1].at("test_vaf_percent")[4].get<double>(),
            sweeps.at("learning_rates")[0].at("test_vaf_percent")[4].get<double>());
  const auto fig = nlohmann::json::parse(test::read_file(out / "vaf_by_learning_rate.json"));
  EXPECT_EQ(fig.at("series").size(), 2u);
  const CliRun bad =
      reference_job("sensor-reduction", {{"input_joints", {"I_MCP", "X_Y"}}}, "--json");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("/input_joints/1"), std::string::npos) << bad.err;
}

// Issue 6: autoencoders per participant, scored on the held-out trials. A linear autoencoder
// cannot beat PCA (the best rank-k linear map) on its own training frames; the deep one beats
// the linear one at a small bottleneck (the paper's Fig. 13).
TEST(CliJob, AutoencodersAreScoredBesidePca) {
  test::TempDir out;
  const nlohmann::json params{{"k", {2}}, {"epochs", 20}, {"keep_models", true}};
  const CliRun r = reference_job("autoencoder", params, "--out " + quote(out.path().string()));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto result = nlohmann::json::parse(test::read_file(out / "result.json"));
  ASSERT_EQ(result.at("results").size(), 8u);  // 2 participants × 2 representations × 2 kinds
  std::map<std::string, double> train, test;
  for (const auto& e : result.at("results")) {
    const std::string key = e.at("participant").get<std::string>() + " " +
                            e.at("representation").get<std::string>() + " " +
                            e.at("architecture").get<std::string>();
    train[key] = e.at("train_rmse_deg");
    test[key] = e.at("test_rmse_deg");
    EXPECT_EQ(e.at("epochs"), 20);
    EXPECT_EQ(e.at("k"), 2);
  }
  for (const auto& p : result.at("pca")) {
    const std::string who = p.at("participant");
    EXPECT_GT(train.at(who + " expmap linear"), 0.98 * p.at("train_rmse_deg").get<double>());
    EXPECT_LT(test.at(who + " expmap deep"), test.at(who + " expmap linear"));
    EXPECT_LT(test.at(who + " quaternion deep"), test.at(who + " quaternion linear"));
  }
  EXPECT_EQ(result.at("models").size(), 8u);
  EXPECT_EQ(result.at("models").at("P01/quaternion/deep/2").at("layers").size(), 6u);
  const auto fig = nlohmann::json::parse(test::read_file(out / "rmse_vs_k.json"));
  EXPECT_EQ(fig.at("series").size(), 5u);  // PCA and four autoencoders
}

TEST(CliJob, StoredSessionsGiveTheOraclesPerParticipantPca) {
  test::TempDir dir;
  const std::string db = test::shared_database(dir / "h.sqlite");
  ASSERT_EQ(handlab("import " + quote(kLong) + " --db " + quote(db)).code, 0);
  const auto oracle = test::load_json("vectors/pipeline_small/oracle_steps.json");
  for (const char* code : {"P01", "P02"}) {
    const CliRun r = handlab("job run pca --db " + quote(db) + " --participant " + code +
                             " --params '{\"groups\": [\"combined\"]}' --json");
    ASSERT_EQ(r.code, 0) << r.err;
    const auto res = nlohmann::json::parse(r.out).at("results").at(0);
    const auto& ref = oracle.at("pca_per_participant").at(code == std::string("P01") ? "0" : "1");
    for (std::size_t i = 0; i < 45; ++i)
      EXPECT_NEAR(res.at("explained_variance_ratio")[i].get<double>(),
                  ref.at("pca").at("explained_variance_ratio")[i].get<double>(), 1e-6);
    EXPECT_EQ(res.at("n_samples"), ref.at("pca_input").size());
  }
}

// Issue 18: the same job on the same recording gives the same result on either engine.
TEST(CliJob, OnPostgresAPcaJobEqualsTheSqliteOne) {
  if (!test::postgres_host()) GTEST_SKIP() << "runs under tests/support/with_postgres";
  test::TempDir dir;
  std::vector<nlohmann::json> results;
  for (const std::string& db : {(dir / "h.sqlite").string(), test::fresh_database()}) {
    ASSERT_EQ(handlab("import " + quote(kLong) + " --db " + quote(db)).code, 0) << db;
    const CliRun r = handlab("job run pca --db " + quote(db) + " --participant P01 --json");
    ASSERT_EQ(r.code, 0) << r.err;
    auto result = nlohmann::json::parse(r.out);
    result.erase("provenance");  // its times and the database differ
    results.push_back(result);
  }
  EXPECT_EQ(results[0].dump(), results[1].dump());
  EXPECT_GT(results[0].at("results").at(0).at("n_samples").get<int>(), 0);
}

TEST(CliJob, JointAnglesRangeOfMotionIsTheOraclesAngles) {
  test::TempDir out;
  const CliRun r = handlab("job run joint-angles --csv " + quote(kLong) + " --out " +
                           quote(out.path().string()) + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto result = nlohmann::json::parse(r.out);
  // The oracle's filtered Euler angles (XZY, degrees), frames × 15 joints × (roll, yaw, pitch).
  const auto oracle = test::load_json("vectors/pipeline_small/oracle_steps.json");
  const auto& euler = oracle.at("steps").at("euler_xzy_deg");
  for (const auto& dof : analysis::kDisplayDofTable) {
    SCOPED_TRACE(std::string(dof.name));
    double lo = 1e300, hi = -1e300, sum = 0;
    for (const auto& frame : euler) {
      const double v = frame.at(static_cast<std::size_t>(dof.joint))
                           .at(static_cast<std::size_t>(dof.axis))
                           .get<double>();
      lo = std::min(lo, v), hi = std::max(hi, v), sum += v;
    }
    const auto& rom = result.at("rom").at(std::string(dof.name));
    EXPECT_NEAR(rom.at("min").get<double>(), lo, 1e-9);
    EXPECT_NEAR(rom.at("max").get<double>(), hi, 1e-9);
    EXPECT_NEAR(rom.at("mean").get<double>(), sum / static_cast<double>(euler.size()), 1e-9);
    EXPECT_LE(rom.at("q1").get<double>(), rom.at("median").get<double>());
    EXPECT_LE(rom.at("median").get<double>(), rom.at("q3").get<double>());
  }
  EXPECT_EQ(result.at("rom_by_participant").size(), 2u);
  // A time-series figure per digit, the box plot per participant and the pooled one (Fig. 10).
  EXPECT_EQ(result.at("figures").size(), 7u);
  const auto count = [](const std::string& svg, const std::string& what) {
    int n = 0;
    for (auto at = svg.find(what); at != std::string::npos; at = svg.find(what, at + 1)) ++n;
    return n;
  };
  EXPECT_EQ(count(test::read_file(out / "rom.svg"), "<g class=\"box\""), 42);  // 21 DoF × 2
  const std::string pooled = test::read_file(out / "rom_pooled.svg");
  EXPECT_EQ(count(pooled, "<g class=\"box\""), 21);
  EXPECT_EQ(count(pooled, "<circle"), 0);  // outliers are not drawn, as the paper
  // Its boxes are the pooled quartiles of the result's rom.
  const auto data = nlohmann::json::parse(test::read_file(out / "rom_pooled.json"));
  ASSERT_EQ(data.at("boxes").size(), 21u);
  for (const auto& b : data.at("boxes")) {
    const auto& rom = result.at("rom").at(b.at("category").get<std::string>());
    EXPECT_NEAR(b.at("median").get<double>(), rom.at("median").get<double>(), 1e-9);
    EXPECT_NEAR(b.at("q1").get<double>(), rom.at("q1").get<double>(), 1e-9);
    EXPECT_NEAR(b.at("q3").get<double>(), rom.at("q3").get<double>(), 1e-9);
    EXPECT_TRUE(b.at("outliers").empty());
  }
  EXPECT_EQ(test::read_file(out / "timeseries_thumb.png").substr(1, 3), "PNG");
}

// A jig recording made by forward kinematics (SPEC §1: sensors on the segments, no boresight)
// at known angles, with sensor noise of `noise_deg` per sample.
std::string jig_recording(double noise_deg) {
  analysis::Random rng(7);
  const double sigma = noise_deg * std::numbers::pi / 180.0 / std::sqrt(3.0);
  const auto n = [&](analysis::Random& r) { return sigma * r.normal(); };
  std::string csv = "participant,movement,trial,frame,t,station,qw,qx,qy,qz\n";
  const std::pair<const char*, analysis::Posture> fixtures[] = {{"J1",
                                                                 [] {
                                                                   analysis::Posture p{};
                                                                   p[5] = 30;  // I_MCP_flexion
                                                                   p[7] = 45;  // I_PIP_flexion
                                                                   return p;
                                                                 }()},
                                                                {"J2",
                                                                 [] {
                                                                   analysis::Posture p{};
                                                                   p[1] = -10;  // T_CMC_abduction
                                                                   p[10] = 5;   // M_MCP_abduction
                                                                   return p;
                                                                 }()},
                                                                {"P1", analysis::Posture{}}};
  const analysis::Quat placement = analysis::from_euler_xzy(0.1, -0.2, 0.3);
  for (const auto& [movement, posture] : fixtures) {
    const auto segments = analysis::segment_orientations(posture, placement);
    for (int f = 0; f < 50; ++f)
      for (int s = 0; s < 16; ++s) {
        const analysis::Quat q =
            analysis::mul(segments[static_cast<std::size_t>(s)],
                          analysis::exp(analysis::Vec3(n(rng), n(rng), n(rng))));
        char row[200];
        std::snprintf(row, sizeof row, "P01,%s,1,%d,%.2f,%d,%.12f,%.12f,%.12f,%.12f\n", movement, f,
                      f / 100.0, s + 1, q[0], q[1], q[2], q[3]);
        csv += row;
      }
  }
  return csv;
}

TEST(CliJob, ValidationMeasuresTheSetAnglesOfAJig) {
  test::TempDir dir;
  const std::string params =
      R"('{"fixtures": [{"movement": "J1", "set_deg": {"I_MCP_flexion": 30, "I_PIP_flexion": 45}},)"
      R"( {"movement": "J2", "set_deg": {"T_CMC_abduction": -10, "M_MCP_abduction": 5}}],)"
      R"( "window": {"from_s": 0.1}}')";
  for (const double noise : {0.0, 0.5}) {
    SCOPED_TRACE(noise);
    test::write_file(dir / "jig.csv", jig_recording(noise));
    const CliRun r =
        handlab("job run validation --csv " + quote((dir / "jig.csv").string()) + " --params " +
                params + " --out " + quote((dir / "out").string()) + " --json");
    ASSERT_EQ(r.code, 0) << r.err;
    const auto result = nlohmann::json::parse(r.out);
    ASSERT_EQ(result.at("rows").size(), 4u);  // P1 is not a fixture
    for (const auto& row : result.at("rows"))
      EXPECT_NEAR(row.at("measured_deg").get<double>(), row.at("set_deg").get<double>(),
                  noise == 0 ? 1e-9 : 0.2)
          << row.dump();
    EXPECT_LT(result.at("max_abs_error_deg").get<double>(), noise == 0 ? 1e-9 : 0.2);
    const std::string table = test::read_file(dir / "out" / "validation.csv");
    EXPECT_EQ(table.substr(0, table.find('\n')),
              "participant,movement,trial,dof,set_deg,measured_deg,error_deg");
    EXPECT_EQ(std::count(table.begin(), table.end(), '\n'), 5);
    EXPECT_EQ(test::read_file(dir / "out" / "validation.png").substr(1, 3), "PNG");
  }
  const CliRun bad = handlab(
      "job run validation --csv " + quote((dir / "jig.csv").string()) +
      R"( --params '{"fixtures": [{"movement": "J1", "set_deg": {"I_MCP_twist": 3}}]}' --json)");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("/fixtures/0/set_deg/I_MCP_twist"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("not one of the 21 DoF"), std::string::npos) << bad.err;
}

TEST(CliPipeline, RunsStepsInOrderAndSkipsWhatHasNotChanged) {
  test::TempDir dir;
  const std::string db = test::shared_database(dir / "h.sqlite");
  ASSERT_EQ(handlab("import " + quote(kLong) + " --db " + quote(db)).code, 0);  // sessions 1, 2
  const auto pipeline = [&](const std::string& pca_params) {
    test::write_file(dir / "p.json",
                     R"({"name": "paper", "version": 1, "steps": [
                          {"id": "pca", "job": "pca", "params": )" +
                         pca_params + R"(, "after": ["angles"]},
                          {"id": "angles", "job": "joint-angles"}]})");
    return "pipeline run " + quote((dir / "p.json").string()) + " --db " + quote(db);
  };
  const std::string groups = R"({"groups": ["combined"]})";
  CliRun r = handlab(pipeline(groups) + " --session 1 --out " + quote((dir / "out").string()));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(
      r.out,
      "step angles (joint-angles): ran as job 1\nstep pca (pca): ran as job 2\n");  // in order
  EXPECT_TRUE(fs::exists(dir / "out" / "pca" / "scree.png"));
  EXPECT_TRUE(fs::exists(dir / "out" / "angles" / "rom.svg"));
  const auto stored = nlohmann::json::parse(test::read_file(dir / "out" / "pca" / "result.json"));
  EXPECT_EQ(stored.at("provenance").at("pipeline").at("step"), "pca");

  r = handlab(pipeline(groups) + " --session 1");
  EXPECT_EQ(r.out,
            "step angles (joint-angles): unchanged since job 1, skipped\n"
            "step pca (pca): unchanged since job 2, skipped\n");
  r = handlab(pipeline(R"({"groups": ["postures"]})") + " --session 1");  // new parameters
  EXPECT_NE(r.out.find("step pca (pca): ran as job 3"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("angles (joint-angles): unchanged"), std::string::npos) << r.out;
  r = handlab(pipeline(groups) + " --session 1,2");  // other inputs
  EXPECT_NE(r.out.find("step angles (joint-angles): ran as job 4"), std::string::npos) << r.out;

  test::write_file(dir / "bad.json", R"({"name": "x", "version": 1, "steps": [
      {"id": "a", "job": "pca", "after": ["b"]}, {"id": "b", "job": "pca", "after": ["a"]}]})");
  r = handlab("pipeline run " + quote((dir / "bad.json").string()) + " --db " + quote(db) +
              " --session 1");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("cycle"), std::string::npos) << r.err;
  test::write_file(dir / "bad.json", R"({"name": "x", "version": 1, "steps": [
      {"id": "a", "job": "pca", "params": {"max_k": 99}}]})");
  r = handlab("pipeline run " + quote((dir / "bad.json").string()) + " --db " + quote(db) +
              " --session 1");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("/steps/0/params/max_k"), std::string::npos) << r.err;
}

TEST(CliJob, BadParametersAndInputSayWhatAndWhere) {
  test::TempDir out;
  CliRun r = handlab("job run pca --csv " + quote(kLong) + " --params '{\"max_k\": 0}' --out " +
                     quote(out.path().string()));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("/max_k"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out / "result.json"));
  r = handlab("job run pca --csv " + quote(kLong) + " --params '{\"by\": ' --json");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("parse error at line 1"), std::string::npos) << r.err;
  test::write_file(out / "bad.csv",
                   "participant,movement,trial,frame,t,station,qw,qx,qy,qz\n"
                   "P01,P1,1,0,0.0,1,2,0,0,0\n");
  r = handlab("job run pca --csv " + quote((out / "bad.csv").string()) + " --json");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(":2:"), std::string::npos) << r.err;  // the line at fault
  EXPECT_EQ(handlab("job run nonsense --csv " + quote(kLong) + " --json").code, 2);
  EXPECT_EQ(handlab("job run pca --json").code, 2);  // no input
  const std::string db = quote((out / "h.sqlite").string());
  r = handlab("job run joint-angles --db " + db + " --session 1 --json");
  EXPECT_EQ(r.code, 2);  // a mistyped --db is not a new, empty database
  EXPECT_NE(r.err.find("no such database file"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out / "h.sqlite"));
  ASSERT_EQ(handlab("import " + quote(kLong) + " --db " + db).code, 0);
  r = handlab("job run joint-angles --db " + db + " --session 1,abc --json");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--session needs session ids separated by commas, got 'abc'"),
            std::string::npos)
      << r.err;
}

}  // namespace
}  // namespace handlab::server
