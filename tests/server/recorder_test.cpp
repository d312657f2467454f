#include <gtest/gtest.h>
#include <handlab/api/trial_statistics.h>
#include <handlab/server/acquisition/recorder.h>
#include <handlab/server/acquisition/simulated_tracker.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <future>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "child_process.h"
#include "test_data.h"

namespace handlab::server::acquisition {
namespace {

class Recording : public ::testing::Test {
 protected:
  test::TempDir dir;
  std::string path = (dir / "h.sqlite").string();
  storage::Database db = storage::Database::open(path);
  storage::Id session = 0;

  void SetUp() override {
    storage::Participant p;
    p.code = "P01";
    storage::Session s;
    s.participant_id = storage::insert_participant(db, p);
    s.protocol_id = storage::insert_protocol(db, {0, "t", 1, "{}", ""});
    session = storage::insert_session(db, s);
  }
  // Another connection (an import, a big delete) holding the write lock for 6 s, longer than
  // the 5 s busy timeout of one try; returns once it holds it.
  std::thread hold_database() {
    std::promise<void> locked;
    auto held = locked.get_future();
    std::thread writer([this, locked = std::move(locked)]() mutable {
      storage::Database other = storage::Database::open(path);
      storage::Transaction tx(other);
      locked.set_value();
      std::this_thread::sleep_for(std::chrono::seconds(6));
      tx.commit();
    });
    held.wait();
    return writer;
  }
  static SimulatedTrackerOptions fast() {
    SimulatedTrackerOptions o;
    o.paced = false;
    return o;
  }
};

TEST_F(Recording, StoresEveryFrameInChunksAndRepeatsAreNewAttempts) {
  SimulatedTracker tracker(fast()), twin(fast());
  TrialRecorder recorder(db, tracker);
  const TrialResult r = recorder.record({session, "P1", 1, 2.0, 100.0, "sim"});
  EXPECT_EQ(r.status, storage::TrialStatus::done);
  EXPECT_EQ(r.frames, 200);
  EXPECT_EQ(r.dropped_frames, 0);
  EXPECT_NEAR(r.measured_rate_hz, 100.0, 1e-9);
  const auto t = storage::find_trial(db, r.trial_id);
  EXPECT_EQ(t->status, storage::TrialStatus::done);
  EXPECT_EQ(t->frame_count, 200);
  EXPECT_EQ(t->station_counts,
            (std::array<std::int64_t, 16>{200, 200, 200, 200, 200, 200, 200, 200, 200, 200, 200,
                                          200, 200, 200, 200, 200}));
  // Unpaced, device time runs far ahead of the host's: the fit sees it.
  ASSERT_TRUE(t->clock_drift_ppm.has_value());
  EXPECT_GT(*t->clock_drift_ppm, 0.0);
  EXPECT_TRUE(t->clock_offset_s.has_value());
  const storage::SampleChunk c = storage::read_samples(db, r.trial_id);
  ASSERT_EQ(c.frames(), 200u);
  const auto first = twin.next({});
  for (int k = 0; k < 4; ++k) EXPECT_EQ(c.quaternions[static_cast<std::size_t>(k)], first->q[0][k]);
  EXPECT_EQ(c.frame_counter[199], 199u);

  EXPECT_EQ(storage::find_trial(db, recorder.record({session, "P1", 1, 0.5, 100.0, "sim"}).trial_id)
                ->attempt,
            2);
}

// An import (one long write transaction) while a trial records: the recorder keeps its frames
// and stores them once the database is free, instead of ending the trial.
TEST_F(Recording, AnotherWriterHoldingTheDatabaseDelaysTheTrialButLosesNothing) {
  SimulatedTracker tracker(fast());
  std::thread importer;
  RecorderOptions o;
  o.committed = [&](const storage::SampleChunk&) {
    if (!importer.joinable()) importer = hold_database();
  };
  TrialRecorder recorder(db, tracker, o);
  const TrialResult r = recorder.record({session, "P1", 1, 1.0, 100.0, "sim"});
  importer.join();
  EXPECT_EQ(r.status, storage::TrialStatus::done);
  EXPECT_EQ(r.frames, 100);
  const auto t = storage::find_trial(db, r.trial_id);
  EXPECT_EQ(t->status, storage::TrialStatus::done);
  EXPECT_EQ(storage::read_samples(db, r.trial_id).frames(), 100u);
}

// The same writer already holding the database when the trial starts: its row waits too.
TEST_F(Recording, AnotherWriterHoldingTheDatabaseAtTheStartDelaysTheTrialButLosesNothing) {
  std::thread importer = hold_database();
  SimulatedTracker tracker(fast());
  TrialRecorder recorder(db, tracker);
  TrialResult r;
  EXPECT_NO_THROW(r = recorder.record({session, "P1", 1, 0.5, 100.0, "sim"}));
  importer.join();
  EXPECT_EQ(r.status, storage::TrialStatus::done);
  EXPECT_EQ(r.frames, 50);
}

// bench/run's 64 Liberty trackers on one database file, each recorder on its own thread and
// connection, 240 Hz in chunks of 100 ms: no recorder fails for a busy database, nothing is lost.
TEST_F(Recording, SixtyFourRecordersOnOneFileStoreEveryFrame) {
  constexpr std::size_t kRecorders = 64;
  std::vector<TrialResult> results(kRecorders);
  std::vector<std::string> failures(kRecorders);
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < kRecorders; ++i)
    threads.emplace_back([&, i] {
      try {
        storage::Database own = storage::Database::open(path);
        SimulatedTrackerOptions o;  // paced, as a device
        o.rate_hz = 240;
        o.seed = i + 1;
        SimulatedTracker tracker(o);
        TrialRecorder recorder(own, tracker);
        results[i] = recorder.record({session, "P1", static_cast<int>(i) + 1, 2.0, 240.0, "sim"});
      } catch (const std::exception& e) {
        failures[i] = e.what();
      }
    });
  for (auto& t : threads) t.join();
  for (std::size_t i = 0; i < kRecorders; ++i) {
    EXPECT_EQ(failures[i], "") << "recorder " << i;
    EXPECT_EQ(results[i].status, storage::TrialStatus::done) << "recorder " << i;
    EXPECT_EQ(results[i].frames, 480) << "recorder " << i;
    if (results[i].trial_id != 0) {
      EXPECT_EQ(storage::read_samples(db, results[i].trial_id).frames(), 480u) << "recorder " << i;
    }
  }
}

TEST_F(Recording, AbortLeavesAnInterruptedTrialWithItsFrames) {
  SimulatedTrackerOptions o;  // paced: 5 s would take 5 s
  SimulatedTracker tracker(o);
  TrialRecorder recorder(db, tracker);
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    recorder.abort();
  });
  const TrialResult r = recorder.record({session, "O3", 2, 5.0, 100.0, "sim"});
  stopper.join();
  EXPECT_EQ(r.status, storage::TrialStatus::interrupted);
  EXPECT_GT(r.frames, 10);
  EXPECT_LT(r.frames, 500);
  EXPECT_EQ(static_cast<std::int64_t>(storage::read_samples(db, r.trial_id).frames()), r.frames);
}

