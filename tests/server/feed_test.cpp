// The feed between a tracker and its consumers (decimation, loss accounting, reconnection), and
// the live hub's subscribers that connect, lag and go away.
#include <gtest/gtest.h>
#include <handlab/server/acquisition/feed.h>
#include <handlab/server/acquisition/live_hub.h>

#include <atomic>
#include <mutex>
#include <thread>

namespace handlab::server::acquisition {
namespace {

// Frames 0, 1, 2 … as fast as asked, optionally skipping counters and dying after `lifetime`.
class CountingSource : public api::TrackerSource {
 public:
  CountingSource(std::uint32_t lifetime, std::vector<std::uint32_t> skip = {})
      : lifetime_(lifetime), skip_(std::move(skip)) {}
  std::optional<api::TrackerFrame> next(std::chrono::milliseconds) override {
    if (counter_ >= lifetime_) throw std::runtime_error("cable pulled");
    std::this_thread::sleep_for(std::chrono::microseconds(200));
    api::TrackerFrame f;
    while (std::find(skip_.begin(), skip_.end(), counter_) != skip_.end()) {
      ++counter_;
      ++f.dropped_before;
    }
    f.frame_counter = counter_++;
    f.device_time_s = f.frame_counter / 240.0;
    f.present.fill(true);
    std::lock_guard lock(cues_mutex_);
    if (cues_.empty() || cues_.back().second != last_cue_)
      cues_.emplace_back(f.frame_counter, last_cue_);
    return f;
  }
  api::TrackerStatus status() const override {
    api::TrackerStatus s;
    s.connected = true;
    s.resync_events = 2;
    return s;
  }
  void cue(const api::Cue& c) override { last_cue_ = c.movement; }  // on the feed's thread
  // The cue in force when the frame `counter` was made (read from any thread).
  std::string cue_of(std::uint32_t counter) const {
    std::lock_guard lock(cues_mutex_);
    std::string in_force;
    for (const auto& [first, movement] : cues_)
      if (first <= counter) in_force = movement;
    return in_force;
  }

