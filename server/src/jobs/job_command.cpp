// `handlab job run TYPE`: an analysis job on a recording file or on stored sessions, with no
// server: for scripts, cron lines and CI pipelines.
#include <handlab/api/errors.h>
#include <handlab/api/io/boresight_csv.h>
#include <handlab/api/io/gzip.h>
#include <handlab/api/jobs.h>
#include <handlab/api/rest.h>
#include <handlab/api/schema.h>
#include <handlab/storage/analysis.h>

#include <charconv>
#include <chrono>
#include <filesystem>
#include <iterator>
#include <sstream>

#include "../command_impl.h"

namespace handlab::server::detail {
namespace {

namespace fs = std::filesystem;

nlohmann::json parse_params(const Args& a) {
  if (a.has("--params") && a.has("--params-file"))
    throw UsageError("give --params or --params-file, not both");
  const std::string source = a.has("--params-file") ? a.get("--params-file", "") : "--params";
  if (!a.has("--params-file")) return api::parse_json(a.get("--params", "{}"), source);
  const auto in = api::io::open_input(source);
  return api::parse_json(std::string(std::istreambuf_iterator<char>(*in), {}), source);
}

}  // namespace

int job_threads(const Args& a) {
  const int n = a.integer("--threads", api::default_job_threads());
  if (n < 1 || n > 64) throw UsageError("--threads must be 1..64");
  return n;
}

std::vector<std::int64_t> requested_sessions(const Args& a, storage::Database& db) {
  std::vector<std::int64_t> sessions;
  if (a.has("--session") && a.has("--participant"))
    throw UsageError("give --session or --participant, not both");
  if (a.has("--session")) {
    std::istringstream list(a.get("--session", ""));
    for (std::string id; std::getline(list, id, ',');) {
      std::int64_t v = 0;
      const auto [end, ec] = std::from_chars(id.data(), id.data() + id.size(), v);
      if (ec != std::errc() || end != id.data() + id.size() || v < 1)
        throw UsageError("--session needs session ids separated by commas, got '" + id + "'");
      sessions.push_back(v);
    }
  } else if (a.has("--participant")) {
    const auto p = storage::find_participant_by_code(db, a.get("--participant", ""));
    if (!p) throw UsageError("no participant " + a.get("--participant", ""));
    for (const auto& s : storage::list_sessions(db, p->id, {0, 1000})) sessions.push_back(s.id);
  } else {
    throw UsageError("with --db give --session or --participant");
  }
  std::sort(sessions.begin(), sessions.end());
  return sessions;
}

void write_job_files(const std::filesystem::path& dir, const nlohmann::json& result,
                     const std::vector<storage::JobFigure>& figures,
                     const std::vector<std::pair<std::string, std::string>>& tables,
                     const std::vector<storage::JobDocument>& documents) {
  fs::create_directories(dir);
  const auto write = [&](const std::string& name, const std::string& content) {
    AtomicFile file((dir / name).string());
    file.stream() << content;
    file.commit();
  };
  for (const auto& f : figures) {
    write(f.name + ".svg", f.svg);
    write(f.name + ".png", api::figures::svg_to_png(f.svg));
    write(f.name + ".pdf", api::figures::svg_to_pdf(f.svg));
    write(f.name + ".json", f.data);
  }
  for (const auto& [name, csv] : tables) write(name + ".csv", csv);
  for (const auto& d : documents) write(d.name, d.content);
  if (!result.is_null()) write("result.json", result.dump(1) + "\n");
}

const char* const kJobUsage =
    R"(usage: handlab job run TYPE (--csv FILE | --db DB (--session ID[,ID...] | --participant CODE))
                        [--boresight B.csv] [--rate HZ] [--params JSON | --params-file F]
                        [--out DIR] [--json] [--threads N]

Runs an analysis job without a server. TYPE is one of GET /api/v1/job-types:
joint-angles, validation, pca, autoencoder, joint-ranking, sensor-reduction or report.

