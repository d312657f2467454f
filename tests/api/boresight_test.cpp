// The boresight use cases (boresight.h) without a server, over a fake Acquisition. SPEC §3:
// stage 1 is REF and the fingers (stations 1, 5–16), stage 2 the thumb (2–4); b_s is the mean of
// each station of the stage over a still window; a frame without a valid sample of the stage is
// left out and the window must keep half its frames.
#include <gtest/gtest.h>
#include <handlab/analysis/rotation.h>
#include <handlab/api/boresight.h>
#include <handlab/api/protocols.h>

#include <cmath>
#include <numbers>

#include "fake_acquisition.h"
#include "test_database.h"

namespace handlab::api {
namespace {

using nlohmann::json;

constexpr double kDeg = std::numbers::pi / 180.0;

// A rotation of `deg` degrees about axis (x, y, z) (unit), as (w, x, y, z).
analysis::Quat about(double deg, double x, double y, double z) {
  const double h = deg * kDeg / 2;
  return analysis::Quat(std::cos(h), std::sin(h) * x, std::sin(h) * y, std::sin(h) * z);
}

class Boresights : public ::testing::Test {
 protected:
  storage::Database db = storage::Database::open(handlab::test::fresh_database());
  test::FakeAcquisition acq{db};
  Services services{db, &acq, nullptr, "tester"};
  storage::Id session = [this] {
    storage::Participant p;
    p.code = "B1";
    storage::Session s;
    s.participant_id = storage::insert_participant(db, p);
    s.protocol_id = ensure_default_protocol(db);
    return storage::insert_session(db, s);
  }();

