// The devices under the server: the real Liberty driver against the emulator's pseudo-terminal
// (also when it corrupts records or is unplugged), and the disk of the database filling up.
#include <gtest/gtest.h>
#include <handlab/analysis/simulator.h>
#include <handlab/server/acquisition/simulated_tracker.h>
#include <sched.h>
#include <sys/mount.h>

#include <cerrno>
#include <cstring>
#include <fstream>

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
  ASSERT_EQ(t.at("status"), "review") << t.dump();
  EXPECT_EQ(t.at("frame_count"), 100);
  EXPECT_EQ(t.at("dropped_frames"), 0);
  EXPECT_EQ(t.at("resync_events"), 0);
  EXPECT_NEAR(t.at("measured_rate_hz").get<double>(), 100.0, 1.0);
  EXPECT_NE(t.at("acquisition").get<std::string>().find("240 Hz, decimated to 100 Hz"),
            std::string::npos);
  const json status = body(get("/api/v1/trackers/liberty")).at("status");
  EXPECT_EQ(status.at("transport"), "serial");
  EXPECT_EQ(status.at("link"), emulator.first_line());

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
  ASSERT_EQ(t.at("status"), "review") << t.dump();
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

// Issue 14 item 3: a serial line carries baud / 10 bytes a second (8N1), and the driver's output
// list is 44 bytes a station and frame.
class SerialLine : public Lab {
 protected:
  // A session on a Liberty tracker `config` (the emulator's pty added), boresighted by posting.
  std::string session_on(const test::ChildProcess& emulator, json config) {
    config["kind"] = "liberty";
    config["device"] = emulator.first_line();
    config["drain_ms"] = 100;
    return session_with_posted_boresight("P01", "liberty", config);
  }
  json connect(const std::string& session) {
    const auto r = post("/api/v1/trackers/liberty/connect",
                        json{{"session", std::stoi(session.substr(session.rfind('/') + 1))}}.dump(),
                        "experimenter");
    return {{"status", r->status}, {"body", body(r)}};
  }
};

TEST_F(SerialLine, OutputTheLineCannotCarryIsRefusedWithBothNumbers) {
  test::ChildProcess emulator({"emulate", "--baud", "115200"});
  const std::string s = session_on(emulator, {{"baud", 115200}});
  const json r = connect(s);
  ASSERT_EQ(r.at("status"), 409) << r.dump();
  const std::string detail = r.at("body").at("detail");
  EXPECT_NE(detail.find("16 stations × 44 bytes × 240 Hz need 168960 bytes/s; 115200 baud carries "
                        "11520 bytes/s"),
            std::string::npos)
      << detail;
  EXPECT_EQ(body(get("/api/v1/trackers/liberty")).at("state"), "refused");
  EXPECT_EQ(post(s + "/trials", R"({"movement": "P1"})", "experimenter")->status, 409);
}

TEST_F(SerialLine, OutputTheLineCarriesRecordsAtItsRate) {
  // 2 stations × 44 bytes × 120 Hz = 10 560 bytes/s, under 11 520.
  test::ChildProcess emulator({"emulate", "--baud", "115200", "--stations", "2", "--rate", "120"});
  const std::string s = session_on(emulator, {{"baud", 115200}, {"device_rate_hz", 120}});
  const int trial = start(s, {{"movement", "P1"}, {"seconds", 1.0}}).at("trial_id");
  const json t = finished(trial);
  ASSERT_EQ(t.at("status"), "review") << t.dump();
  EXPECT_EQ(t.at("frame_count"), 100);
  EXPECT_EQ(t.at("dropped_frames"), 0) << t.dump();
  EXPECT_NEAR(t.at("measured_rate_hz").get<double>(), 100.0, 1.0);
}

// Unchecked (a pty without a configured baud), the paced emulator shows what the refusal
// prevents: frames lost on the way.
TEST_F(SerialLine, AnOverrunLineLosesFrames) {
  test::ChildProcess emulator({"emulate", "--baud", "115200"});
  const std::string s = session_on(emulator, json::object());
  const int trial = start(s, {{"movement", "P1"}, {"seconds", 0.2}}).at("trial_id");
  const json t = finished(trial);
  EXPECT_GT(t.at("dropped_frames").get<int>(), 20) << t.dump();
}

