#include <handlab/api/errors.h>
#include <handlab/api/jobs.h>
#include <handlab/api/pipelines.h>
#include <handlab/api/protocols.h>
#include <handlab/api/schema.h>
#include <handlab/storage/access.h>
#include <handlab/storage/analysis.h>

#include <map>

#include "../json_rows.h"

namespace handlab::api {

void ensure_preset_pipelines(storage::Database& db) {
  for (const char* name : kPresetPipelines) {
    const nlohmann::json doc =
        nlohmann::json::parse(*embedded_file(std::string(name) + ".pipeline.json"));
    const Pipeline p = parse_pipeline(doc, name);  // the shipped document obeys the schema
    const auto stored = [&] {
      const auto latest = storage::find_latest_pipeline(db, name);
      return latest && latest->version >= p.version;
    };
    if (stored()) continue;       // read first: once stored, no write lock is taken
    storage::Transaction tx(db);  // two servers starting together store it once
    if (stored()) continue;
    const storage::Id id =
        storage::insert_pipeline(db, {0, p.name, p.version, doc.dump(), p.run_on, "handlab", ""});
    storage::audit(db, "handlab", "create", "pipeline", id,
                   "preset " + p.name + " v" + std::to_string(p.version));
    tx.commit();
  }
}

void ensure_shipped_documents(storage::Database& db) {
  ensure_default_protocol(db);
  ensure_preset_pipelines(db);
}

Pipeline parse_pipeline(const nlohmann::json& doc, const std::string& source) {
  validate_or_throw("pipeline.schema.json", doc, source);
  Pipeline p;
  p.name = doc.at("name");
  p.version = doc.at("version");
  p.run_on = doc.value("run_on", "manual");
  p.completion_inputs = doc.value("completion_inputs", "session");
  std::vector<PipelineStep> steps;
  std::map<std::string, std::size_t> index;
  const auto types = job_types();
  for (std::size_t i = 0; i < doc.at("steps").size(); ++i) {
    const auto& s = doc["steps"][i];
    const std::string at = "/steps/" + std::to_string(i);
    PipelineStep step{s.at("id"), s.at("job"), s.value("params", nlohmann::json::object()),
                      s.value("after", std::vector<std::string>{})};
    if (std::find(types.begin(), types.end(), step.job) == types.end())
      throw InputError(source, 0, at + "/job", "unknown job type '" + step.job + "'");
    try {
      validate_job_params(step.job, step.params);
    } catch (const InputError& e) {
      throw e.within(source, at + "/params");
    }
    if (!index.emplace(step.id, i).second)
      throw InputError(source, 0, at + "/id", "step id '" + step.id + "' is used twice");
    steps.push_back(std::move(step));
  }
  for (std::size_t i = 0; i < steps.size(); ++i)
    for (std::size_t k = 0; k < steps[i].after.size(); ++k)
      if (!index.count(steps[i].after[k]))
        throw InputError(source, 0, "/steps/" + std::to_string(i) + "/after/" + std::to_string(k),
                         "no step '" + steps[i].after[k] + "'");
  // Kahn's order, keeping the document's order among ready steps.
  std::vector<bool> placed(steps.size(), false);
  while (p.steps.size() < steps.size()) {
    bool progressed = false;
    for (std::size_t i = 0; i < steps.size(); ++i) {
      if (placed[i]) continue;
      const bool ready = std::all_of(steps[i].after.begin(), steps[i].after.end(),
                                     [&](const std::string& a) { return placed[index.at(a)]; });
      if (!ready) continue;
      placed[i] = true;
      p.steps.push_back(steps[i]);
      progressed = true;
    }
    if (!progressed) {
      const auto stuck = std::find(placed.begin(), placed.end(), false) - placed.begin();
      throw InputError(source, 0, "/steps/" + std::to_string(stuck) + "/after",
                       "the prerequisites of step '" + steps[static_cast<std::size_t>(stuck)].id +
                           "' form a cycle");
    }
  }
  return p;
}

storage::Id queue_pipeline_run(storage::Database& db, const Pipeline& pipeline,
                               std::optional<storage::Id> pipeline_id,
                               const std::vector<storage::Id>& sessions, const std::string& actor,
                               std::optional<storage::Id> completed_session,
                               std::optional<std::string> completion_key) {
  nlohmann::json jobs = nlohmann::json::array();
  std::map<std::string, storage::Id> job_of;  // steps come after their prerequisites
  for (const auto& step : pipeline.steps) {
    const storage::Id id =
        queue_job(db, step.job, step.params, sessions, std::nullopt, actor,
                  step.job + " (pipeline " + pipeline.name + " v" +
                      std::to_string(pipeline.version) + " step " + step.id + ")");
    for (const auto& after : step.after) storage::add_job_prerequisite(db, id, job_of.at(after));
    job_of[step.id] = id;
    jobs.push_back({{"step", step.id}, {"job_id", id}});
  }
  storage::PipelineRun run;
  run.pipeline_id = pipeline_id;
  run.name = pipeline.name;
  run.version = pipeline.version;
  run.trigger = completed_session ? "session-completed" : "manual";
  run.completed_session = completed_session;
  run.completion_key = std::move(completion_key);
  run.sessions = nlohmann::json(sessions).dump();
  run.jobs = jobs.dump();
  run.created_by = actor;
  return storage::insert_pipeline_run(db, run);
}

std::vector<storage::Id> run_completion_pipelines(storage::Database& db, storage::Id session,
                                                  const std::string& actor) {
  std::vector<storage::Id> runs;
  storage::Transaction tx(db);
  const auto stored = storage::latest_pipelines_run_on(db, "session-completed");
  if (stored.empty() || !session_plan_complete(db, session)) return runs;
  std::string key;  // the accepted trials, in id order
  for (storage::Page page{0, 1000};;) {
    const auto trials =
        storage::list_trials(db, {session, {}, {}, storage::TrialStatus::done}, page);
    if (trials.empty()) break;
    page.after_id = trials.back().id;
    for (const auto& t : trials) key += (key.empty() ? "" : ",") + std::to_string(t.id);
  }
  for (const auto& row : stored) {
    if (storage::pipeline_ran_on_completion(db, row.id, session, key)) continue;
    const Pipeline p = parse_pipeline(nlohmann::json::parse(row.document), row.name);
    std::vector<storage::Id> sessions{session};
    if (p.completion_inputs == "participant") {
      sessions.clear();
      const auto s = storage::find_session(db, session);
      for (storage::Page page{0, 1000};;) {
        const auto list = storage::list_sessions(db, s->participant_id, page);
        if (list.empty()) break;
        page.after_id = list.back().id;
        for (const auto& x : list) sessions.push_back(x.id);
      }
    }
    runs.push_back(queue_pipeline_run(db, p, row.id, sessions, actor, session, key));
  }
  tx.commit();
  return runs;
}

nlohmann::json pipeline_run_json(storage::Database& db, const storage::PipelineRun& run) {
  nlohmann::json jobs = nlohmann::json::parse(run.jobs);
  for (auto& j : jobs) {
    const auto job = storage::find_job(db, j.at("job_id").get<storage::Id>());
    j["status"] = job ? name_of(job->status) : "deleted";
  }
  return {{"id", run.id},
          {"pipeline_id", or_null(run.pipeline_id)},
          {"pipeline", run.name},
          {"version", run.version},
          {"trigger", run.trigger},
          {"completed_session", or_null(run.completed_session)},
          {"sessions", nlohmann::json::parse(run.sessions)},
          {"jobs", std::move(jobs)},
          {"created_by", run.created_by},
          {"created_at", run.created_at}};
}

}  // namespace handlab::api
