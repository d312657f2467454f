#pragma once
// Analysis jobs with their figures, tables and documents, pipelines and their runs, and the
// reduced-sensor mode's models and predictions.
// Plain rows in, plain rows out, as study.h's; every function throws StorageError.
#include <handlab/storage/study.h>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace handlab::storage {

// ---- analysis jobs ----
// Where a job is: queued, running, succeeded, failed, cancelled (the last three: ended).
enum class JobStatus { queued, running, succeeded, failed, cancelled };
inline constexpr Names<JobStatus, 5> kJobStatus{
    {"queued", "running", "succeeded", "failed", "cancelled"}};
inline std::string name_of(JobStatus s) { return kJobStatus(s); }
inline bool ended(JobStatus s) { return s != JobStatus::queued && s != JobStatus::running; }

struct Job {
  Id id = 0;
  std::string type;
  std::string params;  // JSON
  std::string inputs;  // JSON
  std::string request_key;
  JobStatus status = JobStatus::queued;
  double progress = 0.0;
  std::string message;
  int attempts = 0;
  std::optional<double> time_limit_s;
  bool cancel_requested = false;
  std::optional<std::string> error, result, samples_sha256;
  std::string created_by, created_at;
  std::optional<std::string> started_at, ended_at;
  // The process that runs the job, or ran it last (a worker or a server), once one claimed it.
  struct Worker {
    std::string host;
    std::int64_t pid = 0;
  };
  std::optional<Worker> worker;
};
struct JobFilter {
  std::optional<JobStatus> status;
  std::optional<std::string> type;
};
// Stored as given (a new job is "queued"; one run elsewhere may be stored "succeeded" with its
// result); created now.
Id insert_job(Database& db, const Job& j);
std::optional<Job> find_job(Database& db, Id id);
std::vector<Job> list_jobs(Database& db, const JobFilter& filter, Page page);
// `job` is not claimed while `after` is queued or running (a pipeline step's prerequisite).
void add_job_prerequisite(Database& db, Id job, Id after);
// The oldest queued job whose prerequisites have all ended (and of one of `types`, when given),
// now running in this process (attempts + 1, started now, this process its worker with a
// heartbeat of now); nullopt when none waits. Atomic across connections and servers.
std::optional<Job> claim_job(Database& db, const std::vector<std::string>& types = {});
// A worker renews its jobs' heartbeat at least every kJobHeartbeatMs; a job of another host whose
// heartbeat is over kJobLeaseMs old is abandoned.
inline constexpr std::int64_t kJobHeartbeatMs = 5'000, kJobLeaseMs = 30'000;
// The heartbeat of every job this process runs, renewed now.
void renew_job_leases(Database& db);
// Of the job as this process claimed it (its id and attempt).
void set_job_progress(Database& db, const Job& claimed, double progress,
                      const std::string& message);
// The channel on which PostgreSQL tells, as it commits, of a change of a job's status, progress
// or message (the payload: its id). Database::listen and notifications hear it.
inline constexpr const char* kJobChanges = "handlab_jobs";
// Ends a running job: succeeded (result, samples hash) or failed/cancelled (error). False when
// the job is no longer this claim's (its attempt run again elsewhere, or by another of this
// process's workers; failed after too many): nothing changed.
bool finish_job(Database& db, const Job& j);
// Asks a queued or running job to stop; a queued one is cancelled at once. False when the job
// had already ended.
bool request_job_cancel(Database& db, Id id);
bool job_cancel_requested(Database& db, Id id);
// Running jobs whose worker is gone (a process of this host that ended; on PostgreSQL one two
// heartbeats late none of whose connections holds its presence lock, the shared lock "worker " +
// its process that claim_job and renew_job_leases take; else one whose heartbeat is older than
// the lease) go back to the queue, or fail once they were started max_attempts times. Returns
// how many were queued again.
int requeue_abandoned_jobs(Database& db, int max_attempts);
// A succeeded job of the same request on the same samples, if any (the newest).
std::optional<Job> find_result(Database& db, const std::string& request_key,
                               const std::string& samples_sha256);
void put_job_figure(Database& db, Id job, const std::string& name, const std::string& svg,
                    const std::string& data);
struct JobFigure {
  std::string name, svg, data;
};
std::vector<std::string> job_figure_names(Database& db, Id job);
std::optional<JobFigure> find_job_figure(Database& db, Id job, const std::string& name);
void put_job_table(Database& db, Id job, const std::string& name, const std::string& csv);
std::vector<std::string> job_table_names(Database& db, Id job);
std::optional<std::string> find_job_table(Database& db, Id job, const std::string& name);
struct JobDocument {
  std::string name, media_type, content;  // e.g. report.pdf, application/pdf, its bytes
};
void put_job_document(Database& db, Id job, const JobDocument& d);
std::vector<std::string> job_document_names(Database& db, Id job);
std::optional<JobDocument> find_job_document(Database& db, Id job, const std::string& name);

// ---- pipelines ----
struct PipelineRow {
  Id id = 0;
  std::string name;
  int version = 1;
  std::string document;           // JSON, schemas/pipeline.schema.json
  std::string run_on = "manual";  // manual | session-completed
  std::string created_by, created_at;
};
Id insert_pipeline(Database& db, const PipelineRow& p);
std::optional<PipelineRow> find_pipeline(Database& db, Id id);
std::optional<PipelineRow> find_pipeline_version(Database& db, const std::string& name,
                                                 int version);
std::optional<PipelineRow> find_latest_pipeline(Database& db, const std::string& name);
std::vector<PipelineRow> list_pipelines(Database& db, Page page);  // every version
// The newest version of each pipeline whose newest version runs on `run_on`.
std::vector<PipelineRow> latest_pipelines_run_on(Database& db, const std::string& run_on);

struct PipelineRun {
  Id id = 0;
  std::optional<Id> pipeline_id;  // nullopt: the document came with the run
  std::string name;
  int version = 1;
  std::string trigger = "manual";  // manual | session-completed
  std::optional<Id> completed_session;
  std::optional<std::string> completion_key;  // the accepted trials the completion had
  std::string sessions;                       // JSON [id, ...]
  std::string jobs;                           // JSON [{"step", "job_id"}, ...]
  std::string created_by, created_at;
};
Id insert_pipeline_run(Database& db, const PipelineRun& r);
std::optional<PipelineRun> find_pipeline_run(Database& db, Id id);
std::vector<PipelineRun> list_pipeline_runs(Database& db, std::optional<Id> pipeline_id, Page page);
// Whether the pipeline has run on this completion of the session (its accepted trials: key).
bool pipeline_ran_on_completion(Database& db, Id pipeline_id, Id session, const std::string& key);

// ---- reduced-sensor mode ----
struct SessionModel {
  Id session_id = 0, job_id = 0;
  std::string attached_by, attached_at;
};
void set_session_model(Database& db, Id session, Id job, const std::string& actor);
bool clear_session_model(Database& db, Id session);
std::optional<SessionModel> find_session_model(Database& db, Id session);
// frames × 15 × 4 values (the model's joint quaternions); replaces the trial's earlier one.
void put_trial_prediction(Database& db, Id trial, Id job, const std::vector<double>& joints);
struct TrialPrediction {
  Id job_id = 0;
  std::vector<double> joints;
};
std::optional<TrialPrediction> find_trial_prediction(Database& db, Id trial);

}  // namespace handlab::storage
