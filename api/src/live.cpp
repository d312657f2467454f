#include <handlab/analysis/kinematics.h>
#include <handlab/analysis/rotation.h>
#include <handlab/api/joints.h>
#include <handlab/api/live.h>

#include <string>

namespace handlab::api {

using nlohmann::json;

json health_event(const LiveHealth& h) {
  const double span_s = h.last_s - h.first_s;
  const double rate_hz = static_cast<double>(h.frames - 1) / span_s;
  json stations = json::array();
  for (std::size_t s = 0; s < 16; ++s)
    stations.push_back(
        {{"station", s + 1},
         {"rate_hz", rate_hz * static_cast<double>(h.good[s]) / static_cast<double>(h.frames)},
         {"missing", h.missing[s]},
         {"damaged", h.damaged[s]}});
  return {{"seconds", span_s},
          {"frames", h.frames},
          {"rate_hz", rate_hz},
          {"dropped", h.dropped},
          {"stations", std::move(stations)}};
}

LiveHand live_hand(const analysis::Quats& joints, const figures::HandSize& size) {
  analysis::Vec3s euler;
  analysis::euler_xzy(joints, euler);
  const auto dofs = display_dofs_deg(euler);
  std::array<double, analysis::kDisplayDofs> posture{};
  LiveHand hand{json::object(), nullptr};
  for (std::size_t d = 0; d < dofs.size(); ++d) {
    posture[d] = dofs[d][0];
    hand.dof_deg[std::string(analysis::kDisplayDofTable[d].name)] = dofs[d][0];
  }
  hand.points_cm = figures::hand_points(posture, size);
  return hand;
}

json frame_event(const TrackerFrame& f, const std::optional<LiveHand>& measured,
                 const std::optional<LivePrediction>& predicted) {
  json q = json::array();
  for (std::size_t s = 0; s < 16; ++s)
    q.push_back(f.present[s] ? json{f.q[s][0], f.q[s][1], f.q[s][2], f.q[s][3]} : json());
  json event{{"frame", f.frame_counter},
             {"t", f.device_time_s},
             {"dropped_before", f.dropped_before},
             {"q", std::move(q)},
             {"dof_deg", measured ? measured->dof_deg : json()},
             {"points_cm", measured ? measured->points_cm : json()}};
  if (predicted) {
    event["predicted_dof_deg"] = predicted->hand ? predicted->hand->dof_deg : json();
    event["predicted_points_cm"] = predicted->hand ? predicted->hand->points_cm : json();
    event["predicted_delay_ms"] = predicted->delay_s * 1000.0;
  }
  return event;
}

}  // namespace handlab::api
