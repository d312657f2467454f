#include <handlab/server/acquisition/feed.h>

#include <cmath>
#include <sstream>

namespace handlab::server::acquisition {

FeedQueue::FeedQueue(std::shared_ptr<const FeedCounters> counters, std::size_t capacity)
    : counters_(std::move(counters)), capacity_(std::max<std::size_t>(capacity, 1)) {}

std::optional<api::TrackerFrame> FeedQueue::next(std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  ready_.wait_for(lock, timeout, [&] { return !frames_.empty() || !failure_.empty(); });
  if (frames_.empty()) {
    if (!failure_.empty()) throw std::runtime_error(failure_);
    return std::nullopt;
  }
  api::TrackerFrame f = std::move(frames_.front());
  frames_.pop_front();
  return f;
}

api::TrackerStatus FeedQueue::status() const {
  std::lock_guard lock(counters_->mutex);
  return counters_->status;
}

void FeedQueue::push(const api::TrackerFrame& f) {
  {
    std::lock_guard lock(mutex_);
    frames_.push_back(f);
    if (frames_.size() > capacity_) {  // the consumer is a minute behind: lose the oldest
      const std::uint32_t lost = frames_.front().dropped_before + 1;
      frames_.pop_front();
      frames_.front().dropped_before += lost;
    }
  }
  ready_.notify_one();
}

void FeedQueue::fail(const std::string& why) {
  {
    std::lock_guard lock(mutex_);
    if (failure_.empty()) failure_ = why;
  }
  ready_.notify_all();
}

void FeedQueue::activate() {
  {
    std::lock_guard lock(mutex_);
    active_ = true;
  }
  ready_.notify_all();
}

void FeedQueue::restart() {
  std::lock_guard lock(mutex_);
  frames_.clear();
  active_ = false;
}

bool FeedQueue::wait_active(std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  return ready_.wait_for(lock, timeout, [&] { return active_ || !failure_.empty(); });
}

Feed::Feed(SourceFactory factory, FeedOptions options)
    : factory_(std::move(factory)), options_(std::move(options)) {
  {
    std::lock_guard lock(counters_->mutex);
    counters_->status.description = options_.description;
    counters_->status.rate_hz = options_.rate_hz;
  }
  thread_ = std::thread([this] { run(); });
}

Feed::~Feed() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  thread_.join();
  fail_queues(options_.description + " was disconnected");
}

std::shared_ptr<FeedQueue> Feed::attach(std::optional<api::Cue> cue) {
  auto q = std::make_shared<FeedQueue>(counters_, options_.queue_capacity);
  {
    std::lock_guard lock(mutex_);
    pending_.emplace_back(std::move(cue), q);
  }
  wake_.notify_all();  // an idle feed connects
  return q;
}

void Feed::detach(const std::shared_ptr<FeedQueue>& q) {
  std::lock_guard lock(mutex_);
  std::erase(queues_, q);
  std::erase_if(pending_, [&](const auto& p) { return p.second == q; });
}

void Feed::recue(const std::shared_ptr<FeedQueue>& q, const api::Cue& cue) {
  {
    std::lock_guard lock(mutex_);
    if (std::erase(queues_, q) == 0) return;  // detached, or not yet delivering
    q->restart();
    pending_.emplace_back(cue, q);
  }
  wake_.notify_all();
}

void Feed::take_pending(api::TrackerSource& source) {
  std::vector<std::pair<std::optional<api::Cue>, std::shared_ptr<FeedQueue>>> pending;
  {
    std::lock_guard lock(mutex_);
    pending.swap(pending_);
  }
  for (auto& [cue, q] : pending) {
    if (cue) {
      source.cue(*cue);
      std::lock_guard lock(mutex_);
      cue_ = cue;
    }
  }
  std::lock_guard lock(mutex_);
  for (auto& [cue, q] : pending) {
    q->activate();
    queues_.push_back(std::move(q));
  }
}

void Feed::listen(std::function<void(const api::TrackerFrame&)> listener) {
  std::lock_guard lock(mutex_);
  listener_ = std::move(listener);
}

