// Analysis jobs with their figures and tables, pipelines and their runs, and the reduced-sensor
// mode's models and predictions.
#include <handlab/storage/analysis.h>
#include <handlab/storage/study.h>

#include <cstdlib>

#include "rows.h"

namespace handlab::storage {

using namespace detail;

// ---- analysis jobs ----

namespace {

constexpr const char* kJobColumns =
    "id, type, params, inputs, request_key, status, progress, message, attempts, time_limit_s, "
    "cancel_requested, error, result, samples_sha256, created_by, created_at, started_at, "
    "ended_at, worker";
Job job_row(const Statement& s) {
  Job j;
  j.id = s.int64(0);
  j.type = s.text(1);
  j.params = s.text(2);
  j.inputs = s.text(3);
  j.request_key = s.text(4);
  const std::string status = s.text(5);
  const auto parsed = kJobStatus.parse(status);
  if (!parsed)
    throw StorageError("job " + std::to_string(j.id) + " has a status '" + status +
                           "' that is none of its statuses",
                       11, 11);  // SQLITE_CORRUPT
  j.status = *parsed;
  j.progress = s.real(6);
  j.message = s.text(7);
  j.attempts = static_cast<int>(s.int64(8));
  j.time_limit_s = s.opt_real(9);
  j.cancel_requested = s.int64(10) != 0;
  j.error = s.opt_text(11);
  j.result = s.opt_text(12);
  j.samples_sha256 = s.opt_text(13);
  j.created_by = s.text(14);
  j.created_at = s.text(15);
  j.started_at = s.opt_text(16);
  j.ended_at = s.opt_text(17);
  if (const auto worker = s.opt_text(18)) {  // "host boot pid start" (this_process)
    std::vector<std::string> fields(1);
    for (const char c : *worker)
      if (c == ' ')
        fields.emplace_back();
      else
        fields.back() += c;
    if (fields.size() == 4) j.worker = Job::Worker{fields[0], std::atoll(fields[2].c_str())};
  }
  return j;
}

}  // namespace

Id insert_job(Database& db, const Job& j) {
  return db
      .statement(
          "INSERT INTO jobs (type, params, inputs, request_key, status, progress, message, "
          "attempts, time_limit_s, error, result, samples_sha256, created_by, created_at, "
          "started_at, ended_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, "
          "?14, ?15, ?16) RETURNING id")
      .bind(1, j.type)
      .bind(2, j.params)
      .bind(3, j.inputs)
      .bind(4, j.request_key)
      .bind(5, name_of(j.status))
      .bind(6, j.progress)
      .bind(7, j.message)
      .bind(8, j.attempts)
      .bind(9, j.time_limit_s)
      .bind(10, j.error)
      .bind(11, j.result)
      .bind(12, j.samples_sha256)
      .bind(13, j.created_by)
      .bind(14, now_utc())
      .bind(15, j.started_at)
      .bind(16, j.ended_at)
      .returned_id();
}

std::optional<Job> find_job(Database& db, Id id) {
  auto& s = db.statement(select(kJobColumns, "FROM jobs WHERE id = ?1"));
  return one<Job>(s.bind(1, id), job_row);
}

std::vector<Job> list_jobs(Database& db, const JobFilter& f, Page page) {
  auto& s = db.statement(select(kJobColumns,
                                "FROM jobs WHERE id > ?1 AND (status = ?3 OR ?3 IS NULL) AND "
                                "(type = ?4 OR ?4 IS NULL) ORDER BY id LIMIT ?2"));
  s.bind(1, page.after_id)
      .bind(2, page.limit)
      .bind(3, f.status ? std::optional(name_of(*f.status)) : std::nullopt)
      .bind(4, f.type);
  return all<Job>(s, job_row);
}

void add_job_prerequisite(Database& db, Id job, Id after) {
  db.statement(
        "INSERT INTO job_prerequisites (job_id, after_id) VALUES (?1, ?2) ON CONFLICT DO NOTHING")
      .bind(1, job)
      .bind(2, after)
      .run();
}

namespace {
// Held (shared) by every connection of a worker process that claims jobs: when no connection
// holds it, the process is gone (PostgreSQL; SQLite has no such locks).
std::string presence_lock(const std::string& worker) { return "worker " + worker; }
}  // namespace

std::optional<Job> claim_job(Database& db, const std::vector<std::string>& types) {
  db.lock_shared(presence_lock(this_process()));
  std::optional<std::string> listed;  // ",pca,autoencoder,": the types this worker runs
  for (const auto& t : types) listed = listed.value_or(",") + t + ",";
  // PostgreSQL: a job another connection is claiming is skipped, not waited for; and
  // `status = 'queued'` outside the subquery checks the row again as a claim that committed
  // before this one's snapshot left it.
  const bool postgres = db.engine() == Engine::postgresql;
  auto& s = db.statement(
      std::string("UPDATE jobs SET status = 'running', attempts = attempts + 1, started_at = ?1, "
                  "progress = 0, message = '', worker = ?3, heartbeat_ms = ?4 WHERE status = "
                  "'queued' AND id = (SELECT q.id FROM jobs q WHERE q.status = 'queued' AND (?2 "
                  "LIKE '%,' || q.type || ',%' OR ?2 IS NULL) AND NOT EXISTS (SELECT 1 FROM "
                  "job_prerequisites p JOIN jobs a ON a.id = p.after_id WHERE p.job_id = q.id AND "
                  "a.status IN ('queued', 'running')) ORDER BY q.id LIMIT 1") +
      (postgres ? " FOR UPDATE OF q SKIP LOCKED" : "") + ") RETURNING id");
  s.bind(1, now_utc()).bind(2, listed).bind(3, this_process()).bind(4, unix_ms());
  const bool claimed = s.step();
  const Id id = claimed ? s.int64(0) : 0;
  s.reset();
  if (!claimed) return std::nullopt;
  return find_job(db, id);
}

void renew_job_leases(Database& db) {
  db.lock_shared(presence_lock(this_process()));
  db.statement("UPDATE jobs SET heartbeat_ms = ?2 WHERE status = 'running' AND worker = ?1")
      .bind(1, this_process())
      .bind(2, unix_ms())
      .run();
}

int requeue_abandoned_jobs(Database& db, int max_attempts) {
  struct Running {
    Id id;
    int attempts;
    std::optional<std::int64_t> heartbeat_ms;
  };
  auto& s = db.statement(
      "SELECT id, attempts, worker, heartbeat_ms FROM jobs WHERE status = 'running' ORDER BY id");
  std::vector<Running> gone;
  std::vector<std::pair<Running, std::string>> check;  // alive by their lease: is their process?
  {
    const Resetting done(s);
    while (s.step()) {
      const Running r{s.int64(0), static_cast<int>(s.int64(1)), s.opt_int64(3)};
      const auto worker = s.opt_text(2);
      if (process_gone(worker, r.heartbeat_ms, kJobLeaseMs))
        gone.push_back(r);
      else if (db.engine() == Engine::postgresql && worker != this_process() && r.heartbeat_ms &&
               unix_ms() - *r.heartbeat_ms > 2 * kJobHeartbeatMs)
        check.push_back({r, *worker});
    }
  }
  // A worker two beats late none of whose connections holds its presence lock has died: its
  // job goes then, not when its lease expires (a worker whose connection was lost for a moment
  // has beaten again by then).
  for (const auto& [job, worker] : check)
    if (!db.lock_held_elsewhere(presence_lock(worker))) gone.push_back(job);
  int requeued = 0;
  for (const Running& r : gone) {
    // Only if its heartbeat is still the one seen: a worker that renewed it meanwhile is alive.
    if (r.attempts >= max_attempts) {
      db.statement(
            "UPDATE jobs SET status = 'failed', ended_at = ?3, error = 'its worker stopped while "
            "the job ran, ' || attempts || ' times' WHERE id = ?1 AND status = 'running' AND "
            "heartbeat_ms IS NOT DISTINCT FROM ?2")
          .bind(1, r.id)
          .bind(2, r.heartbeat_ms)
          .bind(3, now_utc())
          .run();
      continue;
    }
    db.statement(
          "UPDATE jobs SET status = CASE cancel_requested WHEN 1 THEN 'cancelled' ELSE 'queued' "
          "END, message = 'queued again: its worker stopped', heartbeat_ms = NULL "
          "WHERE id = ?1 AND status = 'running' AND heartbeat_ms IS NOT DISTINCT FROM ?2")
        .bind(1, r.id)
        .bind(2, r.heartbeat_ms)
        .run();
    if (changed(db)) ++requeued;
  }
  return requeued;
}

// Both only while this process is the job's worker: once another worker took it over (this
// one's heartbeat late), this one's progress and end are not stored.
void set_job_progress(Database& db, const Job& claimed, double progress,
                      const std::string& message) {
  db.statement(
        "UPDATE jobs SET progress = ?2, message = ?3 WHERE id = ?1 AND status = 'running' AND "
        "worker = ?4 AND attempts = ?5")
      .bind(1, claimed.id)
      .bind(2, progress)
      .bind(3, message)
      .bind(4, this_process())
      .bind(5, claimed.attempts)
      .run();
}

bool finish_job(Database& db, const Job& j) {
  db.statement(
        "UPDATE jobs SET status = ?2, progress = ?3, message = ?4, error = ?5, result = ?6, "
        "samples_sha256 = ?7, ended_at = ?8 WHERE id = ?1 AND status = 'running' "
        "AND worker = ?9 AND attempts = ?10")
      .bind(1, j.id)
      .bind(2, name_of(j.status))
      .bind(3, j.progress)
      .bind(4, j.message)
      .bind(5, j.error)
      .bind(6, j.result)
      .bind(7, j.samples_sha256)
      .bind(8, now_utc())
      .bind(9, this_process())
      .bind(10, j.attempts)
      .run();
  return changed(db);
}

bool request_job_cancel(Database& db, Id id) {
  db.statement(
        "UPDATE jobs SET status = CASE status WHEN 'queued' THEN 'cancelled' ELSE status END, "
        "ended_at = CASE status WHEN 'queued' THEN ?2 ELSE ended_at END, cancel_requested = 1 "
        "WHERE id = ?1 AND status IN ('queued', 'running')")
      .bind(1, id)
      .bind(2, now_utc())
      .run();
  return changed(db);
}

bool job_cancel_requested(Database& db, Id id) {
  auto& s = db.statement("SELECT cancel_requested FROM jobs WHERE id = ?1");
  s.bind(1, id);
  const bool yes = s.step() && s.int64(0) != 0;
  s.reset();
  return yes;
}

std::optional<Job> find_result(Database& db, const std::string& request_key,
                               const std::string& samples_sha256) {
  auto& s = db.statement(select(kJobColumns,
                                "FROM jobs WHERE request_key = ?1 AND samples_sha256 = ?2 AND "
                                "status = 'succeeded' ORDER BY id DESC LIMIT 1"));
  s.bind(1, request_key).bind(2, samples_sha256);
  return one<Job>(s, job_row);
}

void put_job_figure(Database& db, Id job, const std::string& name, const std::string& svg,
                    const std::string& data) {
  db.statement(
        "INSERT INTO job_figures (job_id, name, svg, data) VALUES (?1, ?2, ?3, ?4) ON CONFLICT "
        "(job_id, name) DO UPDATE SET svg = excluded.svg, data = excluded.data")
      .bind(1, job)
      .bind(2, name)
      .bind(3, svg)
      .bind(4, data)
      .run();
}

std::vector<std::string> job_figure_names(Database& db, Id job) {
  auto& s = db.statement("SELECT name FROM job_figures WHERE job_id = ?1 ORDER BY name");
  s.bind(1, job);
  return all<std::string>(s, [](const Statement& r) { return r.text(0); });
}

std::optional<JobFigure> find_job_figure(Database& db, Id job, const std::string& name) {
  auto& s = db.statement("SELECT name, svg, data FROM job_figures WHERE job_id = ?1 AND name = ?2");
  s.bind(1, job).bind(2, name);
  return one<JobFigure>(s, [](const Statement& r) {
    return JobFigure{r.text(0), r.text(1), r.text(2)};
  });
}

void put_job_table(Database& db, Id job, const std::string& name, const std::string& csv) {
  db.statement(
        "INSERT INTO job_tables (job_id, name, csv) VALUES (?1, ?2, ?3) ON CONFLICT (job_id, name) "
        "DO UPDATE SET csv = excluded.csv")
      .bind(1, job)
      .bind(2, name)
      .bind(3, csv)
      .run();
}

std::vector<std::string> job_table_names(Database& db, Id job) {
  auto& s = db.statement("SELECT name FROM job_tables WHERE job_id = ?1 ORDER BY name");
  s.bind(1, job);
  return all<std::string>(s, [](const Statement& r) { return r.text(0); });
}

std::optional<std::string> find_job_table(Database& db, Id job, const std::string& name) {
  auto& s = db.statement("SELECT csv FROM job_tables WHERE job_id = ?1 AND name = ?2");
  s.bind(1, job).bind(2, name);
  return one<std::string>(s, [](const Statement& r) { return r.text(0); });
}

void put_job_document(Database& db, Id job, const JobDocument& d) {
  db.statement(
        "INSERT INTO job_documents (job_id, name, media_type, content) VALUES (?1, ?2, ?3, ?4) "
        "ON CONFLICT (job_id, name) DO UPDATE SET media_type = excluded.media_type, "
        "content = excluded.content")
      .bind(1, job)
      .bind(2, d.name)
      .bind(3, d.media_type)
      .bind_blob(4, std::as_bytes(std::span(d.content.data(), d.content.size())))
      .run();
}

std::vector<std::string> job_document_names(Database& db, Id job) {
  auto& s = db.statement("SELECT name FROM job_documents WHERE job_id = ?1 ORDER BY name");
  s.bind(1, job);
  return all<std::string>(s, [](const Statement& r) { return r.text(0); });
}

std::optional<JobDocument> find_job_document(Database& db, Id job, const std::string& name) {
  auto& s = db.statement(
      "SELECT name, media_type, content FROM job_documents WHERE job_id = ?1 AND name = ?2");
  s.bind(1, job).bind(2, name);
  return one<JobDocument>(s, [](const Statement& r) {
    const auto b = r.blob(2);
    return JobDocument{r.text(0), r.text(1),
                       std::string(reinterpret_cast<const char*>(b.data()), b.size())};
  });
}

// ---- pipelines ----

namespace {

constexpr const char* kPipelineColumns =
    "id, name, version, document, run_on, created_by, created_at";
PipelineRow pipeline_row(const Statement& s) {
  return {s.int64(0), s.text(1), static_cast<int>(s.int64(2)), s.text(3), s.text(4),
          s.text(5),  s.text(6)};
}

constexpr const char* kPipelineRunColumns =
    "id, pipeline_id, name, version, trigger, completed_session, completion_key, sessions, jobs, "
    "created_by, created_at";
PipelineRun pipeline_run_row(const Statement& s) {
  PipelineRun r;
  r.id = s.int64(0);
  r.pipeline_id = s.opt_int64(1);
  r.name = s.text(2);
  r.version = static_cast<int>(s.int64(3));
  r.trigger = s.text(4);
  r.completed_session = s.opt_int64(5);
  r.completion_key = s.opt_text(6);
  r.sessions = s.text(7);
  r.jobs = s.text(8);
  r.created_by = s.text(9);
  r.created_at = s.text(10);
  return r;
}

}  // namespace

Id insert_pipeline(Database& db, const PipelineRow& p) {
  return db
      .statement(
          "INSERT INTO pipelines (name, version, document, run_on, created_by, created_at) "
          "VALUES (?1, ?2, ?3, ?4, ?5, ?6) RETURNING id")
      .bind(1, p.name)
      .bind(2, p.version)
      .bind(3, p.document)
      .bind(4, p.run_on)
      .bind(5, p.created_by)
      .bind(6, now_utc())
      .returned_id();
}

std::optional<PipelineRow> find_pipeline(Database& db, Id id) {
  auto& s = db.statement(select(kPipelineColumns, "FROM pipelines WHERE id = ?1"));
  return one<PipelineRow>(s.bind(1, id), pipeline_row);
}

std::optional<PipelineRow> find_pipeline_version(Database& db, const std::string& name,
                                                 int version) {
  auto& s =
      db.statement(select(kPipelineColumns, "FROM pipelines WHERE name = ?1 AND version = ?2"));
  return one<PipelineRow>(s.bind(1, name).bind(2, version), pipeline_row);
}

std::optional<PipelineRow> find_latest_pipeline(Database& db, const std::string& name) {
  auto& s = db.statement(
      select(kPipelineColumns, "FROM pipelines WHERE name = ?1 ORDER BY version DESC LIMIT 1"));
  return one<PipelineRow>(s.bind(1, name), pipeline_row);
}

std::vector<PipelineRow> list_pipelines(Database& db, Page page) {
  auto& s =
      db.statement(select(kPipelineColumns, "FROM pipelines WHERE id > ?1 ORDER BY id LIMIT ?2"));
  return all<PipelineRow>(s.bind(1, page.after_id).bind(2, page.limit), pipeline_row);
}

std::vector<PipelineRow> latest_pipelines_run_on(Database& db, const std::string& run_on) {
  auto& s = db.statement(select(kPipelineColumns,
                                "FROM pipelines p WHERE run_on = ?1 AND version = (SELECT "
                                "MAX(version) FROM pipelines WHERE name = p.name) ORDER BY id"));
  return all<PipelineRow>(s.bind(1, run_on), pipeline_row);
}

Id insert_pipeline_run(Database& db, const PipelineRun& r) {
  return db
      .statement(
          "INSERT INTO pipeline_runs (pipeline_id, name, version, trigger, completed_session, "
          "completion_key, sessions, jobs, created_by, created_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6, "
          "?7, ?8, ?9, ?10) RETURNING id")
      .bind(1, r.pipeline_id)
      .bind(2, r.name)
      .bind(3, r.version)
      .bind(4, r.trigger)
      .bind(5, r.completed_session)
      .bind(6, r.completion_key)
      .bind(7, r.sessions)
      .bind(8, r.jobs)
      .bind(9, r.created_by)
      .bind(10, now_utc())
      .returned_id();
}

std::optional<PipelineRun> find_pipeline_run(Database& db, Id id) {
  auto& s = db.statement(select(kPipelineRunColumns, "FROM pipeline_runs WHERE id = ?1"));
  return one<PipelineRun>(s.bind(1, id), pipeline_run_row);
}

std::vector<PipelineRun> list_pipeline_runs(Database& db, std::optional<Id> pipeline_id,
                                            Page page) {
  auto& s = db.statement(select(kPipelineRunColumns,
                                "FROM pipeline_runs WHERE id > ?1 AND (pipeline_id = ?2 OR "
                                "?2 IS NULL) ORDER BY id LIMIT ?3"));
  return all<PipelineRun>(s.bind(1, page.after_id).bind(2, pipeline_id).bind(3, page.limit),
                          pipeline_run_row);
}

bool pipeline_ran_on_completion(Database& db, Id pipeline_id, Id session, const std::string& key) {
  auto& s = db.statement(
      "SELECT 1 FROM pipeline_runs WHERE trigger = 'session-completed' AND pipeline_id = ?1 AND "
      "completed_session = ?2 AND completion_key = ?3");
  const bool ran = s.bind(1, pipeline_id).bind(2, session).bind(3, key).step();
  s.reset();
  return ran;
}

// ---- reduced-sensor mode ----

void set_session_model(Database& db, Id session, Id job, const std::string& actor) {
  db.statement(
        "INSERT INTO session_models (session_id, job_id, attached_by, attached_at) "
        "VALUES (?1, ?2, ?3, ?4) ON CONFLICT (session_id) DO UPDATE SET job_id = excluded.job_id, "
        "attached_by = excluded.attached_by, attached_at = excluded.attached_at")
      .bind(1, session)
      .bind(2, job)
      .bind(3, actor)
      .bind(4, now_utc())
      .run();
}

bool clear_session_model(Database& db, Id session) {
  db.statement("DELETE FROM session_models WHERE session_id = ?1").bind(1, session).run();
  return changed(db);
}

std::optional<SessionModel> find_session_model(Database& db, Id session) {
  auto& s = db.statement(
      "SELECT session_id, job_id, attached_by, attached_at FROM session_models WHERE session_id = "
      "?1");
  return one<SessionModel>(s.bind(1, session), [](const Statement& r) {
    return SessionModel{r.int64(0), r.int64(1), r.text(2), r.text(3)};
  });
}

void put_trial_prediction(Database& db, Id trial, Id job, const std::vector<double>& joints) {
  db.statement(
        "INSERT INTO trial_predictions (trial_id, job_id, joints) VALUES (?1, ?2, ?3) ON CONFLICT "
        "(trial_id) DO UPDATE SET job_id = excluded.job_id, joints = excluded.joints")
      .bind(1, trial)
      .bind(2, job)
      .bind_blob(3, as_blob(joints))
      .run();
}

std::optional<TrialPrediction> find_trial_prediction(Database& db, Id trial) {
  auto& s = db.statement("SELECT job_id, joints FROM trial_predictions WHERE trial_id = ?1");
  return one<TrialPrediction>(s.bind(1, trial), [](const Statement& r) {
    return TrialPrediction{r.int64(0), blob_array<double>(r, 1)};
  });
}

}  // namespace handlab::storage
