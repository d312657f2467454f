#pragma once
// The study's records: participants, protocols, sessions, boresights, trials, raw samples,
// tokens and the audit trail. Plain rows in, plain rows out; JSON and CSV shapes live in api/.
// Every function runs on the given connection (see Database for threading) and throws
// StorageError; a refused constraint (duplicate code, unknown reference) has is_constraint().
#include <handlab/storage/database.h>

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace handlab::storage {

using Id = std::int64_t;

// Keyset pagination: rows with id > after_id, at most limit of them, in id order.
struct Page {
  Id after_id = 0;
  int limit = 100;
};

// UTC now as ISO 8601 with milliseconds ("2026-12-12T05:18:35.123Z"); such times sort as text.
std::string now_utc();
// The same for `seconds` from now.
std::string utc_from_now(std::int64_t seconds);

// ---- participants ----
struct Participant {
  Id id = 0;
  std::string code;
  std::optional<std::string> handedness;  // right | left | ambidextrous
  std::optional<std::string> age_range;
  std::optional<std::string> sex;
  std::optional<double> hand_length_cm;
  std::optional<double> hand_breadth_cm;
  std::string notes;
  std::string created_at, updated_at;
};
Id insert_participant(Database& db, const Participant& p);    // sets timestamps; returns the id
bool update_participant(Database& db, const Participant& p);  // by id; false when absent
std::optional<Participant> find_participant(Database& db, Id id);
std::optional<Participant> find_participant_by_code(Database& db, const std::string& code);
std::vector<Participant> list_participants(Database& db, Page page);
bool delete_participant(Database& db, Id id);  // refused (constraint) while it has sessions

// ---- protocols (versioned documents: a change is a new version) ----
struct Protocol {
  Id id = 0;
  std::string name;
  int version = 1;
  std::string document;  // JSON text
  std::string created_at;
};
Id insert_protocol(Database& db, const Protocol& p);
std::optional<Protocol> find_protocol(Database& db, Id id);
std::optional<Protocol> find_latest_protocol(Database& db, const std::string& name);
std::vector<Protocol> list_protocols(Database& db, Page page);

// A movement's picture (PNG or JPEG bytes, as the route checked them), per protocol version.
struct Picture {
  std::string media_type;  // image/png | image/jpeg
  std::string data;
  std::string created_at;
};
void put_picture(Database& db, Id protocol, const std::string& movement, const Picture& p);
std::optional<Picture> find_picture(Database& db, Id protocol, const std::string& movement);
std::vector<std::string> picture_movements(Database& db, Id protocol);  // in id order
bool delete_picture(Database& db, Id protocol, const std::string& movement);
// Gives version `to` the pictures `from` has of the movements listed.
void copy_pictures(Database& db, Id from, Id to, const std::vector<std::string>& movements);

// ---- sessions ----
struct Session {
  Id id = 0;
  Id participant_id = 0;
  Id protocol_id = 0;
  std::string operator_name;
  std::string tracker;
  std::string hand = "right";                          // right | left
  std::array<double, 4> device_to_source{1, 0, 0, 0};  // C of SPEC §1, (w, x, y, z)
  std::string notes;
  std::string created_at;
};
Id insert_session(Database& db, const Session& s);
bool update_session_notes(Database& db, Id id, const std::string& operator_name,
                          const std::string& tracker, const std::string& notes);
std::optional<Session> find_session(Database& db, Id id);
std::vector<Session> list_sessions(Database& db, std::optional<Id> participant_id, Page page);
// Deletes the session with its trials, samples and boresights.
bool delete_session(Database& db, Id id);
// Frames recorded in the session's trials (0: nothing recorded).
std::int64_t session_frame_count(Database& db, Id id);

// ---- boresights (SPEC §3) ----
struct Boresight {
  Id id = 0;
  Id session_id = 0;
  int stage = 1;  // 1: REF + fingers, 2: thumb
  double window_s = 1.0;
  std::array<double, 64> quaternions{};  // 16 × (w, x, y, z)
  std::string captured_at;
};
Id insert_boresight(Database& db, const Boresight& b);
// The capture in force for each stage (the newest), when there is one.
std::optional<Boresight> latest_boresight(Database& db, Id session_id, int stage);

// ---- trials ----
struct Trial {
  Id id = 0;
  Id session_id = 0;
  std::string movement;
  int repetition = 1;
  int attempt = 1;
  // planned | recording | review (recorded, waiting for a verdict) | done (accepted) |
  // interrupted | rejected
  std::string status = "planned";
  std::optional<std::string> started_at, ended_at;
  std::optional<double> nominal_rate_hz, measured_rate_hz;
  std::int64_t frame_count = 0;
  std::int64_t dropped_frames = 0;
  std::int64_t resync_events = 0;
  std::int64_t device_errors = 0;
  std::optional<double> clock_offset_s;   // device − host time at the first frame
  std::optional<double> clock_drift_ppm;  // device clock rate against the host's
  std::optional<std::array<std::int64_t, 16>> station_counts;  // frames each station reported
  std::string acquisition;           // what the recorder did (source, device rate, decimation)
  std::int64_t damaged_records = 0;  // refused by the recorder, not stored
  std::string note;                  // the experimenter's, at most 2000 characters
  std::string tracking_system;       // what recorded it, as it named itself (BIDS)
};
struct TrialFilter {
  std::optional<Id> session_id;
  std::optional<Id> participant_id;
  std::optional<std::string> movement;
  std::optional<std::string> status;
};
Id insert_trial(Database& db, const Trial& t);
// The next attempt number for a (session, movement, repetition): 1 + the highest so far. In a
// write transaction: the number stays this one's until it ends (other transactions that ask for
// the same trial's wait), also in one that writes alongside others.
int next_attempt(Database& db, Id session_id, const std::string& movement, int repetition);
// Everything but the identity and the note (the recorder's end of a trial must not undo a note
// written meanwhile).
bool update_trial(Database& db, const Trial& t);
// A verdict: the trial's status becomes `to` if it is still `from`; false otherwise (it changed
// meanwhile, or there is no such trial).
bool set_trial_status(Database& db, Id id, const std::string& from, const std::string& to);
bool set_trial_note(Database& db, Id id, const std::string& note);  // false: no such trial

// An operator's event marker in a trial: what, when on the server's clock, when in the trial.
struct TrialEvent {
  Id id = 0;
  Id trial_id = 0;
  std::string label;
  std::int64_t host_time_ms = 0;  // ms since 1970
  double trial_time_s = 0;        // from the trial's first frame
  std::string created_by, created_at;
};
Id insert_trial_event(Database& db, const TrialEvent& e);
std::vector<TrialEvent> trial_events(Database& db, Id trial);  // by trial time
// After a crash: every trial still "recording" whose recorder is gone becomes "interrupted",
// with the statistics its stored frames give (frame count, measured rate, clock, station counts,
// drops; see measure_samples). Returns how many. A trial inserted "recording" notes its recorder
// (this process) and each chunk appended renews its heartbeat: a trial another live process (or
// server) records is left alone; the recorder of another host is gone once its heartbeat is 5
// minutes old.
int mark_interrupted_trials(Database& db);
std::optional<Trial> find_trial(Database& db, Id id);
std::vector<Trial> list_trials(Database& db, const TrialFilter& filter, Page page);

// ---- raw samples: append-only chunks of consecutive frames ----
struct SampleChunk {
  std::int64_t first_frame = 0;
  std::vector<std::uint32_t> frame_counter;  // per frame (device frame counter)
  std::vector<double> device_time;           // per frame, s
  std::vector<double> host_time;             // per frame, s (steady clock at receipt)
  std::vector<double> quaternions;           // frames × 16 × (w, x, y, z), as recorded
  std::vector<double> positions;             // frames × 16 × (x, y, z) cm, or empty
  std::size_t frames() const { return device_time.size(); }
  // Seconds from the first frame (SPEC §8's t): device_time on the trial's own clock.
  std::vector<double> trial_time() const {
    std::vector<double> t(device_time);
    for (double& v : t) v -= device_time.front();
    return t;
  }
};
void append_samples(Database& db, Id trial_id, const SampleChunk& chunk);
// What a frame's samples take in the database file at most: its counter, two times, and 16
// stations' quaternion and position.
inline constexpr std::size_t kStoredFrameBytes = 4 + 8 + 8 + 16 * (4 + 3) * 8;

// A trial's measured rate (frames per second of device time) and its device clock against the
// host's (a least-squares line of device on host time: the offset device − host at the first
// frame, the slope as ppm away from 1); each unset when the frames are too few.
struct ClockMeasure {
  std::optional<double> rate_hz, offset_s, drift_ppm;
};
ClockMeasure measure_clock(const std::vector<double>& device, const std::vector<double>& host);
// What stored frames say of their recording, into t: frame count, measure_clock, station counts
// (non-NaN samples) and dropped frames (frame-counter gaps beyond the step the decimation from
// the device's rate, measured on the counters, to t.nominal_rate_hz leaves).
void measure_samples(const SampleChunk& c, Trial& t);
// All of a trial's samples in frame order, as one chunk.
SampleChunk read_samples(Database& db, Id trial_id);
// How many frames a trial has stored, and whether they carry positions, without reading them.
struct StoredFrames {
  std::int64_t frames = 0;
  bool positions = false;
};
StoredFrames stored_frames(Database& db, Id trial_id);

// ---- analysis jobs ----
struct Job {
  Id id = 0;
  std::string type;
  std::string params;  // JSON
  std::string inputs;  // JSON
  std::string request_key;
  std::string status = "queued";  // queued | running | succeeded | failed | cancelled
  double progress = 0.0;
  std::string message;
  int attempts = 0;
  std::optional<double> time_limit_s;
  bool cancel_requested = false;
  std::optional<std::string> error, result, samples_sha256;
  std::string created_by, created_at;
  std::optional<std::string> started_at, ended_at;
  // The process that runs the job, or ran it last (a worker or a server), once one claimed it.
  struct Worker {
    std::string host;
    std::int64_t pid = 0;
  };
  std::optional<Worker> worker;
};
struct JobFilter {
  std::optional<std::string> status;
  std::optional<std::string> type;
};
// Stored as given (a new job is "queued"; one run elsewhere may be stored "succeeded" with its
// result); created now.
Id insert_job(Database& db, const Job& j);
std::optional<Job> find_job(Database& db, Id id);
std::vector<Job> list_jobs(Database& db, const JobFilter& filter, Page page);
// `job` is not claimed while `after` is queued or running (a pipeline step's prerequisite).
void add_job_prerequisite(Database& db, Id job, Id after);
// The oldest queued job whose prerequisites have all ended (and of one of `types`, when given),
// now running in this process (attempts + 1, started now, this process its worker with a
// heartbeat of now); nullopt when none waits. Atomic across connections and servers.
std::optional<Job> claim_job(Database& db, const std::vector<std::string>& types = {});
// A worker renews its jobs' heartbeat at least every kJobHeartbeatMs; a job of another host whose
// heartbeat is over kJobLeaseMs old is abandoned.
inline constexpr std::int64_t kJobHeartbeatMs = 5'000, kJobLeaseMs = 30'000;
// The heartbeat of every job this process runs, renewed now.
void renew_job_leases(Database& db);
// Of the job as this process claimed it (its id and attempt).
void set_job_progress(Database& db, const Job& claimed, double progress,
                      const std::string& message);
// The channel on which PostgreSQL tells, as it commits, of a change of a job's status, progress
// or message (the payload: its id). Database::listen and notifications hear it.
inline constexpr const char* kJobChanges = "handlab_jobs";
// Ends a running job: succeeded (result, samples hash) or failed/cancelled (error). False when
// the job is no longer this claim's (its attempt run again elsewhere, or by another of this
// process's workers; failed after too many): nothing changed.
bool finish_job(Database& db, const Job& j);
// Asks a queued or running job to stop; a queued one is cancelled at once. False when the job
// had already ended.
bool request_job_cancel(Database& db, Id id);
bool job_cancel_requested(Database& db, Id id);
// Running jobs whose worker is gone (a process of this host that ended; on PostgreSQL one two
// heartbeats late none of whose connections holds its presence lock, the shared lock "worker " +
// its process that claim_job and renew_job_leases take; else one whose heartbeat is older than
// the lease) go back to the queue, or fail once they were started max_attempts times. Returns
// how many were queued again.
int requeue_abandoned_jobs(Database& db, int max_attempts);
// A succeeded job of the same request on the same samples, if any (the newest).
std::optional<Job> find_result(Database& db, const std::string& request_key,
                               const std::string& samples_sha256);
void put_job_figure(Database& db, Id job, const std::string& name, const std::string& svg,
                    const std::string& data);
struct JobFigure {
  std::string name, svg, data;
};
std::vector<std::string> job_figure_names(Database& db, Id job);
std::optional<JobFigure> find_job_figure(Database& db, Id job, const std::string& name);
void put_job_table(Database& db, Id job, const std::string& name, const std::string& csv);
std::vector<std::string> job_table_names(Database& db, Id job);
std::optional<std::string> find_job_table(Database& db, Id job, const std::string& name);
struct JobDocument {
  std::string name, media_type, content;  // e.g. report.pdf, application/pdf, its bytes
};
void put_job_document(Database& db, Id job, const JobDocument& d);
std::vector<std::string> job_document_names(Database& db, Id job);
std::optional<JobDocument> find_job_document(Database& db, Id job, const std::string& name);

// ---- pipelines ----
struct PipelineRow {
  Id id = 0;
  std::string name;
  int version = 1;
  std::string document;           // JSON, schemas/pipeline.schema.json
  std::string run_on = "manual";  // manual | session-completed
  std::string created_by, created_at;
};
Id insert_pipeline(Database& db, const PipelineRow& p);
std::optional<PipelineRow> find_pipeline(Database& db, Id id);
std::optional<PipelineRow> find_pipeline_version(Database& db, const std::string& name,
                                                 int version);
std::optional<PipelineRow> find_latest_pipeline(Database& db, const std::string& name);
std::vector<PipelineRow> list_pipelines(Database& db, Page page);  // every version
// The newest version of each pipeline whose newest version runs on `run_on`.
std::vector<PipelineRow> latest_pipelines_run_on(Database& db, const std::string& run_on);

struct PipelineRun {
  Id id = 0;
  std::optional<Id> pipeline_id;  // nullopt: the document came with the run
  std::string name;
  int version = 1;
  std::string trigger = "manual";  // manual | session-completed
  std::optional<Id> completed_session;
  std::optional<std::string> completion_key;  // the accepted trials the completion had
  std::string sessions;                       // JSON [id, ...]
  std::string jobs;                           // JSON [{"step", "job_id"}, ...]
  std::string created_by, created_at;
};
Id insert_pipeline_run(Database& db, const PipelineRun& r);
std::optional<PipelineRun> find_pipeline_run(Database& db, Id id);
std::vector<PipelineRun> list_pipeline_runs(Database& db, std::optional<Id> pipeline_id, Page page);
// Whether the pipeline has run on this completion of the session (its accepted trials: key).
bool pipeline_ran_on_completion(Database& db, Id pipeline_id, Id session, const std::string& key);

// ---- reduced-sensor mode ----
struct SessionModel {
  Id session_id = 0, job_id = 0;
  std::string attached_by, attached_at;
};
void set_session_model(Database& db, Id session, Id job, const std::string& actor);
bool clear_session_model(Database& db, Id session);
std::optional<SessionModel> find_session_model(Database& db, Id session);
// frames × 15 × 4 values (the model's joint quaternions); replaces the trial's earlier one.
void put_trial_prediction(Database& db, Id trial, Id job, const std::vector<double>& joints);
struct TrialPrediction {
  Id job_id = 0;
  std::vector<double> joints;
};
std::optional<TrialPrediction> find_trial_prediction(Database& db, Id trial);

// ---- tokens ----
struct Token {
  Id id = 0;
  std::string name;
  std::string role;  // admin | experimenter | analyst | viewer
  std::string hash;  // SHA-256 digest bytes
  std::string created_at;
  std::optional<std::string> revoked_at;
  std::optional<std::string> expires_at;  // nullopt: never
};
Id insert_token(Database& db, const Token& t);  // sets created_at
std::optional<Token> find_token_by_hash(Database& db, const std::string& hash);
std::optional<Token> find_token(Database& db, Id id);
std::vector<Token> list_tokens(Database& db, Page page);
// Revokes a token now; false when there is no such token or it was revoked already.
bool revoke_token(Database& db, Id id);

std::int64_t count_tokens(Database& db);  // every token, also revoked and expired ones

// ---- first-run login codes ----
// Creation time of the newest code not yet exchanged, if any.
std::optional<std::string> latest_unused_login_code(Database& db);
Id insert_login_code(Database& db, const std::string& hash, const std::string& role);
// Creation time of the unused code with this hash, if there is one.
std::optional<std::string> unused_login_code(Database& db, const std::string& hash);
// Marks the unused code with this hash used: its role, or nullopt (no such code, or used).
std::optional<std::string> use_login_code(Database& db, const std::string& hash);
void delete_unused_login_codes(Database& db);

// ---- audit ----
struct AuditEntry {
  Id id = 0;
  std::string at;
  std::string actor;
  std::string action;
  std::string entity;
  std::optional<Id> entity_id;
  std::string detail;
};
void audit(Database& db, const std::string& actor, const std::string& action,
           const std::string& entity, std::optional<Id> entity_id, const std::string& detail = "");
std::vector<AuditEntry> list_audit(Database& db, Page page);

// ---- maintenance ----
// What is wrong with the stored study, one line each, empty when it is sound: SQLite's
// integrity check, and each sample chunk's blob sizes against its frame count (naming the
// trial and the chunk's first frame).
std::vector<std::string> check_study(Database& db);

}  // namespace handlab::storage
