// `handlab record`: one trial from the simulated tracker into a session, from the command line.
#include <handlab/api/protocols.h>
#include <handlab/api/trial_statistics.h>
#include <handlab/server/acquisition/recorder.h>
#include <handlab/server/acquisition/simulated_tracker.h>

#include <functional>

#include "../command_impl.h"

namespace handlab::server::detail {

const char* const kRecordUsage =
    R"(usage: handlab record --db PATH --session ID --movement ID [--repetition N] [--seconds S] [--rate HZ] [--seed N]

Records one trial (a new attempt) from the simulated tracker into an existing session, writing
samples in chunks of at most 100 ms. Trials that a crash left "recording" are first marked
"interrupted" with the frames they had.

  --repetition N  default 1        --seconds S  default 5
  --rate HZ       default 100      --seed N     default 1
)";

int record_command(std::span<char* const> argv, std::ostream& out, std::ostream& err) {
  const Args a = parse_args(
      argv, {"--db", "--session", "--movement", "--repetition", "--seconds", "--rate", "--seed"},
      {});
  if (!a.has("--db") || !a.has("--session") || !a.has("--movement"))
    throw UsageError("--db, --session and --movement are required");
  storage::Database db = storage::Database::open(a.get("--db", ""));
  if (const int n = api::mark_interrupted_trials(db); n > 0)
    err << "handlab record: " << n << " trial(s) left recording by a crash are now interrupted\n";
  const storage::Id session = a.integer("--session", 0);
  if (!storage::find_session(db, session))
    throw UsageError("no session " + std::to_string(session));
  acquisition::SimulatedTrackerOptions o;
  o.rate_hz = a.number("--rate", 100.0);
  const double seconds = a.number("--seconds", 5.0);
  if (!(o.rate_hz > 0.0 && o.rate_hz <= 1000.0)) throw UsageError("--rate must be in (0, 1000]");
  if (!(seconds > 0.0 && seconds <= 3600.0)) throw UsageError("--seconds must be in (0, 3600]");
  const int repetition = a.integer("--repetition", 1);
  if (repetition < 1) throw UsageError("--repetition must be 1 or more");
  o.seed = static_cast<std::uint64_t>(a.integer("--seed", 1));
  acquisition::SimulatedTracker tracker(o);
  const std::string movement = a.get("--movement", "");
  tracker.set_target(analysis::simulated_posture(movement));
  out << "recording" << std::endl;  // for scripts and tests that wait for the start
  acquisition::TrialRecorder recorder(db, tracker);
  const std::string system = tracker.status().description;
  const auto r = recorder.record(
      {session, movement, repetition, seconds, o.rate_hz, system, 0, false, system});
  out << "trial " << r.trial_id << " " << storage::name_of(r.status) << ": " << r.frames
      << " frames, " << r.dropped_frames << " dropped, " << r.measured_rate_hz << " Hz\n";
  return kExitOk;
}

}  // namespace handlab::server::detail
