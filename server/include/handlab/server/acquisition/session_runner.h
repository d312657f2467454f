#pragma once
// Runs a session's remaining trials by itself: cue (with a countdown on the live stream), record,
// next — until the plan is done, paused, or aborted. Pause takes effect after the trial being
// recorded; resume goes on with the next one; abort ends the trial now (rejected) and the run.
// A trial that ends interrupted pauses the run, so the operator decides; resuming records it
// again as a new attempt.
#include <handlab/api/acquisition.h>

#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

namespace handlab::server::acquisition {

class SessionRunner {
 public:
  // `rest_s`: the cue's countdown before each trial.
  SessionRunner(api::Acquisition& acquisition, std::string db_path,
                std::vector<api::TrialRequest> plan, double rest_s);
  ~SessionRunner();  // aborts

  void pause();
  void resume();
  void abort();
  nlohmann::json state() const;  // {"state", "index", "total", "next", "last_trial_id"}
  bool finished() const;

 private:
  void run();  // the thread: run_plan(), whatever it throws ends the run "failed"
  void run_plan();
  bool wait_unless_stopped(std::chrono::duration<double> d);  // false: aborted
  void announce(const std::string& state);  // sets it and tells the live stream; mutex_ free

  api::Acquisition& acquisition_;
  std::string db_path_;
  std::vector<api::TrialRequest> plan_;
  double rest_s_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::string state_ = "running";  // running | paused | finished | aborted | failed
  std::string error_;
  bool pause_ = false, abort_ = false;
  std::size_t index_ = 0;  // the plan's next trial
  storage::Id last_trial_ = 0;
  std::thread thread_;
};

}  // namespace handlab::server::acquisition
