// Analysis jobs through the REST API: validation, results equal to the reference, answers from
// the stored result, cancellation, progress events, and a server killed in the middle of a job.
#include <gtest/gtest.h>
#include <handlab/api/import.h>
#include <handlab/api/io/gzip.h>
#include <handlab/api/jobs.h>

#include <algorithm>
#include <set>
#include <sstream>
#include <thread>

#include "child_process.h"
#include "rest_fixture.h"

namespace handlab::server {
namespace {

class Jobs : public Rest {
 protected:
  // A finished job (polled).
  json finished(int id) {
    json j;
    for (int i = 0; i < 3000; ++i) {
      j = body(get("/api/v1/jobs/" + std::to_string(id)));
      const std::string s = j.at("status");
      if (s == "succeeded" || s == "failed" || s == "cancelled") break;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return j;
  }
  int submit(const json& request) {
    const auto r = post("/api/v1/jobs", request.dump(), "analyst");
    EXPECT_EQ(r->status, 202) << r->body;
    return body(r).at("id");
  }
};

TEST_F(Jobs, RequestsAreCheckedAndSayWhere) {
  import_fixture();
  const json types = body(get("/api/v1/job-types")).at("items");
  ASSERT_EQ(types.size(), api::job_types().size());
  for (const auto& t : types)  // every type's parameter schema is served
    EXPECT_EQ(get("/api/v1/schemas/" + t.at("params_schema").get<std::string>())->status, 200)
        << t.dump();
  auto r = post("/api/v1/jobs", R"({"type": "pca", "sessions": [1], "params": {"max_k": 0}})",
                "analyst");
  EXPECT_EQ(r->status, 422);
  EXPECT_EQ(body(r).at("pointer"), "/params/max_k");
  // The parameters' causes keep their place in the request; one about the parameters as a
  // whole points at them, not below them.
  r = post("/api/v1/jobs",
           R"({"type": "pca", "sessions": [1], "params": {"max_k": 0, "tempo": 1}})", "analyst");
  std::set<std::string> where;
  const json causes = body(r).at("errors");
  for (const json& e : causes) where.insert(e.at("pointer").get<std::string>());
  EXPECT_EQ(where, (std::set<std::string>{"/params/max_k", "/params"})) << r->body;
  r = post("/api/v1/jobs", R"({"type": "pca", "sessions": [1, 99]})", "analyst");
  EXPECT_EQ(r->status, 422);
  EXPECT_EQ(body(r).at("pointer"), "/sessions/1");
  r = post("/api/v1/jobs", R"({"type": "magic", "sessions": [1]})", "analyst");
  EXPECT_EQ(body(r).at("pointer"), "/type");
  EXPECT_EQ(post("/api/v1/jobs", R"({"type": "pca"})", "analyst")->status, 422);  // no input
  EXPECT_EQ(post("/api/v1/jobs", R"({"type": "pca", "sessions": [1]})", "viewer")->status, 403);
  EXPECT_TRUE(body(get("/api/v1/jobs")).at("items").empty());  // nothing was queued
}

TEST_F(Jobs, APcaJobGivesTheReferenceAndAnIdenticalRequestTheStoredResult) {
  import_fixture();
  const auto oracle = test::load_json("vectors/pipeline_small/oracle_steps.json");
  const json request{
      {"type", "pca"}, {"participants", {"P01"}}, {"params", {{"groups", {"combined"}}}}};
  const int id = submit(request);
  const json done = finished(id);
  ASSERT_EQ(done.at("status"), "succeeded") << done.dump();
  EXPECT_EQ(done.at("progress"), 1.0);
  const json& result = done.at("result");
  EXPECT_EQ(result.at("params").at("max_k"), 6);
  const auto evr = result.at("results")[0].at("explained_variance_ratio");
  const auto ref =
      oracle.at("pca_per_participant").at("0").at("pca").at("explained_variance_ratio");
  for (std::size_t i = 0; i < 45; ++i)
    EXPECT_NEAR(evr[i].get<double>(), ref[i].get<double>(), 1e-6);
  const json& provenance = result.at("provenance");
  EXPECT_EQ(provenance.at("job_id"), id);
  EXPECT_EQ(provenance.at("inputs").size(), 2u);  // P01's two trials, by trial id
  EXPECT_TRUE(provenance.at("inputs")[0].contains("trial_id"));
  EXPECT_FALSE(provenance.at("started_at").is_null());
  // Two movements of 40 frames each: fewer frames than PCA of 45 features assumes (issue 15
  // item 8), said in the result; the movements and trials are enough.
  ASSERT_EQ(result.at("warnings").size(), 1u) << result.at("warnings");
  EXPECT_EQ(result.at("warnings")[0].get<std::string>().rfind("frames: 80 where 450 or more", 0),
            0u)
      << result.at("warnings");

  const json again = finished(submit(request));
  ASSERT_EQ(again.at("status"), "succeeded");
  EXPECT_EQ(again.at("result").at("provenance").at("cached_from_job"), id);
  EXPECT_EQ(again.at("result").at("results"), result.at("results"));

  // Its figures, drawn on the server.
  EXPECT_EQ(done.at("figures"), (json{"eigenposture_1", "eigenposture_2", "eigenposture_3",
                                      "eigenposture_4", "rmse_vs_k", "scree"}));
  const std::string figure = "/api/v1/jobs/" + std::to_string(id) + "/figures/scree";
  const auto svg = get(figure + ".svg", "viewer");
  EXPECT_EQ(svg->status, 200);
  EXPECT_EQ(svg->get_header_value("Content-Type"), "image/svg+xml");
  EXPECT_NE(svg->body.find("data-label=\"combined\""), std::string::npos);
  EXPECT_EQ(get(figure + ".png")->body.substr(1, 3), "PNG");
  EXPECT_EQ(body(get(figure + ".json")).at("series").size(), 1u);
  EXPECT_EQ(get(figure + ".gif")->status, 404);
  EXPECT_EQ(get("/api/v1/jobs/" + std::to_string(id) + "/figures/nothing.svg")->status, 404);
  // Its numbers as tables: the explained variance of every component, the RMSE per k.
  EXPECT_EQ(done.at("tables"), (json{"explained_variance", "reconstruction_rmse"}));
  const auto table = get("/api/v1/jobs/" + std::to_string(id) + "/tables/explained_variance.csv");
  ASSERT_EQ(table->status, 200);
  std::istringstream rows(table->body);
  std::string line;
  std::getline(rows, line);
  EXPECT_EQ(line, "participant,group,component,eigenvalue,explained_variance_ratio,cumulative");
  std::size_t i = 0;
  double cumulative = 0;
  for (; std::getline(rows, line); ++i) {
    ASSERT_LT(i, 45u);
    const std::string ratio = line.substr(0, line.rfind(','));
    cumulative += ref[i].get<double>();
    EXPECT_NEAR(std::stod(ratio.substr(ratio.rfind(',') + 1)), ref[i].get<double>(), 1e-6) << line;
    EXPECT_NEAR(std::stod(line.substr(line.rfind(',') + 1)), cumulative, 1e-6) << line;
    EXPECT_EQ(line.rfind("P01,combined," + std::to_string(i + 1) + ",", 0), 0u) << line;
  }
  EXPECT_EQ(i, 45u);  // one row per component
  const auto errors = get("/api/v1/jobs/" + std::to_string(id) + "/tables/reconstruction_rmse.csv");
  EXPECT_NE(errors->body.find("\nP01,combined,6,"), std::string::npos) << errors->body;

  // The progress stream of an ended job: its last state, then the end.
  const auto events = get("/api/v1/jobs/" + std::to_string(id) + "/events");
  EXPECT_NE(events->body.find("event: end\ndata: {\"message\":\"done\""), std::string::npos)
      << events->body;
  EXPECT_EQ(post("/api/v1/jobs/" + std::to_string(id) + "/cancel", "", "analyst")->status, 409);
  EXPECT_EQ(body(get("/api/v1/jobs?status=succeeded")).at("items").size(), 2u);
}

TEST_F(Jobs, APipelineQueuesItsStepsInOrderAndUnchangedStepsComeFromStore) {
  import_fixture();
  const json run{{"participants", {"P01"}},
                 {"pipeline",
                  {{"name", "paper"},
                   {"version", 1},
                   {"steps",
                    {{{"id", "pca"}, {"job", "pca"}, {"after", {"angles"}}},
                     {{"id", "angles"}, {"job", "joint-angles"}}}}}}};
  const auto first = post("/api/v1/pipeline-runs", run.dump(), "analyst");
  ASSERT_EQ(first->status, 202) << first->body;
  const json jobs = body(first).at("jobs");
  ASSERT_EQ(jobs.size(), 2u);
  EXPECT_EQ(jobs[0].at("step"), "angles");  // the prerequisite first
  for (const auto& j : jobs) EXPECT_EQ(finished(j.at("job_id")).at("status"), "succeeded");
  const json again = body(post("/api/v1/pipeline-runs", run.dump(), "analyst")).at("jobs");
  for (std::size_t i = 0; i < again.size(); ++i)
    EXPECT_EQ(finished(again[i].at("job_id")).at("result").at("provenance").at("cached_from_job"),
              jobs[i].at("job_id"));

  json cycle = run;
  cycle["pipeline"]["steps"][1]["after"] = {"pca"};
  const auto bad = post("/api/v1/pipeline-runs", cycle.dump(), "analyst");
  EXPECT_EQ(bad->status, 422);
  EXPECT_EQ(body(bad).at("pointer").get<std::string>().rfind("/pipeline/steps/", 0), 0u)
      << bad->body;
}

TEST_F(Jobs, TablesAreServedAsCsv) {
  import_fixture();
  const int id = submit(
      {{"type", "validation"},
       {"sessions", {1}},
       {"params", {{"fixtures", {{{"movement", "P1"}, {"set_deg", {{"I_MCP_flexion", 0}}}}}}}}});
  const json j = finished(id);
  ASSERT_EQ(j.at("status"), "succeeded") << j.dump();
  EXPECT_EQ(j.at("tables"), (json{"validation"}));
  EXPECT_EQ(j.at("result").at("warnings"), json::array());  // validation assumes nothing more
  const auto csv = get("/api/v1/jobs/" + std::to_string(id) + "/tables/validation.csv", "viewer");
  EXPECT_EQ(csv->status, 200);
  EXPECT_EQ(csv->get_header_value("Content-Type"), "text/csv");
  EXPECT_EQ(csv->body.rfind("participant,movement,trial,dof,set_deg,measured_deg,error_deg\n", 0),
            0u);
  EXPECT_EQ(get("/api/v1/jobs/" + std::to_string(id) + "/tables/other.csv")->status, 404);
}

// A report queued over REST: stored with its job, its documents served by name.
TEST_F(Jobs, AReportsDocumentsAreServedWithTheJob) {
  import_fixture();
  const int id = submit(
      {{"type", "report"},
       {"sessions", {1}},
       {"params", {{"title", "Two trials"}, {"analyses", {{"joint-angles", json::object()}}}}}});
  const json j = finished(id);
  ASSERT_EQ(j.at("status"), "succeeded") << j.dump();
  EXPECT_EQ(j.at("documents"), (json{"report.html", "report.pdf"}));
  const std::string base = "/api/v1/jobs/" + std::to_string(id) + "/documents/";
  const auto html = get(base + "report.html", "viewer");
  ASSERT_EQ(html->status, 200);
  EXPECT_EQ(html->get_header_value("Content-Type"), "text/html; charset=utf-8");
  EXPECT_EQ(html->get_header_value("Content-Security-Policy").rfind("default-src 'none'", 0), 0u);
  EXPECT_NE(html->body.find("<h1>Two trials</h1>"), std::string::npos);
  EXPECT_NE(html->body.find("<b>Fig. 9. "), std::string::npos);  // joint angles: Figs. 9, 10
  EXPECT_NE(html->body.find("Fig. 11. Explained variance"), std::string::npos);  // not drawn
  const auto pdf = get(base + "report.pdf", "viewer");
  ASSERT_EQ(pdf->status, 200);
  EXPECT_EQ(pdf->get_header_value("Content-Type"), "application/pdf");
  EXPECT_EQ(pdf->body.substr(0, 5), "%PDF-");
  EXPECT_EQ(get(base + "other.html", "viewer")->status, 404);
  EXPECT_EQ(get("/api/v1/jobs/999/documents/report.html", "viewer")->status, 404);
}

TEST_F(Jobs, AJobOnBadDataFailsWithTheReason) {
  import_fixture();
  // Valid parameters the data cannot take: a 60 Hz low-pass of 100 Hz samples.
  const int id = submit({{"type", "pca"}, {"sessions", {1}}, {"params", {{"filter_hz", 60}}}});
  const json j = finished(id);
  EXPECT_EQ(j.at("status"), "failed");
  EXPECT_NE(j.at("error").get<std::string>().find("Nyquist"), std::string::npos) << j.dump();
}

TEST_F(Jobs, RunningJobsStopWhenCancelledOrOutOfTime) {
  {
    storage::Database db = storage::Database::open(db_path);
    std::istringstream text(
        api::io::read_gzip_file(test::data_path("reference-2p/reference-2p.wide.csv.gz").string()));
    api::import_recording(db, text, "reference-2p", {});
  }
  const json request{
      {"type", "pca"}, {"participants", {"P01", "P02"}}, {"params", {{"by", "both"}}}};
  const int id = submit(request);
  const std::string url = "/api/v1/jobs/" + std::to_string(id);
  for (int i = 0; i < 2000 && body(get(url)).at("status") != "running"; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  ASSERT_EQ(post(url + "/cancel", "", "analyst")->status, 200);
  const json cancelled = finished(id);
  EXPECT_EQ(cancelled.at("status"), "cancelled");
  EXPECT_TRUE(cancelled.at("result").is_null());

  json limited = request;
  limited["time_limit_s"] = 0.05;
  const json out_of_time = finished(submit(limited));
  EXPECT_EQ(out_of_time.at("status"), "failed");
  EXPECT_NE(out_of_time.at("error").get<std::string>().find("time limit"), std::string::npos);
}

using test::port_of;

// A pca job of P01 and P02 by both groupings: its combined results are the reference's.
void expect_reference_pca(const nlohmann::json& job) {
  const auto oracle = test::load_json("reference-2p/reference-2p.oracle.json");
  for (const auto& res : job.at("result").at("results")) {
    if (res.at("group") != "combined") continue;
    const std::string who = res.at("participant");
    const auto& ref = who == "all" ? oracle.at("pca_pooled").at("pca")
                                   : oracle.at("pca_per_participant")
                                         .at(std::to_string(std::stoi(who.substr(1)) - 1))
                                         .at("pca");
    for (std::size_t k = 0; k < 6; ++k)
      EXPECT_NEAR(res.at("reconstruction_rmse_deg")[k].get<double>(),
                  ref.at("reconstruction")[k].at("rmse_deg").get<double>(), 1e-6)
          << who;
  }
}

constexpr const char* kAnalystToken = "test-token-for-the-analyst-role-0123456789";

// The reference study (P01, P02) imported into `db` with `handlab import`, and kAnalystToken.
void import_reference_study(const std::string& db) {
  {
    storage::Database d = storage::Database::open(db);
    api::create_token(d, "analyst-bot", api::Role::analyst, kAnalystToken, "test");
  }
  test::ChildProcess import(
      {"import", test::data_path("reference-2p/reference-2p.wide.csv.gz").string(), "--db", db});
  ASSERT_EQ(import.first_line().rfind("imported 216 trials", 0), 0u) << import.first_line();
  ASSERT_EQ(import.stop(0), 0);
}

// The issue's "done when": the same job through the API survives a server restart mid-run.
TEST(JobsRestart, AJobRunningWhenTheServerIsKilledRunsAgainAfterTheRestart) {
  test::TempDir dir;
  const std::string db = test::shared_database(dir / "h.sqlite");
  ASSERT_NO_FATAL_FAILURE(import_reference_study(db));
  const httplib::Headers auth{{"Authorization", "Bearer " + std::string(kAnalystToken)}};
  auto server = std::make_unique<test::ChildProcess>(
      std::vector<std::string>{"serve", "--db", db, "--port", "0"});
  httplib::Client client("127.0.0.1", port_of(server->first_line()));
  const auto r = client.Post("/api/v1/jobs", auth,
                             R"({"type": "pca", "participants": ["P01", "P02"],
                                 "params": {"by": "both"}})",
                             "application/json");
  ASSERT_EQ(r->status, 202) << r->body;
  const int id = nlohmann::json::parse(r->body).at("id");
  const std::string url = "/api/v1/jobs/" + std::to_string(id);
  std::string status;
  for (int i = 0; i < 2000 && status != "running"; ++i) {
    status = nlohmann::json::parse(client.Get(url, auth)->body).at("status");
    if (status != "running") std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ASSERT_EQ(status, "running");
  server->stop(SIGKILL);  // mid-run

  server = std::make_unique<test::ChildProcess>(
      std::vector<std::string>{"serve", "--db", db, "--port", "0"});
  httplib::Client again("127.0.0.1", port_of(server->first_line()));
  nlohmann::json job;
  for (int i = 0; i < 6000; ++i) {
    job = nlohmann::json::parse(again.Get(url, auth)->body);
    if (job.at("status") == "succeeded" || job.at("status") == "failed") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(job.at("status"), "succeeded") << job.dump().substr(0, 500);
  EXPECT_EQ(job.at("attempts"), 2);
  expect_reference_pca(job);
}

// Two servers that run no jobs (--no-worker) on one database, PostgreSQL under with_postgres,
// else one SQLite file, holding the reference study.
class JobsWorkers : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_NO_FATAL_FAILURE(import_reference_study(db));
    one = std::make_unique<test::ChildProcess>(
        std::vector<std::string>{"serve", "--db", db, "--port", "0", "--no-worker"});
    two = std::make_unique<test::ChildProcess>(
        std::vector<std::string>{"serve", "--db", db, "--port", "0", "--no-worker"});
    a = std::make_unique<httplib::Client>("127.0.0.1", port_of(one->first_line()));
    b = std::make_unique<httplib::Client>("127.0.0.1", port_of(two->first_line()));
  }
  test::TempDir dir;
  const std::string db = test::shared_database(dir / "h.sqlite");
  const httplib::Headers auth{{"Authorization", "Bearer " + std::string(kAnalystToken)}};
  std::unique_ptr<test::ChildProcess> one, two;
  std::unique_ptr<httplib::Client> a, b;
};

// Issue 18: two servers and workers on one database (PostgreSQL under with_postgres, else one
// SQLite file): what one server stores the other lists, a job queued on one is run by a worker
// (not by the servers, --no-worker), and a worker killed in the middle of the job is replaced:
// the job succeeds once.
TEST_F(JobsWorkers, TwoServersShareTheStudyAndAKilledWorkersJobIsFinishedByAnother) {
  EXPECT_EQ(a->Get("/api/v1/sessions", auth)->body, b->Get("/api/v1/sessions", auth)->body);

  const auto r = a->Post("/api/v1/jobs", auth,
                         R"({"type": "pca", "participants": ["P01", "P02"],
                            "params": {"by": "both"}})",
                         "application/json");
  ASSERT_EQ(r->status, 202) << r->body;
  const std::string url =
      "/api/v1/jobs/" + std::to_string(nlohmann::json::parse(r->body).at("id").get<int>());
  const auto status = [&](httplib::Client& c) {
    return nlohmann::json::parse(c.Get(url, auth)->body).at("status").get<std::string>();
  };
  // Its progress streamed by a server that runs no jobs, from the workers' changes (on
  // PostgreSQL told by the database as they commit), to the end.
  std::string streamed;
  std::jthread follow([&] {  // joined also when an assertion ends the test early
    httplib::Client c("127.0.0.1", port_of(two->first_line()));
    c.set_read_timeout(120, 0);
    if (const auto events = c.Get(url + "/events", auth)) streamed = events->body;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  EXPECT_EQ(status(*b), "queued") << "no server runs jobs";

  auto first = std::make_unique<test::ChildProcess>(std::vector<std::string>{"worker", "--db", db});
  for (int i = 0; i < 2000 && status(*b) != "running"; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  ASSERT_EQ(status(*b), "running");
  first->stop(SIGKILL);  // mid-run
  test::ChildProcess second({"worker", "--db", db, "--types", "pca,joint-angles"});
  nlohmann::json job;
  for (int i = 0; i < 6000; ++i) {
    job = nlohmann::json::parse(a->Get(url, auth)->body);
    if (job.at("status") == "succeeded" || job.at("status") == "failed") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  follow.join();
  ASSERT_EQ(job.at("status"), "succeeded") << job.dump().substr(0, 500);
  EXPECT_EQ(job.at("attempts"), 2);
  expect_reference_pca(job);
  EXPECT_EQ(nlohmann::json::parse(b->Get(url, auth)->body).at("result"), job.at("result"));
  EXPECT_NE(streamed.find(R"("status":"queued")"), std::string::npos) << streamed;
  EXPECT_NE(streamed.find(R"("status":"running")"), std::string::npos) << streamed;
  EXPECT_NE(
      streamed.find(
          "event: end\ndata: {\"message\":\"done\",\"progress\":1.0,\"status\":\"succeeded\"}"),
      std::string::npos)
      << streamed;
}

// Issue 18: two workers at once take the queue between them; one killed in the middle of a job
// leaves it to the other, and every job succeeds once, its answer naming the worker that ran it.
TEST_F(JobsWorkers, TwoWorkersShareTheQueueAndTheSurvivorFinishesTheKilledOnesJob) {
  // Six requests that differ (no stored result answers one for another), queued on both servers.
  std::vector<std::string> urls;
  for (int k = 6; k < 12; ++k) {
    const auto r = (k % 2 ? *a : *b)
                       .Post("/api/v1/jobs", auth,
                             R"({"type": "pca", "participants": ["P01", "P02"],
                                 "params": {"by": "both", "max_k": )" +
                                 std::to_string(k) + "}}",
                             "application/json");
    ASSERT_EQ(r->status, 202) << r->body;
    urls.push_back("/api/v1/jobs/" +
                   std::to_string(nlohmann::json::parse(r->body).at("id").get<int>()));
  }
  const auto jobs = [&] {
    std::vector<nlohmann::json> out;
    for (const auto& url : urls) out.push_back(nlohmann::json::parse(a->Get(url, auth)->body));
    return out;
  };
  const auto by = [](const nlohmann::json& job, const test::ChildProcess& worker) {
    return job.at("worker").is_object() && job.at("worker").at("pid") == worker.pid();
  };

  auto first = std::make_unique<test::ChildProcess>(std::vector<std::string>{"worker", "--db", db});
  test::ChildProcess second({"worker", "--db", db});
  const pid_t killed = first->pid();
  // Killed once it has finished a job and runs another.
  std::string running_when_killed;
  for (int i = 0; i < 3000 && running_when_killed.empty(); ++i) {
    const auto now = jobs();
    const bool finished_one = std::any_of(now.begin(), now.end(), [&](const auto& j) {
      return j.at("status") == "succeeded" && by(j, *first);
    });
    for (std::size_t k = 0; k < now.size() && finished_one; ++k)
      if (now[k].at("status") == "running" && by(now[k], *first)) running_when_killed = urls[k];
    if (running_when_killed.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_FALSE(running_when_killed.empty()) << "the first worker never ran a second job";
  first->stop(SIGKILL);

  std::vector<nlohmann::json> done;
  for (int i = 0; i < 1200; ++i) {
    done = jobs();
    if (std::all_of(done.begin(), done.end(), [](const auto& j) {
          return j.at("status") != "queued" && j.at("status") != "running";
        }))
      break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  int by_first = 0, by_second = 0;
  for (std::size_t k = 0; k < done.size(); ++k) {
    const auto& job = done[k];
    ASSERT_EQ(job.at("status"), "succeeded") << job.dump().substr(0, 500);
    expect_reference_pca(job);
    ASSERT_TRUE(job.at("worker").is_object()) << job.dump().substr(0, 500);
    // The job it ran when killed ran again, on the other (unless it ended in the instant
    // before the signal: then it is the killed worker's, once).
    if (job.at("attempts") != 1) {
      EXPECT_EQ(urls[k], running_when_killed);
      EXPECT_EQ(job.at("attempts"), 2) << "its first run was cut, its second finished";
      EXPECT_TRUE(by(job, second)) << job.at("worker");
    }
    by_first += job.at("worker").at("pid") == killed;
    by_second += by(job, second);
  }
  EXPECT_GE(by_first, 1);
  EXPECT_GE(by_second, 1);
  EXPECT_EQ(by_first + by_second, 6);
}

}  // namespace
}  // namespace handlab::server
