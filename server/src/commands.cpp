#include <handlab/api/auth.h>
#include <handlab/api/errors.h>
#include <handlab/api/io/boresight_csv.h>
#include <handlab/api/io/recording_csv.h>
#include <handlab/api/joints.h>
#include <handlab/api/log.h>
#include <handlab/api/version.h>
#include <handlab/server/commands.h>
#include <handlab/server/http.h>
#include <handlab/storage/access.h>
#include <signal.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <thread>

#include "command_impl.h"

namespace handlab::server {
namespace {

namespace fs = std::filesystem;

// The web pages' default place, found beside the running executable: <exe dir>/share/handlab/web
// (the build tree, where CMake links it to the source's web/) or <exe dir>/../share/handlab/web
// (installed: bin/handlab and share/handlab/web). The first that is a directory; else the
// installed place (the start then says it does not exist).
std::string default_web_dir() {
  std::error_code e;
  const fs::path exe = fs::read_symlink("/proc/self/exe", e);
  const fs::path dir = e ? fs::path(".") : exe.parent_path();
  const fs::path candidates[] = {dir / "share" / "handlab" / "web",
                                 dir.parent_path() / "share" / "handlab" / "web"};
  for (const fs::path& c : candidates)
    if (fs::is_directory(c, e)) return c.string();
  return candidates[1].string();
}

int version(std::span<char* const> argv, std::ostream& out, std::ostream&) {
  parse_args(argv, {}, {});
  out << api::version_string() << '\n';
  return kExitOk;
}

// ---- serve ---------------------------------------------------------------------------------

constexpr const char* kServeUsage =
    R"(usage: handlab serve [--db PATH] [--port N] [--bind ADDR] [--web DIR] [--threads N] [--max-body-mb N]
                    [--max-connections N] [--display-hz HZ] [--job-workers N] [--no-worker]
                    [--min-free-mb N] [--tls-cert FILE --tls-key FILE] [--log-level LEVEL]

Starts the HandLab server: the REST API under /api/v1, /healthz, and the web pages.

