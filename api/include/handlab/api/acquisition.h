#pragma once
// What the REST API needs from acquisition; server/acquisition implements it (trackers,
// threads), so api tests can run without devices.
#include <handlab/analysis/simulator.h>
#include <handlab/api/tracker.h>
#include <handlab/storage/names.h>
#include <handlab/storage/study.h>
#include <handlab/storage/trackers.h>

#include <chrono>
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace handlab::api {

// Milliseconds since the Unix epoch on the server's clock: the times in live events, so that a
// browser can count down in step with the recorder whatever its own clock says.
inline std::int64_t unix_time_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// Where a tracker's connection is: idle (not wanted now), connecting, connected, reconnecting
// (lost, trying again), disconnected (the device is not there; tried again as it comes back),
// refused (its configuration cannot work until changed), held_elsewhere (another server on the
// database holds it).
enum class TrackerState {
  idle,
  connecting,
  connected,
  reconnecting,
  disconnected,
  refused,
  held_elsewhere
};
inline constexpr storage::Names<TrackerState, 7> kTrackerState{{"idle", "connecting", "connected",
                                                                "reconnecting", "disconnected",
                                                                "refused", "held_elsewhere"}};
inline std::string name_of(TrackerState s) { return kTrackerState(s); }

// Where a session's plan run is: none (never started here), running, review (its trial waits for
// a verdict), paused, then finished, aborted or failed.
enum class RunState { none, running, review, paused, finished, aborted, failed };
inline constexpr storage::Names<RunState, 7> kRunState{
    {"none", "running", "review", "paused", "finished", "aborted", "failed"}};
inline std::string name_of(RunState s) { return kRunState(s); }

struct RecorderState {
  bool recording = false;
  storage::Id trial_id = 0;  // the trial being (or last) recorded; 0 for none
  std::string tracker;       // the session's tracker name
  // The trial being (or last) recorded, and when it started (unix_time_ms; 0 before it has).
  std::string movement;
  int repetition = 0;
  double seconds = 0;
  std::int64_t started_at_ms = 0;
};

// The tracker a session records from: its own, or the built-in simulated one when it names none.
inline std::string tracker_of(const storage::Session& s) {
  return s.tracker.empty() ? "simulated" : s.tracker;
}

struct TrialRequest {
  storage::Id session = 0;
  std::string tracker;  // name of the session's tracker
  std::string movement;
  int repetition = 1;
  double seconds = 5.0;
  double rate_hz = 100.0;      // the protocol's rate: frames are stored at this rate
  analysis::Posture target{};  // what a simulated hand performs
  // The protocol's target, shown to the participant; none: "no target defined".
  std::optional<analysis::Posture> shown_target;
  double get_ready_s = 0;    // the countdown between the request and the first frame stored
  bool auto_accept = false;  // false: the recorded trial ends as "review", not "done"
};

// A configured tracker and what it is doing now.
struct TrackerInfo {
  std::string name;
  nlohmann::json config;  // schemas/tracker.schema.json
  TrackerState state = TrackerState::idle;
  std::string error;        // the last connection error, if any
  storage::Id session = 0;  // the session it is attached to; 0 for none
  TrackerStatus status;     // counters since the tracker was connected
  // Other servers on the database using it (a simulated tracker: one hold per session).
  std::vector<storage::TrackerHold> held_elsewhere;
};

// One subscriber of a session's live stream: Server-Sent-Events text, one event at a time.
class LiveStream {
 public:
  virtual ~LiveStream() = default;
  // The next event ("event: …\ndata: …\n\n"), or nullopt after `timeout` without one.
  virtual std::optional<std::string> next(std::chrono::milliseconds timeout) = 0;
  virtual bool open() const = 0;  // false once the server closes the stream
};

class Acquisition {
 public:
  virtual ~Acquisition() = default;

  virtual std::vector<TrackerInfo> trackers() = 0;
  // Throws NotFound (rest.h) for an unknown name.
  virtual TrackerInfo tracker(const std::string& name) = 0;
  // Stores a (schema-checked) configuration; a connected tracker reconnects with it. Throws
  // Conflict while the tracker is recording.
  virtual TrackerInfo configure_tracker(const std::string& name, const nlohmann::json& config) = 0;
  // Connects for `session` (frames start flowing to its live stream). Throws Unavailable with
  // the device's error, Conflict when another session is recording with it.
  virtual TrackerInfo connect(const std::string& name, storage::Id session) = 0;
  virtual void disconnect(const std::string& name) = 0;

  // The frames of the next `seconds` from the session's tracker (a boresight window).
  virtual std::vector<TrackerFrame> capture(storage::Id session, const std::string& tracker,
                                            double seconds, double rate_hz) = 0;
  // Starts recording a new attempt in the background and returns its trial id. Throws
  // Conflict while the session is already recording.
  virtual storage::Id start_trial(const TrialRequest& request) = 0;
  // Ends the session's recording now: the trial keeps its frames as "interrupted". Throws
  // Conflict when nothing is recording. Returns the trial's id.
  virtual storage::Id stop_trial(storage::Id session) = 0;
  virtual RecorderState state(storage::Id session) = 0;

  // A new subscriber of the session's live stream. Throws Unavailable when there are too many.
  virtual std::unique_ptr<LiveStream> subscribe(storage::Id session) = 0;
  // A frame from a network source (POST …/stream) for the session's tracker, which must be of
  // kind network (Conflict otherwise). Blocks while the recorder is more than a second behind.
  virtual void ingest(storage::Id session, const std::string& tracker, const TrackerFrame& f) = 0;
  // Records `plan` one trial after another in the background: a cue with a countdown of
  // rest_s, then the trial. Throws Conflict while the session records or runs.
  virtual nlohmann::json start_run(storage::Id session, std::vector<TrialRequest> plan,
                                   double rest_s) = 0;
  // pause | resume | abort; Conflict when the session has no run going.
  virtual nlohmann::json control_run(storage::Id session, const std::string& action) = 0;
  virtual nlohmann::json run_state(storage::Id session) = 0;  // {"state": "none"} without one

  // Tells the session's live subscribers that something happened (e.g. a trial was accepted).
  virtual void notify(storage::Id session, const std::string& event,
                      const nlohmann::json& data) = 0;
};

}  // namespace handlab::api
