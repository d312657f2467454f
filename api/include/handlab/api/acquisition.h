#pragma once
// What the REST API needs from acquisition; server/acquisition implements it (trackers,
// threads), so api tests can run without devices.
#include <handlab/analysis/simulator.h>
#include <handlab/storage/study.h>

#include <string>

namespace handlab::api {

struct RecorderState {
  bool recording = false;
  storage::Id trial_id = 0;  // the trial being (or last) recorded; 0 for none
  std::string tracker;       // description of the session's tracker
};

struct TrialRequest {
  storage::Id session = 0;
  std::string movement;
  int repetition = 1;
  double seconds = 5.0;
  double rate_hz = 100.0;
  analysis::Posture target{};  // what the simulated hand performs
};

class Acquisition {
 public:
  virtual ~Acquisition() = default;
  // Starts recording a new attempt in the background and returns its trial id. Throws
  // Conflict (rest.h) while the session is already recording.
  virtual storage::Id start_trial(const TrialRequest& request) = 0;
  // Stops the session's recording early: the trial ends "interrupted" with its frames.
  // Throws Conflict when nothing is recording.
  virtual void stop_trial(storage::Id session) = 0;
  virtual RecorderState state(storage::Id session) = 0;
};

}  // namespace handlab::api
