#pragma once
// The simulated tracker as an in-process TrackerSource: the simulator's hand (analysis/
// simulator.h) sampled at the tracker's rate, paced by the steady clock. The default source of
// a fresh install. Thread-compatible: one consumer calls next(); set_target() may be called from
// another thread. Values are rounded to float32, as a Liberty sends them.
#include <handlab/analysis/simulator.h>
#include <handlab/api/tracker.h>

#include <chrono>
#include <mutex>

namespace handlab::server::acquisition {

struct SimulatedTrackerOptions {
  double rate_hz = 100.0;
  std::uint64_t seed = 1;
  analysis::SimulatorSettings motion;
  bool paced = true;   // false: frames as fast as asked (replays, tests)
  double speed = 1.0;  // paced at rate × speed: device time runs `speed` times faster (demos)
};

class SimulatedTracker final : public api::TrackerSource {
 public:
  explicit SimulatedTracker(SimulatedTrackerOptions options);

  // The hand starts a new movement towards `target` from the flat posture, now. On the
  // boresight jig it is held flat, without the participant's own offsets: it stays still.
  void set_target(const analysis::Posture& target, bool on_jig = false);

  std::optional<api::TrackerFrame> next(std::chrono::milliseconds timeout) override;
  api::TrackerStatus status() const override;
  void cue(const api::Cue& c) override { set_target(c.target, c.movement == api::kBoresightCue); }

 private:
  using Clock = std::chrono::steady_clock;
  SimulatedTrackerOptions options_;
  analysis::SimulatedParticipant hand_, on_jig_;  // on_jig_: without offsets
  mutable std::mutex
      mutex_;  // guards target_, jig_, movement_start_frame_, frame_, start_, status_
  analysis::Posture target_{};
  bool jig_ = false;
  std::uint32_t movement_start_frame_ = 0;
  std::uint32_t frame_ = 0;
  Clock::time_point start_;
  api::TrackerStatus status_;
};

}  // namespace handlab::server::acquisition
