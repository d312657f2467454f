#include <handlab/api/errors.h>
#include <handlab/api/import.h>
#include <handlab/api/io/recording_csv.h>
#include <handlab/api/io/xdf.h>
#include <handlab/api/protocols.h>
#include <handlab/storage/access.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <optional>
#include <regex>

namespace handlab::api {
namespace {

// The measured rate: frames over the time they span (nullopt for a single frame).
std::optional<double> measured_rate(const std::vector<double>& t) {
  if (t.size() < 2 || !(t.back() > t.front())) return std::nullopt;
  return static_cast<double>(t.size() - 1) / (t.back() - t.front());
}

// One import's target: the protocol, the session of each participant so far, the summary.
class Importer {
 public:
  Importer(storage::Database& db, const ImportOptions& options, const std::string& source)
      : db_(db), options_(options), source_(source) {
    if (options.protocol == kDefaultProtocol) ensure_default_protocol(db);
    const auto protocol = storage::find_latest_protocol(db, options.protocol);
    if (!protocol)
      throw InputError("options", 0, "protocol", "no protocol named '" + options.protocol + "'");
    protocol_id_ = protocol->id;
    spec_ = parse_protocol(nlohmann::json::parse(protocol->document), protocol->name);
    if (!(options.rate_hz >= 0.0) || !std::isfinite(options.rate_hz))  // 0: the protocol's
      throw InputError("options", 0, "rate",
                       "must be a positive number of Hz, got " + std::to_string(options.rate_hz));
  }

  const ProtocolSpec& spec() const { return spec_; }
  double rate(double file_rate_hz = 0.0) const {
    return options_.rate_hz > 0.0 ? options_.rate_hz
           : file_rate_hz > 0     ? file_rate_hz
                                  : spec_.rate_hz;
  }

  void check_movement(const std::string& movement, std::size_t line,
                      const std::string& where = "") const {
    if (!spec_.movement(movement))
      throw InputError(source_, line, where.empty() ? "movement" : where,
                       "movement '" + movement + "' is not in protocol '" + spec_.name + "'");
  }

  storage::Id session_for(const std::string& code, std::size_t line = 0) {
    if (const auto it = session_of_.find(code); it != session_of_.end()) return it->second;
    static const std::regex valid("[A-Za-z0-9_-]{1,32}");  // participant.schema.json's code
    if (code.size() > 32 || !std::regex_match(code, valid))
      throw InputError(
          source_, line, "participant",
          "participant code '" + excerpt(code) + "' is not 1 to 32 letters, digits, '_' or '-'");
    storage::Id participant;
    if (const auto p = storage::find_participant_by_code(db_, code)) {
      participant = p->id;
    } else {
      storage::Participant row;
      row.code = code;
      participant = storage::insert_participant(db_, row);
      storage::audit(db_, options_.actor, "create", "participant", participant, code);
      ++summary.participants_created;
    }
    storage::Session s;
    s.participant_id = participant;
    s.protocol_id = protocol_id_;
    s.tracker = "import";
    s.notes = "imported from " + source_;
    const storage::Id id = storage::insert_session(db_, s);
    storage::audit(db_, options_.actor, "import", "session", id, source_);
    summary.session_ids.push_back(id);
    return session_of_[code] = id;
  }

  // Stores a trial as a new attempt, accepted: `t` per frame, `q` 64 values a frame (NaN where
  // missing), `p` 48 a frame or null, `counter` the frame numbers (or 0, 1, …).
  void store(storage::Trial t, const std::vector<double>& time, const double* q, const double* p,
             const std::vector<std::uint32_t>& counter = {}) {
    t.attempt = storage::next_attempt(db_, t.session_id, t.movement, t.repetition);
    t.status = storage::TrialStatus::done;
    t.measured_rate_hz = measured_rate(time);
    t.frame_count = static_cast<std::int64_t>(time.size());
    const storage::Id trial_id = storage::insert_trial(db_, t);
    if (t.clock_offset_s || t.clock_drift_ppm) {  // insert_trial leaves the clock to the end
      t.id = trial_id;
      storage::update_trial(db_, t);
    }
    const std::size_t frames = time.size(), step = std::max<std::size_t>(1, options_.chunk_frames);
    storage::SampleChunk chunk;
    for (std::size_t f0 = 0; f0 < frames; f0 += step) {
      const std::size_t n = std::min(step, frames - f0);
      chunk.first_frame = static_cast<std::int64_t>(f0);
      chunk.frame_counter.resize(n);
      for (std::size_t k = 0; k < n; ++k)
        chunk.frame_counter[k] =
            counter.empty() ? static_cast<std::uint32_t>(f0 + k) : counter[f0 + k];
      // A file has one clock: its t is both the device and the host time.
      chunk.device_time.assign(time.begin() + static_cast<std::ptrdiff_t>(f0),
                               time.begin() + static_cast<std::ptrdiff_t>(f0 + n));
      chunk.host_time = chunk.device_time;
      chunk.quaternions.assign(q + f0 * 64, q + (f0 + n) * 64);
      if (p) chunk.positions.assign(p + f0 * 48, p + (f0 + n) * 48);
      storage::append_samples(db_, trial_id, chunk);
    }
    ++summary.trials;
    summary.frames += frames;
  }