void Feed::watch(std::function<void(api::TrackerState, const std::string&)> watcher) {
  std::lock_guard lock(mutex_);
  watcher_ = std::move(watcher);
}

void Feed::set_state(api::TrackerState state, const std::string& error) {
  std::function<void(api::TrackerState, const std::string&)> watcher;
  {
    std::lock_guard lock(mutex_);
    state_ = state;
    if (!error.empty()) error_ = error;
    watcher = watcher_;
  }
  if (watcher) watcher(state, error);
}

void Feed::keep_while(std::function<bool()> used) {
  std::lock_guard lock(mutex_);
  used_ = std::move(used);
}

void Feed::resume() {
  {
    std::lock_guard lock(mutex_);
    resume_ = true;
  }
  wake_.notify_all();
}

bool Feed::unused() {
  std::function<bool()> used;
  bool queued = false;
  {
    std::lock_guard lock(mutex_);
    used = used_;
    queued = !queues_.empty() || !pending_.empty() || resume_;
    resume_ = false;
  }
  const auto now = std::chrono::steady_clock::now();
  if (queued || (used && used())) last_used_ = now;
  return options_.idle.count() > 0 && now - last_used_ > options_.idle;
}

api::TrackerState Feed::state() const {
  std::lock_guard lock(mutex_);
  return state_;
}

std::string Feed::error() const {
  std::lock_guard lock(mutex_);
  return error_;
}

api::TrackerStatus Feed::status() const {
  std::lock_guard lock(counters_->mutex);
  return counters_->status;
}

std::string Feed::describe() const {
  std::ostringstream s;
  s << options_.description << " at " << options_.device_rate_hz << " Hz";
  if (options_.rate_hz < options_.device_rate_hz)
    s << ", decimated to " << options_.rate_hz
      << " Hz (the first frame of each output period by frame counter)";
  return s.str();
}

std::string Feed::tracking_system() const {
  std::string reported;
  {
    std::lock_guard lock(counters_->mutex);
    reported = counters_->reported;
  }
  reported = reported.substr(0, reported.find_first_of("\r\n"));
  // A Liberty's WhoAmI record begins with its station number ("0  Polhemus Liberty …").
  const auto name = reported.find_first_not_of("0123456789 \t");
  if (name == std::string::npos) return options_.tracking_system;
  return reported.substr(name);
}

void Feed::fail_queues(const std::string& why) {
  std::vector<std::shared_ptr<FeedQueue>> queues;
  {
    std::lock_guard lock(mutex_);
    queues.swap(queues_);
    for (auto& p : pending_) queues.push_back(p.second);
    pending_.clear();
  }
  for (auto& q : queues) q->fail(why);
}

