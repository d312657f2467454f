#pragma once
// api::Acquisition for the server: one simulated tracker per session (the embedded default),
// each trial recorded on its own thread with its own database connection.
#include <handlab/api/acquisition.h>

#include <map>
#include <memory>
#include <mutex>
#include <string>

namespace handlab::server::acquisition {

class SessionAcquisition final : public api::Acquisition {
 public:
  explicit SessionAcquisition(std::string db_path);
  ~SessionAcquisition() override;  // stops every recording and waits for it

  storage::Id start_trial(const api::TrialRequest& request) override;
  void stop_trial(storage::Id session) override;
  api::RecorderState state(storage::Id session) override;

 private:
  struct Run;
  std::string db_path_;
  std::mutex mutex_;  // guards runs_
  std::map<storage::Id, std::unique_ptr<Run>> runs_;
};

}  // namespace handlab::server::acquisition
