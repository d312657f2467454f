#pragma once
// A session's live stream (SessionAcquisition's): each frame of its tracker counted into the
// stations' health and, at the display rate, published as a frame event with the measured (and
// in reduced-sensor mode the predicted) joint angles and hand.
#include <handlab/analysis/kinematics.h>
#include <handlab/api/figures/figure.h>
#include <handlab/api/live.h>
#include <handlab/api/reduced.h>
#include <handlab/server/acquisition/live_hub.h>
#include <handlab/server/acquisition/session_acquisition.h>

#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

namespace handlab::server::acquisition {

// A session's live stream and what its frame events need.
struct SessionAcquisition::Live {
  LiveHub hub;
  std::mutex mutex;  // guards the rest
  std::optional<analysis::Boresight> boresight;
  analysis::Quat device_to_source = analysis::identity();
  std::optional<api::LivePredictor> predictor;  // reduced-sensor mode
  double frame_rate_hz = 100.0;                 // the frames' (the protocol's)
  api::figures::HandSize hand;                  // the participant's, read again at each boresight
  double period_s;
  std::optional<double> last_s;  // device time of the last published frame

  // Each station's health over about a second of device time, published as a "health" event
  // (every frame counts, not only those the display gets). Under `mutex`: a session whose
  // tracker changed may hear an old feed for a while too.
  api::LiveHealth health;

  explicit Live(double display_hz) : period_s(1.0 / display_hz) {}

  // Under `mutex`: predicts with m from now on (none: stops). A model whose filter cannot run at
  // the frames' rate predicts nothing.
  void use(std::shared_ptr<const api::ReducedSensorModel> m);
  // Counts a frame; the health event's text when its window closes with it, else "".
  std::string count_health(const api::TrackerFrame& f);
  // Each frame of the session's tracker.
  void frame(const api::TrackerFrame& f);
};

}  // namespace handlab::server::acquisition