  --db PATH      SQLite database file, created with its directory if missing, or a
                 PostgreSQL URL (postgresql://USER@HOST/DB; the database must exist)
                 (default ./data/handlab.sqlite)
  --port N       TCP port; 0 picks a free one (default 8080)
  --bind ADDR    address to listen on (default 127.0.0.1; 0.0.0.0 for every interface)
  --web DIR      directory of the static web pages (default: share/handlab/web beside the
                 executable, or in its parent directory when installed)
  --threads N    API requests handled at once (default 32; each open live stream holds one,
                 and all but 4 may)
  --max-connections N  open connections (default 512; more are answered 503 at once)
  --display-hz HZ  frames per second on the live streams (default 25)
  --job-workers N  analysis jobs run at once (default 1)
  --no-worker      run no jobs here: they are queued for handlab worker (or another server)
  --max-body-mb N  largest request body accepted, in MiB (default 512; larger get 413)
  --min-free-mb N  free space kept on the database's disk: a trial that would leave less is
                 refused with 409 (default 64)
  --tls-cert FILE  serve HTTPS (TLS 1.2 or later) with this PEM certificate chain
  --tls-key FILE   and this PEM private key (both or neither)
  --log-level LEVEL  debug, info (default), warning or error: the least the log on standard
                 error says (each line naming its request, as the answer's X-Request-Id does)

Every /api route but /api/v1/version and /api/v1/openapi.json needs a bearer token (handlab
token create).
Prints "listening on http://ADDR:PORT" (https:// with TLS) once it accepts connections; stops cleanly on
SIGINT or SIGTERM.
)";

int serve(std::span<char* const> argv, std::ostream& out, std::ostream& err) {
  const Args a = parse_args(
      argv,
      {"--db", "--port", "--bind", "--web", "--threads", "--max-body-mb", "--max-connections",
       "--display-hz", "--job-workers", "--min-free-mb", "--tls-cert", "--tls-key", "--log-level"},
      {"--no-worker"});
  if (!a.positional.empty()) throw UsageError("unexpected argument '" + a.positional[0] + "'");
  try {
    api::set_log_level(api::log_level_from(a.get("--log-level", "info")));
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--log-level: ") + e.what());
  }
  HttpConfig config;
  config.bind = a.get("--bind", config.bind);
  config.port = a.integer("--port", config.port);
  config.threads = a.integer("--threads", config.threads);
  config.display_hz = a.number("--display-hz", config.display_hz);
  config.job_workers = a.integer("--job-workers", config.job_workers);
  if (config.job_workers < 1 || config.job_workers > 64)
    throw UsageError("--job-workers must be 1..64");
  if (a.has("--no-worker")) config.job_workers = 0;
  if (!(config.display_hz >= 1 && config.display_hz <= 240))
    throw UsageError("--display-hz must be 1..240");
  config.web_dir = a.has("--web") ? a.get("--web", "") : default_web_dir();
  if (config.port < 0 || config.port > 65535) throw UsageError("--port must be 0..65535");
  if (config.threads < 1 || config.threads > 256) throw UsageError("--threads must be 1..256");
  config.max_connections = a.integer("--max-connections", config.max_connections);
  if (config.max_connections < 1 || config.max_connections > 10000)
    throw UsageError("--max-connections must be 1..10000");
  config.db_path = a.get("--db", "./data/handlab.sqlite");
  if (config.db_path == ":memory:") throw UsageError("--db must be a file (threads share it)");
  const int max_body_mb = a.integer("--max-body-mb", 512);
  if (max_body_mb < 1 || max_body_mb > 4096) throw UsageError("--max-body-mb must be 1..4096");
  config.max_body_bytes = static_cast<std::size_t>(max_body_mb) << 20;
  const int min_free_mb = a.integer("--min-free-mb", 64);
  if (min_free_mb < 0 || min_free_mb > 1 << 20)
    throw UsageError("--min-free-mb must be 0..1048576");
  config.min_free_bytes = static_cast<std::uint64_t>(min_free_mb) << 20;
  config.tls_cert = a.get("--tls-cert", "");
  config.tls_key = a.get("--tls-key", "");
  if (config.tls_cert.empty() != config.tls_key.empty())
    throw UsageError("--tls-cert and --tls-key go together");
  const std::string scheme = config.tls_cert.empty() ? "http" : "https";
  if (const fs::path dir = fs::path(config.db_path).parent_path();
      !storage::is_postgres_url(config.db_path) && !dir.empty())
    fs::create_directories(dir);

  // SIGINT/SIGTERM are taken by one thread that stops the server; every other thread blocks them.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  HttpServer server(config);
  server.bind();
  std::thread stopper([&] {
    int sig = 0;
    sigwait(&signals, &sig);
    server.stop();
  });
  out << "listening on " << scheme << "://" << config.bind << ":" << server.port() << " (database "
      << storage::without_password(config.db_path) << ")" << std::endl;
  try {  // A database without tokens: a one-time admin login, shown here only.
    storage::Database db = storage::Database::open(config.db_path);
    if (const auto code = api::first_run_login_code(db)) {
      std::string host = config.bind == "0.0.0.0" ? "127.0.0.1"
                         : config.bind == "::"    ? "::1"
                                                  : config.bind;
      if (host.find(':') != std::string::npos) host = "[" + host + "]";  // IPv6
      out << "first run: log in as admin at " << scheme << "://" << host << ":" << server.port()
          << "/#login=" << *code << " (once, within an hour; more with handlab token create)"
          << std::endl;
    }
  } catch (const std::exception& e) {  // it still serves: log in with a token
    err << "handlab serve: no first-run login: " << e.what() << '\n';
  }
  server.serve();
  // serve() also returns if the server fails; wake the stopper so it can be joined.
  pthread_kill(stopper.native_handle(), SIGTERM);
  stopper.join();
  err << "handlab serve: stopped\n";
  return kExitOk;
}

// ---- joints --------------------------------------------------------------------------------

constexpr const char* kJointsUsage =
    R"(usage: handlab joints IN.csv [--boresight B.csv] [--filter-hz HZ] [--rate HZ] [-o OUT.csv]

Computes the joint kinematics of every frame of a recording (long or wide CSV, SPEC §8; the
layout is detected from the header).

  --boresight B.csv  boresight quaternions: header station,qw,qx,qy,qz and 16 rows
                     (default: identity, i.e. raw sensor orientations are the segments)
  --filter-hz HZ     low-pass the joints' exponential maps per trial with a zero-lag 2nd-order
                     Butterworth filter at HZ (SPEC §4; default: no filtering)
  --rate HZ          the recording's sample rate, for the filter (default 100)
  -o, --output F     write to F (default: standard output); F is replaced only on success

Output: one row per frame and joint,
  participant,movement,trial,frame,t,joint,qw,qx,qy,qz,rx,ry,rz,roll,yaw,pitch
with the joint quaternion (w >= 0), its exponential map (rad) and Euler XZY angles (deg).
Bad input stops with the line and field at fault, exit code 2, and no output file.
)";

std::ifstream open_input(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw api::InputError(path, 0, "", "cannot open the file");
  return in;
}

int joints(std::span<char* const> argv, std::ostream& out, std::ostream& err) {
  const Args a = parse_args(argv, {"--boresight", "--filter-hz", "--rate", "--output"}, {},
                            {{"-o", "--output"}});
  if (a.positional.size() != 1) throw UsageError("expected one input file");
  api::JointsOptions options;
  options.rate_hz = a.number("--rate", options.rate_hz);
  if (a.has("--filter-hz")) options.filter_hz = a.number("--filter-hz", 0.0);
  const std::string input = a.positional[0];
  const std::string output = a.get("--output", "");

  try {
    analysis::Boresight boresight = analysis::identity_boresight();
    if (a.has("--boresight")) {
      auto in = open_input(a.get("--boresight", ""));
      boresight = api::io::read_boresight_csv(in, a.get("--boresight", ""));
    }
    auto in = open_input(input);
    const api::io::Recording recording = api::io::read_recording_csv(in, input);

    api::JointsSummary summary;
    if (output.empty()) {
      summary = api::write_joints_csv(recording, boresight, options, input, out);
      out.flush();
    } else {
      // Written beside the target and renamed over it on success: never a partial file.
      detail::AtomicFile file(output);
      summary = api::write_joints_csv(recording, boresight, options, input, file.stream());
      file.commit();
    }
    for (const auto& w : summary.warnings) err << "handlab joints: warning: " << w << '\n';
    err << "handlab joints: " << summary.trials << " trials, " << summary.frames << " frames\n";
    return kExitOk;
  } catch (const api::InputError& e) {
    err << "handlab joints: " << e.what() << '\n';
    return kExitBadInput;
  }
}

const Command kCommands[] = {
    {"serve", "start the HandLab server (REST API and web pages)", kServeUsage, serve},
    {"joints", "joint angles of a recording (CSV in, CSV out)", kJointsUsage, joints},
    {"import", "import a recording CSV into the database", detail::kImportUsage,
     detail::import_command},
    {"export", "export sessions as long/wide CSV or Motion-BIDS", detail::kExportUsage,
     detail::export_command},
    {"token", "create, list and revoke access tokens for the REST API", detail::kTokenUsage,
     detail::token_command},
    {"backup", "copy the database consistently, also while it records", detail::kBackupUsage,
     detail::backup_command},
    {"check", "check a database: integrity and each sample chunk's size", detail::kCheckUsage,
     detail::check_command},
    {"emulate", "emulate a Polhemus Liberty on a pseudo-terminal", detail::kEmulateUsage,
     detail::emulate_command},
    {"devices", "list the USB units and serial lines a Liberty may be on", detail::kDevicesUsage,
     detail::devices_command},
    {"record", "record one trial from the simulated tracker", detail::kRecordUsage,
     detail::record_command},
    {"job", "run an analysis job on a recording file or stored sessions", detail::kJobUsage,
     detail::job_command},
    {"pipeline", "run a pipeline of jobs over stored sessions, skipping unchanged steps",
     detail::kPipelineUsage, detail::pipeline_command},
    {"worker", "run queued analysis jobs of a (PostgreSQL) database, from any machine",
     detail::kWorkerUsage, detail::worker_command},
    {"version", "print the version and build id", "usage: handlab version\n", version},
};

}  // namespace

std::span<const Command> commands() { return kCommands; }

}  // namespace handlab::server
