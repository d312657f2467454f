#include <handlab/api/rest.h>
#include <handlab/server/acquisition/recorder.h>
#include <handlab/server/acquisition/session_acquisition.h>
#include <handlab/server/acquisition/simulated_tracker.h>

#include <future>
#include <iostream>
#include <thread>

namespace handlab::server::acquisition {

struct SessionAcquisition::Run {
  storage::Database db;
  SimulatedTracker tracker;
  TrialRecorder recorder;
  std::thread thread;
  std::atomic<bool> recording{false};
  storage::Id trial_id = 0;

  Run(const std::string& path, storage::Id session, double rate_hz)
      : db(storage::Database::open(path)),
        tracker([session, rate_hz] {
          SimulatedTrackerOptions o;
          o.seed = static_cast<std::uint64_t>(session);  // one simulated participant a session
          o.rate_hz = rate_hz;
          return o;
        }()),
        recorder(db, tracker) {}
  ~Run() {
    recorder.abort();
    if (thread.joinable()) thread.join();
  }
};

SessionAcquisition::SessionAcquisition(std::string db_path) : db_path_(std::move(db_path)) {}

SessionAcquisition::~SessionAcquisition() {
  std::lock_guard lock(mutex_);
  runs_.clear();
}

storage::Id SessionAcquisition::start_trial(const api::TrialRequest& r) {
  std::lock_guard lock(mutex_);
  if (const auto it = runs_.find(r.session); it != runs_.end()) {
    if (it->second->recording)
      throw api::Conflict("session " + std::to_string(r.session) + " is recording trial " +
                          std::to_string(it->second->trial_id) + "; stop it first");
    runs_.erase(it);  // joins the finished thread, closes its connection
  }
  // A fresh tracker and connection per trial: the tracker runs at this trial's rate and is
  // paced from now; nothing is inserted into runs_ unless it could be built.
  auto run = std::make_unique<Run>(db_path_, r.session, r.rate_hz);
  Run* the = run.get();
  runs_.emplace(r.session, std::move(run));
  the->tracker.set_target(r.target);
  the->recording = true;
  std::promise<storage::Id> started;
  auto id = started.get_future();
  the->thread = std::thread([the, r, &started] {
    bool announced = false;
    try {
      the->recorder.record(r.session, r.movement, r.repetition, r.seconds, r.rate_hz,
                           [&](storage::Id trial) {
                             the->trial_id = trial;
                             announced = true;
                             started.set_value(trial);
                           });
    } catch (const std::exception& e) {
      std::cerr << "handlab: recording in session " << r.session << " failed: " << e.what() << '\n';
      if (!announced) started.set_exception(std::current_exception());
    }
    the->recording = false;
  });
  return id.get();  // the trial row exists when this returns
}

void SessionAcquisition::stop_trial(storage::Id session) {
  std::lock_guard lock(mutex_);
  const auto it = runs_.find(session);
  if (it == runs_.end() || !it->second->recording)
    throw api::Conflict("session " + std::to_string(session) + " is not recording");
  it->second->recorder.abort();
  it->second->thread.join();
}

api::RecorderState SessionAcquisition::state(storage::Id session) {
  std::lock_guard lock(mutex_);
  api::RecorderState s;
  s.tracker = "HandLab simulated tracker";
  const auto it = runs_.find(session);
  if (it == runs_.end()) return s;
  s.recording = it->second->recording;
  s.trial_id = it->second->trial_id;
  s.tracker = it->second->tracker.status().description;
  return s;
}

}  // namespace handlab::server::acquisition
