#pragma once
// Records trials from a TrackerSource into the store (the recording path never drops a frame):
// samples go to SQLite in chunks of at most chunk_s, each in its own transaction, so a crash
// loses at most the chunk in progress; mark_interrupted_trials() settles what a crash left.
#include <handlab/api/tracker.h>
#include <handlab/storage/study.h>

#include <atomic>
#include <functional>
#include <string>

namespace handlab::server::acquisition {

struct RecorderOptions {
  double chunk_s = 0.1;  // ≤ 100 ms of frames per stored chunk
};

struct TrialResult {
  storage::Id trial_id = 0;
  std::string status;  // done | interrupted
  std::int64_t frames = 0;
  std::int64_t dropped_frames = 0;  // frame-counter gaps
  double measured_rate_hz = 0.0;
  double clock_drift_ppm = 0.0;  // device clock against the host's (linear fit)
};

class TrialRecorder {
 public:
  TrialRecorder(storage::Database& db, api::TrackerSource& source, RecorderOptions options = {});

  // Records `seconds` of frames as a new attempt of (session, movement, repetition). Blocks
  // until the time is up, abort() is called (from another thread), or the source fails; the
  // last two leave the trial "interrupted" with the frames it has.
  // `started` is called with the trial's id once its row exists.
  TrialResult record(storage::Id session, const std::string& movement, int repetition,
                     double seconds, double nominal_rate_hz,
                     const std::function<void(storage::Id)>& started = {});
  void abort() { abort_ = true; }

 private:
  storage::Database& db_;
  api::TrackerSource& source_;
  RecorderOptions options_;
  std::atomic<bool> abort_{false};
};

}  // namespace handlab::server::acquisition
