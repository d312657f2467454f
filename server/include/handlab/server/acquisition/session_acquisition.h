#pragma once
// api::Acquisition for the server. Trackers are named configurations in the database (kind
// simulated, liberty, replay or network); a session records from the tracker it names. A tracker
// in use is a Feed (one reading thread, reconnecting with back-off); a simulated tracker has one
// feed per session (one simulated participant each), any other kind one feed shared by sessions
// in turn. Each trial is recorded on its own thread with its own database connection; each
// session has a live hub for its Server-Sent-Events subscribers.
#include <handlab/api/acquisition.h>
#include <handlab/server/acquisition/session_runner.h>
#include <handlab/storage/pool.h>

#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>

namespace handlab::server::acquisition {

struct AcquisitionOptions {
  double display_hz = 25.0;                      // frames per second on the live streams
  std::size_t max_subscribers = 24;              // live streams at once (each holds an HTTP thread)
  std::chrono::milliseconds connect_wait{3000};  // how long a call waits for a connection
  // Called on the recording thread after a trial of the session has been stored done.
  std::function<void(storage::Id session)> trial_done;
  // A tracker no trial, capture or live stream uses this long stops reconnecting and lets its
  // device go, until it is connected again.
  std::chrono::milliseconds tracker_idle{60000};
  // A trial is refused (409) when the disk of the database would have less than this free
  // after it.
  std::uint64_t min_free_bytes = 64u << 20;
};

class SessionAcquisition final : public api::Acquisition {
 public:
  SessionAcquisition(std::string db_path, AcquisitionOptions options = {});
  ~SessionAcquisition() override;  // stops every recording and waits for it

  std::vector<api::TrackerInfo> trackers() override;
  api::TrackerInfo tracker(const std::string& name) override;
  api::TrackerInfo configure_tracker(const std::string& name,
                                     const nlohmann::json& config) override;
  api::TrackerInfo connect(const std::string& name, storage::Id session) override;
  void disconnect(const std::string& name) override;

  std::vector<api::TrackerFrame> capture(storage::Id session, const std::string& tracker,
                                         double seconds, double rate_hz) override;
  storage::Id start_trial(const api::TrialRequest& request) override;
  storage::Id stop_trial(storage::Id session) override;
  api::RecorderState state(storage::Id session) override;

  std::unique_ptr<api::LiveStream> subscribe(storage::Id session) override;
  void ingest(storage::Id session, const std::string& tracker, const api::TrackerFrame& f) override;
  void notify(storage::Id session, const std::string& event, const nlohmann::json& data) override;
  nlohmann::json start_run(storage::Id session, std::vector<api::TrialRequest> plan,
                           double rest_s) override;
  nlohmann::json control_run(storage::Id session, const std::string& action) override;
  nlohmann::json run_state(storage::Id session) override;

  void close_streams();  // ends every live stream (server shutdown)
  // Other servers on the database, asked for a tracker this one holds, name it "handlab serve on
  // HOST:PORT (pid N)" once it serves at PORT (before, "handlab on HOST (pid N)").
  void serving_at(int port);

 private:
  struct Slot;
  struct Run;
  struct Live;
  Slot& slot_for(const std::string& name, storage::Id session, double rate_hz);  // mutex_ held
  Slot& connected_slot(const std::string& name, storage::Id session, double rate_hz,
                       std::unique_lock<std::mutex>& lock);
  std::shared_ptr<Live> live(storage::Id session);  // mutex_ held
  double protocol_rate(storage::Id session);        // mutex_ held
  bool recording(storage::Id session) const;        // mutex_ held
  // Joins the recordings that have ended, keeping what state() says of them, so that past
  // sessions hold no thread (their connections go back to the pool).
  void sweep_ended_runs();  // mutex_ held
  // A connection ready for each tracker's next trial, as far as the database gives them.
  void keep_recorder_connections();                                           // mutex_ held
  api::TrackerInfo info(const std::string& name, const std::string& config);  // mutex_ held
  // Other servers' holds of tracker `name` (each session's, for a simulated one).  mutex_ held
  std::vector<storage::TrackerHold> held_elsewhere_of(const std::string& name);

  std::string db_path_;
  AcquisitionOptions options_;
  std::mutex mutex_;                       // guards everything below
  std::unique_ptr<storage::Database> db_;  // holds the trackers of slots_ (on PostgreSQL)
  storage::ConnectionPool recorders_;      // the recorders' connections, kept between trials
  std::string holder_;
  std::map<std::string, std::unique_ptr<Slot>> slots_;  // by tracker name (+ "#session")
  std::map<storage::Id, std::unique_ptr<Run>> runs_;
  std::map<storage::Id, api::RecorderState> ended_;  // the last trial of a swept run
  std::map<storage::Id, std::shared_ptr<Live>> lives_;
  // Session runners call into this object from their threads: they are kept under their own
  // mutex, never taken while mutex_ is held, and joined without mutex_.
  std::mutex runners_mutex_;
  std::map<storage::Id, std::unique_ptr<SessionRunner>> runners_;
};

}  // namespace handlab::server::acquisition