  --csv FILE        a recording in the long or wide CSV of SPEC §8 (FILE.gz is read as gzip)
  --boresight B.csv with --csv: the boresight (station,qw,qx,qy,qz; default identity)
  --rate HZ         with --csv: the sample rate (default 100)
  --db DB           stored sessions: the accepted trials of --session IDs, or of every session
                    of --participant CODE, each with its own boresight
  --params JSON     the job's parameters (schemas/jobs/TYPE.schema.json; defaults from SPEC)
  --out DIR         writes DIR/result.json, each figure as NAME.svg, .png, .pdf and .json
                    (its data), each table as NAME.csv and each document (a report's
                    report.html and report.pdf); the directory is created
  --json            prints the result document on standard output
  --threads N       threads the job may use (default 2, or 1 on a one-core machine); the
                    result is the same bits whatever N, and its provenance says which

Bad input or parameters stop with what and where, exit code 2, and nothing written.
)";

int job_command(std::span<char* const> argv, std::ostream& out, std::ostream& err) {
  const Args a = parse_args(argv,
                            {"--csv", "--db", "--session", "--participant", "--boresight", "--rate",
                             "--params", "--params-file", "--out", "--threads"},
                            {"--json"});
  if (a.positional.size() != 2 || a.positional[0] != "run")
    throw UsageError("expected: handlab job run TYPE ...");
  const std::string type = a.positional[1];
  const auto types = api::job_types();
  if (std::find(types.begin(), types.end(), type) == types.end())
    throw UsageError("unknown job type '" + type + "'");
  if (a.has("--csv") == a.has("--db")) throw UsageError("give --csv FILE or --db DB");
  if (!a.has("--out") && !a.has("--json")) throw UsageError("give --out DIR, --json or both");
  try {
    const nlohmann::json params = parse_params(a);
    api::validate_job_params(type, params);
    api::JobInput input;
    std::optional<storage::Database> db;
    std::vector<std::int64_t> sessions;
    if (a.has("--csv")) {
      const std::string path = a.get("--csv", "");
      const auto recording = api::io::read_recording_csv(*api::io::open_input(path), path);
      analysis::Boresight b = analysis::identity_boresight();
      if (a.has("--boresight")) {
        b = api::io::read_boresight_csv(*api::io::open_input(a.get("--boresight", "")),
                                        a.get("--boresight", ""));
      }
      input = api::job_input(recording, b, a.number("--rate", 100.0), path);
    } else {
      db = storage::Database::open(existing_db(a));
      sessions = requested_sessions(a, *db);
      input = api::job_input(*db, sessions);
    }
    nlohmann::json provenance = api::job_provenance(input);
    if (db) input.prior = api::stored_outputs(*db, sessions, provenance.at("samples_sha256"));
    const auto started = std::chrono::system_clock::now();
    api::JobControl control;
    control.threads = job_threads(a);
    control.progress = [&err](double fraction, const std::string& message) {
      err << "handlab job: " << static_cast<int>(fraction * 100) << "% " << message << '\n';
    };
    api::JobOutput output = api::run_job(type, params, input, control);
    nlohmann::json& result = output.result;
    provenance["started_at"] = storage::now_utc();
    provenance["seconds"] =
        std::chrono::duration<double>(std::chrono::system_clock::now() - started).count();
    result["provenance"].update(provenance);
    if (a.has("--out")) {
      std::vector<storage::JobFigure> figures;
      for (const auto& f : output.figures)
        figures.push_back(
            {f.name, api::figures::to_svg(f), api::figures::to_json(f).dump(1) + "\n"});
      write_job_files(a.get("--out", ""), result, figures, output.tables, output.documents);
    }
    if (a.has("--json")) out << result.dump() << '\n';
    return kExitOk;
  } catch (const api::InputError& e) {
    err << "handlab job: " << e.what() << '\n';
    return kExitBadInput;
  }
}

}  // namespace handlab::server::detail
