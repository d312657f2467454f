// The learning jobs (autoencoder, joint ranking, sensor reduction) and the report on the job
// tests' study (job_study.h), and what every type shares: queue_job and stored_outputs,
// parameters outside a type's schema, cancellation, progress, an unknown type.
#include "job_study.h"

namespace handlab::api::jobs_test {
namespace {

TEST_F(JobStudy, AutoencodersAreScoredPerParticipantOnTheTrialSplit) {
  const JobOutput out = run_checked("autoencoder", {{"k", {1, 2}}, {"epochs", 2}});
  const json& r = out.result;
  std::set<std::tuple<std::string, std::string, std::string, int>> seen;
  for (const json& row : r.at("results")) {
    seen.insert({row.at("participant").get<std::string>(),
                 row.at("representation").get<std::string>(),
                 row.at("architecture").get<std::string>(), row.at("k").get<int>()});
    EXPECT_EQ(row.at("epochs"), 2);
    for (const char* score : {"train_rmse_deg", "test_rmse_deg"}) {
      EXPECT_TRUE(std::isfinite(row.at(score).get<double>())) << row.dump();
      EXPECT_GE(row.at(score).get<double>(), 0.0) << row.dump();
    }
  }
  EXPECT_EQ(seen.size(), 16u);  // 2 participants × 2 representations × 2 architectures × 2 k
  EXPECT_EQ(r.at("results").size(), 16u);
  for (const std::string who : {"P01", "P02"})
    for (const std::string rep : {"quaternion", "expmap"})
      for (const std::string arch : {"linear", "deep"})
        for (const int k : {1, 2}) EXPECT_TRUE(seen.count({who, rep, arch, k})) << who << rep;
  EXPECT_EQ(r.at("split").at("kind"), "trial");
  EXPECT_EQ(r.at("split").at("test_trials"), 11);  // every participant's movement has 2
  int p01 = 0;
  for (const json& row : r.at("pca")) {
    if (row.at("participant") != "P01" || row.at("k") != 2) continue;
    ++p01;
    EXPECT_LT(row.at("train_rmse_deg").get<double>(), 1e-6);
    EXPECT_LT(row.at("test_rmse_deg").get<double>(), 1e-6);
  }
  EXPECT_EQ(p01, 1);
  EXPECT_EQ(r.at("figures"), (json{"rmse_vs_k"}));
}

// SPEC §6, §10: importances normalised, a joint's the sum of its three features', the ranking
// in their order; the split and the cross-validation as recorded.
TEST_F(JobStudy, JointRankingRanksTheJointsByTheirImportance) {
  const JobOutput out = run_checked("joint-ranking", {{"trees", 10}, {"seed", 3}, {"cv", 2}});
  const json& r = out.result;
  const double accuracy = r.at("accuracy");
  // Half of each held-out frame holds one of six distinct postures (×1.1 of the trained one):
  // at least those are told apart, whatever the forest does with the frames near the flat start.
  EXPECT_GE(accuracy, 0.45);
  EXPECT_LE(accuracy, 1.0);
  const auto fi = r.at("feature_importance").get<std::vector<double>>();
  ASSERT_EQ(fi.size(), 45u);
  double sum = 0;
  for (double v : fi) {
    EXPECT_GE(v, 0.0);
    sum += v;
  }
  EXPECT_NEAR(sum, 1.0, 1e-9);
  const json& joints = r.at("joint_importance");
  ASSERT_EQ(joints.size(), 15u);
  double joint_sum = 0;
  for (int j = 0; j < 15; ++j) {
    const double v = joints.at(kSpecJoints[j].name);
    EXPECT_NEAR(v, fi[3 * j] + fi[3 * j + 1] + fi[3 * j + 2], 1e-12) << kSpecJoints[j].name;
    joint_sum += v;
  }
  EXPECT_NEAR(joint_sum, 1.0, 1e-9);
  const json& ranking = r.at("ranking");
  ASSERT_EQ(ranking.size(), 15u);
  EXPECT_EQ(names_of(ranking).size(), 15u);
  for (std::size_t i = 1; i < ranking.size(); ++i)
    EXPECT_GE(joints.at(ranking[i - 1].get<std::string>()).get<double>(),
              joints.at(ranking[i].get<std::string>()).get<double>());
  EXPECT_EQ(r.at("split").at("kind"), "trial");
  EXPECT_EQ(r.at("split").at("test_rows"), 11 * kFrames);
  EXPECT_EQ(r.at("split").at("train_rows"), 11 * kFrames);
  const json& cv = r.at("cv");
  EXPECT_EQ(cv.at("folds"), 2);
  const auto folds = cv.at("fold_accuracy").get<std::vector<double>>();
  ASSERT_EQ(folds.size(), 2u);
  for (double a : folds) EXPECT_TRUE(a >= 0 && a <= 1) << a;
  const double mean = (folds[0] + folds[1]) / 2;
  EXPECT_NEAR(cv.at("accuracy_mean").get<double>(), mean, 1e-12);
  EXPECT_NEAR(cv.at("accuracy_sd").get<double>(), std::abs(folds[0] - folds[1]) / 2, 1e-12);
  EXPECT_EQ(r.at("figures"), (json{"joint_importance"}));
  EXPECT_EQ(kind_of(out, "joint_importance"), "bar");
}

// SPEC §6, §10: the paper's six joints need the eight stations SPEC §6 lists; the other nine are
// predicted; the test RMSE is eq. 6 over the cells of rmse_by_movement_joint.
TEST_F(JobStudy, SensorReductionPredictsTheOtherJointsFromTheLayoutsStations) {
  const json six{"T_IP", "I_MCP", "I_PIP", "M_MCP", "L_MCP", "L_PIP"};
  const JobOutput out =
      run_checked("sensor-reduction", {{"input_joints", six}, {"hidden", 4}, {"epochs", 3}});
  const json& r = out.result;
  EXPECT_EQ(r.at("stations"), (json{1, 3, 4, 5, 6, 8, 14, 15}));
  const std::set<std::string> inputs = names_of(six),
                              predicted = names_of(r.at("predicted_joints"));
  EXPECT_EQ(names_of(r.at("input_joints")), inputs);
  ASSERT_EQ(predicted.size(), 9u);
  for (const auto& j : kSpecJoints)
    EXPECT_NE(predicted.count(j.name), inputs.count(j.name)) << j.name;
  const double test_rmse = r.at("test_rmse_deg"), train_rmse = r.at("train_rmse_deg");
  EXPECT_TRUE(std::isfinite(test_rmse) && test_rmse >= 0);
  EXPECT_TRUE(std::isfinite(train_rmse) && train_rmse >= 0);
  EXPECT_LE(r.at("vaf_percent").get<double>(), 100.0);
  EXPECT_EQ(r.at("vaf_per_column_percent").size(), 27u);
  ASSERT_EQ(r.at("combinations").size(), 1u);
  EXPECT_EQ(r.at("combinations")[0].at("input_joints"), r.at("input_joints"));
  // Eq. 6 per cell, then over every test row: movements A*, G* have 2 held-out trials (one per
  // participant), the jig one (P02's).
  const json& cells = r.at("rmse_by_movement_joint");
  ASSERT_EQ(cells.size(), std::size(kMovements));
  double squares = 0, rows = 0;
  for (const auto& m : kMovements) {
    const json& row = cells.at(m.id);
    ASSERT_EQ(row.size(), 9u) << m.id;
    const double n = std::string(m.id) == "J1" ? kFrames : 2 * kFrames;
    for (const auto& [joint, value] : row.items()) {
      EXPECT_TRUE(predicted.count(joint)) << joint;
      squares += n * value.get<double>() * value.get<double>();
    }
    rows += n;
  }
  EXPECT_NEAR(std::sqrt(squares / (rows * 9)), test_rmse, 1e-9 * (1 + test_rmse));
  const std::set<std::string> figures = names_of(r.at("figures"));
  for (const char* f :
       {"rmse_by_combination", "rmse_by_movement_joint", "rmse_by_movement_joint_train"})
    EXPECT_TRUE(figures.count(f)) << f;
  EXPECT_EQ(kind_of(out, "rmse_by_combination"), "bar");
  EXPECT_EQ(kind_of(out, "rmse_by_movement_joint"), "heatmap");
}

// The search of the schema's description: the top joints with each candidate in turn, then
// every joint whose two stations the chosen layout has already (I_PIP: I_MCP's and I_DIP's).
TEST_F(JobStudy, SensorReductionSearchesTheRankingAndAddsJointsTheLayoutMeasuresAlready) {
  const json ranking{"I_MCP", "I_DIP", "M_PIP", "T_IP",  "R_MCP", "L_MCP", "I_PIP", "M_MCP",
                     "R_PIP", "L_PIP", "T_CMC", "T_MCP", "M_DIP", "R_DIP", "L_DIP"};
  const JobOutput out = run_checked(
      "sensor-reduction",
      {{"ranking", ranking}, {"top_joints", 2}, {"candidates", 2}, {"hidden", 3}, {"epochs", 2}});
  const json& c = out.result.at("combinations");
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c[0].at("input_joints"), (json{"I_MCP", "I_DIP", "M_PIP"}));
  EXPECT_EQ(c[1].at("input_joints"), (json{"I_MCP", "I_DIP", "T_IP"}));
  EXPECT_TRUE(c[2].value("shared", false));
  // The better of the two, then every joint within its stations (SPEC §1's parent and child).
  const json& best = c[1].at("test_rmse_deg") < c[0].at("test_rmse_deg") ? c[1] : c[0];
  std::set<std::string> expected = names_of(best.at("input_joints"));
  std::set<int> layout;
  for (const auto& j : kSpecJoints)
    if (expected.count(j.name)) layout.insert({j.parent, j.child});
  for (const auto& j : kSpecJoints)
    if (layout.count(j.parent) && layout.count(j.child)) expected.insert(j.name);
  EXPECT_TRUE(expected.count("I_PIP"));
  EXPECT_EQ(names_of(c[2].at("input_joints")), expected);
  EXPECT_EQ(out.result.at("input_joints"), c[2].at("input_joints"));
  EXPECT_EQ(out.result.at("stations"), json(std::vector<int>(layout.begin(), layout.end())));
}

// A report of three analyses: its two documents, Table 1 from the jig, the figures the analyses
// draw (Figs. 9–12) and not the others', and where each analysis came from.
TEST_F(JobStudy, AReportHoldsItsAnalysesDocumentsAndFigures) {
  const json analyses{
      {"joint-angles", {{"filter_hz", nullptr}}},
      {"validation",
       {{"fixtures", {{{"movement", "J1"}, {"set_deg", {{"T_CMC_rotation", -18}}}}}}}},
      {"pca", {{"groups", {"combined"}}, {"max_k", 3}, {"eigenpostures", 1}}}};
  const JobOutput out = run_checked("report", {{"title", "A small study"}, {"analyses", analyses}});
  const json& r = out.result;
  EXPECT_EQ(r.at("documents"), (json{"report.html", "report.pdf"}));
  ASSERT_EQ(out.documents.size(), 2u);
  EXPECT_EQ(out.documents[0].name, "report.html");
  const std::string& html = out.documents[0].content;
  EXPECT_NE(html.find("<h1>A small study</h1>"), std::string::npos);
  EXPECT_NE(html.find("2 participants, 6 movements, 22 trials, 2200 frames"), std::string::npos);
  EXPECT_NE(html.find("<td>T_CMC_rotation</td>"), std::string::npos);  // Table 1's rows
  EXPECT_EQ(out.documents[1].name, "report.pdf");
  EXPECT_EQ(out.documents[1].media_type, "application/pdf");
  EXPECT_EQ(out.documents[1].content.substr(0, 5), "%PDF-");
  std::set<int> drawn;
  for (const json& f : r.at("figures_drawn")) drawn.insert(f.at("figure").get<int>());
  EXPECT_EQ(drawn, (std::set<int>{9, 10, 11, 12}));
  ASSERT_EQ(r.at("analyses").size(), 3u);
  for (const json& a : r.at("analyses")) EXPECT_EQ(a.at("source"), "run by the report") << a;
  EXPECT_EQ(r.at("warnings"), json::array());
  EXPECT_GE(r.at("pages").get<int>(), 9);  // the text, then a page per panel: Fig. 9's five, 10-12

  // An analysis's parameters outside its schema: refused where they are in the report's.
  try {
    run_job("report", {{"analyses", {{"pca", {{"max_k", 0}}}}}}, input());
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "/analyses/pca/max_k");
  }
}

