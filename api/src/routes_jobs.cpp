// Routes of the analysis jobs: start, list, watch, cancel, fetch results and figures.
#include <handlab/api/errors.h>
#include <handlab/api/jobs.h>
#include <handlab/api/pipelines.h>
#include <handlab/api/rest.h>

#include <thread>

#include "json_rows.h"

namespace handlab::api {
namespace {

using nlohmann::json;

json job_json(storage::Database& db, const storage::Job& j, bool with_result) {
  json out{{"id", j.id},
           {"type", j.type},
           {"params", json::parse(j.params)},
           {"inputs", json::parse(j.inputs)},
           {"status", j.status},
           {"progress", j.progress},
           {"message", j.message},
           {"attempts", j.attempts},
           {"time_limit_s", or_null(j.time_limit_s)},
           {"error", or_null(j.error)},
           {"created_by", j.created_by},
           {"created_at", j.created_at},
           {"started_at", or_null(j.started_at)},
           {"ended_at", or_null(j.ended_at)},
           {"figures", storage::job_figure_names(db, j.id)},
           {"tables", storage::job_table_names(db, j.id)}};
  if (with_result) out["result"] = j.result ? json::parse(*j.result) : json(nullptr);
  return out;
}

storage::Job existing(Context& c) {
  auto j = storage::find_job(c.db, c.id());
  if (!j) throw NotFound("no job " + std::to_string(c.id()));
  return *j;
}

bool ended(const std::string& status) {
  return status == "succeeded" || status == "failed" || status == "cancelled";
}

// The sessions a request names: "sessions" ids and every session of the "participants" codes,
// sorted; InputError with the pointer of a name that does not exist.
std::vector<storage::Id> requested_sessions(Context& c) {
  std::vector<storage::Id> sessions;
  if (c.body.contains("sessions"))
    for (std::size_t i = 0; i < c.body["sessions"].size(); ++i) {
      const auto id = c.body["sessions"][i].get<storage::Id>();
      if (!storage::find_session(c.db, id))
        throw InputError("request body", 0, "/sessions/" + std::to_string(i),
                         "no session " + std::to_string(id));
      sessions.push_back(id);
    }
  if (c.body.contains("participants"))
    for (std::size_t i = 0; i < c.body["participants"].size(); ++i) {
      const std::string code = c.body["participants"][i];
      const auto p = storage::find_participant_by_code(c.db, code);
      if (!p)
        throw InputError("request body", 0, "/participants/" + std::to_string(i),
                         "no participant " + code);
      for (const auto& s : storage::list_sessions(c.db, p->id, {0, 1000}))
        if (std::find(sessions.begin(), sessions.end(), s.id) == sessions.end())
          sessions.push_back(s.id);
    }
  if (sessions.empty())
    throw InputError("request body", 0, "/sessions", "the job needs sessions to read");
  std::sort(sessions.begin(), sessions.end());
  return sessions;
}

// Queues a job (the caller holds the transaction).
storage::Id queue_job(Context& c, const std::string& type, const json& params,
                      const std::vector<storage::Id>& sessions, std::optional<double> time_limit_s,
                      const std::string& detail) {
  storage::Job j;
  j.type = type;
  j.params = params.dump();
  j.inputs = json{{"sessions", sessions}}.dump();
  j.request_key = job_request_key(type, params, json::parse(j.inputs));
  j.time_limit_s = time_limit_s;
  j.created_by = c.actor();
  const storage::Id id = storage::insert_job(c.db, j);
  storage::audit(c.db, c.actor(), "create", "job", id, detail);
  return id;
}

}  // namespace

void Router::add_job_routes() {
  add({"GET", "/api/v1/job-types", "the analysis job types and their parameter schemas",
       Role::viewer, "", "", [](Context&) {
         json items = json::array();
         for (const auto& t : job_types())
           items.push_back({{"type", t}, {"params_schema", "jobs." + t + ".schema.json"}});
         return json_response({{"items", items}});
       }});
  add({"POST", "/api/v1/jobs",
       "queue an analysis job over sessions' accepted trials (202); an identical request on "
       "unchanged samples is answered from the stored result",
       Role::analyst, "application/json", "job-request.schema.json", [this](Context& c) {
         const std::string type = c.body.at("type");
         const auto types = job_types();
         if (std::find(types.begin(), types.end(), type) == types.end())
           throw InputError("request body", 0, "/type", "unknown job type '" + type + "'");
         const json params = c.body.value("params", json::object());
         try {
           validate_job_params(type, params);
         } catch (const InputError& e) {
           throw InputError("request body", 0, "/params" + e.field(), e.message());
         }
         const std::vector<storage::Id> sessions = requested_sessions(c);
         std::optional<double> limit;
         if (c.body.contains("time_limit_s")) limit = c.body["time_limit_s"].get<double>();
         storage::Transaction tx(c.db);
         const storage::Id id = queue_job(c, type, params, sessions, limit, type);
         tx.commit();
         if (jobs_) jobs_->notify();
         Response r = json_response(job_json(c.db, *storage::find_job(c.db, id), false), 202);
         r.headers.emplace_back("Location", "/api/v1/jobs/" + std::to_string(id));
         return r;
       }});
  add({"POST", "/api/v1/pipeline-runs",
       "queue a pipeline's steps as jobs over sessions, in prerequisite order (202); steps whose "
       "parameters and samples are unchanged are answered from their stored results",
       Role::analyst, "application/json", "pipeline-run.schema.json", [this](Context& c) {
         Pipeline pipeline;
         try {
           pipeline = parse_pipeline(c.body.at("pipeline"), "request body");
         } catch (const InputError& e) {
           throw InputError("request body", 0, "/pipeline" + e.field(), e.message());
         }
         const std::vector<storage::Id> sessions = requested_sessions(c);
         json steps = json::array();
         storage::Transaction tx(c.db);
         for (const auto& step : pipeline.steps)
           steps.push_back({{"step", step.id},
                            {"job_id", queue_job(c, step.job, step.params, sessions, std::nullopt,
                                                 step.job + " (pipeline " + pipeline.name +
                                                     " step " + step.id + ")")}});
         tx.commit();
         if (jobs_) jobs_->notify();
         return json_response({{"pipeline", pipeline.name},
                               {"version", pipeline.version},
                               {"sessions", sessions},
                               {"jobs", std::move(steps)}},
                              202);
       }});
  add({"GET", "/api/v1/jobs", "list jobs (?status, ?type)", Role::viewer, "", "", [](Context& c) {
         json items = json::array();
         const auto jobs = storage::list_jobs(c.db, {c.query("status"), c.query("type")}, c.page());
         for (const auto& j : jobs) items.push_back(job_json(c.db, j, false));
         return json_response(
             {{"items", items},
              {"next_after", jobs.size() == static_cast<std::size_t>(c.page().limit)
                                 ? json(jobs.back().id)
                                 : json(nullptr)}});
       }});
  add({"GET", "/api/v1/jobs/{id}", "one job with its result document", Role::viewer, "", "",
       [](Context& c) { return json_response(job_json(c.db, existing(c), true)); }});
  add({"POST", "/api/v1/jobs/{id}/cancel", "stop a queued or running job (409 once it has ended)",
       Role::analyst, "", "", [this](Context& c) {
         const storage::Job j = existing(c);
         if (!storage::request_job_cancel(c.db, j.id))
           throw Conflict("job " + std::to_string(j.id) + " has already " +
                          (j.status == "succeeded" ? "succeeded" : "ended: " + j.status));
         storage::audit(c.db, c.actor(), "cancel", "job", j.id);
         if (jobs_) jobs_->notify();
         return json_response(job_json(c.db, *storage::find_job(c.db, j.id), false));
       }});
  add({"GET", "/api/v1/jobs/{id}/figures/{file}",
       "a figure of the job as NAME.svg, NAME.png, NAME.pdf, or NAME.json (the data it was drawn "
       "from)",
       Role::viewer, "", "", [](Context& c) {
         const storage::Job j = existing(c);
         const std::string& file = c.params.at("file");
         const auto dot = file.rfind('.');
         const std::string name = file.substr(0, dot),
                           ext = dot == file.npos ? "" : file.substr(dot);
         const auto f = storage::find_job_figure(c.db, j.id, name);
         if (!f) throw NotFound("job " + std::to_string(j.id) + " has no figure '" + name + "'");
         Response r;
         if (ext == ".svg")
           r = {200, "image/svg+xml", f->svg, {}, {}};
         else if (ext == ".png")
           r = {200, "image/png", figures::svg_to_png(f->svg), {}, {}};
         else if (ext == ".pdf")
           r = {200, "application/pdf", figures::svg_to_pdf(f->svg), {}, {}};
         else if (ext == ".json")
           r = {200, "application/json", f->data, {}, {}};
         else
           throw NotFound("figures come as .svg, .png, .pdf or .json");
         r.headers.emplace_back("Cache-Control", "private, max-age=31536000, immutable");
         return r;
       }});
  add({"GET", "/api/v1/jobs/{id}/tables/{file}", "a table of the job as NAME.csv", Role::viewer, "",
       "", [](Context& c) {
         const storage::Job j = existing(c);
         const std::string& file = c.params.at("file");
         const auto csv = file.ends_with(".csv")
                              ? storage::find_job_table(c.db, j.id, file.substr(0, file.size() - 4))
                              : std::nullopt;
         if (!csv) throw NotFound("job " + std::to_string(j.id) + " has no table '" + file + "'");
         Response r{200, "text/csv", *csv, {}, {}};
         r.headers.emplace_back("Content-Disposition", "attachment; filename=\"" + file + "\"");
         return r;
       }});
  add({"GET", "/api/v1/jobs/{id}/events",
       "Server-Sent Events: progress of the job until it ends (then an end event)", Role::viewer,
       "", "", [this](Context& c) {
         const storage::Id id = existing(c).id;
         Response r{200, "text/event-stream", "", {}, {}};
         r.headers.emplace_back("Cache-Control", "no-store");
         // The producer runs on this handler thread: the thread's connection stays valid.
         storage::Database* db = &c.db;
         r.stream = [db, id](const Chunk& write) {
           std::string last;
           for (int tick = 1;; ++tick) {
             const auto j = storage::find_job(*db, id);
             if (!j) return;
             const json e{
                 {"status", j->status}, {"progress", j->progress}, {"message", j->message}};
             const std::string text = e.dump();
             if (text != last && !write("event: progress\ndata: " + text + "\n\n")) return;
             last = text;
             if (ended(j->status)) {
               write("event: end\ndata: " + text + "\n\n");
               return;
             }
             if (tick % 25 == 0 && !write(": keep-alive\n\n")) return;  // a gone client ends it
             std::this_thread::sleep_for(std::chrono::milliseconds(200));
           }
         };
         return r;
       }});
}

}  // namespace handlab::api
