#pragma once
// The shapes of a session's live stream events (GET /api/v1/sessions/{id}/live, server-sent
// events "frame" and "health"), built here from plain values; the server counts the frames,
// predicts and publishes (server/acquisition/session_live.cpp).
#include <handlab/analysis/quaternion.h>
#include <handlab/api/figures/figure.h>
#include <handlab/api/tracker.h>

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>

namespace handlab::api {

// The counts of a health window (about a second of device time; every frame counts, not only
// those the display gets).
struct LiveHealth {
  double first_s = 0.0, last_s = 0.0;  // device times of the window's first and last frame
  std::uint64_t frames = 0, dropped = 0;
  // Per station (index s: station s + 1): sound samples (sound_sample), absent, damaged.
  std::array<std::uint64_t, 16> good{}, missing{}, damaged{};
};

// The "health" event's data: {"seconds": last_s − first_s, "frames", "rate_hz": (frames − 1) /
// seconds, "dropped", "stations": 16 × {"station" (1-based), "rate_hz" (the frame rate times the
// station's share of good samples), "missing", "damaged"}}. Meant for a window of 2 or more
// frames over a positive span (else rates are not finite).
nlohmann::json health_event(const LiveHealth& h);

// One frame's joints (analysis::kJoints rows) as the live view draws them: "dof_deg", the 21
// display DoF (degrees) by kDisplayDofTable name; "points_cm", figures::hand_points of them for a
// hand of `size`. Throws what the kinematics throw for a joint that is not a unit quaternion.
struct LiveHand {
  nlohmann::json dof_deg, points_cm;
};
LiveHand live_hand(const analysis::Quats& joints, const figures::HandSize& size);

// In reduced-sensor mode: the predicted hand (none when the model predicted nothing usable) and
// the delay its causal filter adds.
struct LivePrediction {
  std::optional<LiveHand> hand;
  double delay_s = 0.0;
};

// The "frame" event's data: {"frame": the device frame counter, "t": device time (s),
// "dropped_before", "q": 16 × [w, x, y, z] as the device sent it or null for an absent station,
// "dof_deg" and "points_cm" of `measured` (null without)}; with `predicted` also
// "predicted_dof_deg" and "predicted_points_cm" (null without its hand) and
// "predicted_delay_ms".
nlohmann::json frame_event(const TrackerFrame& f, const std::optional<LiveHand>& measured,
                           const std::optional<LivePrediction>& predicted);

}  // namespace handlab::api
