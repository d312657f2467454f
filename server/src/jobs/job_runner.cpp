#include <handlab/api/errors.h>
#include <handlab/api/log.h>
#include <handlab/server/job_runner.h>
#include <handlab/storage/analysis.h>

#include <cmath>
#include <optional>

namespace handlab::server {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

JobRunner::JobRunner(std::string db_path, JobRunnerOptions options)
    : db_path_(std::move(db_path)), options_(options) {
  storage::Database::open(db_path_);  // the error now, not in a thread
  for (int i = 0; i < options_.workers; ++i) workers_.emplace_back([this] { work(); });
  leases_ = std::thread([this] { keep_leases(); });
}

JobRunner::~JobRunner() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  for (auto& w : workers_) w.join();
  leases_.join();
  if (listener_.joinable()) listener_.join();
}

std::uint64_t JobRunner::changes_heard() {
  std::lock_guard lock(changes_mutex_);
  return heard_;
}

void JobRunner::heard() {
  {
    std::lock_guard lock(changes_mutex_);
    ++heard_;
  }
  changed_.notify_all();
}

void JobRunner::wait_for_change(std::uint64_t seen, std::chrono::milliseconds timeout) {
  if (storage::is_postgres_url(db_path_))
    std::call_once(listening_, [this] { listener_ = std::thread([this] { listen(); }); });
  std::unique_lock lock(changes_mutex_);
  // Without the database's notifications, other processes' changes are looked for every 200 ms.
  if (!hears_all_) timeout = std::min(timeout, std::chrono::milliseconds(200));
  changed_.wait_for(lock, timeout, [&] { return heard_ != seen || stop_; });
}

void JobRunner::listen() {
  std::optional<storage::Database> db;
  while (!stop_) {
    try {
      if (!db) {
        db = storage::Database::open(db_path_);
        db->listen(storage::kJobChanges);
        std::lock_guard lock(changes_mutex_);
        hears_all_ = true;
      }
      if (!db->notifications(std::chrono::milliseconds(500)).empty()) heard();
    } catch (const storage::StorageError& e) {  // lost: polled meanwhile, listened again
      {
        std::lock_guard lock(changes_mutex_);
        hears_all_ = false;
      }
      if (db) api::log_warning(std::string("job notifications: ") + e.what() + "; again in 1 s");
      db.reset();
      std::this_thread::sleep_for(std::chrono::seconds(1));
    }
  }
}

// At once (the jobs a stop left running), then at every heartbeat.
void JobRunner::keep_leases() {
  std::optional<storage::Database> db;
  std::unique_lock lock(mutex_);
  do {
    lock.unlock();
    try {
      if (!db) db = storage::Database::open(db_path_);
      storage::renew_job_leases(*db);
      if (const int n = storage::requeue_abandoned_jobs(*db, options_.max_attempts); n > 0) {
        api::log_info(std::to_string(n) + " job(s) of a stopped worker are queued again");
        notify();
      }
    } catch (const storage::StorageError& e) {  // busy or unreachable: at the next beat
      api::log_warning("job leases: the database is busy or unreachable (SQLSTATE " +
                       (e.sqlstate().empty() ? std::to_string(e.code()) : e.sqlstate()) +
                       "), again in 5 s");
      if (db && !db->healthy()) db.reset();
    }
    lock.lock();
  } while (!wake_.wait_for(lock, std::chrono::milliseconds(storage::kJobHeartbeatMs),
                           [&] { return stop_.load(); }));
}

void JobRunner::notify() {
  {
    std::lock_guard lock(mutex_);
    pending_ = true;
  }
  wake_.notify_all();
}

void JobRunner::work() {
  storage::Database db = storage::Database::open(db_path_);
  while (!stop_) {
    std::optional<storage::Job> job;
    try {
      job = storage::claim_job(db, options_.types);
    } catch (const storage::StorageError& e) {  // busy: try again shortly
      api::log_warning(std::string("job queue: ") + e.what());
    }
    if (!job) {
      std::unique_lock lock(mutex_);
      wake_.wait_for(lock, options_.poll, [&] { return stop_ || pending_; });
      pending_ = false;
      continue;
    }
    run(db, std::move(*job));
    notify();  // the steps that came after it may run now, on any idle worker
  }
}

