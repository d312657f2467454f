#include <handlab/analysis/hand_model.h>
#include <handlab/api/errors.h>
#include <handlab/api/export.h>
#include <handlab/api/version.h>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

namespace handlab::api {
namespace {

using analysis::kStations;

struct ExportTrial {
  storage::Session session;
  std::string participant;  // code
  storage::Trial trial;
};

std::vector<storage::Session> selected_sessions(storage::Database& db, const ExportSelection& s) {
  if (s.session_id) {
    const auto one = storage::find_session(db, *s.session_id);
    if (!one)
      throw InputError("options", 0, "session", "no session " + std::to_string(*s.session_id));
    return {*one};
  }
  std::optional<storage::Id> participant;
  if (s.participant_code) {
    const auto p = storage::find_participant_by_code(db, *s.participant_code);
    if (!p)
      throw InputError("options", 0, "participant", "no participant '" + *s.participant_code + "'");
    participant = p->id;
  }
  std::vector<storage::Session> all;
  for (storage::Page page{0, 1000};;) {
    auto batch = storage::list_sessions(db, participant, page);
    if (batch.empty()) break;
    page.after_id = batch.back().id;
    all.insert(all.end(), batch.begin(), batch.end());
  }
  return all;
}

std::vector<ExportTrial> selected_trials(storage::Database& db, const ExportSelection& s) {
  std::vector<ExportTrial> out;
  for (const auto& session : selected_sessions(db, s)) {
    const std::string code = storage::find_participant(db, session.participant_id)->code;
    for (auto& t : accepted_trials(db, session.id)) out.push_back({session, code, std::move(t)});
  }
  return out;
}

// Shortest decimal that reads back to the same double.
void append_exact(std::string& out, double x) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  out.append(buf, r.ptr);
}

std::string bids_label(const std::string& s) {
  std::string l;
  for (char c : s)
    if (std::isalnum(static_cast<unsigned char>(c))) l += c;
  return l.empty() ? "x" : l;
}

}  // namespace

std::vector<storage::Trial> accepted_trials(storage::Database& db, storage::Id session) {
  std::vector<storage::Trial> out;
  std::map<std::pair<std::string, int>, std::size_t> newest;  // → index in out
  for (storage::Page page{0, 1000};;) {
    const auto trials = storage::list_trials(
        db, {session, std::nullopt, std::nullopt, storage::TrialStatus::done}, page);
    if (trials.empty()) break;
    page.after_id = trials.back().id;
    for (const auto& t : trials) {
      const auto [it, added] = newest.try_emplace({t.movement, t.repetition}, out.size());
      if (added)
        out.push_back(t);
      else if (t.attempt > out[it->second].attempt)
        out[it->second] = t;
    }
  }
  return out;
}

std::function<void(const Sink&)> csv_export(storage::Database& db, const ExportSelection& selection,
                                            io::CsvLayout layout) {
  auto trials = selected_trials(db, selection);
  std::set<std::tuple<std::string, std::string, int>> keys;
  for (const auto& t : trials)
    if (!keys.insert({t.participant, t.trial.movement, t.trial.repetition}).second)
      throw InputError("options", 0, "session",
                       io::describe({t.participant, t.trial.movement, t.trial.repetition}) +
                           " is in more than one selected session; export one session at a time "
                           "or as BIDS");
  bool positions = layout == io::CsvLayout::long_form && !trials.empty();
  for (const auto& t : trials)
    positions = positions && storage::stored_frames(db, t.trial.id).positions;

  return [&db, trials = std::move(trials), layout, positions](const Sink& write) {
    std::string buf = "participant,movement,trial,frame,t";
    if (layout == io::CsvLayout::long_form) {
      buf += ",station,qw,qx,qy,qz";
      if (positions) buf += ",px,py,pz";
    } else {
      for (int s = 1; s <= kStations; ++s)
        for (const char* c : {"qw", "qx", "qy", "qz"}) buf += ",s" + std::to_string(s) + "_" + c;
    }
    buf += '\n';
    for (const auto& t : trials) {
      const storage::SampleChunk c = storage::read_samples(db, t.trial.id);
      const std::string prefix =
          t.participant + "," + t.trial.movement + "," + std::to_string(t.trial.repetition) + ",";
      const double t0 = c.frames() ? c.device_time[0] : 0.0;  // t: seconds from trial start
      for (std::size_t f = 0; f < c.frames(); ++f) {
        const std::string frame =
            prefix + std::to_string(c.first_frame + static_cast<std::int64_t>(f)) + ",";
        if (layout == io::CsvLayout::long_form) {
          for (int s = 0; s < kStations; ++s) {
            buf += frame;
            append_exact(buf, c.device_time[f] - t0);
            buf += ',' + std::to_string(s + 1);
            for (int k = 0; k < 4; ++k) {
              buf += ',';
              append_exact(buf, c.quaternions[(f * kStations + static_cast<std::size_t>(s)) * 4 +
                                              static_cast<std::size_t>(k)]);
            }
            if (positions)
              for (int k = 0; k < 3; ++k) {
                buf += ',';
                append_exact(buf, c.positions[(f * kStations + static_cast<std::size_t>(s)) * 3 +
                                              static_cast<std::size_t>(k)]);
              }
            buf += '\n';
          }
        } else {
          buf += frame;
          append_exact(buf, c.device_time[f] - t0);
          for (std::size_t k = 0; k < 64; ++k) {
            buf += ',';
            append_exact(buf, c.quaternions[f * 64 + k]);
          }
          buf += '\n';
        }
        if (buf.size() > (1 << 20)) {
          if (!write(buf)) return;
          buf.clear();
        }
      }
    }
    write(buf);
  };
}

