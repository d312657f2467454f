#include <handlab/server/acquisition/live_hub.h>

#include <condition_variable>
#include <deque>
#include <mutex>
#include <vector>

namespace handlab::server::acquisition {
namespace {

struct Queue {
  std::mutex mutex;
  std::condition_variable ready;
  std::deque<std::string> events;
  std::uint64_t lagged = 0;  // events lost since the subscriber last read
  bool closed = false;
};

}  // namespace

struct LiveHub::Shared {
  std::size_t capacity;
  std::mutex mutex;
  std::vector<std::shared_ptr<Queue>> queues;
  bool closed = false;
};

class LiveHub::Stream final : public api::LiveStream {
 public:
  Stream(std::shared_ptr<Shared> s, std::shared_ptr<Queue> q)
      : shared_(std::move(s)), q_(std::move(q)) {}
  ~Stream() override {
    std::lock_guard lock(shared_->mutex);
    std::erase(shared_->queues, q_);
  }
  std::optional<std::string> next(std::chrono::milliseconds timeout) override {
    std::unique_lock lock(q_->mutex);
    if (q_->lagged > 0) {
      const auto n = q_->lagged;
      q_->lagged = 0;
      return "event: lagged\ndata: {\"lost_events\":" + std::to_string(n) + "}\n\n";
    }
    if (!q_->ready.wait_for(lock, timeout, [&] { return !q_->events.empty() || q_->closed; }) ||
        q_->events.empty())
      return std::nullopt;
    std::string e = std::move(q_->events.front());
    q_->events.pop_front();
    return e;
  }
  bool open() const override {
    std::lock_guard lock(q_->mutex);
    return !q_->closed || !q_->events.empty();
  }

 private:
  std::shared_ptr<Shared> shared_;
  std::shared_ptr<Queue> q_;
};

LiveHub::LiveHub(std::size_t queue_events) : shared_(std::make_shared<Shared>()) {
  shared_->capacity = std::max<std::size_t>(queue_events, 1);
}

LiveHub::~LiveHub() { close(); }

std::unique_ptr<api::LiveStream> LiveHub::subscribe() {
  auto q = std::make_shared<Queue>();
  std::lock_guard lock(shared_->mutex);
  q->closed = shared_->closed;
  shared_->queues.push_back(q);
  return std::make_unique<Stream>(shared_, std::move(q));
}

void LiveHub::publish(const std::string& event, const std::string& json) {
  std::vector<std::shared_ptr<Queue>> queues;
  {
    std::lock_guard lock(shared_->mutex);
    if (shared_->queues.empty()) return;
    queues = shared_->queues;
  }
  const std::string text = "event: " + event + "\ndata: " + json + "\n\n";
  for (auto& q : queues) {
    {
      std::lock_guard lock(q->mutex);
      q->events.push_back(text);
      if (q->events.size() > shared_->capacity) {
        q->events.pop_front();
        ++q->lagged;
      }
    }
    q->ready.notify_one();
  }
}

std::size_t LiveHub::subscribers() const {
  std::lock_guard lock(shared_->mutex);
  return shared_->queues.size();
}

void LiveHub::close() {
  std::vector<std::shared_ptr<Queue>> queues;
  {
    std::lock_guard lock(shared_->mutex);
    shared_->closed = true;
    queues = shared_->queues;
  }
  for (auto& q : queues) {
    {
      std::lock_guard lock(q->mutex);
      q->closed = true;
    }
    q->ready.notify_all();
  }
}

}  // namespace handlab::server::acquisition
