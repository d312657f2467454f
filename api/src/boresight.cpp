// The boresight use cases (boresight.h).
#include <handlab/analysis/kinematics.h>
#include <handlab/api/boresight.h>
#include <handlab/api/errors.h>
#include <handlab/api/protocols.h>
#include <handlab/storage/access.h>

#include <algorithm>
#include <cmath>

#include "existing.h"

namespace handlab::api {
namespace {

using analysis::kStations;
using nlohmann::json;

json boresight_json(const std::optional<storage::Boresight>& b) {
  if (!b) return nullptr;
  json q = json::array();
  for (int s = 0; s < kStations; ++s)
    if (analysis::in_boresight_stage(b->stage, s + 1)) {
      const double* v = b->quaternions.data() + static_cast<std::size_t>(s) * 4;
      q.push_back({{"station", s + 1}, {"q", {v[0], v[1], v[2], v[3]}}});
    }
  return {{"id", b->id},
          {"stage", b->stage},
          {"window_s", b->window_s},
          {"captured_at", b->captured_at},
          {"quaternions", q}};
}

std::array<double, 64> stored(const analysis::Boresight& b) {
  std::array<double, 64> out{};
  for (std::size_t s = 0; s < b.size(); ++s) std::copy(b[s].data(), b[s].data() + 4, &out[s * 4]);
  return out;
}

// Stores a boresight stage and tells the session's live stream; answers it with `extra`.
json store(const Services& s, const storage::Boresight& b, const json& extra = json::object()) {
  storage::Transaction tx(s.db);
  const storage::Id id = storage::insert_boresight(s.db, b);
  storage::audit(s.db, s.actor, "create", "boresight", id,
                 "session " + std::to_string(b.session_id) + " stage " + std::to_string(b.stage));
  tx.commit();
  const json j = boresight_json(storage::latest_boresight(s.db, b.session_id, b.stage));
  s.notify(b.session_id, "boresight", j);
  json answer = j;
  answer.update(extra);
  return answer;
}

}  // namespace

json session_boresights(const Services& s, storage::Id session) {
  existing_session(s.db, session);
  const auto b1 = storage::latest_boresight(s.db, session, 1);
  const auto b2 = storage::latest_boresight(s.db, session, 2);
  return {{"stage1", boresight_json(b1)}, {"stage2", boresight_json(b2)}, {"ready", b1 && b2}};
}

json post_boresight(const Services& s, storage::Id session, const PostedBoresight& posted) {
  existing_session(s.db, session);
  storage::Boresight b;
  b.session_id = session;
  b.stage = posted.stage;
  b.window_s = posted.window_s;
  if (posted.averaged) {
    analysis::Boresight q = analysis::identity_boresight();
    for (int st = 0; st < kStations; ++st)
      if (analysis::in_boresight_stage(posted.stage, st + 1))
        q[static_cast<std::size_t>(st)] = (*posted.averaged)[static_cast<std::size_t>(st)];
    b.quaternions = stored(q);
  } else {
    try {
      b.quaternions = stored(
          analysis::boresight_stage_from_window(posted.window, posted.stage, posted.max_motion_deg)
              .b);
    } catch (const std::invalid_argument& e) {
      throw InputError("request body", 0, "/samples", e.what());
    }
  }
  return store(s, b);
}

PostedBoresight posted_boresight(const nlohmann::json& body) {
  PostedBoresight b;
  b.stage = body.at("stage").get<int>();
  b.window_s = body.value("window_s", 1.0);
  b.max_motion_deg = body.value("max_motion_deg", 2.0);
  const auto unit = [&](const nlohmann::json& v, int station, const std::string& pointer) {
    if (!analysis::in_boresight_stage(b.stage, station)) return analysis::identity();
    const auto q = analysis::checked_unit(analysis::Quat(v[0], v[1], v[2], v[3]));
    if (!q) throw InputError("request body", 0, pointer, "not a unit quaternion");
    return *q;
  };
  if (body.contains("quaternions")) {
    b.averaged.emplace();
    for (int s = 0; s < kStations; ++s)
      (*b.averaged)[static_cast<std::size_t>(s)] =
          unit(body.at("quaternions").at(static_cast<std::size_t>(s)), s + 1,
               "/quaternions/" + std::to_string(s));
    return b;
  }
  const auto& samples = body.at("samples");
  b.window.resize(static_cast<Eigen::Index>(samples.size()) * kStations, 4);
  for (std::size_t f = 0; f < samples.size(); ++f)
    for (int s = 0; s < kStations; ++s)
      b.window.row(static_cast<Eigen::Index>(f) * kStations + s) =
          unit(samples[f].at(static_cast<std::size_t>(s)), s + 1,
               "/samples/" + std::to_string(f) + "/" + std::to_string(s))
              .transpose();
  return b;
}

json post_boresight(const Services& s, storage::Id session, const json& body) {
  existing_session(s.db, session);  // 404 before what is wrong with the body
  return post_boresight(s, session, posted_boresight(body));
}

json capture_boresight(const Services& s, storage::Id session, int stage,
                       std::optional<double> window_s, double max_motion_deg) {
  Acquisition& acq = s.acquire();
  const storage::Session row = existing_session(s.db, session);
  const auto protocol = storage::find_protocol(s.db, row.protocol_id);
  const ProtocolSpec spec = parse_protocol(json::parse(protocol->document), protocol->name);
  storage::Boresight b;
  b.session_id = session;
  b.stage = stage;
  b.window_s = window_s.value_or(spec.boresight_window_s);
  const auto captured = acq.capture(session, tracker_of(row), b.window_s, spec.rate_hz);
  // A frame with a missing, non-finite or non-unit sample of the stage is left out.
  std::vector<std::array<analysis::Quat, kStations>> frames;
  std::array<std::size_t, kStations> bad{};
  for (const auto& f : captured) {
    std::array<analysis::Quat, kStations> w;
    bool sound = true;
    for (int st = 0; st < kStations; ++st) {
      const auto i = static_cast<std::size_t>(st);
      const auto q = analysis::checked_unit(f.q[i]);
      if (analysis::in_boresight_stage(stage, st + 1) && (!f.present[i] || !q)) {
        sound = false;
        ++bad[i];
      }
      w[i] = q.value_or(analysis::identity());
    }
    if (sound) frames.push_back(w);
  }
  const std::size_t skipped = captured.size() - frames.size();
  if (frames.empty() || frames.size() * 2 < captured.size()) {
    const auto worst = std::max_element(bad.begin(), bad.end()) - bad.begin();
    throw Conflict(std::to_string(skipped) + " of the window's " + std::to_string(captured.size()) +
                   " frames had no valid sample of every station (station " +
                   std::to_string(worst + 1) + " in " +
                   std::to_string(bad[static_cast<std::size_t>(worst)]) +
                   "): check the sensors and capture again");
  }
  analysis::Quats window(static_cast<Eigen::Index>(frames.size()) * kStations, 4);
  for (std::size_t f = 0; f < frames.size(); ++f)
    for (std::size_t st = 0; st < kStations; ++st)
      window.row(static_cast<Eigen::Index>(f * kStations + st)) = frames[f][st].transpose();
  analysis::StageBoresight result;
  try {
    result = analysis::boresight_stage_from_window(window, stage, max_motion_deg);
  } catch (const std::invalid_argument& e) {
    throw Conflict(e.what());
  }
  b.quaternions = stored(result.b);
  json moved_deg = json::array();  // null: not of this stage
  for (const double m : result.moved_deg) moved_deg.push_back(std::isnan(m) ? json() : json(m));
  return store(s, b,
               {{"skipped_frames", skipped},
                {"frames", captured.size()},
                {"moved_deg", moved_deg},
                {"max_motion_deg", max_motion_deg}});
}

}  // namespace handlab::api