// A tracker that dies after n frames.
class DyingTracker : public api::TrackerSource {
 public:
  explicit DyingTracker(int n)
      : n_(n), inner_([] {
          SimulatedTrackerOptions o;
          o.paced = false;
          return o;
        }()) {}
  std::optional<api::TrackerFrame> next(std::chrono::milliseconds t) override {
    if (n_-- <= 0) throw std::runtime_error("device disconnected");
    auto f = inner_.next(t);
    if (n_ == 5) {  // three frames lost on the way, as a source reports them
      lost_ = 3;
      f->dropped_before = 3;
      f->error[4] = 'A';
    }
    f->frame_counter += lost_;
    return f;
  }
  api::TrackerStatus status() const override { return inner_.status(); }

 private:
  int n_;
  std::uint32_t lost_ = 0;
  SimulatedTracker inner_;
};

TEST_F(Recording, ADeviceThatDiesInterruptsTheTrialAndDropsAreCounted) {
  DyingTracker tracker(42);
  TrialRecorder recorder(db, tracker);
  const TrialResult r = recorder.record({session, "P2", 1, 5.0, 100.0, "sim"});
  EXPECT_EQ(r.status, storage::TrialStatus::interrupted);
  EXPECT_EQ(r.frames, 42);
  EXPECT_EQ(r.dropped_frames, 3);
  const auto t = storage::find_trial(db, r.trial_id);
  EXPECT_EQ(t->dropped_frames, 3);
  EXPECT_EQ(t->device_errors, 1);
  ASSERT_TRUE(t->station_counts.has_value());
  EXPECT_EQ((*t->station_counts)[0], 42);
  EXPECT_EQ(t->acquisition, "sim");
}