// A Liberty no trial, capture or live stream uses for its idle_s lets its device go.
TEST_F(Lab, AnUnusedLibertyLetsItsDeviceGoAfterItsIdleTime) {
  test::ChildProcess emulator({"emulate", "--seed", "3"});
  const auto r = put("/api/v1/trackers/liberty", {{"kind", "liberty"},
                                                  {"device", emulator.first_line()},
                                                  {"drain_ms", 100},
                                                  {"idle_s", 1},
                                                  {"max_counter_jump", 960}});
  ASSERT_EQ(r->status, 200) << r->body;
  const std::string s = new_session("P01", "liberty");
  capture_boresight(s);  // connects it
  const auto state = [&] { return body(get("/api/v1/trackers/liberty")).at("state"); };
  EXPECT_EQ(state(), "connected");
  EXPECT_EQ(body(get("/api/v1/trackers/liberty")).at("config").at("max_counter_jump"), 960);
  for (int i = 0; i < 400 && state() != "idle"; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(state(), "idle");
}

// The disk of the database: a trial it cannot take is refused before it starts, and a disk
// that fills up all the same ends the trial interrupted with what was stored.
class KeepFree : public Lab {
 protected:
  void configure(HttpConfig& c) override {
    Lab::configure(c);
    c.min_free_bytes = std::uint64_t{1} << 60;  // more than any disk has
  }
};

TEST_F(KeepFree, ATrialTheDiskCannotTakeIsRefusedBeforeItStarts) {
  const std::string s = new_session("P01");
  capture_boresight(s);
  const auto r = post(s + "/trials", R"({"movement": "P1", "seconds": 5})", "experimenter");
  ASSERT_EQ(r->status, 409) << r->body;
  const std::string detail = body(r).at("detail");
  EXPECT_NE(detail.find(dir.path().string()), std::string::npos) << detail;
  EXPECT_NE(detail.find("a 5 s trial at 100 Hz needs 1.9 MiB"), std::string::npos) << detail;
  EXPECT_NE(detail.find("--min-free-mb"), std::string::npos) << detail;
  EXPECT_TRUE(
      body(get("/api/v1/trials?session=" + s.substr(s.rfind('/') + 1))).at("items").empty());
}

// The database on a 16 MiB file system of the test's own, which a file written beside it fills:
// a tmpfs in a mount namespace of the test's thread and the server threads it starts (root
// only; skipped otherwise).
class SmallDisk : public Lab {
 protected:
  void SetUp() override {
    const char* dir_path = dir.path().c_str();
    if (unshare(CLONE_NEWNS) != 0 ||
        mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0 ||
        mount("tmpfs", dir_path, "tmpfs", 0, "size=16m") != 0)
      GTEST_SKIP() << "needs a file system of its own (mount(2), as root): "
                   << std::strerror(errno);
    mounted_ = true;
    Lab::SetUp();
  }
  ~SmallDisk() override {
    client.reset();
    server.reset();
    if (mounted_) umount2(dir.path().c_str(), MNT_DETACH);
  }
  void configure(HttpConfig& c) override {
    Lab::configure(c);
    c.min_free_bytes = 0;
  }
  // Writes a file beside the database until the disk is full.
  void fill_disk() {
    std::ofstream filler(dir / "filler", std::ios::binary);
    const std::string block(1 << 16, 'x');
    while (filler.write(block.data(), block.size()) && filler.flush()) {
    }
  }

 private:
  bool mounted_ = false;
};

TEST_F(SmallDisk, ADiskFullMidTrialKeepsTheStoredFramesAndTheServerCarriesOn) {
  const std::string s = new_session("P01");
  capture_boresight(s);
  const int trial = start(s, {{"movement", "P1"}, {"seconds", 60}}).at("trial_id");
  std::size_t before = 0;
  for (int i = 0; i < 500 && (before = stored_frame_count(trial)) == 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_GT(before, 0u);
  fill_disk();

  const json t = finished(trial);
  ASSERT_EQ(t.at("status"), "interrupted") << t.dump();
  EXPECT_GE(t.at("frame_count").get<std::size_t>(), before);
  EXPECT_LT(t.at("frame_count").get<int>(), 6000);
  EXPECT_EQ(stored_frame_count(trial), t.at("frame_count").get<std::size_t>());
  EXPECT_EQ(client->Get("/healthz")->status, 200);
  const auto refused = post(s + "/trials", R"({"movement": "P2"})", "experimenter");
  EXPECT_EQ(refused->status, 409) << refused->body;
  EXPECT_NE(refused->body.find("make room first"), std::string::npos) << refused->body;

  std::filesystem::remove(dir / "filler");
  const int next = start(s, {{"movement", "P2"}, {"seconds", 0.5}}).at("trial_id");
  EXPECT_EQ(finished(next).at("status"), "review");
  EXPECT_EQ(stored_frame_count(next), 50u);
}

}  // namespace
}  // namespace handlab::server