  ImportSummary summary;

 private:
  storage::Database& db_;
  const ImportOptions& options_;
  const std::string& source_;
  storage::Id protocol_id_ = 0;
  ProtocolSpec spec_;
  std::map<std::string, storage::Id> session_of_;  // participant code → this import's session
};

// ---- XDF ----

// The tracker stream: named, or the one numeric stream of 64 channels.
const io::XdfStream& tracker_stream(const io::XdfRecording& r, const std::string& source,
                                    const std::string& name) {
  std::vector<const io::XdfStream*> fits;
  std::string seen;
  for (const auto& s : r.streams) {
    seen += (seen.empty() ? "" : ", ") +
            ("'" + s.name + "' (" + std::to_string(s.channels) + " channels of " + s.format + ")");
    if (!name.empty() && s.name != name) continue;
    if (s.channels == 64 && (s.format == "float32" || s.format == "double64")) fits.push_back(&s);
  }
  const std::string where = name.empty() ? "" : "stream";
  if (fits.empty())
    throw InputError(source, 0, where,
                     (name.empty() ? "no stream" : "no stream named '" + name + "'") +
                         " of 64 channels (16 stations × qw, qx, qy, qz) in float32 or double64; "
                         "the file has " +
                         (seen.empty() ? "no stream" : seen));
  if (fits.size() > 1)
    throw InputError(source, 0, "stream",
                     "several streams of 64 channels (" + seen + "): name the tracker's");
  if (fits[0]->samples == 0)
    throw InputError(source, 0, "stream", "stream '" + fits[0]->name + "' has no samples");
  return *fits[0];
}

// For each of the 64 values of a frame (station-major, w x y z), the stream's channel.
std::array<int, 64> channel_map(const io::XdfStream& s, const std::string& order,
                                const std::string& source) {
  std::array<int, 64> map{};
  if (order == "station-major") {
    for (int k = 0; k < 64; ++k) map[static_cast<std::size_t>(k)] = k;
    return map;
  }
  if (order != "labels")
    throw InputError(source, 0, "channel_order",
                     "must be labels or station-major, not '" + excerpt(order) + "'");
  map.fill(-1);
  static const std::regex label(R"(s([0-9]{1,2})_q([wxyz]))", std::regex::icase);
  for (int c = 0; c < 64; ++c) {
    const std::string l = c < static_cast<int>(s.labels.size()) ? s.labels[c] : "";
    std::smatch m;
    const int station = l.size() <= 6 && std::regex_match(l, m, label) ? std::stoi(m[1].str()) : 0;
    if (station < 1 || station > 16)
      throw InputError(source, 0, "channel " + std::to_string(c + 1),
                       "stream '" + s.name + "': label '" + excerpt(l) +
                           "' is not s1_qw … s16_qz; label the channels so or give "
                           "channel_order station-major");
    const auto component = static_cast<int>(std::string_view("wxyz").find(
        static_cast<char>(std::tolower(static_cast<unsigned char>(m[2].str()[0])))));
    int& slot = map[static_cast<std::size_t>((station - 1) * 4 + component)];
    if (slot >= 0)
      throw InputError(source, 0, "channel " + std::to_string(c + 1),
                       "stream '" + s.name + "': label '" + l + "' is also channel " +
                           std::to_string(slot + 1) + "'s");
    slot = c;
  }
  return map;
}

struct XdfTrial {
  std::string movement;
  int repetition = 1;
  double start = 0, end = 0;  // recorder time, s
  std::string where;          // the marker, for messages
};

// The trials the markers cut: `trial_start MOVEMENT REPETITION` … `trial_end`.
std::vector<XdfTrial> marked_trials(const io::XdfRecording& r, const std::string& source) {
  std::vector<const io::XdfMarker*> marks;
  for (const auto& m : r.markers)
    if (m.text.starts_with("trial_start ") || m.text == "trial_end") marks.push_back(&m);
  std::stable_sort(marks.begin(), marks.end(),
                   [](const auto* a, const auto* b) { return a->time < b->time; });
  std::vector<XdfTrial> trials;
  std::optional<XdfTrial> open;
  for (const io::XdfMarker* m : marks) {
    const std::string where = "marker '" + excerpt(m->text) + "' at " + std::to_string(m->time) +
                              " s (stream '" + r.streams[m->stream].name + "')";
    if (m->text == "trial_end") {
      if (!open) throw InputError(source, 0, "markers", where + " ends no trial_start");
      open->end = m->time;
      trials.push_back(std::move(*open));
      open.reset();
      continue;
    }
    static const std::regex start(R"(trial_start ([A-Za-z0-9_-]{1,16}) ([0-9]{1,4}))");
    std::smatch parts;
    if (m->text.size() > 40 || !std::regex_match(m->text, parts, start) ||
        std::stoi(parts[2].str()) < 1)
      throw InputError(source, 0, "markers",
                       where +
                           " is not 'trial_start MOVEMENT REPETITION' (e.g. trial_start P1 1)"
                           " nor 'trial_end'");
    if (open)
      throw InputError(source, 0, "markers", where + " comes before " + open->where + " ended");
    open = XdfTrial{parts[1].str(), std::stoi(parts[2].str()), m->time, m->time, where};
  }
  if (open) throw InputError(source, 0, "markers", open->where + " has no trial_end");
  return trials;
}

// A stream's clock offsets (recorder − stream time) for a trial: the one libxdf applied to its
// first sample, and their slope over the file (least squares, ppm).
std::pair<std::optional<double>, std::optional<double>> trial_clock(
    const std::vector<std::pair<double, double>>& offsets, double first) {
  if (offsets.empty()) return {};
  std::size_t k = 0;
  while (k + 1 < offsets.size() && offsets[k + 1].first < first) ++k;
  std::optional<double> drift;
  if (offsets.size() >= 2) {
    double mt = 0, mv = 0;
    for (const auto& [t, v] : offsets) mt += t, mv += v;
    mt /= static_cast<double>(offsets.size()), mv /= static_cast<double>(offsets.size());
    double stt = 0, stv = 0;
    for (const auto& [t, v] : offsets) stt += (t - mt) * (t - mt), stv += (t - mt) * (v - mv);
    if (stt > 0) drift = stv / stt * 1e6;
  }
  return {offsets[k].second, drift};
}

}  // namespace

ImportSummary import_recording(storage::Database& db, std::istream& in, const std::string& source,
                               const ImportOptions& options) {
  Importer importer(db, options, source);
  storage::Transaction tx(db);
  io::stream_recording_csv(in, source, [&](io::TrialSamples&& trial) {
    importer.check_movement(trial.id.movement, trial.first_line);
    storage::Trial t;
    t.session_id = importer.session_for(trial.id.participant, trial.first_line);
    t.movement = trial.id.movement;
    t.repetition = trial.id.trial;
    t.nominal_rate_hz = importer.rate();
    importer.store(t, trial.t, trial.raw.data(),
                   trial.position.rows() > 0 ? trial.position.data() : nullptr);
  });
  tx.commit();
  return importer.summary;
}

ImportSummary import_xdf(storage::Database& db, std::string_view bytes, const std::string& source,
                         const ImportOptions& options) {
  Importer importer(db, options, source);
  const io::XdfRecording r = io::read_xdf(bytes, source);
  const io::XdfStream& s = tracker_stream(r, source, options.stream);
  for (std::size_t i = 1; i < s.time_stamps.size(); ++i)  // as libxdf left them
    if (!(s.time_stamps[i] >= s.time_stamps[i - 1]))
      throw InputError(source, 0, "sample " + std::to_string(i + 1),
                       "stream '" + s.name + "': time stamp " + std::to_string(s.time_stamps[i]) +
                           " s (clock offsets applied) is before the one before it, " +
                           std::to_string(s.time_stamps[i - 1]) +
                           " s: HandLab takes samples in time order");
  const std::array<int, 64> map = channel_map(s, options.channel_order, source);
  const std::string code = options.participant.empty() ? s.subject : options.participant;
  if (code.empty())
    throw InputError(source, 0, "participant",
                     "the file names no participant (the tracker stream's desc/subject/id): "
                     "give its code");

  // The samples as HandLab keeps them: 64 doubles a frame, NaN where missing.
  const std::size_t n = s.time_stamps.size();
  std::vector<double> q(n * 64);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t station = 0; station < 16; ++station) {
      double* out = &q[i * 64 + station * 4];
      int nans = 0;
      double norm = 0;
      for (std::size_t k = 0; k < 4; ++k) {
        out[k] = s.values[i * 64 + static_cast<std::size_t>(map[station * 4 + k])];
        nans += std::isnan(out[k]);
        norm += out[k] * out[k];
      }
      if (nans == 4) continue;
      if (nans > 0 || !std::isfinite(norm) || std::abs(std::sqrt(norm) - 1.0) > 1e-3)
        throw InputError(source, 0, "sample " + std::to_string(i + 1),
                         "stream '" + s.name + "', station " + std::to_string(station + 1) +
                             " at " + std::to_string(s.time_stamps[i]) +
                             " s: not a unit quaternion (w, x, y, z = " + std::to_string(out[0]) +
                             ", " + std::to_string(out[1]) + ", " + std::to_string(out[2]) + ", " +
                             std::to_string(out[3]) + "; NaN in all four marks a missing sample)");
    }