// queue_job stores the request as a worker reads it; once run, its stored result (with its
// figures) answers the identical request on the same samples through stored_outputs, which a
// report reads instead of running the analysis again.
TEST_F(JobStudy, AQueuedJobsStoredResultAnswersAReportsAnalysis) {
  const json pca{{"groups", {"combined"}}, {"max_k", 3}, {"eigenpostures", 1}};
  const json inputs{{"sessions", sessions}};
  storage::Id id = 0;
  {
    storage::Transaction tx(db);
    id = queue_job(db, "pca", pca, sessions, 60.0, "analyst", "from the test");
    tx.commit();
  }
  const auto queued = storage::find_job(db, id);
  ASSERT_TRUE(queued);
  EXPECT_EQ(queued->type, "pca");
  EXPECT_EQ(queued->status, storage::JobStatus::queued);
  EXPECT_EQ(json::parse(queued->params), pca);
  EXPECT_EQ(json::parse(queued->inputs), inputs);
  EXPECT_EQ(queued->request_key, job_request_key("pca", pca, inputs));
  EXPECT_EQ(queued->time_limit_s, 60.0);
  EXPECT_EQ(queued->created_by, "analyst");
  const auto audit = storage::list_audit(db, {});
  EXPECT_TRUE(std::any_of(audit.begin(), audit.end(), [&](const storage::AuditEntry& a) {
    return a.action == "create" && a.entity == "job" && a.entity_id == id &&
           a.detail == "from the test";
  }));
  EXPECT_NE(job_request_key("pca", json{{"max_k", 4}}, inputs), queued->request_key);

  // A worker's run (as server/jobs does it), stored with its figures; its scree replaced by a
  // marked drawing, to tell a stored figure from one drawn again.
  auto claimed = storage::claim_job(db);
  ASSERT_TRUE(claimed);
  ASSERT_EQ(claimed->id, id);
  const JobInput in = input();
  const std::string hash = job_provenance(in).at("samples_sha256");
  const JobOutput out = run_job("pca", json::parse(claimed->params), in);
  claimed->status = storage::JobStatus::succeeded;
  claimed->result = out.result.dump();
  claimed->samples_sha256 = hash;
  const std::string marked =
      "<svg xmlns=\"http://www.w3.org/2000/svg\" data-stored=\"yes\" width=\"10\" "
      "height=\"10\"></svg>";
  {
    storage::Transaction tx(db);
    ASSERT_TRUE(storage::finish_job(db, *claimed));
    for (const auto& f : out.figures)
      storage::put_job_figure(db, id, f.name, f.name == "scree" ? marked : figures::to_svg(f),
                              figures::to_json(f).dump());
    tx.commit();
  }
  const auto prior = stored_outputs(db, sessions, hash);
  const auto found = prior("pca", pca);
  ASSERT_TRUE(found);
  EXPECT_EQ(found->result, out.result);
  EXPECT_EQ(found->figures.size(), out.figures.size());
  EXPECT_FALSE(prior("pca", json{{"max_k", 4}}));  // another request
  EXPECT_FALSE(prior("joint-angles", pca));
  EXPECT_FALSE(stored_outputs(db, sessions, std::string(64, '0'))("pca", pca));  // other samples
  EXPECT_FALSE(stored_outputs(db, {sessions[0]}, hash)("pca", pca));             // other inputs

  JobInput with_prior = in;
  with_prior.prior = prior;
  const JobOutput report = run_job("report", {{"analyses", {{"pca", pca}}}}, with_prior);
  ASSERT_EQ(report.result.at("analyses").size(), 1u);
  EXPECT_EQ(report.result.at("analyses")[0].at("source"), "stored result");
  EXPECT_NE(report.documents.at(0).content.find("data-stored=\"yes\""), std::string::npos);
  const JobOutput again = run_job("report", {{"analyses", {{"pca", pca}}}}, in);  // no prior
  EXPECT_EQ(again.result.at("analyses")[0].at("source"), "run by the report");
  EXPECT_EQ(again.documents.at(0).content.find("data-stored"), std::string::npos);
}