void export_csv(storage::Database& db, const ExportSelection& selection, io::CsvLayout layout,
                std::ostream& out) {
  csv_export(db, selection, layout)([&out](std::string_view piece) {
    out.write(piece.data(), static_cast<std::streamsize>(piece.size()));
    return static_cast<bool>(out);
  });
}

namespace {

// The reference frame the ORNT channels' quaternions are in (channels.tsv's reference_frame
// "source"): the tracker's own frame, as it reports it; the session's device_to_source C turns it
// into SPEC §1's source frame.
nlohmann::json reference_frame(const storage::Session& s) {
  const auto& c = s.device_to_source;
  const bool identity = c[0] == 1 && c[1] == 0 && c[2] == 0 && c[3] == 0;
  nlohmann::json level{
      {"RotationRule", "right-hand"},
      {"RotationOrder", "n/a"},
      {"Description",
       "The transmitter's frame as the tracker reports it: each quaternion (w, x, y, z) "
       "rotates the sensor's frame into it. " +
           std::string(identity ? "It is the source frame of the HandLab SPEC: +X away from the "
                                  "participant, +Y to their left, +Z up."
                                : "The rotation C (w, x, y, z) = " + nlohmann::json(c).dump() +
                                      " turns it into the HandLab SPEC's source frame (+X away "
                                      "from the participant, +Y to their left, +Z up).")}};
  if (identity) level["SpatialAxes"] = "FLU";
  return {{"reference_frame",
           {{"Description", "the frame the orientations are given in"},
            {"Levels", {{"source", std::move(level)}}}}}};
}

// A value of a TSV column: no tab or line break inside.
std::string tsv_field(std::string v) {
  for (char& ch : v)
    if (ch == '\t' || ch == '\n' || ch == '\r') ch = ' ';
  return v;
}

// "2026-12-23T10:00:00.250Z" from milliseconds since 1970.
std::string utc_of_ms(std::int64_t ms) {
  const std::time_t seconds = static_cast<std::time_t>(ms / 1000);
  std::tm tm{};
  gmtime_r(&seconds, &tm);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                static_cast<int>(ms % 1000));
  return buf;
}

const char* const kEventsSidecar = R"json({
  "onset": {"Description": "seconds from the trial's first frame", "Units": "s"},
  "duration": {"Description": "an operator's mark is an instant", "Units": "s"},
  "trial_type": {"Description": "the operator's label for what happened"},
  "host_time": {"Description": "when it was marked, on the HandLab server's clock, in UTC"}
}
)json";

}  // namespace