void JobRunner::run(storage::Database& db, storage::Job job) {
  const auto started = Clock::now();
  const std::string started_at = storage::now_utc();
  bool timed_out = false;
  auto last_check = started;
  bool cancel = false;
  api::JobControl control;
  control.threads = options_.threads;
  control.cancelled = [&] {
    if (stop_) return true;
    const auto now = Clock::now();
    if (job.time_limit_s &&
        std::chrono::duration<double>(now - started).count() > *job.time_limit_s)
      return timed_out = true;
    if (now - last_check > std::chrono::milliseconds(200)) {  // the database, now and then
      last_check = now;
      cancel = storage::job_cancel_requested(db, job.id);
    }
    return cancel;
  };
  auto last_progress = started;
  control.progress = [&](double fraction, const std::string& message) {
    const auto now = Clock::now();
    if (now - last_progress < std::chrono::milliseconds(200) && fraction < 1.0) return;
    last_progress = now;
    storage::set_job_progress(db, job, fraction, message);
    heard();
  };
  struct {
    std::vector<storage::JobFigure> figures;
    std::vector<std::pair<std::string, std::string>> tables;  // name, CSV
    std::vector<storage::JobDocument> documents;
  } files;
  try {
    const json inputs = json::parse(job.inputs);
    const auto sessions = inputs.at("sessions").get<std::vector<std::int64_t>>();
    api::JobInput input = api::job_input(db, sessions);
    json provenance = api::job_provenance(input);
    const std::string hash = provenance.at("samples_sha256");
    input.prior = api::stored_outputs(db, sessions, hash);
    json result;
    if (const auto cached = storage::find_result(db, job.request_key, hash)) {
      result = json::parse(*cached->result);
      result["provenance"]["cached_from_job"] = cached->id;
      for (const auto& name : storage::job_figure_names(db, cached->id))
        files.figures.push_back(*storage::find_job_figure(db, cached->id, name));
      for (const auto& name : storage::job_table_names(db, cached->id))
        files.tables.emplace_back(name, *storage::find_job_table(db, cached->id, name));
      for (const auto& name : storage::job_document_names(db, cached->id))
        files.documents.push_back(*storage::find_job_document(db, cached->id, name));
    } else {
      api::JobOutput output = api::run_job(job.type, json::parse(job.params), input, control);
      result = std::move(output.result);
      for (const auto& f : output.figures)
        files.figures.push_back({f.name, api::figures::to_svg(f), api::figures::to_json(f).dump()});
      files.tables = std::move(output.tables);
      files.documents = std::move(output.documents);
      provenance["job_id"] = job.id;
      provenance["attempt"] = job.attempts;
      provenance["started_at"] = started_at;
      provenance["ended_at"] = storage::now_utc();
      result["provenance"].update(provenance);
    }
    job.status = storage::JobStatus::succeeded;
    job.progress = 1.0;
    job.message = "done";
    job.result = result.dump();
    job.samples_sha256 = hash;
  } catch (const api::JobCancelled&) {
    if (stop_) {
      job.status = storage::JobStatus::queued;  // the server is stopping: another start will run it
      job.message = "queued again: the server stopped";
    } else {
      job.status = timed_out ? storage::JobStatus::failed : storage::JobStatus::cancelled;
      job.error = timed_out
                      ? "the time limit of " + std::to_string(*job.time_limit_s) + " s was exceeded"
                      : "cancelled on request";
    }
  } catch (const std::exception& e) {
    job.status = storage::JobStatus::failed;
    job.error = e.what();
  }
  // The end with the files, in one transaction, and only while the job is still this claim's:
  // one whose lease lapsed (its job run again elsewhere) stores nothing. Beside other writers:
  // the end takes the job's row first, which orders two claims, and the files are the job's
  // own rows. Files that cannot be stored (a full disk; still busy after a second try) fail
  // the job.
  bool ours = true;
  const auto store = [&](bool with_files) {
    storage::Transaction tx(db, storage::Transaction::Writers::alongside);
    ours = storage::finish_job(db, job);
    if (!ours) return;
    if (with_files) {
      for (const auto& f : files.figures)
        storage::put_job_figure(db, job.id, f.name, f.svg, f.data);
      for (const auto& [name, csv] : files.tables) storage::put_job_table(db, job.id, name, csv);
      for (const auto& d : files.documents) storage::put_job_document(db, job.id, d);
    }
    tx.commit();
  };
  try {
    try {
      try {
        store(true);
      } catch (const storage::StorageError& e) {
        if (!e.is_busy()) throw;
        store(true);
      }
    } catch (const storage::StorageError& e) {
      job.status = storage::JobStatus::failed;
      job.result.reset();
      job.error = std::string("cannot store its results: ") + e.what();
      store(false);
    }
    heard();
  } catch (const storage::StorageError& e) {
    api::log_error("job " + std::to_string(job.id) + ": cannot store its end: " + e.what());
  }
  api::log_info(
      "job " + std::to_string(job.id) + " (" + job.type + ", attempt " +
      std::to_string(job.attempts) + "): " +
      (ours ? name_of(job.status)
            : "no longer this worker's (run again, or failed): nothing stored") +
      " after " +
      std::to_string(std::lround(std::chrono::duration<double>(Clock::now() - started).count())) +
      " s");
}

}  // namespace handlab::server
