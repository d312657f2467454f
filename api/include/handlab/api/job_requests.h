#pragma once
// The job use cases, whatever asks for them: queue an analysis job or a pipeline's run over
// sessions, cancel a job, follow it until it ends, store a pipeline version; and a job's answer.
// (The jobs themselves, and how one runs, are jobs.h's; pipelines.h reads their documents.)
#include <handlab/api/services.h>
#include <handlab/storage/analysis.h>

#include <chrono>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace handlab::api {

// The sessions a request names: ids, and every session of participants named by code.
struct SessionSelection {
  std::vector<storage::Id> sessions;
  std::vector<std::string> participants;
};
// Their ids, sorted, each once. InputError at /sessions/I or /participants/I for one that does
// not exist, at /sessions when they come to none.
std::vector<storage::Id> selected_sessions(storage::Database& db, const SessionSelection& s);

// A job as answered (answers: job), with its result document when `with_result`.
nlohmann::json job_json(storage::Database& db, const storage::Job& j, bool with_result);
storage::Job find_existing_job(storage::Database& db, storage::Id id);  // NotFound

// Queues a job over the sessions' accepted trials and wakes the workers. InputError at /type for
// an unknown type, within /params for parameters its schema refuses.
storage::Job request_job(const Services& s, const std::string& type, const nlohmann::json& params,
                         const SessionSelection& sessions, std::optional<double> time_limit_s);
// Asks a queued or running job to stop (Conflict once it has ended).
storage::Job cancel_job(const Services& s, storage::Id job);

// Tells the job's {status, progress, message}: as event "progress" at once and each time it
// changes, then as "end" once it has ended. `idle` is called every `quiet` (a gone client ends it
// by returning false, as `tell` does). Returns when the job has ended or is gone.
void follow_job(
    const Services& s, storage::Id job,
    const std::function<bool(const std::string& event, const nlohmann::json& state)>& tell,
    const std::function<bool()>& idle, std::chrono::milliseconds quiet = std::chrono::seconds(5));

// Stores a pipeline version: its row, and whether it is new (false: this version was stored with
// the same document already). Conflict for a version stored with another document, or older
// than the newest.
std::pair<storage::PipelineRow, bool> store_pipeline(const Services& s,
                                                     const nlohmann::json& document);
// Queues the steps of a pipeline (a document, the id of a stored version or a stored name: its
// newest) as jobs over the sessions, in prerequisite order. InputError within /pipeline.
storage::PipelineRun request_pipeline_run(const Services& s, const nlohmann::json& pipeline,
                                          const SessionSelection& sessions);

}  // namespace handlab::api
