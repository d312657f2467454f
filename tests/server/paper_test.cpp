// Issue 17 from the command line: determinism across thread counts, cross-validation, the
// paper's presets and their report.
#include <gtest/gtest.h>
#include <handlab/api/io/gzip.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>
#include <vector>

#include "cli_run.h"
#include "test_data.h"

namespace handlab::server {
namespace {

namespace fs = std::filesystem;

// Issue 17 item 5: a job's result is the same bytes on one thread or two; only provenance's
// times and thread count differ. With item 3's cross-validation: RMSE and VAF per fold.
TEST(CliJob, SensorReductionGivesTheSameBytesOnOneThreadOrTwo) {
  const nlohmann::json params{
      {"input_joints", {"T_IP", "I_MCP", "I_PIP", "M_MCP", "L_MCP", "L_PIP"}},
      {"epochs", 20},
      {"cv", 2}};
  const auto run = [&](int threads) {
    const CliRun r =
        reference_job("sensor-reduction", params, "--json --threads " + std::to_string(threads));
    EXPECT_EQ(r.code, 0) << r.err;
    auto result = nlohmann::json::parse(r.out);
    EXPECT_EQ(result.at("provenance").at("threads"), threads);
    EXPECT_EQ(result.at("provenance").at("seeds"), (nlohmann::json{{"/params/seed", 0}}));
    for (const char* varies : {"threads", "started_at", "seconds"})
      result["provenance"].erase(varies);
    return result.dump();
  };
  const std::string one = run(1);
  const auto cv = nlohmann::json::parse(one).at("cv");
  EXPECT_EQ(cv.at("folds"), 2);
  for (const char* name : {"rmse_deg", "vaf_percent"}) {
    const auto folds = cv.at(std::string("fold_") + name).get<std::vector<double>>();
    ASSERT_EQ(folds.size(), 2u) << name;
    EXPECT_NEAR(cv.at(std::string(name) + "_mean").get<double>(), (folds[0] + folds[1]) / 2, 1e-12);
    EXPECT_NEAR(cv.at(std::string(name) + "_sd").get<double>(), std::abs(folds[0] - folds[1]) / 2,
                1e-12);
  }
  EXPECT_GT(cv.at("fold_vaf_percent")[0].get<double>(), 50.0);
  EXPECT_EQ(one, run(2));
  EXPECT_EQ(handlab("job run sensor-reduction --csv x.csv --json --threads 0").code, 2);
}

// Issue 17 item 3: "cv": K gives K fold accuracies beside the held-out split's, their mean and
// numpy's standard deviation; on whole trials they are near the held-out trials' accuracy.
TEST(CliJob, JointRankingCrossValidatesInKFolds) {
  for (const char* split : {"trial", "random"}) {
    const CliRun r =
        reference_job("joint-ranking", {{"cv", 3}, {"trees", 20}, {"split", split}}, "--json");
    ASSERT_EQ(r.code, 0) << r.err;
    const auto result = nlohmann::json::parse(r.out);
    const auto& cv = result.at("cv");
    EXPECT_EQ(cv.at("folds"), 3);
    const auto acc = cv.at("fold_accuracy").get<std::vector<double>>();
    ASSERT_EQ(acc.size(), 3u);
    const double mean = (acc[0] + acc[1] + acc[2]) / 3;
    EXPECT_NEAR(cv.at("accuracy_mean").get<double>(), mean, 1e-15);
    double sq = 0;
    for (const double a : acc) sq += (a - mean) * (a - mean);
    EXPECT_NEAR(cv.at("accuracy_sd").get<double>(), std::sqrt(sq / 3), 1e-15);
    for (const double a : acc) {
      EXPECT_GT(a, 0.5) << split;  // 36 movements: chance is 3 %
      EXPECT_LE(a, 1.0) << split;
    }
    if (std::string(split) == "trial")  // whole trials held out, as the held-out split does
      EXPECT_NEAR(mean, result.at("accuracy").get<double>(), 0.1);
    else  // neighbouring frames on both sides: near perfect, as the paper's
      EXPECT_GT(mean, 0.95);
  }
  const CliRun bad = reference_job("joint-ranking", {{"cv", 1}}, "--json");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("/cv"), std::string::npos) << bad.err;
}

// A small study for the presets: the reference study's first 12 movements at 25 Hz (every
// fourth frame): 2 participants × 12 movements × 3 trials × 50 frames, as a wide CSV.
void write_small_study(const fs::path& file) {
  const std::string all =
      api::io::read_gzip_file(test::data_path("reference-2p/reference-2p.wide.csv.gz").string());
  std::istringstream in(all);
  std::string out, line;
  std::getline(in, line);
  out += line + "\n";
  std::set<std::string> movements;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::istringstream cells(line);
    for (std::string c; f.size() < 5 && std::getline(cells, c, ',');) f.push_back(c);
    if (movements.size() < 12) movements.insert(f[1]);
    const int frame = std::stoi(f[3]);
    if (!movements.count(f[1]) || frame % 4 != 0) continue;
    std::string rest;
    std::getline(cells, rest);
    out += f[0] + "," + f[1] + "," + f[2] + "," + std::to_string(frame / 4) + "," + f[4] + "," +
           rest + "\n";
  }
  test::write_file(file, out);
}

