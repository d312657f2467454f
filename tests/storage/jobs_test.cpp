// Analysis jobs: claims, prerequisites, workers and their leases, and the changes told.
#include <gtest/gtest.h>
#include <handlab/storage/analysis.h>
#include <handlab/storage/study.h>
#include <handlab/storage/trackers.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "study_fixture.h"
#include "test_data.h"
#include "test_database.h"

namespace handlab::storage {
namespace {

// A pipeline's step waits for the steps it comes after, whichever worker asks: claimed once
// they have ended, whatever their outcome.
TEST_F(Study, AJobIsNotClaimedBeforeItsPrerequisitesHaveEnded) {
  const Job j = pca_job();
  const Id ranking = insert_job(db, j), reduction = insert_job(db, j), report = insert_job(db, j),
           other = insert_job(db, j);
  add_job_prerequisite(db, reduction, ranking);
  add_job_prerequisite(db, report, ranking);
  add_job_prerequisite(db, report, reduction);
  EXPECT_EQ(claim_job(db)->id, ranking);
  auto next = claim_job(db);  // a second worker: the others wait for `ranking`
  ASSERT_TRUE(next);
  EXPECT_EQ(next->id, other);
  EXPECT_FALSE(claim_job(db).has_value());
  Job done = *find_job(db, ranking);
  done.status = JobStatus::failed;
  done.error = "no";
  finish_job(db, done);
  auto r = claim_job(db);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->id, reduction);
  EXPECT_FALSE(claim_job(db).has_value());  // the report waits for the reduction too
  r->status = JobStatus::succeeded;
  r->result = "{}";
  r->samples_sha256 = "abc";
  finish_job(db, *r);
  EXPECT_EQ(claim_job(db)->id, report);
}

// Workers on their own connections (on PostgreSQL: other servers) never claim one job twice.
TEST(Jobs, ConnectionsClaimingAtOnceNeverShareAJob) {
  test::TempDir dir;
  const std::string path = test::shared_database(dir / "h.sqlite");
  constexpr int kJobs = 60;
  {
    Database db = Database::open(path);
    Job j;
    j.type = "pca";
    j.params = "{}";
    j.inputs = R"({"sessions":[1]})";
    for (int i = 0; i < kJobs; ++i) insert_job(db, j);
  }
  std::atomic<int> claimed{0};
  std::vector<std::vector<Id>> got(4);
  std::vector<std::thread> workers;
  for (auto& mine : got)
    workers.emplace_back([&] {
      Database db = Database::open(path);
      const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
      while (claimed < kJobs && std::chrono::steady_clock::now() < until)
        if (const auto job = claim_job(db)) {
          mine.push_back(job->id);
          ++claimed;
        }
    });
  for (auto& w : workers) w.join();
  std::vector<Id> all;
  for (const auto& mine : got) all.insert(all.end(), mine.begin(), mine.end());
  std::sort(all.begin(), all.end());
  EXPECT_EQ(all.size(), static_cast<std::size_t>(kJobs));
  EXPECT_EQ(std::adjacent_find(all.begin(), all.end()), all.end()) << "a job claimed twice";
}

TEST_F(Study, AWorkerOfSomeTypesClaimsOnlyThose) {
  Job pca = pca_job(), ranking = pca_job();
  ranking.type = "joint-ranking";
  const Id first = insert_job(db, pca), second = insert_job(db, ranking);
  EXPECT_EQ(claim_job(db, {"joint-ranking", "autoencoder"})->id, second);
  EXPECT_FALSE(claim_job(db, {"autoencoder"}).has_value());
  EXPECT_FALSE(claim_job(db, {"pc"}).has_value());  // whole names only
  EXPECT_EQ(claim_job(db)->id, first);
}

// Issue 18: a worker whose job was taken over (its lease lapsed, another worker runs it now)
// stores neither its progress nor its end.
TEST_F(Study, AJobTakenOverByAnotherWorkerKeepsThatWorkersState) {
  const Id id = insert_job(db, pca_job());
  Job mine = *claim_job(db);
  db.execute("UPDATE jobs SET worker = 'elsewhere b00t 4242 77', attempts = 2 WHERE id = " +
             std::to_string(id));
  set_job_progress(db, mine, 0.5, "half");
  mine.status = JobStatus::succeeded;
  mine.result = "{}";
  EXPECT_FALSE(finish_job(db, mine));
  const Job now = *find_job(db, id);
  EXPECT_EQ(now.status, JobStatus::running);
  EXPECT_EQ(now.message, "");
  EXPECT_EQ(now.worker->host, "elsewhere");
  EXPECT_EQ(now.worker->pid, 4242);
}

TEST_F(Study, JobsAreClaimedInOrderCancelledAndRequeuedAfterACrash) {
  const Job j = pca_job();
  const Id first = insert_job(db, j), second = insert_job(db, j), third = insert_job(db, j);
  EXPECT_TRUE(request_job_cancel(db, third));  // queued: cancelled at once
  EXPECT_EQ(find_job(db, third)->status, JobStatus::cancelled);
  EXPECT_FALSE(request_job_cancel(db, third));

  auto a = claim_job(db);
  ASSERT_TRUE(a);
  EXPECT_EQ(a->id, first);
  EXPECT_EQ(a->status, JobStatus::running);
  EXPECT_EQ(a->attempts, 1);
  auto b = claim_job(db);
  ASSERT_TRUE(b);
  EXPECT_EQ(b->id, second);
  EXPECT_FALSE(claim_job(db).has_value());  // nothing else queued

  set_job_progress(db, *a, 0.5, "half");
  EXPECT_EQ(find_job(db, first)->message, "half");
  a->status = JobStatus::succeeded;
  a->result = R"({"job":"pca"})";
  a->samples_sha256 = "abc";
  EXPECT_TRUE(finish_job(db, *a));
  EXPECT_EQ(find_result(db, "k", "abc")->id, first);
  ASSERT_TRUE(find_job(db, first)->worker);  // it keeps the name of the process that ran it
  EXPECT_EQ(find_job(db, first)->worker->pid, ::getpid());
  EXPECT_FALSE(find_result(db, "k", "other samples").has_value());

  // `second` runs in this process, alive: it stays running, its heartbeat renewed.
  EXPECT_EQ(requeue_abandoned_jobs(db, 2), 0);
  EXPECT_EQ(find_job(db, second)->status, JobStatus::running);
  // Its worker, on another host (alive: on PostgreSQL a connection of it holds its presence
  // lock), stops beating: past the lease it is queued again, and it fails after max attempts.
  Database elsewhere = Database::open(url);
  elsewhere.lock_shared("worker elsewhere b00t 4242 77");
  const auto beat_from_elsewhere = [&](std::int64_t age_ms) {
    const std::int64_t now = std::chrono::duration_cast<std::chrono::milliseconds>(
                                 std::chrono::system_clock::now().time_since_epoch())
                                 .count();
    db.execute("UPDATE jobs SET worker = 'elsewhere b00t 4242 77', heartbeat_ms = " +
               std::to_string(now - age_ms) + " WHERE id = " + std::to_string(second));
  };
  beat_from_elsewhere(kJobLeaseMs / 2);
  EXPECT_EQ(requeue_abandoned_jobs(db, 2), 0);
  beat_from_elsewhere(2 * kJobLeaseMs);
  EXPECT_EQ(requeue_abandoned_jobs(db, 2), 1);
  EXPECT_EQ(find_job(db, second)->status, JobStatus::queued);
  EXPECT_EQ(claim_job(db)->attempts, 2);
  renew_job_leases(db);
  EXPECT_EQ(requeue_abandoned_jobs(db, 2), 0);
  beat_from_elsewhere(2 * kJobLeaseMs);
  EXPECT_EQ(requeue_abandoned_jobs(db, 2), 0);
  const auto failed = find_job(db, second);
  EXPECT_EQ(failed->status, JobStatus::failed);
  EXPECT_NE(failed->error->find("2 times"), std::string::npos);
  EXPECT_EQ(list_jobs(db, {JobStatus::succeeded, std::nullopt}, {}).size(), 1u);

  put_job_figure(db, first, "scree", "<svg/>", "{}");
  EXPECT_EQ(job_figure_names(db, first), std::vector<std::string>{"scree"});
  EXPECT_EQ(find_job_figure(db, first, "scree")->svg, "<svg/>");
  put_job_table(db, first, "validation", "a,b\n1,2\n");
  EXPECT_EQ(job_table_names(db, first), std::vector<std::string>{"validation"});
  EXPECT_EQ(find_job_table(db, first, "validation"), "a,b\n1,2\n");
  EXPECT_FALSE(find_job_table(db, first, "other").has_value());
}

// On PostgreSQL a worker's death is seen two heartbeats late, before its lease ends: every
// connection of a worker that claimed a job holds its presence lock ("worker " + the process), and
// when none does, its jobs go back to the queue.
TEST_F(Study, OnPostgresTheJobOfAWorkerWhoseConnectionsAreAllGoneIsQueuedAgainBeforeItsLease) {
  if (db.engine() != Engine::postgresql) GTEST_SKIP() << "SQLite: by the lease only";
  const Id id = insert_job(db, pca_job());
  auto worker = std::make_unique<Database>(Database::open(url));
  ASSERT_EQ(claim_job(*worker)->id, id);  // holds this process's presence lock
  const std::string name = "elsewhere b00t 4242 77";
  const auto beat = [&](std::int64_t age_ms) {
    const std::int64_t now = std::chrono::duration_cast<std::chrono::milliseconds>(
                                 std::chrono::system_clock::now().time_since_epoch())
                                 .count();
    db.execute("UPDATE jobs SET worker = '" + name + "', heartbeat_ms = " +
               std::to_string(now - age_ms) + " WHERE id = " + std::to_string(id));
  };
  worker->lock_shared("worker " + name);
  beat(3 * kJobHeartbeatMs);  // late, within its lease, its process there
  EXPECT_EQ(requeue_abandoned_jobs(db, 2), 0);
  EXPECT_EQ(find_job(db, id)->status, JobStatus::running);
  worker.reset();         // its process is killed: its connection ends
  beat(kJobHeartbeatMs);  // one beat late: a connection lost for a moment, perhaps
  EXPECT_EQ(requeue_abandoned_jobs(db, 2), 0);
  beat(3 * kJobHeartbeatMs);  // then gone, well before its lease ends
  int requeued = 0;  // once its server process has ended, a moment after the connection closed
  for (int i = 0; i < 300 && (requeued = requeue_abandoned_jobs(db, 2)) == 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(requeued, 1);
  EXPECT_EQ(find_job(db, id)->status, JobStatus::queued);
}

// Issue 18: on PostgreSQL every server hears, as it commits, that a job's status, progress or
// message changed (LISTEN/NOTIFY, the job's id), not that its heartbeat was renewed. SQLite
// tells nothing, at once.
TEST_F(Study, AJobsChangesAreToldToEveryListenerAsTheyCommit) {
  Database listener = Database::open(url);
  listener.listen(kJobChanges);
  const Id id = insert_job(db, pca_job());
  const auto heard = [&] {
    std::vector<std::string> all;
    for (const auto& n : listener.notifications(std::chrono::milliseconds(300))) all.push_back(n);
    for (const auto& n : listener.notifications(std::chrono::milliseconds(0))) all.push_back(n);
    return all;
  };
  if (db.engine() == Engine::sqlite) {
    set_job_progress(db, *find_job(db, id), 0.5, "half");
    const auto since = std::chrono::steady_clock::now();
    EXPECT_TRUE(listener.notifications(std::chrono::milliseconds(5000)).empty());
    EXPECT_LT(std::chrono::steady_clock::now() - since, std::chrono::milliseconds(1000));
    return;
  }
  EXPECT_TRUE(heard().empty()) << "a new job is not a change";
  ASSERT_EQ(claim_job(db)->id, id);
  EXPECT_EQ(heard(), std::vector<std::string>{std::to_string(id)});
  {
    Transaction tx(db);
    set_job_progress(db, *find_job(db, id), 0.5, "half");
    EXPECT_TRUE(listener.notifications(std::chrono::milliseconds(200)).empty())
        << "told before it commits";
    tx.commit();
  }
  EXPECT_EQ(heard(), std::vector<std::string>{std::to_string(id)});
  renew_job_leases(db);
  EXPECT_TRUE(heard().empty()) << "a heartbeat alone";
}

}  // namespace
}  // namespace handlab::storage

namespace handlab::storage {
namespace {

TEST_F(Study, EachJobStatusIsStoredByItsOwnNameAndTheLastThreeHaveEnded) {
  const char* names[] = {"queued", "running", "succeeded", "failed", "cancelled"};
  for (std::size_t i = 0; i < std::size(names); ++i) {
    const auto status = kJobStatus.parse(names[i]);
    ASSERT_TRUE(status) << names[i];
    EXPECT_EQ(name_of(*status), names[i]);
    EXPECT_EQ(ended(*status), i >= 2) << names[i];
    Job j = pca_job();
    j.request_key = names[i];
    j.status = *status;
    const Id id = insert_job(db, j);
    EXPECT_EQ(find_job(db, id)->status, *status) << names[i];
    const auto listed = list_jobs(db, {*status, std::nullopt}, {});
    ASSERT_EQ(listed.size(), 1u) << names[i];
    EXPECT_EQ(listed[0].id, id);
  }
  EXPECT_FALSE(kJobStatus.parse("done"));
  EXPECT_FALSE(kJobStatus.parse("Queued"));
}

}  // namespace
}  // namespace handlab::storage
