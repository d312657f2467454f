// Joint kinematics of stored sessions and trials (joints.h): a session's accepted trials as CSV
// or JSON, a trial's motion for replay, a trial's samples boresighted.
#include <handlab/analysis/rotation.h>
#include <handlab/api/errors.h>
#include <handlab/api/export.h>
#include <handlab/api/joints.h>
#include <handlab/api/protocols.h>
#include <handlab/storage/analysis.h>

#include <algorithm>

#include "existing.h"

namespace handlab::api {
namespace {

using analysis::kStations;
using nlohmann::json;

// A stored trial as the CSV reader would have produced it.
io::TrialSamples trial_samples(storage::Database& db, const storage::Trial& t,
                               const std::string& participant) {
  const storage::SampleChunk c = storage::read_samples(db, t.id);
  io::TrialSamples s;
  s.id = {participant, t.movement, t.repetition};
  s.t = c.trial_time();
  s.raw = Eigen::Map<const analysis::Quats>(c.quaternions.data(),
                                            static_cast<Eigen::Index>(c.frames()) * kStations, 4);
  return s;
}

std::string json_text(const json& j) {
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

analysis::Quat rotation_c(const storage::Session& s) {
  const auto& dc = s.device_to_source;
  return analysis::Quat(dc[0], dc[1], dc[2], dc[3]).normalized();
}

// The 21 display DoF series (degrees) by name.
json named_dofs(std::array<std::vector<double>, analysis::kDisplayDofs> series) {
  json dofs = json::object();
  for (std::size_t d = 0; d < series.size(); ++d)
    dofs[std::string(analysis::kDisplayDofTable[d].name)] = std::move(series[d]);
  return dofs;
}

std::array<std::vector<double>, analysis::kDisplayDofs> dofs_of(const analysis::Quats& joints) {
  analysis::Vec3s euler;
  analysis::euler_xzy(joints, euler);
  return display_dofs_deg(euler);
}

analysis::Quats predicted_joints(const storage::TrialPrediction& p) {
  return Eigen::Map<const analysis::Quats>(p.joints.data(),
                                           static_cast<Eigen::Index>(p.joints.size() / 4), 4);
}

// One trial of the session's joints as JSON: the 21 display DoF in degrees (SPEC §1), and in
// reduced-sensor mode the whole hand stored when the trial ended (store_trial_prediction: its
// inputs filtered as in the model's training), whatever the filter asked for.
json trial_dofs_json(storage::Database& db, const SessionJoints& j, const storage::Trial& t) {
  const io::TrialSamples samples = trial_samples(db, t, j.participant);
  const TrialJoints joints =
      trial_joints(samples, j.boresight.value_or(analysis::identity_boresight()), j.filter,
                   j.options.device_to_source);
  json out{{"trial_id", t.id},
           {"movement", t.movement},
           {"repetition", t.repetition},
           {"attempt", t.attempt},
           {"t", samples.t},
           {"gimbal_lock_samples", joints.gimbal_lock_samples},
           {"dof_deg", named_dofs(display_dofs_deg(joints.euler))}};
  if (const auto p = storage::find_trial_prediction(db, t.id)) {
    out["predicted_dof_deg"] = named_dofs(dofs_of(predicted_joints(*p)));
    out["model_job_id"] = p->job_id;
  }
  return out;
}

}  // namespace

SessionJoints session_joints(storage::Database& db, storage::Id session,
                             std::optional<double> filter_hz) {
  const storage::Session found = existing_session(db, session);
  SessionJoints j;
  j.session = session;
  j.participant = storage::find_participant(db, found.participant_id)->code;
  j.options.filter_hz = filter_hz;
  j.options.device_to_source = rotation_c(found);
  j.boresight = session_boresight(db, session);
  j.trials = accepted_trials(db, session);
  std::sort(j.trials.begin(), j.trials.end(), [](auto& a, auto& b) { return a.id < b.id; });
  for (const auto& t : j.trials) j.options.rate_hz = t.nominal_rate_hz.value_or(j.options.rate_hz);
  const std::string source = "session " + std::to_string(session);
  j.filter = joints_filter(j.options);
  for (const auto& t : j.trials)
    check_filter_length(j.filter, {j.participant, t.movement, t.repetition},
                        storage::stored_frames(db, t.id).frames, source,
                        static_cast<std::size_t>(t.id));
  return j;
}

void write_session_joints_csv(storage::Database& db, const SessionJoints& j,
                              const std::function<bool(std::string_view)>& write) {
  JointsSummary summary;
  if (!write(std::string(kJointsCsvHeader) + "\n")) return;
  const auto b = j.boresight.value_or(analysis::identity_boresight());
  for (const auto& t : j.trials)
    if (!write_trial_joints_csv(trial_samples(db, t, j.participant), b, j.filter, j.options,
                                summary, write))
      return;
}

void write_session_joints_json(storage::Database& db, const SessionJoints& j,
                               const std::function<bool(std::string_view)>& write) {
  // dump() sorts an object's members and "trials" comes last, so the members before it are
  // written first and then the trials one at a time.
  const json head{{"session_id", j.session},
                  {"boresight", j.boresight.has_value()},
                  {"filter_hz", j.options.filter_hz ? json(*j.options.filter_hz) : json()}};
  std::string text = json_text(head);
  text.back() = ',';
  text += "\"trials\":[";
  for (std::size_t i = 0; i < j.trials.size(); ++i) {
    if (i) text += ',';
    text += json_text(trial_dofs_json(db, j, j.trials[i]));
    if (!write(text)) return;
    text.clear();
  }
  write(text + "]}");
}

json trial_motion(storage::Database& db, storage::Id trial, std::optional<double> filter_hz) {
  const storage::Trial t = existing_trial(db, trial);
  const auto session = storage::find_session(db, t.session_id);
  const std::string code = storage::find_participant(db, session->participant_id)->code;
  const io::TrialSamples samples = trial_samples(db, t, code);
  // Per DoF its series, and per frame the 16 segments' start and end.
  const figures::HandSize hand = session_hand(db, t.session_id);
  const auto motion = [&hand](const analysis::Quats& joints) {
    const auto dofs = dofs_of(joints);
    json points = json::array();
    for (std::size_t f = 0; f < dofs[0].size(); ++f) {
      std::array<double, analysis::kDisplayDofs> posture{};
      for (std::size_t d = 0; d < dofs.size(); ++d) posture[d] = dofs[d][f];
      points.push_back(figures::hand_points(posture, hand));
    }
    return json{{"dof_deg", named_dofs(dofs)}, {"points_cm", std::move(points)}};
  };
  json out{{"trial_id", t.id},       {"session_id", t.session_id},
           {"movement", t.movement}, {"repetition", t.repetition},
           {"attempt", t.attempt},   {"status", name_of(t.status)},
           {"t", samples.t},         {"measured", nullptr}};
  if (samples.raw.allFinite()) {  // a reduced layout measures only some joints
    JointsOptions options;
    options.filter_hz = filter_hz;
    options.rate_hz = t.nominal_rate_hz.value_or(options.rate_hz);
    io::Recording one;
    one.trials.push_back(samples);
    const auto filter = joints_filter(one, options, trial_name(t));
    out["measured"] = motion(
        trial_joints(samples,
                     session_boresight(db, t.session_id).value_or(analysis::identity_boresight()),
                     filter, rotation_c(*session))
            .q);
  }
  if (const auto p = storage::find_trial_prediction(db, t.id)) {
    out["predicted"] = motion(predicted_joints(*p));
    out["model_job_id"] = p->job_id;
  }
  return out;
}

storage::SampleChunk stored_samples(storage::Database& db, storage::Id trial, bool boresighted) {
  const storage::Trial t = existing_trial(db, trial);
  storage::SampleChunk s = storage::read_samples(db, t.id);
  if (!boresighted) return s;
  const auto b = session_boresight(db, t.session_id);
  if (!b) throw Conflict("the session has no complete two-stage boresight");
  for (std::size_t f = 0; f < s.frames(); ++f)
    for (std::size_t st = 0; st < kStations; ++st) {
      double* q = s.quaternions.data() + (f * kStations + st) * 4;
      const analysis::Quat seg = analysis::mul(analysis::Quat(q[0], q[1], q[2], q[3]).normalized(),
                                               analysis::conj((*b)[st]));  // SPEC §3
      std::copy(seg.data(), seg.data() + 4, q);
    }
  return s;
}

}  // namespace handlab::api