// Issue 17's "done when": `handlab pipeline run shenoy2022` on stored sessions runs the paper's
// steps with its settings and writes report.html and report.pdf naming Figs. 9–17, the report
// reading the steps' stored results; a second run skips every step.
TEST(CliPipeline, TheShenoy2022PresetWritesTheReport) {
  test::TempDir dir;
  write_small_study(dir / "study.csv");
  const std::string db = quote((dir / "h.sqlite").string());
  ASSERT_EQ(
      handlab("import " + quote((dir / "study.csv").string()) + " --db " + db + " --rate 25").code,
      0);
  const std::string run = "pipeline run shenoy2022 --db " + db + " --session 1,2 --out " +
                          quote((dir / "out").string());
  const CliRun r = handlab(run);
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* step :
       {"angles (joint-angles)", "pca (pca)", "autoencoder (autoencoder)",
        "ranking (joint-ranking)", "reduction (sensor-reduction)", "report (report)"})
    EXPECT_NE(r.out.find(std::string("step ") + step + ": ran as job"), std::string::npos)
        << step << "\n"
        << r.out;
  EXPECT_LT(r.out.find("reduction (sensor-reduction)"), r.out.find("report (report)"));

  const std::string html = test::read_file(dir / "out" / "report.html");
  for (int fig = 9; fig <= 17; ++fig)
    EXPECT_NE(html.find("<b>Fig. " + std::to_string(fig) + ". "), std::string::npos) << fig;
  EXPECT_NE(html.find("Table 1 needs jig (validation) trials"), std::string::npos);
  EXPECT_NE(html.find("The paper reports 5.1° for its layout"), std::string::npos);
  {  // eq. 6's reading: √J × the RMSE over J predicted joints, and half that
    const auto reduction =
        nlohmann::json::parse(test::read_file(dir / "out" / "reduction" / "result.json"));
    const double rmse = reduction.at("test_rmse_deg");
    const double j = static_cast<double>(reduction.at("predicted_joints").size());
    std::ostringstream eq6;
    eq6.setf(std::ios::fixed);
    eq6.precision(2);
    eq6 << "read as eq. 6 it is " << std::sqrt(j) * rmse << "°, and with eq. 4's half angles "
        << std::sqrt(j) * rmse / 2 << "°";
    EXPECT_NE(html.find(eq6.str()), std::string::npos) << eq6.str();
  }
  EXPECT_EQ(html.find("<script"), std::string::npos);  // self-contained, nothing to run
  const std::string pdf = test::read_file(dir / "out" / "report.pdf");
  EXPECT_EQ(pdf.substr(0, 5), "%PDF-");
  EXPECT_EQ(test::read_file(dir / "out" / "report" / "report.pdf"), pdf);

  const auto ranking =
      nlohmann::json::parse(test::read_file(dir / "out" / "ranking" / "result.json"));
  EXPECT_EQ(ranking.at("cv").at("folds"), 10);  // the paper's settings
  EXPECT_EQ(ranking.at("cv").at("fold_accuracy").size(), 10u);
  EXPECT_EQ(ranking.at("forest").at("splits"), "exact");
  EXPECT_EQ(ranking.at("split").at("kind"), "random");
  const auto report =
      nlohmann::json::parse(test::read_file(dir / "out" / "report" / "result.json"));
  EXPECT_EQ(report.at("figures_drawn").size(), 9u);
  int pages = 0;
  std::map<int, int> panels;
  for (const auto& f : report.at("figures_drawn")) {
    pages += f.at("panels").get<int>();
    panels[f.at("figure").get<int>()] = f.at("panels").get<int>();
  }
  EXPECT_EQ(panels[10], 1);          // pooled, as the paper
  EXPECT_EQ(panels[12], 4 + 2 * 4);  // 4 eigenpostures pooled and of each of 2 participants
  EXPECT_EQ(panels[15], 4);          // training and test VAF, per activation and learning rate
  EXPECT_EQ(panels[17], 2);          // on the test and on the training rows
  for (const char* title : {"all participants pooled (outliers not drawn)", "PC 1 of P01",
                            "Training VAF of the network", "Training RMSE per movement"})
    EXPECT_NE(html.find(title), std::string::npos) << title;
  EXPECT_GT(report.at("pages").get<int>(), pages);  // a page per panel, after the text
  for (const auto& a : report.at("analyses"))       // the steps' stored results, not run again
    EXPECT_EQ(a.at("source"), "stored result") << a.at("analysis");

  const CliRun again = handlab(run);
  EXPECT_EQ(again.code, 0) << again.err;
  EXPECT_NE(again.out.find("step report (report): unchanged since job"), std::string::npos)
      << again.out;
  const CliRun unknown = handlab("pipeline run no-such-preset --db " + db + " --session 1");
  EXPECT_EQ(unknown.code, 2);
  EXPECT_NE(unknown.err.find("(stored: shenoy2022, shenoy2022-grouped)"), std::string::npos)
      << unknown.err;
  // A mistyped --db is not a new empty database; --session and --participant are one or other.
  const fs::path typo = dir / "h.sqlite3";
  const CliRun missing =
      handlab("pipeline run shenoy2022 --db " + quote(typo.string()) + " --session 1");
  EXPECT_EQ(missing.code, 2);
  EXPECT_NE(missing.err.find("no such database file"), std::string::npos) << missing.err;
  EXPECT_FALSE(fs::exists(typo));
  const CliRun both =
      handlab("pipeline run shenoy2022 --db " + db + " --session 1 --participant P01");
  EXPECT_EQ(both.code, 2);
  EXPECT_NE(both.err.find("not both"), std::string::npos) << both.err;
}

}  // namespace
}  // namespace handlab::server