// A tracker whose records are damaged on the way, as a corrupted serial line leaves them.
class DamagingTracker : public api::TrackerSource {
 public:
  std::optional<api::TrackerFrame> next(std::chrono::milliseconds t) override {
    auto f = inner_.next(t);
    switch (f->frame_counter) {
      case 3:
        f->q[2] = analysis::Quat(4.2e23, 0, 0, 0);  // a flipped exponent byte
        break;
      case 5:
        f->q[0][1] = std::nan("");
        break;
      case 7:
        f->has_position = true;
        f->position[1][2] = std::numeric_limits<double>::infinity();
        break;
      case 9:
        f->frame_counter = 2;  // goes back
        break;
      case 11:
        f->device_time_s = std::nan("");
        break;
    }
    return f;
  }
  api::TrackerStatus status() const override { return inner_.status(); }

 private:
  SimulatedTracker inner_{[] {
    SimulatedTrackerOptions o;
    o.paced = false;
    return o;
  }()};
};

// Issue 13 item 5: every record is checked as import checks it; damaged ones are counted with
// the trial and never stored.
TEST_F(Recording, DamagedRecordsAreCountedAndNeverStored) {
  DamagingTracker tracker;
  TrialRecorder recorder(db, tracker);
  const TrialResult r = recorder.record({session, "P1", 1, 1.0, 100.0, "sim"});
  EXPECT_EQ(r.status, storage::TrialStatus::done);
  EXPECT_EQ(r.frames, 100);
  EXPECT_EQ(r.damaged_records, 5);
  const auto t = storage::find_trial(db, r.trial_id);
  EXPECT_EQ(t->damaged_records, 5);
  ASSERT_TRUE(t->station_counts.has_value());
  EXPECT_EQ((*t->station_counts)[0], 99);
  EXPECT_EQ((*t->station_counts)[1], 99);
  EXPECT_EQ((*t->station_counts)[2], 99);
  EXPECT_EQ((*t->station_counts)[3], 100);
  const storage::SampleChunk c = storage::read_samples(db, r.trial_id);
  ASSERT_EQ(c.frames(), 100u);
  for (std::size_t i = 1; i < c.frames(); ++i) {
    EXPECT_GT(c.frame_counter[i], c.frame_counter[i - 1]);
    EXPECT_TRUE(std::isfinite(c.device_time[i]));
  }
  EXPECT_EQ(std::count(c.frame_counter.begin(), c.frame_counter.end(), 9u), 0);
  EXPECT_EQ(std::count(c.frame_counter.begin(), c.frame_counter.end(), 11u), 0);
  for (std::size_t i = 0; i < c.quaternions.size(); i += 4) {
    const analysis::Quat q(c.quaternions[i], c.quaternions[i + 1], c.quaternions[i + 2],
                           c.quaternions[i + 3]);
    if (std::isnan(q[0])) continue;  // a hole
    EXPECT_NEAR(q.norm(), 1.0, 1e-3) << "sample " << i / 4;
  }
  EXPECT_TRUE(std::isnan(c.quaternions[(3 * 16 + 2) * 4]));  // frame 3, station 3: a hole
  EXPECT_TRUE(std::isnan(c.quaternions[(7 * 16 + 1) * 4]));  // frame 7, station 2
}

// A tracker whose frame count starts over after 40 frames (a device reset, a reconnected
// bridge), saying so in its resync count or not.
class RestartingTracker : public api::TrackerSource {
 public:
  explicit RestartingTracker(bool reports_resync) : reports_(reports_resync) {}
  std::optional<api::TrackerFrame> next(std::chrono::milliseconds t) override {
    auto f = inner_.next(t);
    if (f->frame_counter > 40) {
      f->frame_counter -= 40;
      restarted_ = true;
    }
    return f;
  }
  api::TrackerStatus status() const override {
    api::TrackerStatus s = inner_.status();
    s.resync_events += reports_ && restarted_;
    return s;
  }

 private:
  bool reports_;
  std::atomic<bool> restarted_{false};
  SimulatedTracker inner_{[] {
    SimulatedTrackerOptions o;
    o.paced = false;
    return o;
  }()};
};