std::function<void(const FileWriter&)> bids_export(storage::Database& db,
                                                   const ExportSelection& selection) {
  auto trials = selected_trials(db, selection);
  // BIDS labels are alphanumeric: two codes that differ only in '_' or '-' would share files.
  const auto claim = [](std::map<std::string, std::string>& labels, const std::string& value,
                        const std::string& what) {
    const auto [it, added] = labels.emplace(bids_label(value), value);
    if (!added && it->second != value)
      throw InputError("options", 0, what,
                       what + "s '" + it->second + "' and '" + value +
                           "' would both be labelled '" + it->first +
                           "' in BIDS; export them separately");
  };
  std::map<std::string, std::string> sub_of, task_of;
  for (const auto& t : trials) {
    claim(sub_of, t.participant, "participant");
    claim(task_of, t.trial.movement, "movement");
  }
  return [&db, trials = std::move(trials)](const FileWriter& write) {
    if (!write(
            "dataset_description.json",
            nlohmann::json{{"Name", "HandLab export"},
                           {"BIDSVersion", "1.9.0"},
                           {"DatasetType", "raw"},
                           {"GeneratedBy", {{{"Name", "HandLab"}, {"Version", version_string()}}}}}
                    .dump(2) +
                "\n"))
      return;
    std::string participants = "participant_id\thandedness\tage_range\tsex\n";
    std::set<storage::Id> seen;
    for (const auto& t : trials) {
      if (!seen.insert(t.session.participant_id).second) continue;
      const auto p = storage::find_participant(db, t.session.participant_id);
      participants += "sub-" + bids_label(p->code) + "\t" + p->handedness.value_or("n/a") + "\t" +
                      p->age_range.value_or("n/a") + "\t" + p->sex.value_or("n/a") + "\n";
    }
    if (!write("participants.tsv", participants)) return;

    std::map<std::string, std::string> scans;  // per session directory: its scans.tsv rows
    for (const auto& t : trials) {
      const auto c = storage::read_samples(db, t.trial.id);
      const std::string sub = "sub-" + bids_label(t.participant);
      const std::string ses = "ses-" + std::to_string(t.session.id);
      const std::string stem = sub + "_" + ses + "_task-" + bids_label(t.trial.movement) + "_run-" +
                               std::to_string(t.trial.repetition) + "_tracksys-EMT";
      const std::string dir = sub + "/" + ses + "/motion/";

      std::string tsv;
      for (std::size_t f = 0; f < c.frames(); ++f) {
        for (std::size_t k = 0; k < 64; ++k) {
          if (k) tsv += '\t';
          const double q = c.quaternions[f * 64 + k];
          if (std::isfinite(q))
            append_exact(tsv, q);
          else
            tsv += "n/a";  // BIDS's missing value: a station the tracker did not report
        }
        tsv += '\n';
      }
      if (!write(dir + stem + "_motion.tsv", tsv)) return;

      std::string channels = "name\tcomponent\ttype\ttracked_point\tunits\treference_frame\n";
      for (const auto& st : analysis::kStationTable)
        for (const char* comp : {"w", "x", "y", "z"})
          channels += std::string(st.name) + "_quat_" + comp + "\tquat_" + comp + "\tORNT\t" +
                      std::string(st.name) + "\tn/a\tsource\n";
      if (!write(dir + stem + "_channels.tsv", channels)) return;
      if (!write(dir + stem + "_channels.json", reference_frame(t.session).dump(2) + "\n")) return;

      const double rate = t.trial.nominal_rate_hz.value_or(0.0);
      // Trials recorded before HandLab kept the name: the session's tracker configuration.
      const std::string& tracker = t.session.tracker;
      const std::string system = !t.trial.tracking_system.empty() ? t.trial.tracking_system
                                 : tracker.empty() || tracker == "import"
                                     ? ""
                                     : "tracker '" + tracker + "'";
      nlohmann::json sidecar{
          {"TaskName", t.trial.movement},
          {"SamplingFrequency", rate},
          {"TrackingSystemName", system.empty() ? "n/a" : system},
          {"MotionChannelCount", 64},
          {"ORNTChannelCount", 64},
          {"RecordingDuration", rate > 0 ? static_cast<double>(c.frames()) / rate : 0.0},
          {"TrackedPointsCount", kStations}};
      if (system.find("Polhemus") != std::string::npos) sidecar["Manufacturer"] = "Polhemus";
      if (t.trial.measured_rate_hz)
        sidecar["SamplingFrequencyEffective"] = *t.trial.measured_rate_hz;
      if (!write(dir + stem + "_motion.json", sidecar.dump(2) + "\n")) return;

      const auto events = storage::trial_events(db, t.trial.id);
      if (!events.empty()) {
        std::string marks = "onset\tduration\ttrial_type\thost_time\n";
        for (const auto& e : events) {
          append_exact(marks, e.trial_time_s);
          marks += "\t0\t" + tsv_field(e.label) + "\t" + utc_of_ms(e.host_time_ms) + "\n";
        }
        if (!write(dir + stem + "_events.tsv", marks) ||
            !write(dir + stem + "_events.json", kEventsSidecar))
          return;
      }
      scans[sub + "/" + ses + "/" + sub + "_" + ses + "_scans.tsv"] +=
          "motion/" + stem + "_motion.tsv\t" + t.trial.started_at.value_or("n/a") + "\n";
    }
    for (const auto& [path, rows] : scans)
      if (!write(path, "filename\tacq_time\n" + rows)) return;
  };
}

void export_bids(storage::Database& db, const ExportSelection& selection, const FileWriter& write) {
  bids_export(db, selection)(write);
}

}  // namespace handlab::api
