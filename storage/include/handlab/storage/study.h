#pragma once
// The study's records: participants, protocols, sessions, boresights, trials and raw samples
// (analysis.h: jobs, pipelines and models; access.h: tokens and the audit trail; trackers.h).
// Plain rows in, plain rows out; JSON and CSV shapes live in api/.
// Every function runs on the given connection (see Database for threading) and throws
// StorageError; a refused constraint (duplicate code, unknown reference) has is_constraint().
#include <handlab/storage/database.h>
#include <handlab/storage/names.h>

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
// What became of a trial: planned, recording, review (recorded, waiting for a verdict), done
// (accepted), interrupted, rejected.
enum class TrialStatus { planned, recording, review, done, interrupted, rejected };
inline constexpr Names<TrialStatus, 6> kTrialStatus{
    {"planned", "recording", "review", "done", "interrupted", "rejected"}};
inline std::string name_of(TrialStatus s) { return kTrialStatus(s); }

struct Trial {
  Id id = 0;
  Id session_id = 0;
  std::string movement;
  int repetition = 1;
  int attempt = 1;
  TrialStatus status = TrialStatus::planned;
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
  std::optional<TrialStatus> status;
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
bool set_trial_status(Database& db, Id id, TrialStatus from, TrialStatus to);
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
// After a crash: the trials still "recording" whose recorder is gone, by id (api's
// mark_interrupted_trials settles them). A trial inserted "recording" notes its recorder (this
// process) and each chunk appended renews its heartbeat: a trial another live process (or server)
// records is left alone; the recorder of another host is gone once its heartbeat is 5 minutes old.
std::vector<Id> orphaned_trials(Database& db);
// Stores t as update_trial does, in one transaction, only if its row is still "recording" (its
// recorder did not finish meanwhile); returns whether it did.
bool settle_orphaned_trial(Database& db, const Trial& t);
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

// All of a trial's samples in frame order, as one chunk.
SampleChunk read_samples(Database& db, Id trial_id);
// How many frames a trial has stored, and whether they carry positions, without reading them.
struct StoredFrames {
  std::int64_t frames = 0;
  bool positions = false;
};
StoredFrames stored_frames(Database& db, Id trial_id);

// ---- maintenance ----
// What is wrong with the stored study, one line each, empty when it is sound: SQLite's
// integrity check, and each sample chunk's blob sizes against its frame count (naming the
// trial and the chunk's first frame).
std::vector<std::string> check_study(Database& db);

}  // namespace handlab::storage
