#pragma once
// Records trials from a TrackerSource into the store (the recording path never drops a frame):
// samples go to SQLite in chunks of at most chunk_s, each committed before the next is begun
// (in one transaction with the chunks other recorders of the same file hand in meanwhile:
// storage::commit_samples), so a crash loses at most the chunk in progress;
// api::mark_interrupted_trials() settles what a crash left. A disk that fills up ends the trial
// interrupted with the chunks stored: the room the recorder keeps (Database::keep_reserve) is
// freed to store its end.
#include <handlab/api/tracker.h>
#include <handlab/storage/study.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <string>

namespace handlab::server::acquisition {

struct RecorderOptions {
  double chunk_s = 0.1;                   // ≤ 100 ms of frames per stored chunk
  std::chrono::milliseconds stall{2500};  // no frame for this long: the device stopped answering
  std::function<void(const storage::SampleChunk&)> committed;  // after each chunk's commit
  // How long the database may stay locked by another writer (an import, a big delete) before
  // the trial gives up; meanwhile the frames wait in memory and each store is tried again (and
  // the trial's row, at the start, until abort()).
  std::chrono::seconds busy_patience{120};
};

struct TrialPlan {
  storage::Id session = 0;
  std::string movement;
  int repetition = 1;
  double seconds = 5.0;
  double rate_hz = 100.0;   // of the frames the source delivers
  std::string acquisition;  // stored with the trial: what was done to get its frames
  // The trial exists (status "recording", with no frames) this long before its first frame:
  // the participant's get-ready countdown. Frames delivered meanwhile are not stored.
  double get_ready_s = 0;
  bool review = false;  // a complete trial ends as "review" (waits for a verdict), else "done"
  std::string tracking_system = "";  // stored with the trial (BIDS TrackingSystemName)
};

struct TrialResult {
  storage::Id trial_id = 0;
  storage::TrialStatus status = storage::TrialStatus::interrupted;  // done | review | interrupted
  std::int64_t frames = 0;
  std::int64_t dropped_frames = 0;  // device frames lost (the source's dropped_before)
  // Records refused: by the source (a frame count that disagrees with its frame's) and by the
  // recorder (a frame whose count does not advance, a sample that is not finite or not unit).
  std::int64_t damaged_records = 0;
  double measured_rate_hz = 0.0;
  double clock_drift_ppm = 0.0;  // device clock against the host's (linear fit)
};

class TrialRecorder {
 public:
  TrialRecorder(storage::Database& db, api::TrackerSource& source, RecorderOptions options = {});

  // Records plan.seconds of frames as a new attempt of (session, movement, repetition). Blocks
  // until the frames are in, abort() is called (from another thread), or the source fails or
  // stalls; the last three leave the trial "interrupted" with the frames it has. Checks every
  // record as import does and stores none that is damaged. Stores the trial's statistics: rate,
  // drops, resyncs, device errors, damaged records, station counts, clock offset and drift.
  // `started` is called with the trial's id once its row exists; `go` when the get-ready
  // countdown ends, before the first frame is taken (to cue the source again).
  TrialResult record(const TrialPlan& plan, const std::function<void(storage::Id)>& started = {},
                     const std::function<void()>& go = {});
  // Ends the record under way, or the next one if it has not begun (a stop that comes before
  // the recording thread gets going is not lost).
  void abort() { abort_ = true; }

 private:
  storage::Database& db_;
  api::TrackerSource& source_;
  RecorderOptions options_;
  std::atomic<bool> abort_{false};
};

}  // namespace handlab::server::acquisition
