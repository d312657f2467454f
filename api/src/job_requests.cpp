// The job use cases (job_requests.h).
#include <handlab/api/errors.h>
#include <handlab/api/job_requests.h>
#include <handlab/api/jobs.h>
#include <handlab/api/pipelines.h>
#include <handlab/storage/access.h>

#include <algorithm>
#include <thread>

#include "json_rows.h"

namespace handlab::api {
namespace {

using nlohmann::json;

// The pipeline a run names: a document, the id of a stored version or a stored name (newest).
std::pair<Pipeline, std::optional<storage::Id>> requested_pipeline(storage::Database& db,
                                                                   const json& p) {
  if (p.is_object()) {
    try {
      return {parse_pipeline(p, "request body"), std::nullopt};
    } catch (const InputError& e) {
      throw e.within("request body", "/pipeline");
    }
  }
  const auto row = p.is_string() ? storage::find_latest_pipeline(db, p.get<std::string>())
                                 : storage::find_pipeline(db, p.get<storage::Id>());
  if (!row) throw InputError("request body", 0, "/pipeline", "no stored pipeline " + p.dump());
  return {parse_pipeline(json::parse(row->document), row->name), row->id};
}

}  // namespace

std::vector<storage::Id> selected_sessions(storage::Database& db, const SessionSelection& s) {
  std::vector<storage::Id> sessions;
  for (std::size_t i = 0; i < s.sessions.size(); ++i) {
    if (!storage::find_session(db, s.sessions[i]))
      throw InputError("request body", 0, "/sessions/" + std::to_string(i),
                       "no session " + std::to_string(s.sessions[i]));
    sessions.push_back(s.sessions[i]);
  }
  for (std::size_t i = 0; i < s.participants.size(); ++i) {
    const auto p = storage::find_participant_by_code(db, s.participants[i]);
    if (!p)
      throw InputError("request body", 0, "/participants/" + std::to_string(i),
                       "no participant " + s.participants[i]);
    for (const auto& session : storage::list_sessions(db, p->id, {0, 1000}))
      sessions.push_back(session.id);
  }
  if (sessions.empty())
    throw InputError("request body", 0, "/sessions", "the job needs sessions to read");
  std::sort(sessions.begin(), sessions.end());
  sessions.erase(std::unique(sessions.begin(), sessions.end()), sessions.end());
  return sessions;
}

json job_json(storage::Database& db, const storage::Job& j, bool with_result) {
  json out{{"id", j.id},
           {"type", j.type},
           {"params", json::parse(j.params)},
           {"inputs", json::parse(j.inputs)},
           {"status", name_of(j.status)},
           {"progress", j.progress},
           {"message", j.message},
           {"attempts", j.attempts},
           {"time_limit_s", or_null(j.time_limit_s)},
           {"error", or_null(j.error)},
           {"created_by", j.created_by},
           {"created_at", j.created_at},
           {"started_at", or_null(j.started_at)},
           {"ended_at", or_null(j.ended_at)},
           {"worker", j.worker ? json{{"host", j.worker->host}, {"pid", j.worker->pid}} : json()},
           {"figures", storage::job_figure_names(db, j.id)},
           {"tables", storage::job_table_names(db, j.id)},
           {"documents", storage::job_document_names(db, j.id)}};
  if (with_result) out["result"] = j.result ? json::parse(*j.result) : json(nullptr);
  return out;
}

storage::Job find_existing_job(storage::Database& db, storage::Id id) {
  auto j = storage::find_job(db, id);
  if (!j) throw NotFound("no job " + std::to_string(id));
  return *j;
}

storage::Job request_job(const Services& s, const std::string& type, const json& params,
                         const SessionSelection& selection, std::optional<double> time_limit_s) {
  const auto types = job_types();
  if (std::find(types.begin(), types.end(), type) == types.end())
    throw InputError("request body", 0, "/type", "unknown job type '" + type + "'");
  try {
    validate_job_params(type, params);
  } catch (const InputError& e) {
    throw e.within("request body", "/params");
  }
  const std::vector<storage::Id> sessions = selected_sessions(s.db, selection);
  storage::Transaction tx(s.db);
  const storage::Id id = queue_job(s.db, type, params, sessions, time_limit_s, s.actor, type);
  tx.commit();
  s.wake_workers();
  return find_existing_job(s.db, id);
}

storage::Job cancel_job(const Services& s, storage::Id job) {
  const storage::Job j = find_existing_job(s.db, job);
  if (!storage::request_job_cancel(s.db, j.id))
    throw Conflict(
        "job " + std::to_string(j.id) + " has already " +
        (j.status == storage::JobStatus::succeeded ? "succeeded" : "ended: " + name_of(j.status)));
  storage::audit(s.db, s.actor, "cancel", "job", j.id);
  s.wake_workers();
  return find_existing_job(s.db, j.id);
}

void follow_job(const Services& s, storage::Id job,
                const std::function<bool(const std::string& event, const json& state)>& tell,
                const std::function<bool()>& idle, std::chrono::milliseconds quiet) {
  json last;
  auto quiet_until = std::chrono::steady_clock::now() + quiet;
  for (;;) {
    // Read after taking the count: a change from here on ends the wait below at once.
    const std::uint64_t seen = s.jobs ? s.jobs->changes_heard() : 0;
    const auto j = storage::find_job(s.db, job);
    if (!j) return;
    const json state{
        {"status", name_of(j->status)}, {"progress", j->progress}, {"message", j->message}};
    if (state != last && !tell("progress", state)) return;
    last = state;
    if (storage::ended(j->status)) {
      tell("end", state);
      return;
    }
    if (std::chrono::steady_clock::now() >= quiet_until) {
      if (!idle()) return;
      quiet_until = std::chrono::steady_clock::now() + quiet;
    }
    if (s.jobs)
      s.jobs->wait_for_change(seen, std::chrono::seconds(1));
    else
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
}

std::pair<storage::PipelineRow, bool> store_pipeline(const Services& s, const json& document) {
  const Pipeline p = parse_pipeline(document, "request body");
  storage::Transaction tx(s.db);
  if (const auto same = storage::find_pipeline_version(s.db, p.name, p.version)) {
    if (json::parse(same->document) != document)
      throw Conflict("pipeline " + p.name + " v" + std::to_string(p.version) +
                     " is stored with another document: give it a new version");
    return {*same, false};
  }
  const auto latest = storage::find_latest_pipeline(s.db, p.name);
  if (latest && latest->version > p.version)
    throw Conflict("pipeline " + p.name + " is at v" + std::to_string(latest->version) +
                   "; a new version must be higher");
  const storage::Id id = storage::insert_pipeline(
      s.db, {0, p.name, p.version, document.dump(), p.run_on, s.actor, ""});
  storage::audit(s.db, s.actor, "create", "pipeline", id,
                 p.name + " v" + std::to_string(p.version));
  tx.commit();
  return {*storage::find_pipeline(s.db, id), true};
}

storage::PipelineRun request_pipeline_run(const Services& s, const json& pipeline,
                                          const SessionSelection& selection) {
  const auto [parsed, stored] = requested_pipeline(s.db, pipeline);
  const std::vector<storage::Id> sessions = selected_sessions(s.db, selection);
  storage::Transaction tx(s.db);
  const storage::Id run = queue_pipeline_run(s.db, parsed, stored, sessions, s.actor);
  tx.commit();
  s.wake_workers();
  return *storage::find_pipeline_run(s.db, run);
}

}  // namespace handlab::api
