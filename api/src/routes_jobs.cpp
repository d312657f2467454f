// Routes of the analysis jobs: start, list, watch, cancel, fetch results and figures.
#include <handlab/api/errors.h>
#include <handlab/api/jobs.h>
#include <handlab/api/pipelines.h>
#include <handlab/api/rest.h>
#include <handlab/storage/access.h>
#include <handlab/storage/analysis.h>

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
           {"worker", j.worker ? json{{"host", j.worker->host}, {"pid", j.worker->pid}} : json()},
           {"figures", storage::job_figure_names(db, j.id)},
           {"tables", storage::job_table_names(db, j.id)},
           {"documents", storage::job_document_names(db, j.id)}};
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

// The pipeline a run names: a document, the id of a stored version or a stored name (newest).
std::pair<Pipeline, std::optional<storage::Id>> requested_pipeline(Context& c) {
  const json& p = c.body.at("pipeline");
  if (p.is_object()) {
    try {
      return {parse_pipeline(p, "request body"), std::nullopt};
    } catch (const InputError& e) {
      throw e.within("request body", "/pipeline");
    }
  }
  const auto row = p.is_string() ? storage::find_latest_pipeline(c.db, p.get<std::string>())
                                 : storage::find_pipeline(c.db, p.get<storage::Id>());
  if (!row) throw InputError("request body", 0, "/pipeline", "no stored pipeline " + p.dump());
  return {parse_pipeline(json::parse(row->document), row->name), row->id};
}

}  // namespace