// From review: a count that starts over is not taken for damage for the rest of the trial. A
// resync the source reports lets the next frame in; without one, the first frame after the
// restart is refused and the one that runs on from it is taken.
TEST_F(Recording, AFrameCountThatStartsOverIsRecordedOn) {
  for (const bool reported : {true, false}) {
    RestartingTracker tracker(reported);
    TrialRecorder recorder(db, tracker);
    const TrialResult r = recorder.record({session, "P1", 1, 1.0, 100.0, "sim"});
    EXPECT_EQ(r.status, storage::TrialStatus::done) << reported;
    EXPECT_EQ(r.frames, 100) << reported;
    EXPECT_EQ(r.damaged_records, reported ? 0 : 1);
    const storage::SampleChunk c = storage::read_samples(db, r.trial_id);
    ASSERT_EQ(c.frames(), 100u);
    EXPECT_EQ(c.frame_counter[41], reported ? 1u : 2u) << reported;
  }
}

// A real kill -9 in the middle of a trial: at most the chunk in progress is lost, and recovery
// marks the trial interrupted with what was stored.
TEST_F(Recording, KillNineLosesAtMostTheLastChunk) {
  test::ChildProcess recording({"record", "--db", path, "--session", std::to_string(session),
                                "--movement", "P5", "--seconds", "5"});
  ASSERT_EQ(recording.first_line(), "recording");
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  // The recorder's host times are this steady clock's (CLOCK_MONOTONIC, one per machine).
  const double killed_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  ASSERT_EQ(recording.stop(SIGKILL), -SIGKILL);

  storage::Database after = storage::Database::open(path);
  const auto trials = storage::list_trials(after, {session, {}, "P5", {}}, {});
  ASSERT_EQ(trials.size(), 1u);
  EXPECT_EQ(trials[0].status, storage::TrialStatus::recording);  // as the crash left it
  EXPECT_EQ(api::mark_interrupted_trials(after), 1);
  const auto t = storage::find_trial(after, trials[0].id);
  EXPECT_EQ(t->status, storage::TrialStatus::interrupted);
  const storage::SampleChunk samples = storage::read_samples(after, t->id);
  const auto stored = static_cast<std::int64_t>(samples.frames());
  ASSERT_GT(stored, 0);
  EXPECT_EQ(t->frame_count, stored);
  // Its statistics come from what was stored (issue 13 item 12).
  ASSERT_TRUE(t->measured_rate_hz.has_value());
  EXPECT_NEAR(*t->measured_rate_hz, 100.0, 1e-6);
  ASSERT_TRUE(t->station_counts.has_value());
  EXPECT_EQ((*t->station_counts)[15], stored);
  EXPECT_EQ(t->dropped_frames, 0);
  EXPECT_TRUE(t->clock_drift_ppm.has_value());
  EXPECT_EQ(stored % 10, 0);  // whole 100 ms chunks
  // Frames received from the first one to the kill, less the chunk in progress and one being
  // committed (the device's start-up, slow under a sanitizer, is not the recorder's loss).
  const double received_s = killed_s - samples.host_time.front();
  EXPECT_GE(stored, static_cast<std::int64_t>(std::floor(received_s * 100.0)) + 1 - 20);
  EXPECT_LE(stored, static_cast<std::int64_t>(std::ceil(received_s * 100.0)) + 1);
}

// Issue 13 item 10: `handlab record` started on the database while another process records
// leaves that trial alone; only trials whose recorder is gone are marked interrupted.
TEST_F(Recording, AProcessStartingOnTheDatabaseLeavesALiveRecordersTrialAlone) {
  std::promise<storage::Id> started;
  TrialResult result;
  std::thread recording([&] {
    storage::Database mine = storage::Database::open(path);
    SimulatedTracker tracker(SimulatedTrackerOptions{});  // paced: 3 s take 3 s
    TrialRecorder recorder(mine, tracker);
    result = recorder.record({session, "P1", 1, 3.0, 100.0, "sim"},
                             [&](storage::Id id) { started.set_value(id); });
  });
  const storage::Id live = started.get_future().get();
  test::ChildProcess other({"record", "--db", path, "--session", std::to_string(session),
                            "--movement", "P2", "--seconds", "0.2"});
  ASSERT_EQ(other.first_line(), "recording");  // its start-up sweep is done
  EXPECT_EQ(storage::find_trial(db, live)->status, storage::TrialStatus::recording);
  EXPECT_EQ(api::mark_interrupted_trials(db), 0);  // nor does this process's
  EXPECT_EQ(storage::find_trial(db, live)->status, storage::TrialStatus::recording);
  other.stop(SIGKILL);
  recording.join();
  EXPECT_EQ(result.status, storage::TrialStatus::done);
  EXPECT_EQ(storage::find_trial(db, live)->status, storage::TrialStatus::done);
}

}  // namespace
}  // namespace handlab::server::acquisition
