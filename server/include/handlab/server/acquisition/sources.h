#pragma once
// Tracker sources besides the Liberty driver and the simulator: frames posted over the network
// (NDJSON from a bridge script), and the replay of a stored session.
#include <handlab/api/tracker.h>
#include <handlab/storage/study.h>

#include <condition_variable>
#include <deque>
#include <mutex>
#include <string>

namespace handlab::server::acquisition {

// Frames pushed by another thread (the HTTP handler of POST …/stream). Thread-safe.
class NetworkSource final : public api::TrackerSource {
 public:
  explicit NetworkSource(double rate_hz, std::size_t capacity = 1000);
  // Waits while `capacity` frames are pending; false when it timed out. Frame-counter gaps are
  // counted as dropped; a counter that does not advance throws std::invalid_argument.
  bool push(api::TrackerFrame f, std::chrono::milliseconds timeout);
  std::optional<api::TrackerFrame> next(std::chrono::milliseconds timeout) override;
  api::TrackerStatus status() const override;

 private:
  std::size_t capacity_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<api::TrackerFrame> frames_;
  std::optional<std::uint32_t> last_counter_;
  api::TrackerStatus status_;
};

// Plays the stored trials of a session: on each cue, the accepted attempt of the cued movement
// and repetition (or its newest attempt), at its recorded rate × speed, looping, with frame
// counters and device time running on. Reads the database on the thread that calls next().
class ReplaySource final : public api::TrackerSource {
 public:
  ReplaySource(const std::string& db_path, storage::Id session, double speed = 1.0);
  std::optional<api::TrackerFrame> next(std::chrono::milliseconds timeout) override;
  api::TrackerStatus status() const override;
  void cue(const api::Cue& c) override;

 private:
  using Clock = std::chrono::steady_clock;
  void load(const api::Cue& c);
  storage::Database db_;
  storage::Id session_;
  double speed_;
  mutable std::mutex mutex_;  // guards pending_ and status_
  std::optional<api::Cue> pending_;
  api::TrackerStatus status_;
  storage::SampleChunk trial_;
  double rate_hz_ = 100.0;
  std::size_t index_ = 0;
  std::uint32_t counter_ = 0;
  Clock::time_point start_;
};

}  // namespace handlab::server::acquisition
