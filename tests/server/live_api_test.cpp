// Live data through the REST API: the live stream, the network source and its bad lines,
// boresight capture from damaged samples, the reduced-sensor model, and replay.
#include <gtest/gtest.h>
#include <handlab/api/import.h>
#include <handlab/api/io/gzip.h>

#include <algorithm>
#include <atomic>
#include <thread>

#include "lab_fixture.h"

namespace handlab::server {
namespace {

TEST_F(Lab, LiveStreamsCarryFramesJointAnglesAndTrialEventsWithoutSlowingTheRecorder) {
  const std::string s = new_session("P01");
  capture_boresight(s);
  // A subscriber that never reads: its socket fills up, the server must not care.
  httplib::Client idle("127.0.0.1", server->port());
  std::thread lagging([&] {
    idle.set_read_timeout(1);
    idle.Get(s + "/live", auth("analyst"), [](const char*, size_t) {
      std::this_thread::sleep_for(std::chrono::seconds(3));
      return false;
    });
  });
  std::vector<std::pair<std::string, json>> events;
  std::thread reader([&] {
    events = read_live(server->port(), s + "/live", tokens["analyst"], [](const auto& e) {
      return std::any_of(e.begin(), e.end(), [](const auto& ev) {
        return ev.first == "trial" && ev.second.at("status") == "review";
      });
    });
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // both subscribed
  const std::int64_t before_ms = api::unix_time_ms();
  const int trial = start(s, {{"movement", "P3"}, {"seconds", 1.0}}).at("trial_id");
  const std::int64_t after_ms = api::unix_time_ms();
  reader.join();
  lagging.join();
  const json t = finished(trial);
  EXPECT_EQ(t.at("frame_count"), 100);
  EXPECT_EQ(t.at("dropped_frames"), 0);
  // Quaternions and angles are data: a viewer reads neither the stream nor the replay.
  EXPECT_EQ(get(s + "/live", "viewer")->status, 403);
  const std::string motion = "/api/v1/trials/" + std::to_string(trial) + "/motion";
  EXPECT_EQ(get(motion, "viewer")->status, 403);
  EXPECT_EQ(get(motion, "analyst")->status, 200);

  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.front().first, "hello");
  int frames = 0;
  bool started = false;
  for (const auto& [name, data] : events) {
    if (name == "trial" && data.at("status") == "recording") {
      started = true;
      EXPECT_EQ(data.at("seconds"), 1.0);
      const auto at = data.at("started_at_ms").get<std::int64_t>();
      EXPECT_LE(before_ms, at);
      EXPECT_LE(at, after_ms);
    }
    if (name != "frame") continue;
    ++frames;
    ASSERT_EQ(data.at("q").size(), 16u);
    EXPECT_EQ(data.at("dof_deg").size(), 21u);  // boresighted: the 21 display DoF
  }
  EXPECT_TRUE(started);
  // 1 s of trial at the display rate of 25 Hz, plus what came before it.
  EXPECT_GE(frames, 20);
}

TEST_F(Lab, ANetworkSourceRecordsPostedFramesAndNamesTheBadLine) {
  const std::string s = glove_session("P01");
  const json identity = identity_quaternions();
  const int trial = start(s, {{"movement", "P1"}, {"seconds", 0.5}}).at("trial_id");
  std::ostringstream ndjson;
  for (int f = 0; f < 60; ++f) {
    if (f == 30) continue;  // lost by the bridge
    json q = json::array();
    const double a = 0.001 * f;
    for (int st = 0; st < 16; ++st)
      q.push_back(st == 8 && f < 5 ? json() : json{std::cos(a), std::sin(a), 0, 0});
    ndjson << json{{"frame", f}, {"t", f / 100.0}, {"q", q}}.dump() << "\n";
  }
  const auto r = post(s + "/stream", ndjson.str(), "experimenter", "application/x-ndjson");
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(body(r).at("accepted_frames"), 59);
  const json t = finished(trial);
  EXPECT_EQ(t.at("status"), "review");
  EXPECT_EQ(accept(trial), "done");
  EXPECT_EQ(t.at("frame_count"), 50);
  EXPECT_EQ(t.at("dropped_frames"), 1);
  EXPECT_EQ(t.at("station_counts")[8], 45);  // station 9 missing in the first 5 frames
  const json stored = samples(trial);
  EXPECT_EQ(stored.at("frames"), 50);
  // The samples as posted: a missing one is null, a whole number stays a float (1.0, 0.0).
  ASSERT_EQ(stored.at("quaternions").size(), 50u);
  EXPECT_TRUE(stored.at("quaternions")[0][8][0].is_null());
  EXPECT_EQ(stored.at("quaternions")[0][0], json::parse("[1.0, 0.0, 0.0, 0.0]"));
  EXPECT_TRUE(stored.at("quaternions")[0][0][0].is_number_float());
  EXPECT_EQ(stored.at("quaternions")[7][3][1].get<double>(), std::sin(0.001 * 7));
  EXPECT_EQ(stored.at("frame_counter")[31], 32);  // frame 30 was lost
  EXPECT_EQ(stored.at("t")[49].get<double>(), 50 / 100.0);
  // Written as nlohmann's dump() would write the whole document, byte for byte.
  const std::string raw = get("/api/v1/trials/" + std::to_string(trial) + "/samples")->body;
  EXPECT_EQ(raw, json::parse(raw).dump());
  const auto csv = get("/api/v1/trials/" + std::to_string(trial) + "/samples?format=csv");
  ASSERT_EQ(csv->status, 200);
  EXPECT_EQ(std::count(csv->body.begin(), csv->body.end(), '\n'), 1 + 50 * 16);
  EXPECT_NE(csv->body.find("\n0,0,9,nan,nan,nan,nan\n"), std::string::npos);
  // In Motion-BIDS the missing samples are BIDS's n/a, never "nan".
  const auto bids = get("/api/v1/exports?format=bids&session=" + s.substr(s.rfind('/') + 1));
  ASSERT_EQ(bids->status, 200);
  EXPECT_NE(bids->body.find("\tn/a\t"), std::string::npos);
  EXPECT_EQ(bids->body.find("nan"), std::string::npos);

  // A bad line: what and where, and the frames before it are kept.
  const std::string lines =
      json{{"frame", 100}, {"t", 1.0}, {"q", identity}}.dump() + "\n" +
      json{{"frame", 101}, {"t", 1.01}, {"q", identity}}.dump() + "\n" +
      R"({"frame": 102, "t": 1.02, "q": [[1,0,0,0],[1,0,0,0],[1,0,0,0],[1,0,0,0],[2,0,0,0]]})" +
      "\n";
  const auto bad = post(s + "/stream", lines, "experimenter", "application/x-ndjson");
  EXPECT_EQ(bad->status, 400);
  const json p = body(bad);
  EXPECT_EQ(p.at("line"), 3);
  EXPECT_EQ(p.at("field"), "q");  // 5 quaternions, not 16
  EXPECT_EQ(p.at("accepted_frames"), 2);
  const auto unit = post(s + "/stream",
                         R"({"frame": 200, "t": 2, "q": [)" + std::string("[1,0,0,0],") +
                             R"([0,0,0,2],[1,0,0,0],[1,0,0,0],[1,0,0,0],[1,0,0,0],[1,0,0,0],)"
                             R"([1,0,0,0],[1,0,0,0],[1,0,0,0],[1,0,0,0],[1,0,0,0],[1,0,0,0],)"
                             R"([1,0,0,0],[1,0,0,0],[1,0,0,0]]})",
                         "experimenter", "application/x-ndjson");
  EXPECT_EQ(unit->status, 400);
  EXPECT_EQ(body(unit).at("field"), "q/1");
  EXPECT_EQ(post(s + "/stream", "{}", "experimenter", "application/json")->status, 415);
  const std::string other = new_session("P02");  // the simulator is not a network source
  EXPECT_EQ(post(other + "/stream", lines, "experimenter", "application/x-ndjson")->status, 409);
}

// Issue 15 item 5: the live stream reports each station's health about once a second of device
// time: its rate of good samples, how many were missing, how many damaged, and frames lost.
TEST_F(Lab, TheLiveStreamReportsEachStationsHealth) {
  const std::string s = glove_session("P01");
  std::vector<std::pair<std::string, json>> events;
  std::thread reader([&] {
    events = read_live(server->port(), s + "/live", tokens["analyst"], [](const auto& e) {
      return std::any_of(e.begin(), e.end(), [](const auto& ev) { return ev.first == "health"; });
    });
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // subscribed
  // 1.5 s at 100 Hz, frame 40 lost; station 9 missing in every other frame.
  std::ostringstream ndjson;
  for (int f = 0; f < 150; ++f) {
    if (f == 40) continue;
    json q = identity_quaternions();
    if (f % 2 == 1) q[8] = nullptr;
    ndjson << json{{"frame", f}, {"t", f / 100.0}, {"q", q}}.dump() << "\n";
  }
  const auto r = post(s + "/stream", ndjson.str(), "experimenter", "application/x-ndjson");
  ASSERT_EQ(r->status, 200) << r->body;
  reader.join();
  const auto health =
      std::find_if(events.begin(), events.end(), [](const auto& e) { return e.first == "health"; });
  ASSERT_NE(health, events.end());
  const json& h = health->second;
  // The first second: frames 0..100 but 40, the window closing at the first frame 1 s on.
  EXPECT_EQ(h.at("frames"), 100);
  EXPECT_NEAR(h.at("seconds").get<double>(), 1.0, 1e-9);
  EXPECT_NEAR(h.at("rate_hz").get<double>(), 99.0, 1e-9);  // 99 intervals in 1 s
  EXPECT_EQ(h.at("dropped"), 1);
  ASSERT_EQ(h.at("stations").size(), 16u);
  const json& ref = h.at("stations")[0];
  EXPECT_EQ(ref.at("station"), 1);
  EXPECT_EQ(ref.at("missing"), 0);
  EXPECT_EQ(ref.at("damaged"), 0);
  EXPECT_NEAR(ref.at("rate_hz").get<double>(), 99.0, 1e-9);
  const json& nine = h.at("stations")[8];
  EXPECT_EQ(nine.at("station"), 9);
  EXPECT_EQ(nine.at("missing"), 50);  // odd frames 1..99, 50 of them (frame 40 is even)
  EXPECT_NEAR(nine.at("rate_hz").get<double>(), 99.0 * 50 / 100, 1e-9);
}

// Issue 13 item 11: a few bad samples in the boresight window are left out (and counted); only a
// window with too few good frames is refused.
TEST_F(Lab, ABoresightCaptureSkipsBadSamplesAndRefusesOnlyTooFewGoodOnes) {
  const std::string s = glove_session("P01");
  // The bridge sends until the capture is done, station 5 missing where `bad` says.
  const auto capture = [&](const std::function<bool(int)>& bad) {
    std::atomic<bool> done{false};
    std::thread bridge([&] {
      httplib::Client own("127.0.0.1", server->port());  // a client is not shared by threads
      for (int f = 0; !done; f += 10) {
        std::ostringstream ndjson;
        for (int k = f; k < f + 10; ++k) {
          json q = identity_quaternions();
          if (bad(k)) q[4] = nullptr;  // station 5, of stage 1
          ndjson << json{{"frame", k}, {"t", k / 100.0}, {"q", q}}.dump() << "\n";
        }
        own.Post(s + "/stream", auth("experimenter"), ndjson.str(), "application/x-ndjson");
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
    });
    auto r = post(s + "/boresights/capture", R"({"stage": 1, "window_s": 0.5})", "experimenter");
    done = true;
    bridge.join();
    return r;
  };
  const auto few = capture([](int k) { return k % 10 == 3; });
  ASSERT_EQ(few->status, 201) << few->body;
  EXPECT_GE(body(few).at("skipped_frames").get<int>(), 4);  // 5 of the window's 50, ± one
  EXPECT_LE(body(few).at("skipped_frames").get<int>(), 6);
  // How far each station of the stage moved, against the limit (issue 15 item 5): identity
  // rotations throughout, so 0; the thumb's stations (stage 2) are not of this stage.
  const json moved = body(few).at("moved_deg");
  ASSERT_EQ(moved.size(), 16u);
  EXPECT_NEAR(moved[0].get<double>(), 0.0, 1e-9);  // REF
  EXPECT_TRUE(moved[1].is_null()) << moved;        // the thumb's metacarpal, stage 2
  EXPECT_EQ(body(few).at("max_motion_deg"), 2.0);
  const auto most = capture([](int k) { return k % 4 != 0; });
  EXPECT_EQ(most->status, 409) << most->body;
  EXPECT_NE(body(most).at("detail").get<std::string>().find("(station 5 in "), std::string::npos)
      << most->body;
}

// Issue 6's reduced-sensor mode: a sensor-reduction network trained on the reference study,
// attached to a session whose glove sends only the layout's 8 stations; the live stream and the
// stored trial carry the whole hand it predicts.
// Issue 13, items 8 and 9: a number beyond a double, a line that never ends and a nesting too
// deep are each answered with the line, keeping the frames before.
TEST_F(Lab, ANetworkSourceAnswersEachBadLineWithItsNumberAndTheFramesKept) {
  const std::string s = glove_session("P01");
  int frame = 0;  // counts on across requests, as a bridge's would
  const auto good = [&] {
    ++frame;
    return json{{"frame", frame}, {"t", frame / 100.0}, {"q", identity_quaternions()}}.dump() +
           "\n";
  };
  const auto refused = [&](const std::string& third_line, const std::string& says) {
    std::string lines = good();
    lines += good() + third_line;
    const auto r = post(s + "/stream", lines, "experimenter", "application/x-ndjson");
    ASSERT_EQ(r->status, 400) << r->body.substr(0, 300);
    const json p = body(r);
    EXPECT_EQ(p.at("line"), 3);
    EXPECT_EQ(p.at("accepted_frames"), 2);
    EXPECT_NE(p.at("detail").get<std::string>().find(says), std::string::npos) << p;
    EXPECT_LT(r->body.size(), 1500u);
  };
  refused(R"({"frame": 100, "t": 1e999, "q": []})", "1e999");
  refused(R"({"frame": 100, "t": 1, "q": )" + std::string(1000, '['), "64 levels");
  refused(R"({"frame": 100, "t": 1, "q": [)" + std::string(500000, ' '), "longer than");
}

TEST_F(Lab, AnAttachedSensorReductionModelPredictsTheWholeHandFromTheLayoutsStations) {
  {
    storage::Database db = storage::Database::open(db_path);
    std::istringstream text(
        api::io::read_gzip_file(test::data_path("reference-2p/reference-2p.wide.csv.gz").string()));
    api::import_recording(db, text, "reference-2p", {});
  }
  const json six{"T_IP", "I_MCP", "I_PIP", "M_MCP", "L_MCP", "L_PIP"};
  const auto queued = post("/api/v1/jobs",
                           json{{"type", "sensor-reduction"},
                                {"participants", {"P01", "P02"}},
                                {"params", {{"input_joints", six}, {"epochs", 10}}}}
                               .dump(),
                           "analyst");
  ASSERT_EQ(queued->status, 202) << queued->body;
  const int job = body(queued).at("id");
  for (int i = 0;
       i < 3000 && body(get("/api/v1/jobs/" + std::to_string(job))).at("status") != "succeeded";
       ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));

  const std::string s = glove_session("P09");
  EXPECT_EQ(client
                ->Put(s + "/model", auth("experimenter"), json{{"job_id", 999}}.dump(),
                      "application/json")
                ->status,
            422);
  const auto attached = client->Put(s + "/model", auth("experimenter"),
                                    json{{"job_id", job}}.dump(), "application/json");
  ASSERT_EQ(attached->status, 200) << attached->body;
  const std::vector<int> layout{1, 3, 4, 5, 6, 8, 14, 15};
  EXPECT_EQ(body(attached).at("stations"), json(layout));
  EXPECT_EQ(body(attached).at("filter_hz"), 5.0);  // the job's default: trained on filtered joints
  EXPECT_EQ(body(get(s + "/model")).at("job_id"), job);

  std::vector<std::pair<std::string, json>> events;
  std::thread reader([&] {
    events = read_live(server->port(), s + "/live", tokens["analyst"], [](const auto& e) {
      return std::any_of(e.begin(), e.end(), [](const auto& ev) {
        return ev.first == "trial" && ev.second.at("status") == "review";
      });
    });
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const int trial = start(s, {{"movement", "P5"}, {"seconds", 0.5}}).at("trial_id");
  const analysis::SimulatorSettings settings;
  const auto who = analysis::simulated_participant(5, settings);
  const auto target = analysis::default_target(11);
  std::ostringstream ndjson;
  for (int f = 0; f < 50; ++f) {
    const auto frame = analysis::sensor_frame(target, who, settings, f / 100.0, 3, f);
    json q = json::array();
    for (int st = 1; st <= 16; ++st) {
      const auto& v = frame[static_cast<std::size_t>(st - 1)];
      q.push_back(std::count(layout.begin(), layout.end(), st) ? json{v[0], v[1], v[2], v[3]}
                                                               : json());
    }
    ndjson << json{{"frame", f}, {"t", f / 100.0}, {"q", q}}.dump() << "\n";
  }
  ASSERT_EQ(post(s + "/stream", ndjson.str(), "experimenter", "application/x-ndjson")->status, 200);
  reader.join();
  EXPECT_EQ(finished(trial).at("status"), "review");
  EXPECT_EQ(accept(trial), "done");
  int predicted = 0;
  for (const auto& [name, data] : events) {
    if (name == "trial" && data.at("status") == "review") {
      EXPECT_TRUE(data.at("predicted").get<bool>());
    }
    if (name != "frame") continue;
    EXPECT_TRUE(data.at("dof_deg").is_null());  // 8 of 16 stations: nothing measured whole
    // Two passes of butter(2, 5 Hz) at the protocol's 100 Hz: 2 × 4.464 samples (scipy).
    EXPECT_NEAR(data.at("predicted_delay_ms").get<double>(), 89.29, 0.01);
    ASSERT_EQ(data.at("predicted_dof_deg").size(), 21u);
    for (const auto& [dof, v] : data.at("predicted_dof_deg").items())
      EXPECT_TRUE(v.is_number()) << dof;
    ++predicted;
  }
  EXPECT_GT(predicted, 0);
  const json joints = body(get(s + "/joints", "analyst"));
  ASSERT_EQ(joints.at("trials").size(), 1u);
  EXPECT_EQ(joints["trials"][0].at("model_job_id"), job);
  EXPECT_EQ(joints["trials"][0].at("predicted_dof_deg").at("I_MCP_flexion").size(), 50u);

  EXPECT_EQ(client->Delete(s + "/model", auth("experimenter"))->status, 204);
  EXPECT_TRUE(body(get(s + "/model")).at("job_id").is_null());
}

TEST_F(Lab, AReplayedSessionGivesTheStoredSamplesBack) {
  const std::string a = new_session("P01");
  capture_boresight(a);
  const int original = start(a, {{"movement", "P4"}, {"seconds", 0.5}}).at("trial_id");
  ASSERT_EQ(finished(original).at("status"), "review");
  const int a_id = std::stoi(a.substr(a.rfind('/') + 1));
  ASSERT_EQ(
      put("/api/v1/trackers/again", {{"kind", "replay"}, {"session", a_id}, {"speed", 4}})->status,
      200);
  const std::string b = new_session("P02", "again");
  capture_boresight(b);  // the replayed session's own boresight, to rounding
  const json qa = body(get(a + "/boresights")).at("stage1").at("quaternions");
  const json qb = body(get(b + "/boresights")).at("stage1").at("quaternions");
  ASSERT_EQ(qa.size(), qb.size());
  for (std::size_t s = 0; s < qa.size(); ++s)
    for (int k = 0; k < 4; ++k)
      EXPECT_NEAR(qa[s]["q"][k].get<double>(), qb[s]["q"][k].get<double>(), 1e-12);
  // After a get-ready countdown, too: the replay starts with the trial's first frame.
  const int copy =
      start(b, {{"movement", "P4"}, {"seconds", 0.5}, {"get_ready_s", 0.3}}).at("trial_id");
  ASSERT_EQ(finished(copy).at("status"), "review");
  EXPECT_EQ(samples(copy).at("quaternions"), samples(original).at("quaternions"));
}

}  // namespace
}  // namespace handlab::server
