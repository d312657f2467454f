#include <handlab/storage/study.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <ctime>
#include <fstream>
#include <map>
#include <sstream>

#include "rows.h"

namespace handlab::storage {

using namespace detail;

namespace {

// ---- row readers, one per table, in the column order of their SELECTs ----

constexpr const char* kParticipantColumns =
    "id, code, handedness, age_range, sex, hand_length_cm, hand_breadth_cm, notes, created_at, "
    "updated_at";
Participant participant_row(const Statement& s) {
  return {s.int64(0),    s.text(1),     s.opt_text(2), s.opt_text(3), s.opt_text(4),
          s.opt_real(5), s.opt_real(6), s.text(7),     s.text(8),     s.text(9)};
}

constexpr const char* kProtocolColumns = "id, name, version, document, created_at";
Protocol protocol_row(const Statement& s) {
  return {s.int64(0), s.text(1), static_cast<int>(s.int64(2)), s.text(3), s.text(4)};
}

constexpr const char* kSessionColumns =
    "id, participant_id, protocol_id, operator, tracker, hand, c_w, c_x, c_y, c_z, notes, "
    "created_at";
Session session_row(const Statement& s) {
  return {s.int64(0),
          s.int64(1),
          s.int64(2),
          s.text(3),
          s.text(4),
          s.text(5),
          {s.real(6), s.real(7), s.real(8), s.real(9)},
          s.text(10),
          s.text(11)};
}

std::optional<std::string> counts_text(const std::optional<std::array<std::int64_t, 16>>& c) {
  if (!c) return std::nullopt;
  std::string t = "[";
  for (std::size_t i = 0; i < c->size(); ++i) t += (i ? "," : "") + std::to_string((*c)[i]);
  return t + "]";
}

std::optional<std::array<std::int64_t, 16>> counts_of(const std::optional<std::string>& text) {
  if (!text) return std::nullopt;
  std::array<std::int64_t, 16> c{};
  const char* p = text->c_str();
  for (auto& v : c) {
    while (*p == '[' || *p == ',' || *p == ' ') ++p;
    char* end = nullptr;
    v = std::strtoll(p, &end, 10);
    if (end == p)
      throw StorageError("a trial's station_counts is not 16 integers: " + *text, 11,
                         11);  // SQLITE_CORRUPT
    p = end;
  }
  return c;
}
// A column's value into a Trial member of its type.
void read_value(const Statement& s, int i, std::int64_t& v) { v = s.int64(i); }
void read_value(const Statement& s, int i, int& v) { v = static_cast<int>(s.int64(i)); }
void read_value(const Statement& s, int i, std::string& v) { v = s.text(i); }
// A stored status; a name that is none is a damaged row.
void read_value(const Statement& s, int i, TrialStatus& v) {
  const std::string name = s.text(i);
  const auto status = kTrialStatus.parse(name);
  if (!status)
    throw StorageError("a trial's status '" + name + "' is none of its statuses", 11,
                       11);  // SQLITE_CORRUPT
  v = *status;
}
void read_value(const Statement& s, int i, std::optional<std::string>& v) { v = s.opt_text(i); }
void read_value(const Statement& s, int i, std::optional<double>& v) { v = s.opt_real(i); }
void read_value(const Statement& s, int i, std::optional<std::array<std::int64_t, 16>>& v) {
  v = counts_of(s.opt_text(i));
}
template <auto Member>
void read_member(const Statement& s, int i, Trial& t) {
  read_value(s, i, t.*Member);
}

// The columns of trials a Trial is read from, each named once beside the member it fills: the
// SELECT lists them in this order (trial_columns) and trial_row reads each at its own index, so
// a column added, moved or removed here cannot land in another member.
struct TrialColumn {
  const char* name;
  void (*read)(const Statement&, int, Trial&);
};
constexpr TrialColumn kTrialColumns[] = {
    {"id", read_member<&Trial::id>},
    {"session_id", read_member<&Trial::session_id>},
    {"movement", read_member<&Trial::movement>},
    {"repetition", read_member<&Trial::repetition>},
    {"attempt", read_member<&Trial::attempt>},
    {"status", read_member<&Trial::status>},
    {"started_at", read_member<&Trial::started_at>},
    {"ended_at", read_member<&Trial::ended_at>},
    {"nominal_rate_hz", read_member<&Trial::nominal_rate_hz>},
    {"measured_rate_hz", read_member<&Trial::measured_rate_hz>},
    {"frame_count", read_member<&Trial::frame_count>},
    {"dropped_frames", read_member<&Trial::dropped_frames>},
    {"resync_events", read_member<&Trial::resync_events>},
    {"device_errors", read_member<&Trial::device_errors>},
    {"clock_offset_s", read_member<&Trial::clock_offset_s>},
    {"clock_drift_ppm", read_member<&Trial::clock_drift_ppm>},
    {"station_counts", read_member<&Trial::station_counts>},
    {"acquisition", read_member<&Trial::acquisition>},
    {"damaged_records", read_member<&Trial::damaged_records>},
    {"note", read_member<&Trial::note>},
    {"tracking_system", read_member<&Trial::tracking_system>},
};

// "id, session_id, …": kTrialColumns' names, for a SELECT.
const std::string& trial_columns() {
  static const std::string columns = [] {
    std::string c;
    for (const TrialColumn& column : kTrialColumns)
      c += (c.empty() ? "" : ", ") + std::string(column.name);
    return c;
  }();
  return columns;
}

Trial trial_row(const Statement& s) {
  Trial t;
  int i = 0;
  for (const TrialColumn& column : kTrialColumns) column.read(s, i++, t);
  return t;
}

}  // namespace

namespace detail {

// ---- which process records a trial or runs a job ----

std::string first_line(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  return line;
}

// When a process started, in clock ticks since boot (field 22 of /proc/PID/stat, after the
// parenthesised name); empty when there is no such process.
std::string process_start(const std::string& pid) {
  const std::string stat = first_line("/proc/" + pid + "/stat");
  const auto close = stat.rfind(')');
  if (close == std::string::npos) return "";
  std::istringstream fields(stat.substr(close + 2));
  std::string field;
  for (int i = 3; i <= 22 && fields >> field; ++i) {
  }
  return field;
}

const std::string& this_process() {
  static const std::string id = [] {
    char host[256] = {};
    ::gethostname(host, sizeof host - 1);
    const std::string pid = std::to_string(::getpid());
    return std::string(host) + " " + first_line("/proc/sys/kernel/random/boot_id") + " " + pid +
           " " + process_start(pid);
  }();
  return id;
}

std::int64_t unix_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

bool process_gone(const std::optional<std::string>& recorder,
                  std::optional<std::int64_t> heartbeat_ms, std::int64_t stale_ms) {
  if (!recorder) return true;
  std::istringstream theirs(*recorder), ours(this_process());
  std::string host, boot, pid, start, our_host, our_boot;
  theirs >> host >> boot >> pid >> start;
  ours >> our_host >> our_boot;
  if (!host.empty() && host == our_host)
    return boot != our_boot || start.empty() || process_start(pid) != start;
  return !heartbeat_ms || unix_ms() - *heartbeat_ms > stale_ms;
}

}  // namespace detail

namespace {

// A recorder of another host renews its heartbeat with each chunk; it may wait up to its busy
// patience (120 s) for a database another writer holds, so only a much older one is gone.
constexpr std::int64_t kHeartbeatStaleMs = 5 * 60 * 1000;

}  // namespace

std::string now_utc() { return utc_from_now(0); }

std::string utc_from_now(std::int64_t seconds) {
  const auto now = std::chrono::system_clock::now() + std::chrono::seconds(seconds);
  const std::time_t secs = std::chrono::system_clock::to_time_t(now);
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[32];
  const std::size_t n = std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
  std::snprintf(buf + n, sizeof buf - n, ".%03dZ", static_cast<int>(ms));
  return buf;
}

// ---- participants ----

Id insert_participant(Database& db, const Participant& p) {
  const std::string now = now_utc();
  return db
      .statement(
          "INSERT INTO participants (code, handedness, age_range, sex, hand_length_cm, "
          "hand_breadth_cm, notes, created_at, updated_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, "
          "?8) RETURNING id")
      .bind(1, p.code)
      .bind(2, p.handedness)
      .bind(3, p.age_range)
      .bind(4, p.sex)
      .bind(5, p.hand_length_cm)
      .bind(6, p.hand_breadth_cm)
      .bind(7, p.notes)
      .bind(8, now)
      .returned_id();
}

bool update_participant(Database& db, const Participant& p) {
  db.statement(
        "UPDATE participants SET code = ?2, handedness = ?3, age_range = ?4, sex = ?5, "
        "hand_length_cm = ?6, hand_breadth_cm = ?7, notes = ?8, updated_at = ?9 WHERE id = ?1")
      .bind(1, p.id)
      .bind(2, p.code)
      .bind(3, p.handedness)
      .bind(4, p.age_range)
      .bind(5, p.sex)
      .bind(6, p.hand_length_cm)
      .bind(7, p.hand_breadth_cm)
      .bind(8, p.notes)
      .bind(9, now_utc())
      .run();
  return changed(db);
}

std::optional<Participant> find_participant(Database& db, Id id) {
  auto& s = db.statement(select(kParticipantColumns, "FROM participants WHERE id = ?1"));
  return one<Participant>(s.bind(1, id), participant_row);
}

std::optional<Participant> find_participant_by_code(Database& db, const std::string& code) {
  auto& s = db.statement(select(kParticipantColumns, "FROM participants WHERE code = ?1"));
  return one<Participant>(s.bind(1, code), participant_row);
}

std::vector<Participant> list_participants(Database& db, Page page) {
  auto& s = db.statement(
      select(kParticipantColumns, "FROM participants WHERE id > ?1 ORDER BY id LIMIT ?2"));
  return all<Participant>(s.bind(1, page.after_id).bind(2, page.limit), participant_row);
}

bool delete_participant(Database& db, Id id) {
  db.statement("DELETE FROM participants WHERE id = ?1").bind(1, id).run();
  return changed(db);
}

// ---- protocols ----

Id insert_protocol(Database& db, const Protocol& p) {
  return db
      .statement(
          "INSERT INTO protocols (name, version, document, created_at) VALUES (?1, ?2, ?3, ?4) "
          "RETURNING id")
      .bind(1, p.name)
      .bind(2, p.version)
      .bind(3, p.document)
      .bind(4, now_utc())
      .returned_id();
}

std::optional<Protocol> find_protocol(Database& db, Id id) {
  auto& s = db.statement(select(kProtocolColumns, "FROM protocols WHERE id = ?1"));
  return one<Protocol>(s.bind(1, id), protocol_row);
}

std::optional<Protocol> find_latest_protocol(Database& db, const std::string& name) {
  auto& s = db.statement(
      select(kProtocolColumns, "FROM protocols WHERE name = ?1 ORDER BY version DESC LIMIT 1"));
  return one<Protocol>(s.bind(1, name), protocol_row);
}

std::vector<Protocol> list_protocols(Database& db, Page page) {
  auto& s =
      db.statement(select(kProtocolColumns, "FROM protocols WHERE id > ?1 ORDER BY id LIMIT ?2"));
  return all<Protocol>(s.bind(1, page.after_id).bind(2, page.limit), protocol_row);
}

// ---- sessions ----

Id insert_session(Database& db, const Session& s) {
  return db
      .statement(
          "INSERT INTO sessions (participant_id, protocol_id, operator, tracker, hand, c_w, c_x, "
          "c_y, c_z, notes, created_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11) "
          "RETURNING id")
      .bind(1, s.participant_id)
      .bind(2, s.protocol_id)
      .bind(3, s.operator_name)
      .bind(4, s.tracker)
      .bind(5, s.hand)
      .bind(6, s.device_to_source[0])
      .bind(7, s.device_to_source[1])
      .bind(8, s.device_to_source[2])
      .bind(9, s.device_to_source[3])
      .bind(10, s.notes)
      .bind(11, now_utc())
      .returned_id();
}

bool update_session_notes(Database& db, Id id, const std::string& operator_name,
                          const std::string& tracker, const std::string& notes) {
  db.statement("UPDATE sessions SET operator = ?2, tracker = ?3, notes = ?4 WHERE id = ?1")
      .bind(1, id)
      .bind(2, operator_name)
      .bind(3, tracker)
      .bind(4, notes)
      .run();
  return changed(db);
}

std::optional<Session> find_session(Database& db, Id id) {
  auto& s = db.statement(select(kSessionColumns, "FROM sessions WHERE id = ?1"));
  return one<Session>(s.bind(1, id), session_row);
}

std::vector<Session> list_sessions(Database& db, std::optional<Id> participant_id, Page page) {
  auto& s =
      db.statement(select(kSessionColumns,
                          "FROM sessions WHERE id > ?1 AND (participant_id = ?3 OR ?3 IS NULL) "
                          "ORDER BY id LIMIT ?2"));
  return all<Session>(s.bind(1, page.after_id).bind(2, page.limit).bind(3, participant_id),
                      session_row);
}

bool delete_session(Database& db, Id id) {
  db.statement(
        "DELETE FROM trial_predictions WHERE trial_id IN (SELECT id FROM trials WHERE session_id = "
        "?1)")
      .bind(1, id)
      .run();
  db.statement("DELETE FROM session_models WHERE session_id = ?1").bind(1, id).run();
  // Runs stay on record, but a new session that reuses the id has not been completed.
  db.statement("UPDATE pipeline_runs SET completed_session = NULL WHERE completed_session = ?1")
      .bind(1, id)
      .run();
  db.statement(
        "DELETE FROM sample_chunks WHERE trial_id IN (SELECT id FROM trials WHERE session_id = ?1)")
      .bind(1, id)
      .run();
  db.statement(
        "DELETE FROM trial_events WHERE trial_id IN (SELECT id FROM trials WHERE session_id = ?1)")
      .bind(1, id)
      .run();
  db.statement("DELETE FROM trials WHERE session_id = ?1").bind(1, id).run();
  db.statement("DELETE FROM boresights WHERE session_id = ?1").bind(1, id).run();
  db.statement("DELETE FROM sessions WHERE id = ?1").bind(1, id).run();
  return changed(db);
}

std::int64_t session_frame_count(Database& db, Id id) {
  auto& s = db.statement(
      "SELECT coalesce(sum(c.frame_count), 0) FROM sample_chunks c JOIN trials t ON t.id = "
      "c.trial_id WHERE t.session_id = ?1");
  s.bind(1, id).step();
  const std::int64_t n = s.int64(0);
  s.reset();
  return n;
}

// ---- boresights ----

Id insert_boresight(Database& db, const Boresight& b) {
  return db
      .statement(
          "INSERT INTO boresights (session_id, stage, window_s, quaternions, captured_at) "
          "VALUES (?1, ?2, ?3, ?4, ?5) RETURNING id")
      .bind(1, b.session_id)
      .bind(2, b.stage)
      .bind(3, b.window_s)
      .bind_blob(4, detail::bytes(std::span<const double>(b.quaternions)))
      .bind(5, b.captured_at.empty() ? now_utc() : b.captured_at)
      .returned_id();
}

std::optional<Boresight> latest_boresight(Database& db, Id session_id, int stage) {
  auto& s = db.statement(
      "SELECT id, session_id, stage, window_s, quaternions, captured_at FROM boresights "
      "WHERE session_id = ?1 AND stage = ?2 ORDER BY id DESC LIMIT 1");
  return one<Boresight>(s.bind(1, session_id).bind(2, stage), [](const Statement& r) {
    Boresight b{r.int64(0), r.int64(1), static_cast<int>(r.int64(2)), r.real(3), {}, r.text(5)};
    const auto q = blob_array<double>(r, 4);
    std::copy(q.begin(), q.end(), b.quaternions.begin());
    return b;
  });
}

// ---- trials ----

Id insert_trial(Database& db, const Trial& t) {
  const bool recording = t.status == TrialStatus::recording;  // by this process
  return db
      .statement(
          "INSERT INTO trials (session_id, movement, repetition, attempt, status, started_at, "
          "ended_at, nominal_rate_hz, measured_rate_hz, frame_count, dropped_frames, acquisition, "
          "recorder, heartbeat_ms, tracking_system) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, "
          "?10, "
          "?11, ?12, ?13, ?14, ?15) RETURNING id")
      .bind(1, t.session_id)
      .bind(2, t.movement)
      .bind(3, t.repetition)
      .bind(4, t.attempt)
      .bind(5, name_of(t.status))
      .bind(6, t.started_at)
      .bind(7, t.ended_at)
      .bind(8, t.nominal_rate_hz)
      .bind(9, t.measured_rate_hz)
      .bind(10, t.frame_count)
      .bind(11, t.dropped_frames)
      .bind(12, t.acquisition)
      .bind(13, recording ? std::optional(this_process()) : std::nullopt)
      .bind(14, recording ? std::optional(unix_ms()) : std::nullopt)
      .bind(15, t.tracking_system)
      .returned_id();
}

int next_attempt(Database& db, Id session_id, const std::string& movement, int repetition) {
  db.lock_for_transaction("attempts of " + std::to_string(session_id) + " " +
                          std::to_string(repetition) + " " + movement);
  auto& s = db.statement(
      "SELECT coalesce(max(attempt), 0) + 1 FROM trials WHERE session_id = ?1 AND movement = ?2 "
      "AND repetition = ?3");
  s.bind(1, session_id).bind(2, movement).bind(3, repetition).step();
  const int n = static_cast<int>(s.int64(0));
  s.reset();
  return n;
}

bool update_trial(Database& db, const Trial& t) {
  db.statement(
        "UPDATE trials SET status = ?2, started_at = ?3, ended_at = ?4, nominal_rate_hz = ?5, "
        "measured_rate_hz = ?6, frame_count = ?7, dropped_frames = ?8, resync_events = ?9, "
        "device_errors = ?10, clock_offset_s = ?11, clock_drift_ppm = ?12, station_counts = ?13, "
        "acquisition = ?14, damaged_records = ?15, tracking_system = ?16 WHERE id = ?1")
      .bind(1, t.id)
      .bind(2, name_of(t.status))
      .bind(3, t.started_at)
      .bind(4, t.ended_at)
      .bind(5, t.nominal_rate_hz)
      .bind(6, t.measured_rate_hz)
      .bind(7, t.frame_count)
      .bind(8, t.dropped_frames)
      .bind(9, t.resync_events)
      .bind(10, t.device_errors)
      .bind(11, t.clock_offset_s)
      .bind(12, t.clock_drift_ppm)
      .bind(13, counts_text(t.station_counts))
      .bind(14, t.acquisition)
      .bind(15, t.damaged_records)
      .bind(16, t.tracking_system)
      .run();
  return changed(db);
}

Id insert_trial_event(Database& db, const TrialEvent& e) {
  return db
      .statement(
          "INSERT INTO trial_events (trial_id, label, host_time_ms, trial_time_s, created_by, "
          "created_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6) RETURNING id")
      .bind(1, e.trial_id)
      .bind(2, e.label)
      .bind(3, e.host_time_ms)
      .bind(4, e.trial_time_s)
      .bind(5, e.created_by)
      .bind(6, e.created_at.empty() ? now_utc() : e.created_at)
      .returned_id();
}

std::vector<TrialEvent> trial_events(Database& db, Id trial) {
  auto& s = db.statement(
      "SELECT id, trial_id, label, host_time_ms, trial_time_s, created_by, created_at FROM "
      "trial_events WHERE trial_id = ?1 ORDER BY trial_time_s, id");
  return all<TrialEvent>(s.bind(1, trial), [](const Statement& r) {
    return TrialEvent{r.int64(0), r.int64(1), r.text(2), r.int64(3),
                      r.real(4),  r.text(5),  r.text(6)};
  });
}

bool set_trial_status(Database& db, Id id, TrialStatus from, TrialStatus to) {
  db.statement("UPDATE trials SET status = ?3 WHERE id = ?1 AND status = ?2")
      .bind(1, id)
      .bind(2, name_of(from))
      .bind(3, name_of(to))
      .run();
  return changed(db);
}

bool set_trial_note(Database& db, Id id, const std::string& note) {
  db.statement("UPDATE trials SET note = ?2 WHERE id = ?1").bind(1, id).bind(2, note).run();
  return changed(db);
}

std::vector<Id> orphaned_trials(Database& db) {
  std::vector<Id> ids;
  auto& s = db.statement(
      "SELECT id, recorder, heartbeat_ms FROM trials WHERE status = 'recording' ORDER BY id");
  const detail::Resetting done(s);
  while (s.step())
    if (process_gone(s.opt_text(1), s.opt_int64(2), kHeartbeatStaleMs)) ids.push_back(s.int64(0));
  return ids;
}

bool settle_orphaned_trial(Database& db, const Trial& t) {
  Transaction tx(db);
  const auto now = find_trial(db, t.id);
  if (!now || now->status != TrialStatus::recording) return false;
  update_trial(db, t);
  tx.commit();
  return true;
}

std::optional<Trial> find_trial(Database& db, Id id) {
  auto& s = db.statement(select(trial_columns(), "FROM trials WHERE id = ?1"));
  return one<Trial>(s.bind(1, id), trial_row);
}

std::vector<Trial> list_trials(Database& db, const TrialFilter& f, Page page) {
  auto& s = db.statement(select(
      trial_columns(),
      "FROM trials WHERE id > ?1 AND (session_id = ?3 OR ?3 IS NULL) AND (session_id IN "
      "(SELECT id FROM sessions WHERE participant_id = ?4) OR ?4 IS NULL) AND (movement = ?5 OR "
      "?5 IS NULL) AND (status = ?6 OR ?6 IS NULL) ORDER BY id LIMIT ?2"));
  s.bind(1, page.after_id)
      .bind(2, page.limit)
      .bind(3, f.session_id)
      .bind(4, f.participant_id)
      .bind(5, f.movement)
      .bind(6, f.status ? std::optional(name_of(*f.status)) : std::nullopt);
  return all<Trial>(s, trial_row);
}

// ---- samples ----

namespace {

// What is wrong with a chunk's blob sizes (bytes of frame_counter, device_time, host_time,
// quaternions; positions, nullopt when NULL) for its frame count; "" when they fit.
std::string chunk_size_problem(std::int64_t frames, const std::array<std::int64_t, 4>& sizes,
                               std::optional<std::int64_t> positions) {
  static constexpr std::array<std::pair<const char*, std::int64_t>, 5> kBytesPerFrame{
      {{"frame_counter", 4},
       {"device_time", 8},
       {"host_time", 8},
       {"quaternions", 512},
       {"positions", 384}}};
  std::string problem;
  const auto expect = [&](std::size_t i, std::int64_t bytes) {
    const auto [name, per_frame] = kBytesPerFrame[i];
    if (bytes != per_frame * frames)
      problem += std::string(problem.empty() ? "" : "; ") + name + " has " + std::to_string(bytes) +
                 " bytes, " + std::to_string(per_frame * frames) + " expected";
  };
  for (std::size_t i = 0; i < sizes.size(); ++i) expect(i, sizes[i]);
  if (positions) expect(4, *positions);
  return problem;
}

}  // namespace

void append_samples(Database& db, Id trial_id, const SampleChunk& c) {
  const std::size_t n = c.frames();
  if (n == 0 || c.frame_counter.size() != n || c.host_time.size() != n ||
      c.quaternions.size() != n * 64 || (!c.positions.empty() && c.positions.size() != n * 48))
    throw StorageError("append_samples: inconsistent chunk sizes", 21, 21);  // SQLITE_MISUSE
  auto& s = db.statement(
      "INSERT INTO sample_chunks (trial_id, first_frame, frame_count, frame_counter, "
      "device_time, host_time, quaternions, positions) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)");
  s.bind(1, trial_id)
      .bind(2, c.first_frame)
      .bind(3, static_cast<std::int64_t>(n))
      .bind_blob(4, as_blob(c.frame_counter))
      .bind_blob(5, as_blob(c.device_time))
      .bind_blob(6, as_blob(c.host_time))
      .bind_blob(7, as_blob(c.quaternions));
  if (c.positions.empty())
    s.bind_null(8);
  else
    s.bind_blob(8, as_blob(c.positions));
  s.run();
  // Once a second at most: a row rewritten with every chunk is work (and, on PostgreSQL, a new
  // row version) for nothing, since a heartbeat counts as stale after minutes.
  db.statement(
        "UPDATE trials SET heartbeat_ms = ?2 WHERE id = ?1 AND status = 'recording' AND "
        "(heartbeat_ms IS NULL OR heartbeat_ms + 1000 < ?2)")
      .bind(1, trial_id)
      .bind(2, unix_ms())
      .run();
}

StoredFrames stored_frames(Database& db, Id trial_id) {
  auto& s = db.statement(
      "SELECT coalesce(sum(frame_count), 0), count(positions) FROM sample_chunks WHERE trial_id = "
      "?1");
  return *one<StoredFrames>(s.bind(1, trial_id), [](const Statement& r) {
    return StoredFrames{r.int64(0), r.int64(1) > 0};
  });
}

SampleChunk read_samples(Database& db, Id trial_id) {
  // One snapshot for the count and the rows: a chunk committed between the two (a trial being
  // recorded) would not fit the count. It nests in a caller's transaction too.
  db.connection().begin_snapshot();
  struct Release {
    Database& db;
    ~Release() { db.connection().end_snapshot(); }
  } const release{db};
  const StoredFrames stored = stored_frames(db, trial_id);
  const auto frames = static_cast<std::size_t>(stored.frames);
  const bool positions = stored.positions;

  SampleChunk out;
  out.frame_counter.reserve(frames);
  out.device_time.reserve(frames);
  out.host_time.reserve(frames);
  out.quaternions.reserve(frames * 64);
  if (positions) out.positions.reserve(frames * 48);
  // Appends a blob's values (memcpy: SQLite's blob pointers need not be aligned for T).
  const auto append = [](auto& to, const std::span<const std::byte> b) {
    using T = typename std::decay_t<decltype(to)>::value_type;
    const std::size_t old = to.size();
    to.resize(old + b.size() / sizeof(T));  // within the reserved capacity
    if (!b.empty()) std::memcpy(to.data() + old, b.data(), b.size());
  };
  auto& s = db.statement(
      "SELECT first_frame, frame_counter, device_time, host_time, quaternions, positions, "
      "frame_count FROM sample_chunks WHERE trial_id = ?1 ORDER BY first_frame");
  s.bind(1, trial_id);
  const detail::Resetting done(s);  // before the snapshot is released
  bool first = true;
  while (s.step()) {
    if (first) out.first_frame = s.int64(0);
    first = false;
    // A chunk's blobs must fit its frame count (and the positions be there for all or none):
    // anything else is a damaged or foreign database, never read past.
    const auto size = [&s](int col) { return static_cast<std::int64_t>(s.blob(col).size()); };
    if (s.is_null(5) == positions ||
        !chunk_size_problem(s.int64(6), {size(1), size(2), size(3), size(4)},
                            s.is_null(5) ? std::nullopt : std::optional(size(5)))
             .empty())
      throw StorageError("trial " + std::to_string(trial_id) + ": a sample chunk at frame " +
                             std::to_string(s.int64(0)) + " is damaged",
                         11, 11);  // SQLITE_CORRUPT
    append(out.frame_counter, s.blob(1));
    append(out.device_time, s.blob(2));
    append(out.host_time, s.blob(3));
    append(out.quaternions, s.blob(4));
    if (!s.is_null(5)) append(out.positions, s.blob(5));
  }
  return out;
}

// ---- maintenance ----

std::vector<std::string> check_study(Database& db) {
  std::vector<std::string> problems = db.integrity_problems();
  // length() reads a blob's size from its record header, not the blob.
  auto& s = db.statement(
      "SELECT trial_id, first_frame, frame_count, length(frame_counter), length(device_time), "
      "length(host_time), length(quaternions), length(positions) FROM sample_chunks ORDER BY "
      "trial_id, first_frame");
  const Resetting done(s);
  std::map<Id, std::pair<bool, bool>> positions;  // trial → (some chunk has them, some has not)
  while (s.step()) {
    const Id trial = s.int64(0);
    const std::int64_t frames = s.int64(2);
    const std::string problem = chunk_size_problem(
        frames, {s.int64(3), s.int64(4), s.int64(5), s.int64(6)}, s.opt_int64(7));
    if (!problem.empty())
      problems.push_back("trial " + std::to_string(trial) + ", chunk at frame " +
                         std::to_string(s.int64(1)) + ": " + problem + " for " +
                         std::to_string(frames) + " frames");
    auto& [with, without] = positions[trial];
    (s.is_null(7) ? without : with) = true;
  }
  for (const auto& [trial, has] : positions)
    if (has.first && has.second)
      problems.push_back("trial " + std::to_string(trial) +
                         ": some chunks have positions and some have not");
  return problems;
}

}  // namespace handlab::storage