  // n frames in which station s holds still at `pose(s)`, but for a swing of ±wobble_deg about z
  // of every station from frame to frame.
  std::vector<TrackerFrame> still(int n, double wobble_deg = 0) {
    std::vector<TrackerFrame> frames(static_cast<std::size_t>(n));
    for (int f = 0; f < n; ++f)
      for (int s = 0; s < 16; ++s) {
        auto& frame = frames[static_cast<std::size_t>(f)];
        frame.present[static_cast<std::size_t>(s)] = true;
        frame.q[static_cast<std::size_t>(s)] =
            analysis::mul(pose(s + 1), about(f % 2 ? wobble_deg : -wobble_deg, 0, 0, 1));
      }
    return frames;
  }
  static analysis::Quat pose(int station) { return about(10.0 * station, 0.6, 0.0, 0.8); }
};

TEST_F(Boresights, ACaptureIsEachStageStationsStillPoseAndTheOthersIdentity) {
  acq.window = still(20, 0.5);
  acq.window[3].present[0] = false;  // station 1 (stage 1) out for a frame
  acq.window[6].present[4] = false;  // station 5 for another: as many +0.5° frames as −0.5°
  acq.window[4].q[1] = analysis::Quat(2, 0, 0, 0);  // station 2 (not stage 1): not looked at
  const json b = capture_boresight(services, session, 1, std::nullopt, 2.0);
  EXPECT_EQ(b["stage"], 1);
  EXPECT_EQ(b["frames"], 20);
  EXPECT_EQ(b["skipped_frames"], 2);
  EXPECT_EQ(b["window_s"], 1.0);            // shenoy2022's boresight_window_s
  ASSERT_EQ(b["quaternions"].size(), 13u);  // REF and the 12 finger stations
  for (const auto& q : b["quaternions"]) {
    const int station = q["station"];
    EXPECT_FALSE(station >= 2 && station <= 4);
    const analysis::Quat expected = pose(station);  // the mean of ±0.5° about the same axis
    const analysis::Quat got(q["q"][0], q["q"][1], q["q"][2], q["q"][3]);
    EXPECT_LT(std::min((got - expected).norm(), (got + expected).norm()), 1e-9)
        << "station " << station;
  }
  for (int s = 1; s <= 16; ++s) {
    const json& moved = b["moved_deg"][static_cast<std::size_t>(s - 1)];
    if (s >= 2 && s <= 4) {
      EXPECT_TRUE(moved.is_null()) << s;
    } else {
      EXPECT_NEAR(moved.get<double>(), 0.5, 1e-6) << s;  // each frame 0.5° from the mean
    }
  }
  EXPECT_EQ(acq.notices.back().first, "boresight");
  const storage::Boresight stored = *storage::latest_boresight(db, session, 1);
  for (int s = 2; s <= 4; ++s)
    EXPECT_EQ(stored.quaternions[static_cast<std::size_t>(s - 1) * 4], 1.0);
  EXPECT_FALSE(session_boresights(services, session)["ready"].get<bool>());
  capture_boresight(services, session, 2, 0.5, 2.0);
  const json both = session_boresights(services, session);
  EXPECT_TRUE(both["ready"].get<bool>());
  EXPECT_EQ(both["stage2"]["quaternions"].size(), 3u);
  EXPECT_EQ(both["stage2"]["window_s"], 0.5);
}

TEST_F(Boresights, ACaptureThatMovedOrLostHalfItsFramesIsRefusedSayingWhy) {
  acq.window = still(10, 3.0);  // each frame 3° from the mean: over 2°
  try {
    capture_boresight(services, session, 2, std::nullopt, 2.0);
    FAIL() << "moved";
  } catch (const Conflict& e) {
    EXPECT_NE(std::string(e.what()).find("station 2 moved"), std::string::npos) << e.what();
  }
  const storage::Id kept = capture_boresight(services, session, 2, std::nullopt, 5.0)["id"];
  acq.window = still(10);
  for (int f = 0; f < 6; ++f) acq.window[static_cast<std::size_t>(f)].present[3] = false;
  try {
    capture_boresight(services, session, 2, std::nullopt, 2.0);
    FAIL() << "6 of 10 frames without station 4";
  } catch (const Conflict& e) {
    EXPECT_NE(std::string(e.what()).find("station 4 in 6"), std::string::npos) << e.what();
  }
  EXPECT_EQ(storage::latest_boresight(db, session, 2)->id, kept);  // the refused stored nothing
  const Services none{db, nullptr, nullptr, "tester"};
  EXPECT_THROW(capture_boresight(none, session, 1, std::nullopt, 2.0), Unavailable);
  EXPECT_THROW(capture_boresight(services, session + 9, 1, std::nullopt, 2.0), NotFound);
}

TEST_F(Boresights, APostedWindowIsAveragedAndAMovedOneRefusedAtSamples) {
  PostedBoresight posted;
  posted.stage = 2;
  const auto frames = still(8, 1.0);
  posted.window.resize(8 * 16, 4);
  for (int f = 0; f < 8; ++f)
    for (int s = 0; s < 16; ++s)
      posted.window.row(f * 16 + s) =
          frames[static_cast<std::size_t>(f)].q[static_cast<std::size_t>(s)].transpose();
  const json b = post_boresight(services, session, posted);
  ASSERT_EQ(b["quaternions"].size(), 3u);
  EXPECT_NEAR(b["quaternions"][0]["q"][0].get<double>(), pose(2)[0], 1e-9);
  posted.max_motion_deg = 0.5;
  try {
    post_boresight(services, session, posted);
    FAIL() << "moved 1° with 0.5° allowed";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "/samples");
  }
  PostedBoresight averaged;
  averaged.stage = 1;
  averaged.averaged.emplace();
  for (int s = 0; s < 16; ++s) (*averaged.averaged)[static_cast<std::size_t>(s)] = pose(s + 1);
  post_boresight(services, session, averaged);
  const storage::Boresight stored = *storage::latest_boresight(db, session, 1);
  EXPECT_DOUBLE_EQ(stored.quaternions[0], pose(1)[0]);
  EXPECT_EQ(stored.quaternions[4], 1.0);  // station 2: the thumb is stage 2's
  EXPECT_THROW(post_boresight(services, session + 9, averaged), NotFound);
}

}  // namespace
}  // namespace handlab::api
