#pragma once
// A session's live stream: events published by the feed's thread and the recorder go to every
// subscriber's own bounded queue. Publishing never blocks: a subscriber that lags loses its
// oldest events and is told how many with a "lagged" event. Thread-safe; streams may outlive
// the hub (they end when it closes).
#include <handlab/api/acquisition.h>

#include <memory>
#include <string>

namespace handlab::server::acquisition {

class LiveHub {
 public:
  explicit LiveHub(std::size_t queue_events = 256);
  ~LiveHub();  // close()

  // Unsubscribes when the returned stream is destroyed.
  std::unique_ptr<api::LiveStream> subscribe();
  // An SSE event with a JSON `data` line.
  void publish(const std::string& event, const std::string& json);
  std::size_t subscribers() const;
  void close();  // every stream ends

 private:
  struct Shared;
  class Stream;
  std::shared_ptr<Shared> shared_;
};

}  // namespace handlab::server::acquisition
