#include <handlab/api/errors.h>
#include <handlab/api/import.h>
#include <handlab/api/io/recording_csv.h>
#include <handlab/api/protocols.h>

#include <algorithm>
#include <cmath>
#include <map>

namespace handlab::api {
namespace {

// The measured rate: frames over the time they span (nullopt for a single frame).
std::optional<double> measured_rate(const std::vector<double>& t) {
  if (t.size() < 2 || !(t.back() > t.front())) return std::nullopt;
  return static_cast<double>(t.size() - 1) / (t.back() - t.front());
}

}  // namespace

ImportSummary import_recording(storage::Database& db, std::istream& in, const std::string& source,
                               const ImportOptions& options) {
  if (options.protocol == kDefaultProtocol) ensure_default_protocol(db);
  const auto protocol = storage::find_latest_protocol(db, options.protocol);
  if (!protocol)
    throw InputError("options", 0, "protocol", "no protocol named '" + options.protocol + "'");
  const ProtocolSpec spec =
      parse_protocol(nlohmann::json::parse(protocol->document), protocol->name);
  if (!(options.rate_hz >= 0.0) || !std::isfinite(options.rate_hz))  // 0: the protocol's
    throw InputError("options", 0, "rate",
                     "must be a positive number of Hz, got " + std::to_string(options.rate_hz));
  const double rate = options.rate_hz > 0.0 ? options.rate_hz : spec.rate_hz;
  const std::size_t chunk_frames = std::max<std::size_t>(1, options.chunk_frames);

  ImportSummary summary;
  std::map<std::string, storage::Id> session_of;  // participant code → this import's session
  storage::Transaction tx(db);

  const auto session_for = [&](const std::string& code) {
    if (const auto it = session_of.find(code); it != session_of.end()) return it->second;
    storage::Id participant;
    if (const auto p = storage::find_participant_by_code(db, code)) {
      participant = p->id;
    } else {
      storage::Participant row;
      row.code = code;
      participant = storage::insert_participant(db, row);
      storage::audit(db, options.actor, "create", "participant", participant, code);
      ++summary.participants_created;
    }
    storage::Session s;
    s.participant_id = participant;
    s.protocol_id = protocol->id;
    s.tracker = "import";
    s.notes = "imported from " + source;
    const storage::Id id = storage::insert_session(db, s);
    storage::audit(db, options.actor, "import", "session", id, source);
    summary.session_ids.push_back(id);
    return session_of[code] = id;
  };

  io::stream_recording_csv(in, source, [&](io::TrialSamples&& trial) {
    if (!spec.movement(trial.id.movement))
      throw InputError(
          source, trial.first_line, "movement",
          "movement '" + trial.id.movement + "' is not in protocol '" + spec.name + "'");
    storage::Trial t;
    t.session_id = session_for(trial.id.participant);
    t.movement = trial.id.movement;
    t.repetition = trial.id.trial;
    t.attempt = storage::next_attempt(db, t.session_id, t.movement, t.repetition);
    t.status = "done";
    t.nominal_rate_hz = rate;
    t.measured_rate_hz = measured_rate(trial.t);
    t.frame_count = trial.frames();
    const storage::Id trial_id = storage::insert_trial(db, t);

    const auto frames = static_cast<std::size_t>(trial.frames());
    storage::SampleChunk chunk;
    for (std::size_t f0 = 0; f0 < frames; f0 += chunk_frames) {
      const std::size_t n = std::min(chunk_frames, frames - f0);
      chunk.first_frame = static_cast<std::int64_t>(f0);
      chunk.frame_counter.resize(n);
      for (std::size_t k = 0; k < n; ++k)
        chunk.frame_counter[k] = static_cast<std::uint32_t>(f0 + k);
      // A file has one clock: its t is both the device and the host time.
      chunk.device_time.assign(trial.t.begin() + static_cast<std::ptrdiff_t>(f0),
                               trial.t.begin() + static_cast<std::ptrdiff_t>(f0 + n));
      chunk.host_time = chunk.device_time;
      const double* q = trial.raw.data() + f0 * 64;
      chunk.quaternions.assign(q, q + n * 64);
      if (trial.position.rows() > 0) {
        const double* p = trial.position.data() + f0 * 48;
        chunk.positions.assign(p, p + n * 48);
      }
      storage::append_samples(db, trial_id, chunk);
    }
    ++summary.trials;
    summary.frames += frames;
  });
  tx.commit();
  return summary;
}

}  // namespace handlab::api