 private:
  std::uint32_t lifetime_, counter_ = 0;
  std::vector<std::uint32_t> skip_;
  std::string last_cue_;
  mutable std::mutex cues_mutex_;
  std::vector<std::pair<std::uint32_t, std::string>> cues_;  // (first frame, cue) as it changed
};

std::vector<api::TrackerFrame> take(FeedQueue& q, std::size_t n) {
  std::vector<api::TrackerFrame> out;
  while (out.size() < n)
    if (auto f = q.next(std::chrono::milliseconds(2000)))
      out.push_back(*f);
    else
      break;
  return out;
}

TEST(Feed, Decimates240To100HzByFrameCounterAndCarriesLosses) {
  FeedOptions o;
  o.device_rate_hz = 240;
  o.rate_hz = 100;
  Feed feed([] { return std::make_shared<CountingSource>(1u << 30, std::vector<std::uint32_t>{}); },
            o);
  const auto q = feed.attach();
  const auto frames = take(*q, 200);
  ASSERT_EQ(frames.size(), 200u);
  // Every 12 device frames give 5 delivered ones, one per 10 ms period.
  for (std::size_t i = 1; i < frames.size(); ++i) {
    const auto gap = frames[i].frame_counter - frames[i - 1].frame_counter;
    EXPECT_TRUE(gap == 2 || gap == 3) << "at " << i;
    EXPECT_EQ(std::floor(frames[i].frame_counter * 100.0 / 240.0),
              std::floor(frames[i - 1].frame_counter * 100.0 / 240.0) + 1);
  }
  const auto span = frames.back().frame_counter - frames.front().frame_counter;
  EXPECT_NEAR(span / 199.0, 2.4, 0.02);
  EXPECT_NE(feed.describe().find("decimated to 100 Hz"), std::string::npos);
}

TEST(Feed, DeviceLossesSurviveDecimation) {
  FeedOptions o;
  o.device_rate_hz = 240;
  o.rate_hz = 100;
  // Counters 6 and 7 never arrive (7 would have been delivered): 2 frames lost.
  Feed feed(
      [] {
        return std::make_shared<CountingSource>(1u << 30, std::vector<std::uint32_t>{6, 7});
      },
      o);
  const auto q = feed.attach();
  std::uint32_t lost = 0;
  for (const auto& f : take(*q, 50)) lost += f.dropped_before;
  EXPECT_EQ(lost, 2u);
}

TEST(Feed, ACueReachesTheSourceBeforeTheQueuesFirstFrame) {
  FeedOptions o;
  std::shared_ptr<CountingSource> source;
  Feed feed(
      [&] {
        source = std::make_shared<CountingSource>(1u << 30);
        return source;
      },
      o);
  for (int i = 0; i < 20; ++i) {
    const std::string movement = "M" + std::to_string(i);
    const auto q = feed.attach(api::Cue{movement, 1, {}});
    const auto first = take(*q, 1);
    ASSERT_FALSE(first.empty());
    EXPECT_EQ(source->cue_of(first[0].frame_counter), movement);
    feed.detach(q);
  }
}

TEST(Feed, AFailedSourceEndsItsQueuesAndReconnectsWithBackoff) {
  std::atomic<int> attempts{0};
  std::vector<std::chrono::steady_clock::time_point> when;
  std::mutex m;
  FeedOptions o;
  o.min_backoff = std::chrono::milliseconds(20);
  o.max_backoff = std::chrono::milliseconds(80);
  Feed feed(
      [&]() -> std::shared_ptr<api::TrackerSource> {
        {
          std::lock_guard lock(m);
          when.push_back(std::chrono::steady_clock::now());
        }
        const int n = ++attempts;
        if (n <= 4) throw std::runtime_error("no reply to ^U");
        return std::make_shared<CountingSource>(n == 5 ? 30 : 1u << 30);
      },
      o);
  // Attempts 1-4 fail (queues attached meanwhile would fail with them); the 5th connects.
  for (int i = 0; i < 300 && feed.state() != api::TrackerState::connected; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  auto q = feed.attach();
  // That source delivers 30 frames, then fails: the queue gives what it got, then the error.
  std::size_t got = 0;
  try {
    for (;;)
      if (q->next(std::chrono::milliseconds(3000)))
        ++got;
      else
        break;
    FAIL() << "the queue did not fail";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cable pulled"), std::string::npos);
  }
  EXPECT_GT(got, 0u);
  EXPECT_LE(got, 30u);
  // It comes back by itself.
  for (int i = 0; i < 200 && feed.state() != api::TrackerState::connected; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  q = feed.attach();
  EXPECT_FALSE(take(*q, 5).empty());
  EXPECT_EQ(feed.state(), api::TrackerState::connected);
  EXPECT_NE(feed.error().find("cable pulled"), std::string::npos);
  EXPECT_EQ(feed.status().resync_events, 4u);  // both connections' counters
  std::lock_guard lock(m);
  ASSERT_GE(when.size(), 6u);
  // The waits between the failed attempts double: 20, 40, 80 ms (at least).
  const auto ms = [&](std::size_t i) {
    return std::chrono::duration<double, std::milli>(when[i] - when[i - 1]).count();
  };
  EXPECT_GE(ms(1), 19.0);
  EXPECT_GE(ms(2), 39.0);
  EXPECT_GE(ms(3), 79.0);
  EXPECT_GE(ms(4), 79.0);  // capped
}

// Issue 14 item 2: a device that is not there (pulled out, not plugged in yet) is 'disconnected',
// also between the attempts that find it still missing, and connected once it is back.
TEST(Feed, AGoneDeviceIsDisconnectedUntilItIsBack) {
  std::atomic<bool> plugged{true};
  std::atomic<int> attempts{0};
  FeedOptions o;
  o.min_backoff = std::chrono::milliseconds(5);
  o.max_backoff = std::chrono::milliseconds(10);
  Feed feed(
      [&]() -> std::shared_ptr<api::TrackerSource> {
        ++attempts;
        if (!plugged) {  // looking for it takes a while, as a bus scan does
          std::this_thread::sleep_for(std::chrono::milliseconds(20));
          throw api::SourceGone("usb: no Polhemus Liberty on USB");
        }
        return std::make_shared<CountingSource>(attempts == 1 ? 20 : 1u << 30);
      },
      o);
  auto q = feed.attach();
  plugged = false;  // the first source dies after 20 frames, with the cable out
  EXPECT_THROW(take(*q, 1000), std::runtime_error);
  for (int i = 0; i < 300 && feed.state() != api::TrackerState::disconnected; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  const int before = attempts;
  std::vector<api::TrackerState> seen;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (attempts < before + 5 && std::chrono::steady_clock::now() < deadline) {
    seen.push_back(feed.state());  // also while an attempt looks for the device
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  EXPECT_GE(attempts, before + 5) << "it keeps trying";
  for (const auto state : seen) EXPECT_EQ(state, api::TrackerState::disconnected);
  EXPECT_NE(feed.error().find("no Polhemus Liberty"), std::string::npos) << feed.error();
  plugged = true;
  for (int i = 0; i < 300 && feed.state() != api::TrackerState::connected; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(feed.state(), api::TrackerState::connected);
  EXPECT_FALSE(take(*feed.attach(), 5).empty());
}

// Issue 13 item 6: a tracker nobody uses stops reconnecting and lets its device go, until it is
// wanted again; a queue or a live consumer keeps it.
TEST(Feed, AnUnusedFeedLetsItsDeviceGoAndStopsReconnecting) {
  std::atomic<int> attempts{0};
  std::atomic<bool> failing{true}, watched{false};
  std::weak_ptr<api::TrackerSource> opened;
  std::mutex m;
  FeedOptions o;
  o.min_backoff = o.max_backoff = std::chrono::milliseconds(10);
  o.idle = std::chrono::milliseconds(200);
  Feed feed(
      [&]() -> std::shared_ptr<api::TrackerSource> {
        ++attempts;
        if (failing) throw std::runtime_error("no such device");
        auto source = std::make_shared<CountingSource>(1u << 30);
        std::lock_guard lock(m);
        opened = source;
        return source;
      },
      o);
  const auto wait_for = [&](api::TrackerState state) {
    for (int i = 0; i < 300 && feed.state() != state; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    return feed.state();
  };
  ASSERT_EQ(wait_for(api::TrackerState::idle),
            api::TrackerState::idle);  // reconnected for 200 ms, then gave up
  const int tried = attempts;
  EXPECT_GT(tried, 2);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(attempts.load(), tried);

  failing = false;
  feed.keep_while([&] { return watched.load(); });
  watched = true;
  feed.resume();
  ASSERT_EQ(wait_for(api::TrackerState::connected), api::TrackerState::connected);
  std::this_thread::sleep_for(std::chrono::milliseconds(400));  // a live consumer keeps it
  EXPECT_EQ(feed.state(), api::TrackerState::connected);
  watched = false;
  ASSERT_EQ(wait_for(api::TrackerState::idle), api::TrackerState::idle);
  {
    std::lock_guard lock(m);
    EXPECT_TRUE(opened.expired());  // the device is closed
  }
  auto q = feed.attach();  // a queue wakes it
  EXPECT_EQ(take(*q, 5).size(), 5u);
  std::this_thread::sleep_for(std::chrono::milliseconds(400));  // and keeps it
  EXPECT_EQ(feed.state(), api::TrackerState::connected);
}

TEST(LiveHub, ALaggingSubscriberLosesItsOldestEventsAndIsTold) {
  LiveHub hub(8);
  auto slow = hub.subscribe();
  auto quick = hub.subscribe();
  EXPECT_EQ(hub.subscribers(), 2u);
  for (int i = 0; i < 20; ++i) {
    hub.publish("frame", "{\"i\":" + std::to_string(i) + "}");
    EXPECT_EQ(quick->next(std::chrono::milliseconds(0)),
              "event: frame\ndata: {\"i\":" + std::to_string(i) + "}\n\n");
  }
  EXPECT_EQ(slow->next(std::chrono::milliseconds(0)),
            "event: lagged\ndata: {\"lost_events\":12}\n\n");
  EXPECT_EQ(slow->next(std::chrono::milliseconds(0)), "event: frame\ndata: {\"i\":12}\n\n");
  EXPECT_FALSE(quick->next(std::chrono::milliseconds(10)).has_value());  // nothing new
  quick.reset();                                                         // goes away
  EXPECT_EQ(hub.subscribers(), 1u);
  EXPECT_TRUE(slow->open());
  hub.close();
  for (int i = 13; i < 20; ++i) EXPECT_TRUE(slow->next(std::chrono::milliseconds(0)).has_value());
  EXPECT_FALSE(slow->open());  // drained and closed
}

TEST(LiveHub, PublishingNeverWaitsForSubscribers) {
  LiveHub hub(4);
  std::vector<std::unique_ptr<api::LiveStream>> idle;
  for (int i = 0; i < 50; ++i) idle.push_back(hub.subscribe());
  for (int i = 0; i < 10000; ++i) hub.publish("frame", "{}");
  // 10 000 events × 50 subscribers that never read: each keeps its newest 4.
  EXPECT_EQ(idle[0]->next(std::chrono::milliseconds(0)),
            "event: lagged\ndata: {\"lost_events\":9996}\n\n");
}

}  // namespace
}  // namespace handlab::server::acquisition
