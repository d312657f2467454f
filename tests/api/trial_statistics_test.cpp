// Trials a crash left "recording": settled "interrupted" with what their stored frames say
// (api::mark_interrupted_trials over an in-memory database, or PostgreSQL under with_postgres).
#include <gtest/gtest.h>
#include <handlab/api/trial_statistics.h>
#include <handlab/storage/study.h>

#include <cmath>
#include <cstdint>
#include <limits>

#include "test_database.h"

namespace handlab::api {
namespace {

using storage::append_samples;
using storage::find_trial;
using storage::Id;
using storage::SampleChunk;
using storage::Trial;
using storage::update_trial;

class InterruptedTrials : public ::testing::Test {
 protected:
  storage::Database db = storage::Database::open(test::fresh_database());

  Id session() {
    storage::Participant p;
    p.code = "P01";
    storage::Session s;
    s.participant_id = storage::insert_participant(db, p);
    s.protocol_id =
        storage::insert_protocol(db, storage::Protocol{0, "test", 1, R"({"movements": []})", ""});
    return storage::insert_session(db, s);
  }
  Id new_trial(Id session_id, const std::string& movement) {
    Trial t;
    t.session_id = session_id;
    t.movement = movement;
    t.repetition = 1;
    t.attempt = storage::next_attempt(db, session_id, movement, 1);
    return storage::insert_trial(db, t);
  }
};

// Issue 13 item 12: a trial a crash left "recording" gets the statistics of its stored frames.
TEST_F(InterruptedTrials, GetTheStatisticsOfTheirStoredFrames) {
  const Id sid = session();
  // Recorded at 100 Hz with two frames lost after counter 9, station 3 missing from 4 frames,
  // the device clock 100 ppm fast against the host's, 5 s behind it.
  Trial t = *find_trial(db, new_trial(sid, "P1"));
  t.status = storage::TrialStatus::recording;
  t.nominal_rate_hz = 100.0;
  ASSERT_TRUE(update_trial(db, t));
  SampleChunk c;
  for (std::uint32_t counter = 0; counter < 20; ++counter) {
    if (counter == 10 || counter == 11) continue;
    c.frame_counter.push_back(counter);
    c.device_time.push_back(0.01 * counter);
    c.host_time.push_back(5.0 + 0.01 * counter / (1 + 100e-6));
    for (int s = 0; s < 16; ++s)
      for (int k = 0; k < 4; ++k)
        c.quaternions.push_back(s == 2 && counter < 4 ? std::nan("") : k == 0 ? 1.0 : 0.0);
  }
  append_samples(db, t.id, c);
  // Decimated from 240 to 100 Hz (the first frame of each 10 ms slot), 20 device frames lost.
  Trial d = *find_trial(db, new_trial(sid, "P2"));
  d.status = storage::TrialStatus::recording;
  d.nominal_rate_hz = 100.0;
  ASSERT_TRUE(update_trial(db, d));
  SampleChunk e;
  std::int64_t last_slot = -1;
  for (std::uint32_t counter = 0; counter < 480; ++counter) {
    const std::int64_t slot = counter * 100 / 240;
    if (slot == last_slot || (counter >= 100 && counter < 120)) continue;
    last_slot = slot;
    e.frame_counter.push_back(counter);
    e.device_time.push_back(counter / 240.0);
    e.host_time.push_back(counter / 240.0);
    for (int s = 0; s < 64; ++s) e.quaternions.push_back(s % 4 == 0 ? 1.0 : 0.0);
  }
  append_samples(db, d.id, e);

  EXPECT_EQ(mark_interrupted_trials(db), 2);
  const Trial back = *find_trial(db, t.id);
  EXPECT_EQ(back.status, storage::TrialStatus::interrupted);
  EXPECT_EQ(back.frame_count, 18);
  EXPECT_EQ(back.dropped_frames, 2);
  ASSERT_TRUE(back.measured_rate_hz.has_value());
  EXPECT_NEAR(*back.measured_rate_hz, 17 / 0.19, 1e-9);
  ASSERT_TRUE(back.clock_drift_ppm.has_value());
  EXPECT_NEAR(*back.clock_drift_ppm, 100.0, 1e-3);
  EXPECT_NEAR(*back.clock_offset_s, -5.0, 1e-9);
  ASSERT_TRUE(back.station_counts.has_value());
  EXPECT_EQ((*back.station_counts)[0], 18);
  EXPECT_EQ((*back.station_counts)[2], 14);
  const Trial decimated = *find_trial(db, d.id);
  EXPECT_EQ(decimated.frame_count, static_cast<std::int64_t>(e.frames()));
  EXPECT_GE(decimated.dropped_frames, 17);  // at least the counts beyond decimation's step
  EXPECT_LE(decimated.dropped_frames, 20);
  EXPECT_EQ(mark_interrupted_trials(db), 0);
}

TEST(TrialStatistics, AnEmptyChunkHasNoRateNorClock) {
  Trial t;
  t.nominal_rate_hz = 100.0;
  measure_samples(SampleChunk{}, t);
  EXPECT_EQ(t.frame_count, 0);
  EXPECT_EQ(t.dropped_frames, 0);
  EXPECT_FALSE(t.measured_rate_hz.has_value());
  EXPECT_FALSE(t.clock_offset_s.has_value());
  EXPECT_FALSE(t.clock_drift_ppm.has_value());
  ASSERT_TRUE(t.station_counts.has_value());
  EXPECT_EQ((*t.station_counts)[0], 0);
}

}  // namespace
}  // namespace handlab::api