void Router::add_job_routes() {
  add({"GET", "/api/v1/job-types", "the analysis job types and their parameter schemas",
       Role::viewer, "", "",
       [](Context&) {
         json items = json::array();
         for (const auto& t : job_types())
           items.push_back({{"type", t}, {"params_schema", "jobs." + t + ".schema.json"}});
         return json_response({{"items", items}});
       }})
      .returns(200, "job_types");
  add({"POST", "/api/v1/jobs",
       "queue an analysis job over sessions' accepted trials (202); an identical request on "
       "unchanged samples is answered from the stored result",
       Role::analyst, "application/json", "job-request.schema.json",
       [this](Context& c) {
         const std::string type = c.body.at("type");
         const auto types = job_types();
         if (std::find(types.begin(), types.end(), type) == types.end())
           throw InputError("request body", 0, "/type", "unknown job type '" + type + "'");
         const json params = c.body.value("params", json::object());
         try {
           validate_job_params(type, params);
         } catch (const InputError& e) {
           throw e.within("request body", "/params");
         }
         const std::vector<storage::Id> sessions = requested_sessions(c);
         std::optional<double> limit;
         if (c.body.contains("time_limit_s")) limit = c.body["time_limit_s"].get<double>();
         storage::Transaction tx(c.db);
         const storage::Id id = queue_job(c.db, type, params, sessions, limit, c.actor(), type);
         tx.commit();
         if (jobs_) jobs_->notify();
         Response r = json_response(job_json(c.db, *storage::find_job(c.db, id), false), 202);
         r.headers.emplace_back("Location", "/api/v1/jobs/" + std::to_string(id));
         return r;
       }})
      .returns(202, "job");
  add({"GET", "/api/v1/pipelines", "list stored pipelines (every version)", Role::viewer, "", "",
       [](Context& c) {
         return json_response(page_json(storage::list_pipelines(c.db, c.page()), c.page()));
       }})
      .returns(200, "pipeline_page");
  add({"POST", "/api/v1/pipelines",
       "store a pipeline version (201; 200 when this version is stored with the same document; "
       "409 for a version that is stored with another document or older than the newest)",
       Role::analyst, "application/json", "pipeline.schema.json",
       [](Context& c) {
         const Pipeline p = parse_pipeline(c.body, "request body");
         storage::Transaction tx(c.db);
         if (const auto same = storage::find_pipeline_version(c.db, p.name, p.version)) {
           if (json::parse(same->document) != c.body)
             throw Conflict("pipeline " + p.name + " v" + std::to_string(p.version) +
                            " is stored with another document: give it a new version");
           return json_response(to_json(*same));
         }
         const auto latest = storage::find_latest_pipeline(c.db, p.name);
         if (latest && latest->version > p.version)
           throw Conflict("pipeline " + p.name + " is at v" + std::to_string(latest->version) +
                          "; a new version must be higher");
         const storage::Id id = storage::insert_pipeline(
             c.db, {0, p.name, p.version, c.body.dump(), p.run_on, c.actor(), ""});
         storage::audit(c.db, c.actor(), "create", "pipeline", id,
                        p.name + " v" + std::to_string(p.version));
         tx.commit();
         return json_response(to_json(*storage::find_pipeline(c.db, id)), 201);
       }})
      .returns(201, "pipeline")
      .returns(200, "pipeline");
  add({"GET", "/api/v1/pipelines/{id}", "one stored pipeline version", Role::viewer, "", "",
       [](Context& c) {
         const auto p = storage::find_pipeline(c.db, c.id());
         if (!p) throw NotFound("no pipeline " + std::to_string(c.id()));
         return json_response(to_json(*p));
       }})
      .returns(200, "pipeline");
  add({"POST", "/api/v1/pipeline-runs",
       "queue a pipeline's steps as jobs over sessions, in prerequisite order (202); steps whose "
       "parameters and samples are unchanged are answered from their stored results",
       Role::analyst, "application/json", "pipeline-run.schema.json",
       [this](Context& c) {
         const auto [pipeline, stored] = requested_pipeline(c);
         const std::vector<storage::Id> sessions = requested_sessions(c);
         storage::Transaction tx(c.db);
         const storage::Id run = queue_pipeline_run(c.db, pipeline, stored, sessions, c.actor());
         tx.commit();
         if (jobs_) jobs_->notify();
         Response r =
             json_response(pipeline_run_json(c.db, *storage::find_pipeline_run(c.db, run)), 202);
         r.headers.emplace_back("Location", "/api/v1/pipeline-runs/" + std::to_string(run));
         return r;
       }})
      .returns(202, "pipeline_run");
  add({"GET", "/api/v1/pipeline-runs",
       "list pipeline runs, by hand and on session completion (?pipeline=ID)", Role::viewer, "", "",
       [](Context& c) {
         const auto runs = storage::list_pipeline_runs(c.db, c.query_id("pipeline"), c.page());
         json items = json::array();
         for (const auto& r : runs) items.push_back(pipeline_run_json(c.db, r));
         return json_response(
             {{"items", items},
              {"next_after", runs.size() == static_cast<std::size_t>(c.page().limit)
                                 ? json(runs.back().id)
                                 : json(nullptr)}});
       }})
      .returns(200, "pipeline_run_page")
      .query("pipeline", nlohmann::json::parse(R"({"type": "integer", "minimum": 1})"),
             "one pipeline's runs");
  add({"GET", "/api/v1/pipeline-runs/{id}", "one pipeline run with the status of its jobs",
       Role::viewer, "", "",
       [](Context& c) {
         const auto r = storage::find_pipeline_run(c.db, c.id());
         if (!r) throw NotFound("no pipeline run " + std::to_string(c.id()));
         return json_response(pipeline_run_json(c.db, *r));
       }})
      .returns(200, "pipeline_run");
  add({"GET", "/api/v1/jobs", "list jobs (?status, ?type)", Role::viewer, "", "",
       [](Context& c) {
         json items = json::array();
         const auto jobs = storage::list_jobs(
             c.db,
             {c.query_one_of("status", {"queued", "running", "succeeded", "failed", "cancelled"}),
              c.query("type")},
             c.page());
         for (const auto& j : jobs) items.push_back(job_json(c.db, j, false));
         return json_response(
             {{"items", items},
              {"next_after", jobs.size() == static_cast<std::size_t>(c.page().limit)
                                 ? json(jobs.back().id)
                                 : json(nullptr)}});
       }})
      .returns(200, "job_page")
      .query("status",
             nlohmann::json::parse(
                 R"({"enum": ["queued", "running", "succeeded", "failed", "cancelled"]})"),
             "only jobs in this state")
      .query("type", nlohmann::json::parse(R"({"type": "string"})"), "only jobs of this type");
  add({"GET", "/api/v1/jobs/{id}", "one job with its result document", Role::viewer, "", "",
       [](Context& c) { return json_response(job_json(c.db, existing(c), true)); }})
      .returns(200, "job");
  add({"POST", "/api/v1/jobs/{id}/cancel", "stop a queued or running job (409 once it has ended)",
       Role::analyst, "", "",
       [this](Context& c) {
         const storage::Job j = existing(c);
         if (!storage::request_job_cancel(c.db, j.id))
           throw Conflict("job " + std::to_string(j.id) + " has already " +
                          (j.status == "succeeded" ? "succeeded" : "ended: " + j.status));
         storage::audit(c.db, c.actor(), "cancel", "job", j.id);
         if (jobs_) jobs_->notify();
         return json_response(job_json(c.db, *storage::find_job(c.db, j.id), false));
       }})
      .returns(200, "job");
  add({"GET", "/api/v1/jobs/{id}/figures/{file}",
       "a figure of the job as NAME.svg, NAME.png, NAME.pdf, or NAME.json (the data it was drawn "
       "from)",
       Role::viewer, "", "",
       [](Context& c) {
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
       }})
      .returns(200, "figure")
      .returns_media(200, "image/svg+xml image/png application/pdf");
  add({"GET", "/api/v1/jobs/{id}/tables/{file}", "a table of the job as NAME.csv", Role::viewer, "",
       "",
       [](Context& c) {
         const storage::Job j = existing(c);
         const std::string& file = c.params.at("file");
         const auto csv = file.ends_with(".csv")
                              ? storage::find_job_table(c.db, j.id, file.substr(0, file.size() - 4))
                              : std::nullopt;
         if (!csv) throw NotFound("job " + std::to_string(j.id) + " has no table '" + file + "'");
         Response r{200, "text/csv", *csv, {}, {}};
         r.headers.emplace_back("Content-Disposition", "attachment; filename=\"" + file + "\"");
         return r;
       }})
      .returns_media(200, "text/csv");
  add({"GET", "/api/v1/jobs/{id}/documents/{file}",
       "a document of the job, e.g. a report's report.html (self-contained, printable) or "
       "report.pdf",
       Role::viewer, "", "",
       [](Context& c) {
         const storage::Job j = existing(c);
         const auto d = storage::find_job_document(c.db, j.id, c.params.at("file"));
         if (!d)
           throw NotFound("job " + std::to_string(j.id) + " has no document '" +
                          c.params.at("file") + "'");
         Response r{200, d->media_type, d->content, {}, {}};
         // Our own markup and inline SVG, styled inline: nothing else runs or loads.
         r.headers.emplace_back("Content-Security-Policy",
                                "default-src 'none'; style-src 'unsafe-inline'; img-src data:");
         r.headers.emplace_back("Cache-Control", "private, max-age=31536000, immutable");
         return r;
       }})
      .returns_media(200, "text/html application/pdf");
  add({"GET", "/api/v1/jobs/{id}/events",
       "Server-Sent Events: progress of the job until it ends (then an end event)", Role::viewer,
       "", "",
       [this](Context& c) {
         const storage::Id id = existing(c).id;
         Response r{200, "text/event-stream", "", {}, {}};
         r.headers.emplace_back("Cache-Control", "no-store");
         // The producer runs on this handler thread: the thread's connection stays valid.
         storage::Database* db = &c.db;
         r.stream = [db, id, jobs = jobs_](const Chunk& write) {
           std::string last;
           auto quiet_until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
           for (;;) {
             // Read after taking the count: a change from here on ends the wait below at once.
             const std::uint64_t seen = jobs ? jobs->changes_heard() : 0;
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
             if (std::chrono::steady_clock::now() >= quiet_until) {  // a gone client ends it
               if (!write(": keep-alive\n\n")) return;
               quiet_until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
             }
             if (jobs)
               jobs->wait_for_change(seen, std::chrono::seconds(1));
             else
               std::this_thread::sleep_for(std::chrono::milliseconds(200));
           }
         };
         return r;
       }})
      .returns_media(200, "text/event-stream");
}

}  // namespace handlab::api
