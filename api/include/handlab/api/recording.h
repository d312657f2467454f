#pragma once
// The recording use cases, whatever asks for them (REST, tests): trackers, a session's plan, its
// trials and their verdicts, event marks, the plan run by itself, the live stream, a network
// source's frames and the reduced-sensor model. Each checks what it needs (a boresight, no run
// going, the session's own tracker), does it, writes the audit trail and tells the live stream.
// Errors: NotFound, Conflict, Unavailable and InputError (errors.h), with what and where.
#include <handlab/api/acquisition.h>
#include <handlab/api/services.h>
#include <handlab/storage/study.h>

#include <cstddef>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace handlab::api {

// ---- trackers ----

// A tracker's name as a route gives it: NotFound unless it is 1 to 64 of [A-Za-z0-9_.-], and not
// "." or ".." (a path could not name it).
std::string checked_tracker_name(const std::string& name);
nlohmann::json tracker_json(const TrackerInfo& t);  // answers: tracker
nlohmann::json list_trackers(const Services& s);    // {"items": [...]}
nlohmann::json find_tracker(const Services& s, const std::string& name);
// Stores a (schema-checked) configuration; a connected tracker reconnects with it.
nlohmann::json configure_tracker(const Services& s, const std::string& name,
                                 const nlohmann::json& config);
// Disconnects and forgets it; the built-in simulated tracker stays (Conflict).
void delete_tracker(const Services& s, const std::string& name);
// Connects it for `session`, which must record from it (Conflict naming its own otherwise).
nlohmann::json connect_tracker(const Services& s, const std::string& name, storage::Id session);
nlohmann::json disconnect_tracker(const Services& s, const std::string& name);

// ---- the session's plan and its trials ----

// The protocol's trials in order, each with its attempts. An item is done once an attempt is
// accepted, in review while its recorded attempt waits for a verdict; the next one to record is
// the first with neither. (answers: plan)
nlohmann::json session_plan(const Services& s, storage::Id session);

struct StartedTrial {
  storage::Id trial = 0;
  std::string movement;
  int repetition = 1;
};
// Records a new attempt of (movement, repetition) in the background after the get-ready
// countdown (`get_ready_s`, else the protocol's); seconds 0: the protocol's duration. Needs both
// boresight stages and no run going (Conflict); InputError for a movement or repetition the
// protocol does not have.
StartedTrial start_trial(const Services& s, storage::Id session, const std::string& movement,
                         int repetition, double seconds, std::optional<double> get_ready_s);
// The plan's next trial: the first neither done nor in review (Conflict when there is none).
StartedTrial start_next_trial(const Services& s, storage::Id session,
                              std::optional<double> get_ready_s);
// Rejects the session's last trial (in review or accepted) and records it again.
StartedTrial repeat_trial(const Services& s, storage::Id session,
                          std::optional<double> get_ready_s);
// Ends the session's recording now: the trial keeps its frames as interrupted.
storage::Trial stop_trial(const Services& s, storage::Id session);
// The same, and the trial is rejected.
storage::Trial abort_trial(const Services& s, storage::Id session);
// Accepts (done) a trial in review, or a rejected one, or rejects one that is not recording;
// none keeps its status (another is an InputError at /status). `note`, if given, replaces its
// note, also while it records. Idempotent; an accepted trial that completes the plan queues the
// completion pipelines.
storage::Trial set_trial_verdict(const Services& s, storage::Id trial,
                                 std::optional<storage::TrialStatus> to,
                                 const std::optional<std::string>& note = std::nullopt);
// Marks an event in a trial: at trial_time_s of a recorded one, or now in the one recording
// (its time from the end of the get-ready countdown). Tells the live stream.
storage::TrialEvent mark_trial_event(const Services& s, storage::Id trial, const std::string& label,
                                     std::optional<double> trial_time_s);
std::vector<storage::TrialEvent> list_trial_events(const Services& s, storage::Id trial);
nlohmann::json recorder_json(const RecorderState& r);  // answers: recorder
nlohmann::json recorder_state(const Services& s, storage::Id session);

// ---- the plan run by itself ----

// Records the plan's remaining trials one after another, rest_s apart (answers: run).
nlohmann::json start_run(const Services& s, storage::Id session, double rest_s);
// pause | resume | abort.
nlohmann::json control_run(const Services& s, storage::Id session, const std::string& action);
nlohmann::json run_state(const Services& s, storage::Id session);

// ---- live ----

struct LiveSubscription {
  std::shared_ptr<LiveStream> stream;
  nlohmann::json hello;  // the first event's data: {session_id, tracker}
};
// A new subscriber of the session's live stream; with `connect`, the session's tracker is
// connected unless it serves another session (a tracker that cannot connect says so with
// tracker events).
LiveSubscription watch_session(const Services& s, storage::Id session, bool connect);

// What a network source's NDJSON upload came to: the frames taken and, when it stopped early, at
// which line and why.
struct StreamIngest {
  std::size_t accepted_frames = 0;
  std::size_t line = 0;  // the line refused or cut, when `error`
  std::optional<std::string> error;
  std::string field;  // the refused field, if known
};
// Feeds a network source's frames (one JSON frame a line: io/stream_frame.h) to the session's
// tracker as they arrive: `read` calls its sink with each piece and returns false when the upload
// was cut short. The session must exist (NotFound); the acquisition refuses a tracker that is not
// of kind network (Conflict).
StreamIngest ingest_stream(const Services& s, storage::Id session,
                           const std::function<bool(const Chunk& sink)>& read);

// ---- reduced-sensor mode ----

// The session's model: its job, layout and joints, or {"job_id": null}. (answers: model)
nlohmann::json session_model(const Services& s, storage::Id session);
// Attaches a succeeded sensor-reduction job's network (InputError at /job_id when it is not one).
nlohmann::json attach_session_model(const Services& s, storage::Id session, storage::Id job);
void detach_session_model(const Services& s, storage::Id session);

}  // namespace handlab::api