// SPEC §10 and the schemas: for every type, a value outside its schema is refused before any
// work, naming its JSON pointer; so is a key the schema does not have.
TEST_F(JobStudy, ParametersOutsideTheSchemaAreRefusedNamingThePointer) {
  const JobInput in = input();
  for (const std::string& type : job_types()) {
    json bad = small_params(type);
    std::string pointer = "/filter_hz";
    if (type == "report")
      bad["title"] = std::string(201, 'x'), pointer = "/title";
    else
      bad["filter_hz"] = -1;
    try {
      run_job(type, bad, in);
      ADD_FAILURE() << type << ": no error";
    } catch (const InputError& e) {
      EXPECT_EQ(e.field(), pointer) << type << ": " << e.what();
      EXPECT_EQ(e.source(), "params") << type;
    }
    EXPECT_THROW(validate_job_params(type, bad), InputError) << type;
    json unknown = small_params(type);
    unknown["tempo"] = 1;
    try {
      run_job(type, unknown, in);
      ADD_FAILURE() << type << ": no error";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("tempo"), std::string::npos) << type << ": " << e.what();
    }
    EXPECT_NO_THROW(validate_job_params(type, small_params(type))) << type;
  }
}

// Every type stops when asked: cancelled from the start, or once it has reported progress.
TEST_F(JobStudy, EveryTypeStopsWithJobCancelledWhenCancelled) {
  const JobInput in = input();
  for (const std::string& type : job_types()) {
    JobControl now;
    now.cancelled = [] { return true; };
    EXPECT_THROW(run_job(type, small_params(type), in, now), JobCancelled) << type;
    bool reported = false;
    JobControl later;
    later.progress = [&](double, const std::string&) { reported = true; };
    later.cancelled = [&] { return reported; };
    EXPECT_THROW(run_job(type, small_params(type), in, later), JobCancelled) << type;
    EXPECT_TRUE(reported) << type;
  }
}

TEST_F(JobStudy, AnUnknownTypeIsNotFoundAndNoTrialsIsBadInput) {
  EXPECT_THROW(run_job("magic", json::object(), input()), NotFound);
  EXPECT_THROW(validate_job_params("magic", json::object()), NotFound);
  EXPECT_THROW(job_params("magic", json::object()), NotFound);
  JobInput none;
  none.source = "nothing";
  EXPECT_THROW(run_job("joint-angles", json::object(), none), InputError);
}

}  // namespace
}  // namespace handlab::api::jobs_test
