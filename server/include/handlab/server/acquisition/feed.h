#pragma once
// A connected tracker. One thread reads the source without pause (a Liberty in continuous mode
// must be read whether or not anyone records), decimates it to the session's rate, and hands
// every frame to the attached queues (lossless: the recorder, a boresight capture) and to one
// live listener (which must not block). When the source fails or stalls, attached queues end
// with that error and the feed reconnects with exponential back-off. A feed nobody uses for a
// while lets its device go and stops reconnecting until it is wanted again. A source that
// refuses its configuration (api::SourceRefused) is not tried again.
#include <handlab/api/acquisition.h>
#include <handlab/api/tracker.h>

#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace handlab::server::acquisition {

using SourceFactory = std::function<std::shared_ptr<api::TrackerSource>()>;

struct FeedOptions {
  std::string description;  // e.g. "liberty /dev/ttyUSB0"
  // What records, for BIDS's TrackingSystemName, until the device names itself (a Liberty's
  // WhoAmI): e.g. "Polhemus Liberty".
  std::string tracking_system;
  double device_rate_hz = 100.0;  // the source's frame rate
  double rate_hz = 100.0;         // delivered: all frames when ≥ the device's, else decimated
  std::chrono::milliseconds stall{2000};  // no frame for this long: the source has failed
  std::chrono::milliseconds min_backoff{250}, max_backoff{8000};
  std::size_t queue_capacity = 60 * 240;  // frames a queue holds before it drops the oldest
  // Unused this long (no queue attached, keep_while() false), the feed lets its device go and
  // stops reconnecting until resume() or attach(); 0: never.
  std::chrono::milliseconds idle{60000};
};

// Counters shared by a feed and its queues (a queue may outlive its feed).
struct FeedCounters {
  mutable std::mutex mutex;
  api::TrackerStatus status;
  std::string reported;  // how the device describes itself, when it does
};

// A lossless consumer of a feed's frames, as a TrackerSource.
class FeedQueue final : public api::TrackerSource {
 public:
  FeedQueue(std::shared_ptr<const FeedCounters> counters, std::size_t capacity);
  // Pending frames first; then nullopt on time-out, or std::runtime_error once the feed failed.
  std::optional<api::TrackerFrame> next(std::chrono::milliseconds timeout) override;
  api::TrackerStatus status() const override;

  void push(const api::TrackerFrame& f);
  void fail(const std::string& why);
  void activate();  // the feed delivers to it from now on
  void restart();   // drops its frames; inactive until the feed activates it again
  // Waits until the feed delivers to this queue (or it failed); false on time-out.
  bool wait_active(std::chrono::milliseconds timeout);

 private:
  std::shared_ptr<const FeedCounters> counters_;
  std::size_t capacity_;
  std::mutex mutex_;
  std::condition_variable ready_;
  std::deque<api::TrackerFrame> frames_;
  std::string failure_;
  bool active_ = false;
};

class Feed {
 public:
  Feed(SourceFactory factory, FeedOptions options);
  ~Feed();  // stops the thread; attached queues fail
  Feed(const Feed&) = delete;
  Feed& operator=(const Feed&) = delete;

  // A queue of the frames from now on. With a cue, the source gets the cue first (on the feed's
  // thread), and the queue's first frame is the first the source made after it.
  std::shared_ptr<FeedQueue> attach(std::optional<api::Cue> cue = std::nullopt);
  void detach(const std::shared_ptr<FeedQueue>& q);
  // Cues the source again for an attached queue: its frames so far are dropped, and its next
  // frame is the first the source made after the cue (wait_active says when).
  void recue(const std::shared_ptr<FeedQueue>& q, const api::Cue& cue);
  // Called on the feed's thread with every delivered frame; must return quickly.
  void listen(std::function<void(const api::TrackerFrame&)> listener);
  // Called on the feed's thread when the state changes (with the error, if any).
  void watch(std::function<void(api::TrackerState state, const std::string& error)> watcher);
  // Called on the feed's thread: the feed is in use while it says so (e.g. a live stream has
  // subscribers), besides its queues. Must be quick and thread-safe.
  void keep_while(std::function<bool()> used);
  void resume();  // an idle feed connects again

  // connecting | connected | reconnecting | disconnected (SourceGone: the device is not there,
  // tried again with back-off) | idle | refused (SourceRefused: until stopped)
  api::TrackerState state() const;
  std::string error() const;  // the last failure
  api::TrackerStatus status() const;
  // What is done to the source's frames, for the trial's record.
  std::string describe() const;
  // The tracking system as the device names itself (the first line of its WhoAmI), else the
  // options' tracking_system.
  std::string tracking_system() const;

 private:
  void run();
  bool pump(api::TrackerSource& source);  // true: stopped, false: gone idle
  bool unused();                          // for options_.idle (on the feed's thread)
  void take_pending(api::TrackerSource& source);
  void deliver(api::TrackerFrame& f);
  void fail_queues(const std::string& why);
  void set_state(api::TrackerState state, const std::string& error);

  SourceFactory factory_;
  FeedOptions options_;
  std::shared_ptr<FeedCounters> counters_ = std::make_shared<FeedCounters>();
  mutable std::mutex mutex_;  // guards everything below but the thread
  std::condition_variable wake_;
  bool stop_ = false;
  api::TrackerState state_ = api::TrackerState::connecting;
  std::string error_;
  std::vector<std::shared_ptr<FeedQueue>> queues_;
  std::function<void(const api::TrackerFrame&)> listener_;
  std::function<void(api::TrackerState, const std::string&)> watcher_;
  std::function<bool()> used_;
  bool resume_ = false;
  std::optional<api::Cue> cue_;  // the last one, given again after a reconnect
  std::vector<std::pair<std::optional<api::Cue>, std::shared_ptr<FeedQueue>>> pending_;
  std::shared_ptr<api::TrackerSource> source_;  // while connected
  // decimation state
  std::optional<std::int64_t> last_slot_;
  std::uint32_t dropped_since_kept_ = 0;
  api::TrackerStatus base_;                          // counters of earlier connections
  std::chrono::steady_clock::time_point last_used_;  // on the feed's thread
  std::thread thread_;
};

}  // namespace handlab::server::acquisition
