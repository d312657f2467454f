#pragma once
// The job workers: threads that take queued jobs from the database, run them (api/jobs.h) with
// progress, cancellation and a time limit, and store the result with its provenance. Jobs live
// in the database, so a stop loses none: a job whose worker is gone (this host's process that
// ended, or another host's whose heartbeat is over 30 s old) is queued again by any runner on the
// database (or failed after max_attempts). An identical request on unchanged samples is
// answered from the stored result.
#include <handlab/api/jobs.h>
#include <handlab/storage/analysis.h>

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace handlab::server {

struct JobRunnerOptions {
  JobRunnerOptions(int jobs = 1) : workers(jobs) {}  // NOLINT: {n} is the common case
  int workers;           // jobs run at once; 0: none (the lease keeper alone)
  int max_attempts = 3;  // starts of one job before a restart fails it
  std::chrono::milliseconds poll{1000};
  std::vector<std::string> types;            // the job types it runs; empty: every type
  int threads = api::default_job_threads();  // each job's
};

class JobRunner final : public api::JobScheduler {
 public:
  JobRunner(std::string db_path, JobRunnerOptions options = {});
  ~JobRunner() override;  // stops the workers; a job they were running is queued again
  JobRunner(const JobRunner&) = delete;
  JobRunner& operator=(const JobRunner&) = delete;

  void notify() override;
  std::uint64_t changes_heard() override;
  void wait_for_change(std::uint64_t seen, std::chrono::milliseconds timeout) override;

 private:
  void work();
  void keep_leases();  // renews this process's heartbeat, queues abandoned jobs again
  void listen();       // PostgreSQL: hears every process's job changes until stopped
  void heard();        // a job changed
  void run(storage::Database& db, storage::Job job);

  std::string db_path_;
  JobRunnerOptions options_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool pending_ = false;  // notify() since a worker last looked
  std::atomic<bool> stop_{false};
  std::vector<std::thread> workers_;
  std::thread leases_;
  // Job changes heard, under changes_mutex_; the listener starts with the first wait on
  // PostgreSQL, and hears_all_ is true while it listens.
  std::mutex changes_mutex_;
  std::condition_variable changed_;
  std::uint64_t heard_ = 0;
  bool hears_all_ = false;
  std::once_flag listening_;
  std::thread listener_;
};

}  // namespace handlab::server
