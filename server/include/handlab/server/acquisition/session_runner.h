#pragma once
// Runs a session's remaining trials by itself: a cue on the live stream (the next movement, with
// a countdown over the rest between trials and the trial's get-ready time), record, wait for the
// verdict, next — until the plan is done, paused, or aborted. A trial that ends in review waits
// (state "review") for the experimenter: accepted, the run goes on; rejected, it is recorded
// again as a new attempt. Pause takes effect after the trial being recorded; resume goes on;
// abort ends the trial being recorded now (rejected) and the run (a trial waiting for its verdict
// keeps waiting). A trial that ends interrupted, or is aborted by hand, pauses the run, so the
// operator decides; resuming records it again as a new attempt.
#include <handlab/api/acquisition.h>

#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

namespace handlab::server::acquisition {

class SessionRunner {
 public:
  // `rest_s`: the rest after a trial's verdict, before the next trial's get-ready countdown.
  SessionRunner(api::Acquisition& acquisition, std::string db_path,
                std::vector<api::TrialRequest> plan, double rest_s);
  ~SessionRunner();  // aborts

  void pause();
  void resume();
  void abort();
  void verdict_given();          // a trial's status changed: the run in review looks again now
  nlohmann::json state() const;  // {"state", "index", "total", "next", "last_trial_id"}
  bool finished() const;

 private:
  void run();  // the thread: run_plan(), whatever it throws ends the run "failed"
  void run_plan();
  bool wait_unless_stopped(std::chrono::duration<double> d);  // false: aborted
  void announce(api::RunState state);  // sets it and tells the live stream; mutex_ free

  api::Acquisition& acquisition_;
  std::string db_path_;
  std::vector<api::TrialRequest> plan_;
  double rest_s_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  api::RunState state_ = api::RunState::running;
  std::string error_;
  bool pause_ = false, abort_ = false, verdict_ = false;
  std::size_t index_ = 0;  // the plan's next trial
  storage::Id last_trial_ = 0;
  std::thread thread_;
};

}  // namespace handlab::server::acquisition
