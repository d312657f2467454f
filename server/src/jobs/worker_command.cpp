// `handlab worker`: a JobRunner without a server, on any machine that reaches the database.
#include <handlab/api/jobs.h>
#include <handlab/server/job_runner.h>
#include <signal.h>

#include <algorithm>
#include <sstream>

#include "../command_impl.h"

namespace handlab::server::detail {

const char* const kWorkerUsage =
    R"(usage: handlab worker --db DB [--types TYPE[,TYPE...]] [--jobs N] [--threads N]

Runs the database's queued analysis jobs until SIGINT or SIGTERM, beside or instead of the
servers' own (handlab serve --no-worker). Each job is claimed by one worker; a worker renews
its jobs' heartbeat every 5 s, and a job whose worker stopped is queued again by another, at
most 3 starts in all: on the same machine at once; on PostgreSQL once its heartbeat is 10 s
late if none of the worker's connections is left; else after 30 s without a heartbeat. Stopped with a signal, it queues its running jobs again.

  --db DB          the study database: postgresql://USER@HOST/DB, or a SQLite file of this
                   machine (which must exist)
  --types LIST     only jobs of these types (GET /api/v1/job-types), e.g. pca,autoencoder
  --jobs N         jobs run at once (default 1)
  --threads N      threads each job may use (default 2, or 1 on a one-core machine)
)";

int worker_command(std::span<char* const> argv, std::ostream& out, std::ostream& err) {
  const Args a = parse_args(argv, {"--db", "--types", "--jobs", "--threads"}, {});
  if (!a.positional.empty()) throw UsageError("unexpected argument '" + a.positional[0] + "'");
  const std::string db = existing_db(a);
  JobRunnerOptions options;
  options.workers = a.integer("--jobs", 1);
  if (options.workers < 1 || options.workers > 64) throw UsageError("--jobs must be 1..64");
  options.threads = job_threads(a);
  std::istringstream types(a.get("--types", ""));
  std::string listed;
  for (std::string t; std::getline(types, t, ',');) {
    if (const auto known = api::job_types();
        std::find(known.begin(), known.end(), t) == known.end())
      throw UsageError("--types: no job type '" + t + "'");
    options.types.push_back(t);
    listed += (listed.empty() ? "" : ",") + t;
  }
  storage::Database::open(db);  // migrated, or the error now

  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  out << "handlab worker: running " << (listed.empty() ? "every job type" : "jobs of " + listed)
      << " of " << storage::without_password(db) << std::endl;
  {
    const JobRunner runner(db, options);
    int sig = 0;
    sigwait(&signals, &sig);
  }
  err << "handlab worker: stopped\n";
  return kExitOk;
}

}  // namespace handlab::server::detail
