#pragma once
// The api tests' stand-in for server/acquisition: an Acquisition without devices or threads.
// A trial it starts is a row "recording" at once, stopped as "interrupted"; what the use cases
// ask of it (trials, runs, connections, frames) and tell it (live notices) is kept to look at.
#include <handlab/api/acquisition.h>
#include <handlab/api/errors.h>
#include <handlab/storage/study.h>

#include <map>
#include <string>
#include <utility>
#include <vector>

namespace handlab::test {

class FakeAcquisition : public api::Acquisition {
 public:
  explicit FakeAcquisition(storage::Database& db) : db_(db) {
    configs_["simulated"] = {{"kind", "simulated"}};
  }

  // What the use cases did through it.
  std::vector<api::TrialRequest> started;
  std::vector<std::pair<std::string, nlohmann::json>> notices;  // (event, data)
  std::vector<api::TrialRequest> run_plan;
  std::map<std::string, storage::Id> connected;  // tracker → session
  std::vector<api::TrackerFrame> ingested;
  // What it answers.
  std::string run = "none";               // run_state's "state"
  std::vector<api::TrackerFrame> window;  // what capture() returns
  std::int64_t started_at_ms = 0;         // of the trial recording
  std::map<std::string, nlohmann::json> configs_;

  std::vector<api::TrackerInfo> trackers() override {
    std::vector<api::TrackerInfo> out;
    for (const auto& [name, config] : configs_) out.push_back(tracker(name));
    return out;
  }
  api::TrackerInfo tracker(const std::string& name) override {
    const auto it = configs_.find(name);
    if (it == configs_.end()) throw api::NotFound("no tracker '" + name + "'");
    api::TrackerInfo t;
    t.name = name;
    t.config = it->second;
    t.state = connected.count(name) ? api::TrackerState::connected : api::TrackerState::idle;
    t.session = connected.count(name) ? connected.at(name) : 0;
    return t;
  }
  api::TrackerInfo configure_tracker(const std::string& name,
                                     const nlohmann::json& config) override {
    configs_[name] = config;
    return tracker(name);
  }
  api::TrackerInfo connect(const std::string& name, storage::Id session) override {
    tracker(name);
    connected[name] = session;
    return tracker(name);
  }
  void disconnect(const std::string& name) override { connected.erase(name); }
  std::vector<api::TrackerFrame> capture(storage::Id, const std::string&, double, double) override {
    return window;
  }
  storage::Id start_trial(const api::TrialRequest& r) override {
    if (recording_) throw api::Conflict("already recording");
    storage::Trial t;
    t.session_id = r.session;
    t.movement = r.movement;
    t.repetition = r.repetition;
    t.attempt = storage::next_attempt(db_, r.session, r.movement, r.repetition);
    t.status = storage::TrialStatus::recording;
    t.nominal_rate_hz = r.rate_hz;
    recording_ = storage::insert_trial(db_, t);
    session_ = r.session;
    started.push_back(r);
    return recording_;
  }
  storage::Id stop_trial(storage::Id session) override {
    if (!recording_ || session != session_) throw api::Conflict("nothing is recording");
    storage::set_trial_status(db_, recording_, storage::TrialStatus::recording,
                              storage::TrialStatus::interrupted);
    return std::exchange(recording_, 0);
  }
  // Ends the trial recording as the recorder would after its seconds: `status` review or done.
  storage::Id finish(storage::TrialStatus status = storage::TrialStatus::review) {
    storage::set_trial_status(db_, recording_, storage::TrialStatus::recording, status);
    return std::exchange(recording_, 0);
  }
  api::RecorderState state(storage::Id session) override {
    api::RecorderState r;
    r.recording = recording_ != 0 && session == session_;
    r.trial_id = r.recording ? recording_ : 0;
    r.started_at_ms = started_at_ms;
    return r;
  }
  std::unique_ptr<api::LiveStream> subscribe(storage::Id) override {
    struct Closed : api::LiveStream {
      std::optional<std::string> next(std::chrono::milliseconds) override { return std::nullopt; }
      bool open() const override { return false; }
    };
    return std::make_unique<Closed>();
  }
  void ingest(storage::Id, const std::string& tracker, const api::TrackerFrame& f) override {
    if (configs_.at(tracker).value("kind", "") != "network")
      throw api::Conflict("tracker '" + tracker + "' is not a network source");
    ingested.push_back(f);
  }
  nlohmann::json start_run(storage::Id, std::vector<api::TrialRequest> plan, double) override {
    if (run != "none") throw api::Conflict("a run is going");
    run_plan = std::move(plan);
    run = "running";
    return {{"state", run}};
  }
  nlohmann::json control_run(storage::Id, const std::string& action) override {
    if (run == "none") throw api::Conflict("no run");
    run = action == "pause" ? "paused" : action == "abort" ? "none" : "running";
    return {{"state", run}};
  }
  nlohmann::json run_state(storage::Id) override { return {{"state", run}}; }
  void notify(storage::Id, const std::string& event, const nlohmann::json& data) override {
    notices.emplace_back(event, data);
  }

 private:
  storage::Database& db_;
  storage::Id recording_ = 0, session_ = 0;
};

}  // namespace handlab::test
