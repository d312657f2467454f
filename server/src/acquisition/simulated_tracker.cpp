#include <handlab/server/acquisition/simulated_tracker.h>

#include <stdexcept>
#include <thread>

namespace handlab::server::acquisition {

SimulatedTracker::SimulatedTracker(SimulatedTrackerOptions options)
    : options_(std::move(options)),
      hand_(analysis::simulated_participant(options_.seed, options_.motion)),
      on_jig_(hand_),
      start_(Clock::now()) {
  on_jig_.offset.fill(0.0);
  status_.connected = true;
  status_.description = "HandLab simulated tracker (seed " + std::to_string(options_.seed) + ")";
  if (!(options_.speed > 0)) throw std::invalid_argument("simulated tracker: speed must be > 0");
  status_.rate_hz = options_.rate_hz;
  status_.active_stations = 0xFFFF;
}

void SimulatedTracker::set_target(const analysis::Posture& target, bool on_jig) {
  std::lock_guard lock(mutex_);
  target_ = target;
  jig_ = on_jig;
  movement_start_frame_ = frame_;
  // Frames are due from now on: an idle tracker does not owe a burst of past frames.
  start_ = Clock::now() - std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(
                              frame_ / options_.rate_hz / options_.speed));
}

std::optional<api::TrackerFrame> SimulatedTracker::next(std::chrono::milliseconds timeout) {
  const double period = 1.0 / options_.rate_hz, host_period = period / options_.speed;
  std::uint32_t frame;
  Clock::time_point due;
  {
    std::lock_guard lock(mutex_);
    frame = frame_;
    due = start_ + std::chrono::duration_cast<Clock::duration>(
                       std::chrono::duration<double>(frame * host_period));
  }
  if (options_.paced) {
    if (due > Clock::now() + timeout) {
      std::this_thread::sleep_for(timeout);
      return std::nullopt;
    }
    std::this_thread::sleep_until(due);
  }
  analysis::Posture target;
  std::uint32_t since;
  bool jig;
  {
    std::lock_guard lock(mutex_);
    target = target_;
    since = movement_start_frame_;
    jig = jig_;
  }
  api::TrackerFrame f;
  f.frame_counter = frame;
  f.device_time_s = frame * period;
  f.host_time_s = std::chrono::duration<double>(Clock::now().time_since_epoch()).count();
  const auto q = analysis::sensor_frame(target, jig ? on_jig_ : hand_, options_.motion,
                                        (frame - since) * period, options_.seed, frame);
  for (std::size_t s = 0; s < q.size(); ++s) {
    f.present[s] = true;
    for (int k = 0; k < 4; ++k) f.q[s][k] = static_cast<float>(q[s][k]);
  }
  std::lock_guard lock(mutex_);
  frame_ = frame + 1;
  ++status_.frames;
  return f;
}

api::TrackerStatus SimulatedTracker::status() const {
  std::lock_guard lock(mutex_);
  return status_;
}

}  // namespace handlab::server::acquisition