void Feed::run() {
  auto backoff = options_.min_backoff;
  last_used_ = std::chrono::steady_clock::now();
  for (;;) {
    if (unused()) {  // nobody wants its frames: the device is let go until someone does
      set_state(api::TrackerState::idle, "");
      {
        std::unique_lock lock(mutex_);
        wake_.wait(lock, [&] { return stop_ || resume_ || !pending_.empty(); });
        if (stop_) return;
      }
      last_used_ = std::chrono::steady_clock::now();
      backoff = options_.min_backoff;
      set_state(api::TrackerState::connecting, "");
    }
    std::shared_ptr<api::TrackerSource> source;
    std::string failure;
    bool gone = false;  // the device is not there: 'disconnected' until it is back
    try {
      source = factory_();
    } catch (const api::SourceGone& e) {
      failure = e.what();
      gone = true;
    } catch (const api::SourceRefused& e) {  // trying again would not help
      fail_queues(options_.description + ": " + e.what());
      set_state(api::TrackerState::refused, e.what());
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [&] { return stop_; });
      return;
    } catch (const std::exception& e) {
      failure = e.what();
    }
    if (source) {
      std::optional<api::Cue> cue;
      {
        std::lock_guard lock(mutex_);
        if (stop_) return;
        source_ = source;
        cue = cue_;
        last_slot_.reset();
        dropped_since_kept_ = 0;
      }
      if (cue) source->cue(*cue);
      set_state(api::TrackerState::connected, "");
      backoff = options_.min_backoff;
      bool idle = false;
      try {
        if (pump(*source)) return;  // stopped
        idle = true;
      } catch (const api::SourceGone& e) {
        failure = e.what();
        gone = true;
      } catch (const std::exception& e) {
        failure = e.what();
      }
      const api::TrackerStatus st = source->status();
      std::lock_guard lock(mutex_);
      source_.reset();
      base_.frames += st.frames;
      base_.dropped_frames += st.dropped_frames;
      base_.resync_events += st.resync_events;
      base_.device_errors += st.device_errors;
      base_.damaged_records += st.damaged_records;
      if (idle) {
        source.reset();  // closes the device
        std::lock_guard counters(counters_->mutex);
        counters_->status.connected = false;
        continue;  // to the idle wait
      }
    }
    source.reset();  // closes the device before the next attempt
    {
      std::lock_guard counters(counters_->mutex);
      counters_->status.connected = false;
    }
    // Before the queues end: their owners see the state so.
    set_state(gone ? api::TrackerState::disconnected : api::TrackerState::reconnecting, failure);
    fail_queues(options_.description + ": " + failure);
    {
      std::unique_lock lock(mutex_);
      if (wake_.wait_for(lock, backoff, [&] { return stop_; })) return;
    }
    backoff = std::min(backoff * 2, options_.max_backoff);
    if (!gone)
      set_state(api::TrackerState::connecting,
                "");  // a device not there stays 'disconnected' till back
  }
}

bool Feed::pump(api::TrackerSource& source) {
  using Clock = std::chrono::steady_clock;
  auto last_frame = Clock::now();
  for (;;) {
    {
      std::lock_guard lock(mutex_);
      if (stop_) return true;
    }
    take_pending(source);
    if (unused()) return false;
    auto f = source.next(std::chrono::milliseconds(100));
    const api::TrackerStatus st = source.status();
    {
      std::lock_guard lock(counters_->mutex);
      api::TrackerStatus& s = counters_->status;
      s.connected = true;
      s.active_stations = st.active_stations;
      s.frames = base_.frames + st.frames;
      s.dropped_frames = base_.dropped_frames + st.dropped_frames;
      s.resync_events = base_.resync_events + st.resync_events;
      s.device_errors = base_.device_errors + st.device_errors;
      s.damaged_records = base_.damaged_records + st.damaged_records;
      if (s.link != st.link) {
        s.transport = st.transport;
        s.link = st.link;
      }
      if (counters_->reported != st.description && !st.description.empty()) {
        counters_->reported = st.description;
        s.description = options_.description + " (" + st.description + ")";
      }
    }
    if (!f) {
      if (options_.stall.count() > 0 && Clock::now() - last_frame > options_.stall)
        throw std::runtime_error("no frames for " + std::to_string(options_.stall.count()) + " ms");
      continue;
    }
    last_frame = Clock::now();
    deliver(*f);
  }
}

void Feed::deliver(api::TrackerFrame& f) {
  dropped_since_kept_ += f.dropped_before;
  if (options_.rate_hz < options_.device_rate_hz) {
    // Frame c belongs to output period floor(c · out / in); the first frame of each period is
    // kept, so 240 → 100 Hz keeps 5 frames of every 12 (spacing 3, 2, 3, 2, 2 …).
    const auto slot = static_cast<std::int64_t>(
        std::floor(f.frame_counter * options_.rate_hz / options_.device_rate_hz));
    if (last_slot_ && slot <= *last_slot_) return;
    last_slot_ = slot;
  }
  f.dropped_before = dropped_since_kept_;
  dropped_since_kept_ = 0;
  std::lock_guard lock(mutex_);
  for (auto& q : queues_) q->push(f);
  if (listener_) listener_(f);
}

}  // namespace handlab::server::acquisition
