#pragma once
// Pipelines: a named, versioned list of jobs with prerequisites (schemas/pipeline.schema.json).
#include <handlab/storage/analysis.h>
#include <handlab/storage/study.h>

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace handlab::api {

struct PipelineStep {
  std::string id;
  std::string job;  // job type
  nlohmann::json params = nlohmann::json::object();
  std::vector<std::string> after;
};

struct Pipeline {
  std::string name;
  int version = 1;
  std::string run_on = "manual";  // manual | session-completed
  // What a run on session completion reads: the "session" or every session of its "participant".
  std::string completion_inputs = "session";
  std::vector<PipelineStep> steps;  // in an order that runs every step after its prerequisites
};

// Checks the document (schema, known job types with valid parameters, unique step ids, known and
// acyclic prerequisites) and orders its steps. Throws InputError (source) with the JSON pointer.
Pipeline parse_pipeline(const nlohmann::json& doc, const std::string& source);

// The shipped presets (api/pipelines/*.pipeline.json: "shenoy2022", the paper's analysis with
// its frame-level splits, and "shenoy2022-grouped", the same on trial-grouped splits), stored when
// the database has no version of them as new. Run at every start, like the default protocol.
inline constexpr const char* kPresetPipelines[] = {"shenoy2022", "shenoy2022-grouped"};
void ensure_preset_pipelines(storage::Database& db);
// What a database holds from the start: the default protocol and the preset pipelines.
void ensure_shipped_documents(storage::Database& db);

// Queues the pipeline's steps as jobs over the sessions, in order, and records the run (the
// caller holds a transaction). Returns the run's id.
storage::Id queue_pipeline_run(storage::Database& db, const Pipeline& pipeline,
                               std::optional<storage::Id> pipeline_id,
                               const std::vector<storage::Id>& sessions, const std::string& actor,
                               std::optional<storage::Id> completed_session = std::nullopt,
                               std::optional<std::string> completion_key = std::nullopt);

// After a trial of the session has been accepted: once the session's plan is complete, runs
// every stored pipeline whose newest version runs on "session-completed", once per pipeline
// version and set of accepted trials (a trial repeated after completion runs it again). Returns
// the runs queued (none most of the time). Holds its own transaction.
std::vector<storage::Id> run_completion_pipelines(storage::Database& db, storage::Id session,
                                                  const std::string& actor);

// A stored run with the status of each of its jobs.
nlohmann::json pipeline_run_json(storage::Database& db, const storage::PipelineRun& run);

}  // namespace handlab::api
