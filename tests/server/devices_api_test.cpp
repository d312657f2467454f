// The devices under the server: the real Liberty driver against the emulator's pseudo-terminal
// (also when it corrupts records or is unplugged).
#include <gtest/gtest.h>
#include <handlab/analysis/simulator.h>
#include <handlab/server/acquisition/simulated_tracker.h>

#include "child_process.h"
#include "lab_fixture.h"

namespace handlab::server {
namespace {

// The real driver against the emulator: the same hand as the in-process simulator, over a
// pseudo-terminal, decimated from 240 to 100 Hz on the host.
TEST_F(Lab, TheLibertyDriverOverTheEmulatorGivesTheSimulatorsSamples) {
  test::ChildProcess emulator({"emulate", "--seed", "5"});
  const std::string s = liberty_session(emulator.first_line());
  const int trial = start(s, {{"movement", "P1"}, {"seconds", 1.0}}).at("trial_id");
  const json t = finished(trial);
  ASSERT_EQ(t.at("status"), "done") << t.dump();
  EXPECT_EQ(t.at("frame_count"), 100);
  EXPECT_EQ(t.at("dropped_frames"), 0);
  EXPECT_EQ(t.at("resync_events"), 0);
  EXPECT_NEAR(t.at("measured_rate_hz").get<double>(), 100.0, 1.0);
  EXPECT_NE(t.at("acquisition").get<std::string>().find("240 Hz, decimated to 100 Hz"),
            std::string::npos);

  const json stored = samples(trial);
  const auto counters = stored.at("frame_counter").get<std::vector<std::uint32_t>>();
  const auto q = stored.at("quaternions");
  acquisition::SimulatedTrackerOptions o;
  o.seed = 5;
  o.rate_hz = 240;
  o.paced = false;
  acquisition::SimulatedTracker twin(o);
  twin.set_target(analysis::default_target(5));
  std::size_t i = 0;
  for (std::uint32_t c = 0; i < counters.size(); ++c) {
    const auto f = twin.next({});
    if (c != counters[i]) continue;
    for (std::size_t st = 0; st < 16; ++st)
      for (int k = 0; k < 4; ++k)
        ASSERT_EQ(q[i][st][k].get<double>(), f->q[st][k]) << "frame " << c << " station " << st;
    ++i;
  }
}

// Issue 13 item 5, its reproduction: a line that corrupts 1 % of the records. A damaged frame
// count is outvoted or refused, not taken for thousands of dropped frames, and no damaged sample
// is stored.
TEST_F(Lab, ACorruptingLineLosesNoTrialAndStoresNoDamagedSample) {
  test::ChildProcess emulator({"emulate", "--seed", "7", "--faults", "corrupt=0.01"});
  const std::string s = liberty_session(emulator.first_line());
  const int trial = start(s, {{"movement", "P1"}, {"seconds", 3.0}}).at("trial_id");
  const json t = finished(trial);
  ASSERT_EQ(t.at("status"), "done") << t.dump();
  EXPECT_EQ(t.at("frame_count"), 300);
  EXPECT_LT(t.at("dropped_frames").get<int>(), 10) << t.dump();
  EXPECT_GT(t.at("damaged_records").get<int>(), 0) << t.dump();
  const json stored = samples(trial);
  const auto counters = stored.at("frame_counter").get<std::vector<std::uint32_t>>();
  for (std::size_t i = 1; i < counters.size(); ++i) {
    ASSERT_GT(counters[i], counters[i - 1]);
    ASSERT_LT(counters[i] - counters[i - 1], 10u) << "frame " << i;
  }
  for (const auto& frame : stored.at("quaternions"))
    for (const auto& q : frame) {
      if (q[0].is_null()) continue;  // a hole (NaN)
      const analysis::Quat v(q[0], q[1], q[2], q[3]);
      ASSERT_NEAR(v.norm(), 1.0, 1e-3) << q.dump();
    }
}

TEST_F(Lab, ADisconnectedDeviceInterruptsTheTrialAndTheServerCarriesOn) {
  test::ChildProcess emulator({"emulate", "--faults", "disconnect=4"});
  const std::string s = liberty_session(emulator.first_line());
  const int trial = start(s, {{"movement", "P1"}}).at("trial_id");
  const json t = finished(trial);
  EXPECT_EQ(t.at("status"), "interrupted");
  EXPECT_GT(t.at("frame_count").get<int>(), 0);
  EXPECT_LT(t.at("frame_count").get<int>(), 500);
  EXPECT_EQ(client->Get("/healthz")->status, 200);
  const json tracker = body(get("/api/v1/trackers/liberty"));
  EXPECT_NE(tracker.at("state"), "connected");
  EXPECT_FALSE(tracker.at("error").get<std::string>().empty());
  EXPECT_EQ(post(s + "/trials", R"({"movement": "P2"})", "experimenter")->status, 503);
}

}  // namespace
}  // namespace handlab::server
