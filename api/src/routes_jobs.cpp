// Routes of the analysis jobs: start, list, watch, cancel, fetch results and figures.
#include <handlab/api/errors.h>
#include <handlab/api/job_requests.h>
#include <handlab/api/jobs.h>
#include <handlab/api/pipelines.h>
#include <handlab/api/rest.h>
#include <handlab/storage/access.h>
#include <handlab/storage/analysis.h>

#include "json_rows.h"

namespace handlab::api {
namespace {

using nlohmann::json;

// The sessions a request body names ("sessions", "participants").
SessionSelection selection(const Context& c) {
  SessionSelection s;
  if (c.body.contains("sessions"))
    s.sessions = c.body.at("sessions").get<std::vector<storage::Id>>();
  if (c.body.contains("participants"))
    s.participants = c.body.at("participants").get<std::vector<std::string>>();
  return s;
}

// 202 with the queued thing's address.
Response queued(json body, const std::string& location) {
  Response r = json_response(body, 202);
  r.headers.emplace_back("Location", location);
  return r;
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
       [](Context& c) {
         std::optional<double> limit;
         if (c.body.contains("time_limit_s")) limit = c.body.at("time_limit_s").get<double>();
         const storage::Job j =
             request_job(c.services(), c.body.at("type"), c.body.value("params", json::object()),
                         selection(c), limit);
         return queued(job_json(c.db, j, false), "/api/v1/jobs/" + std::to_string(j.id));
       }})
      .returns(202, "job");
  add({"GET", "/api/v1/jobs", "list jobs (?status, ?type)", Role::viewer, "", "",
       [](Context& c) {
         const auto jobs = storage::list_jobs(
             c.db, {c.query_as("status", storage::kJobStatus), c.query("type")}, c.page());
         return json_response(page_json(
             jobs, c.page(), [&c](const storage::Job& j) { return job_json(c.db, j, false); }));
       }})
      .returns(200, "job_page")
      .query("status", enum_schema(storage::kJobStatus), "only jobs in this state")
      .query("type", nlohmann::json::parse(R"({"type": "string"})"), "only jobs of this type");
  add({"GET", "/api/v1/jobs/{id}", "one job with its result document", Role::viewer, "", "",
       [](Context& c) {
         return json_response(job_json(c.db, find_existing_job(c.db, c.id()), true));
       }})
      .returns(200, "job");
  add({"POST", "/api/v1/jobs/{id}/cancel", "stop a queued or running job (409 once it has ended)",
       Role::analyst, "", "",
       [](Context& c) {
         return json_response(job_json(c.db, cancel_job(c.services(), c.id()), false));
       }})
      .returns(200, "job");
  add({"GET", "/api/v1/jobs/{id}/events",
       "Server-Sent Events: progress of the job until it ends (then an end event)", Role::viewer,
       "", "",
       [](Context& c) {
         const storage::Id id = find_existing_job(c.db, c.id()).id;
         Response r{200, "text/event-stream", "", {}, {}};
         r.headers.emplace_back("Cache-Control", "no-store");
         // The producer runs on this handler thread: the thread's connection stays valid.
         r.stream = [services = c.services(), id](const Chunk& write) {
           follow_job(
               services, id,
               [&write](const std::string& event, const json& state) {
                 return write("event: " + event + "\ndata: " + state.dump() + "\n\n");
               },
               [&write] { return write(": keep-alive\n\n"); });
         };
         return r;
       }})
      .returns_media(200, "text/event-stream");
}

// A job's outputs: figures in four formats, tables, documents.
void Router::add_job_output_routes() {
  add({"GET", "/api/v1/jobs/{id}/figures/{file}",
       "a figure of the job as NAME.svg, NAME.png, NAME.pdf, or NAME.json (the data it was drawn "
       "from)",
       Role::viewer, "", "",
       [](Context& c) {
         const storage::Job j = find_existing_job(c.db, c.id());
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
         const storage::Job j = find_existing_job(c.db, c.id());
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
         const storage::Job j = find_existing_job(c.db, c.id());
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
}

void Router::add_pipeline_routes() {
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
         const auto [row, created] = store_pipeline(c.services(), c.body);
         return json_response(to_json(row), created ? 201 : 200);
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
       [](Context& c) {
         const storage::PipelineRun run =
             request_pipeline_run(c.services(), c.body.at("pipeline"), selection(c));
         return queued(pipeline_run_json(c.db, run),
                       "/api/v1/pipeline-runs/" + std::to_string(run.id));
       }})
      .returns(202, "pipeline_run");
  add({"GET", "/api/v1/pipeline-runs",
       "list pipeline runs, by hand and on session completion (?pipeline=ID)", Role::viewer, "", "",
       [](Context& c) {
         const auto runs = storage::list_pipeline_runs(c.db, c.query_id("pipeline"), c.page());
         return json_response(page_json(runs, c.page(), [&c](const storage::PipelineRun& r) {
           return pipeline_run_json(c.db, r);
         }));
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
}

}  // namespace handlab::api
