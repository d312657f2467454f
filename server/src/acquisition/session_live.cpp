#include "session_live.h"

#include <handlab/api/joints.h>
#include <handlab/api/log.h>

#include <cmath>

namespace handlab::server::acquisition {

using nlohmann::json;

void SessionAcquisition::Live::use(std::shared_ptr<const api::ReducedSensorModel> m) {
  predictor.reset();
  if (m) try {
      predictor.emplace(std::move(m), frame_rate_hz);
    } catch (const std::invalid_argument& e) {
      api::log_warning(std::string("reduced-sensor model not used live: ") + e.what());
    }
}

std::string SessionAcquisition::Live::count_health(const api::TrackerFrame& f) {
  api::LiveHealth& h = health;
  if (h.frames > 0 && f.device_time_s < h.last_s) h = {};  // the device started over
  if (h.frames == 0) h.first_s = f.device_time_s;
  h.last_s = f.device_time_s;
  if (h.frames > 0) h.dropped += f.dropped_before;
  ++h.frames;
  for (std::size_t s = 0; s < 16; ++s) {
    if (!f.present[s])
      ++h.missing[s];
    else if (api::sound_sample(f, s))
      ++h.good[s];
    else
      ++h.damaged[s];
  }
  const double span_s = h.last_s - h.first_s;
  if (span_s < 1.0 || h.frames < 2) return "";
  std::string report = api::health_event(h).dump();
  h = {};
  return report;
}

void SessionAcquisition::Live::frame(const api::TrackerFrame& f) {
  const bool heard = hub.subscribers() > 0;
  analysis::Quats raw(16, 4);
  bool complete = true;
  for (int s = 0; s < 16; ++s) {
    const auto i = static_cast<std::size_t>(s);
    complete = complete && f.present[i];
    const analysis::Quat v =
        f.present[i] ? analysis::Quat(f.q[i]) : analysis::Quat::Constant(std::nan(""));
    raw.row(s) = v.transpose();
  }
  std::string report;
  bool shown = false;
  std::optional<analysis::Boresight> b;
  analysis::Quat c;
  std::optional<analysis::Quats> predicted_joints;
  std::optional<double> delay_s;
  api::figures::HandSize size;
  {
    std::lock_guard lock(mutex);
    if (!heard) {
      health = {};  // a new subscriber gets a whole window
      if (predictor) predictor->reset();
      return;
    }
    report = count_health(f);
    shown = !(last_s && f.device_time_s < *last_s + period_s * 0.999 && f.device_time_s >= *last_s);
    if (shown) last_s = f.device_time_s;
    b = boresight;
    c = device_to_source;
    size = hand;
    // Every frame advances the predictor's filter; only a shown one is predicted.
    if (b && predictor) try {
        delay_s = predictor->delay_s();
        predicted_joints = predictor->frame(raw, f.device_time_s, *b, c, shown);
      } catch (const std::exception&) {  // a sample the kinematics refuse
        predictor->reset();
      }
  }
  if (!report.empty()) hub.publish("health", report);
  if (!shown) return;
  std::optional<api::LiveHand> measured;
  // A sample the kinematics refuse (not a unit quaternion) leaves its angles out of the event.
  if (b && complete) try {  // measured joint angles need every station
      api::io::TrialSamples one;
      one.t = {f.device_time_s};
      one.raw = raw;
      measured = api::live_hand(api::trial_joints(one, *b, std::nullopt, c).q, size);
    } catch (const std::exception&) {
      measured.reset();
    }
  std::optional<api::LivePrediction> prediction;
  if (delay_s) {
    prediction.emplace();
    prediction->delay_s = *delay_s;
    if (predicted_joints && predicted_joints->allFinite())
      prediction->hand = api::live_hand(*predicted_joints, size);
  }
  const json event = api::frame_event(f, measured, prediction);
  hub.publish("frame", event.dump());
}
}  // namespace handlab::server::acquisition