  std::vector<XdfTrial> trials;
  if (!options.movement.empty()) {
    if (options.repetition < 1) throw InputError("options", 0, "repetition", "must be 1 or more");
    trials.push_back({options.movement, options.repetition, s.time_stamps.front(),
                      s.time_stamps.back(), "the file as one trial"});
  } else {
    trials = marked_trials(r, source);
    if (trials.empty())
      throw InputError(source, 0, "markers",
                       "no trial markers ('trial_start MOVEMENT REPETITION' … 'trial_end' in a "
                       "marker stream): give the movement of a file that is one trial");
  }
  for (const XdfTrial& trial : trials)
    importer.check_movement(trial.movement, 0, options.movement.empty() ? "markers" : "movement");

  storage::Transaction tx(db);
  const storage::Id session = importer.session_for(code);
  for (const XdfTrial& trial : trials) {
    const auto first = std::lower_bound(s.time_stamps.begin(), s.time_stamps.end(), trial.start);
    const auto last = std::upper_bound(first, s.time_stamps.end(), trial.end);
    if (first == last)
      throw InputError(source, 0, "markers",
                       trial.where + ": no sample of stream '" + s.name + "' lies in it");
    const auto i0 = static_cast<std::size_t>(first - s.time_stamps.begin());
    std::vector<double> t;
    std::vector<std::uint32_t> counter;
    for (auto it = first; it != last; ++it) {
      t.push_back(*it - trial.start);
      counter.push_back(static_cast<std::uint32_t>(it - s.time_stamps.begin()));
    }
    if (!(t.back() <= 86400))  // as a CSV's t: within a day of the trial's start
      throw InputError(source, 0, "markers", trial.where + ": a trial of more than a day");
    storage::Trial row;
    row.session_id = session;
    row.movement = trial.movement;
    row.repetition = trial.repetition;
    row.nominal_rate_hz = importer.rate(s.nominal_rate_hz);
    row.tracking_system =
        "XDF stream '" + s.name + "'" + (s.type.empty() ? "" : " (" + s.type + ")");
    // An LSL offset is the recorder's time minus the stream's: the trial's device − host is its
    // negative. libxdf chose it by the stream's own time, which the corrected one is close to
    // (offsets are milliseconds, measured seconds apart).
    const auto [offset, drift] = trial_clock(s.clock_offsets, *first);
    if (offset) row.clock_offset_s = -*offset;
    if (drift) row.clock_drift_ppm = -*drift;
    nlohmann::json offsets = nlohmann::json::array();
    for (const auto& [time, value] : s.clock_offsets) offsets.push_back({time, value});
    row.acquisition = nlohmann::json{
        {"source", "xdf"},
        {"file", source},
        {"stream",
         {{"name", s.name},
          {"type", s.type},
          {"source_id", s.source_id},
          {"channel_format", s.format},
          {"nominal_rate_hz", s.nominal_rate_hz},
          {"first_sample", i0 + 1},
          {"samples", t.size()}}},
        {"cut_by", options.movement.empty() ? "markers" : "the whole file"},
        {"start_s", trial.start},
        {"end_s", trial.end},
        {"clock_offsets", std::move(offsets)},
        {"clock_offsets_applied",
         "by libxdf: each time stamp plus the last offset measured before it (the first "
         "before any)"}}.dump();
    importer.store(row, t, q.data() + i0 * 64, nullptr, counter);
  }
  tx.commit();
  return importer.summary;
}

}  // namespace handlab::api
