// `handlab pipeline run FILE`: a pipeline's jobs in order over stored sessions, each result kept
// in the database; a step whose parameters and input samples are unchanged since its stored
// result is skipped.
#include <handlab/api/errors.h>
#include <handlab/api/figures/figure.h>
#include <handlab/api/io/gzip.h>
#include <handlab/api/jobs.h>
#include <handlab/api/pipelines.h>
#include <handlab/api/schema.h>
#include <handlab/storage/access.h>
#include <handlab/storage/analysis.h>

#include <filesystem>
#include <iterator>
#include <set>

#include "../command_impl.h"

namespace handlab::server::detail {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// A stored job's result, figures and tables into `dir`.
void write_stored(storage::Database& db, storage::Id job, const fs::path& dir) {
  std::vector<storage::JobFigure> figures;
  for (const auto& name : storage::job_figure_names(db, job))
    figures.push_back(*storage::find_job_figure(db, job, name));
  std::vector<std::pair<std::string, std::string>> tables;
  for (const auto& name : storage::job_table_names(db, job))
    tables.emplace_back(name, *storage::find_job_table(db, job, name));
  std::vector<storage::JobDocument> documents;
  for (const auto& name : storage::job_document_names(db, job))
    documents.push_back(*storage::find_job_document(db, job, name));
  write_job_files(dir, json::parse(*storage::find_job(db, job)->result), figures, tables,
                  documents);
  // A report's documents also at the top of the pipeline's output.
  if (storage::find_job(db, job)->type == "report" && dir.has_parent_path())
    write_job_files(dir.parent_path(), nullptr, {}, {}, documents);
}

}  // namespace

const char* const kPipelineUsage =
    R"(usage: handlab pipeline run FILE|NAME --db DB (--session ID[,ID...] | --participant CODE)
                             [--out DIR] [--force] [--threads N]

Runs a pipeline (schemas/pipeline.schema.json: named, versioned steps, each a job with its
parameters and the steps it comes after) over the accepted trials of the sessions: a file, or
the newest stored version of NAME. The presets shenoy2022 (the paper's analysis, its frame-level
splits) and shenoy2022-grouped (the same on trial-grouped splits) end with a report: DIR/report.html
and DIR/report.pdf. Each result
is stored in the database like a job of the server's; a step whose parameters and input samples
are unchanged since its stored result is skipped (--force runs it anyway).

  --out DIR   writes DIR/STEP/result.json, its figures (.svg, .png, .pdf, .json), tables (.csv)
              and documents; a report step's documents also as DIR/report.html and .pdf
  --threads N threads each step may use (default 2, or 1 on a one-core machine); the results
              are the same bits whatever N
)";

int pipeline_command(std::span<char* const> argv, std::ostream& out, std::ostream& err) {
  const Args a =
      parse_args(argv, {"--db", "--session", "--participant", "--out", "--threads"}, {"--force"});
  if (a.positional.size() != 2 || a.positional[0] != "run")
    throw UsageError("expected: handlab pipeline run FILE ...");
  if (!a.has("--db")) throw UsageError("--db is required");
  const std::string file = a.positional[1];
  const int threads = job_threads(a);
  try {
    storage::Database db = storage::Database::open(existing_db(a));
    // A file, or the name of a stored pipeline (the presets are stored first).
    json doc;
    if (fs::exists(file) || file.find('/') != std::string::npos || file.ends_with(".json")) {
      const auto in = api::io::open_input(file);
      doc = api::parse_json(std::string(std::istreambuf_iterator<char>(*in), {}), file);
    } else {
      api::ensure_preset_pipelines(db);
      const auto stored = storage::find_latest_pipeline(db, file);
      if (!stored) {
        std::set<std::string> names;
        for (const auto& p : storage::list_pipelines(db, {0, 1000})) names.insert(p.name);
        std::string known;
        for (const auto& n : names) known += (known.empty() ? "" : ", ") + n;
        throw UsageError("no file and no stored pipeline named '" + file + "' (stored: " + known +
                         ")");
      }
      doc = json::parse(stored->document);
    }
    const api::Pipeline pipeline = api::parse_pipeline(doc, file);
    const auto sessions = requested_sessions(a, db);
    api::JobInput input = api::job_input(db, sessions);
    json provenance = api::job_provenance(input);
    const std::string hash = provenance.at("samples_sha256");
    input.prior = api::stored_outputs(db, sessions, hash);
    const json inputs{{"sessions", sessions}};
    for (const auto& step : pipeline.steps) {
      const std::string key = api::job_request_key(step.job, step.params, inputs);
      storage::Id id = 0;
      if (const auto stored = storage::find_result(db, key, hash); stored && !a.has("--force")) {
        id = stored->id;
        out << "step " << step.id << " (" << step.job << "): unchanged since job " << id
            << ", skipped\n";
      } else {
        api::JobControl control;
        control.threads = threads;
        control.progress = [&](double f, const std::string& m) {
          err << "handlab pipeline: " << step.id << ": " << static_cast<int>(f * 100) << "% " << m
              << '\n';
        };
        const std::string started = storage::now_utc();
        api::JobOutput o = api::run_job(step.job, step.params, input, control);
        json p = provenance;
        p["pipeline"] = {{"name", pipeline.name}, {"version", pipeline.version}, {"step", step.id}};
        p["started_at"] = started;
        p["ended_at"] = storage::now_utc();
        o.result["provenance"].update(p);
        storage::Job j;
        j.type = step.job;
        j.params = step.params.dump();
        j.inputs = inputs.dump();
        j.request_key = key;
        j.status = storage::JobStatus::succeeded;
        j.progress = 1.0;
        j.message = "done";
        j.attempts = 1;
        j.result = o.result.dump();
        j.samples_sha256 = hash;
        j.created_by = "pipeline " + pipeline.name;
        j.started_at = started;
        j.ended_at = storage::now_utc();
        storage::Transaction tx(db);
        id = storage::insert_job(db, j);
        for (const auto& f : o.figures)
          storage::put_job_figure(db, id, f.name, api::figures::to_svg(f),
                                  api::figures::to_json(f).dump());
        for (const auto& [name, csv] : o.tables) storage::put_job_table(db, id, name, csv);
        for (const auto& d : o.documents) storage::put_job_document(db, id, d);
        storage::audit(db, "cli", "run", "job", id,
                       "pipeline " + pipeline.name + " step " + step.id);
        tx.commit();
        out << "step " << step.id << " (" << step.job << "): ran as job " << id << '\n';
      }
      if (a.has("--out")) write_stored(db, id, fs::path(a.get("--out", "")) / step.id);
    }
    return kExitOk;
  } catch (const api::InputError& e) {
    err << "handlab pipeline: " << e.what() << '\n';
    return kExitBadInput;
  }
}

}  // namespace handlab::server::detail
