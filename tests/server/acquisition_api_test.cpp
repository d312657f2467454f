// Acquisition through the REST API, as the browser and scripts drive it: trackers, boresight
// capture, the trial state machine, the live stream, the network source, replay, and the real
// Liberty driver against the emulator's pseudo-terminal.
#include <gtest/gtest.h>
#include <handlab/analysis/simulator.h>
#include <handlab/api/import.h>
#include <handlab/api/io/gzip.h>
#include <handlab/server/acquisition/simulated_tracker.h>

#include <atomic>
#include <functional>
#include <sstream>
#include <thread>

#include "child_process.h"
#include "rest_fixture.h"

namespace handlab::server {
namespace {

class Lab : public Rest {
 protected:
  void configure(HttpConfig& c) override { c.threads = 8; }

  httplib::Result put(const std::string& path, const json& body) {
    return client->Put(path, auth("admin"), body.dump(), "application/json");
  }
  // A new participant's session recording from `tracker` ("" for the built-in simulator).
  std::string new_session(const std::string& code, const std::string& tracker = "") {
    const json p = create_participant(code);
    json s{{"participant_id", p.at("id")}};
    if (!tracker.empty()) s["tracker"] = tracker;
    const auto r = post("/api/v1/sessions", s.dump());
    EXPECT_EQ(r->status, 201) << r->body;
    return "/api/v1/sessions/" + std::to_string(body(r).at("id").get<int>());
  }
  // Both stages; a hand that moved is asked to hold still and captured again, as an operator
  // would (the emulator's hand moves to its posture in its first second).
  void capture_boresight(const std::string& session) {
    for (int stage : {1, 2}) {
      const auto capture = [&] {
        return post(session + "/boresights/capture", json{{"stage", stage}}.dump(), "experimenter");
      };
      auto r = capture();
      for (int attempt = 1;
           attempt < 5 && r->status == 409 && r->body.find("hold still") != std::string::npos;
           ++attempt)
        r = capture();
      ASSERT_EQ(r->status, 201) << r->body;
    }
  }
  static json identity_quaternions() {
    json q = json::array();
    for (int i = 0; i < 16; ++i) q.push_back({1, 0, 0, 0});
    return q;
  }
  // A new participant's session recording from the network tracker "glove", its boresight
  // stages posted as identity rotations.
  std::string glove_session(const std::string& code) {
    EXPECT_EQ(put("/api/v1/trackers/glove", {{"kind", "network"}})->status, 200);
    const std::string s = new_session(code, "glove");
    for (int stage : {1, 2})
      EXPECT_EQ(post(s + "/boresights",
                     json{{"stage", stage}, {"quaternions", identity_quaternions()}}.dump(),
                     "experimenter")
                    ->status,
                201);
    return s;
  }
  // A boresighted session recording from a Liberty on `device` (the emulator's pty).
  std::string liberty_session(const std::string& device) {
    const auto r = put("/api/v1/trackers/liberty",
                       {{"kind", "liberty"}, {"device", device}, {"drain_ms", 100}});
    EXPECT_EQ(r->status, 200) << r->body;
    const std::string s = new_session("P01", "liberty");
    capture_boresight(s);
    return s;
  }
  json start(const std::string& session, const json& request) {
    const auto r = post(session + "/trials", request.dump(), "experimenter");
    EXPECT_EQ(r->status, 202) << r->body;
    return body(r);
  }
  // The trial once it is no longer recording.
  json finished(int trial) {
    json t;
    for (int i = 0; i < 1000; ++i) {
      t = body(get("/api/v1/trials/" + std::to_string(trial)));
      if (t.at("status") != "recording") break;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return t;
  }
  json samples(int trial) {
    return body(get("/api/v1/trials/" + std::to_string(trial) + "/samples"));
  }
};

TEST_F(Lab, TrialsNeedBothBoresightStagesThenRecordRepeatAndTakeVerdicts) {
  const std::string s = new_session("P01");
  EXPECT_EQ(post(s + "/trials", R"({"movement": "P1"})", "experimenter")->status, 409);
  EXPECT_FALSE(body(get(s + "/plan")).at("boresight_ready").get<bool>());
  capture_boresight(s);
  const json plan = body(get(s + "/plan"));
  EXPECT_TRUE(plan.at("boresight_ready").get<bool>());
  EXPECT_EQ(plan.at("to_do"), 108);
  EXPECT_EQ(plan.at("next").at("movement"), "P1");

  const int trial = start(s, {{"movement", "P1"}, {"seconds", 0.3}}).at("trial_id");
  EXPECT_EQ(post(s + "/trials", R"({"movement": "P2"})", "experimenter")->status, 409);
  const json done = finished(trial);
  EXPECT_EQ(done.at("status"), "done");
  EXPECT_EQ(done.at("frame_count"), 30);  // 0.3 s at the protocol's 100 Hz
  EXPECT_EQ(done.at("dropped_frames"), 0);
  EXPECT_EQ(done.at("station_counts"), json(std::vector<int>(16, 30)));
  EXPECT_NE(done.at("acquisition").get<std::string>().find("simulated"), std::string::npos);
  EXPECT_FALSE(done.at("clock_offset_s").is_null());
  EXPECT_EQ(samples(trial).at("frames"), 30);
  // Exported, its t counts from the trial's start (SPEC §8), not on the tracker's clock.
  const auto csv = get("/api/v1/exports?format=long&session=" + s.substr(s.rfind('/') + 1));
  ASSERT_EQ(csv->status, 200) << csv->body;
  std::istringstream rows(csv->body);
  std::string header, first, last;
  std::getline(rows, header);
  std::getline(rows, first);
  for (std::string row; std::getline(rows, row);) last = row;
  const auto t_of = [](const std::string& row) {  // participant,movement,trial,frame,t,…
    std::size_t at = 0;
    for (int comma = 0; comma < 4; ++comma) at = row.find(',', at) + 1;
    return std::stod(row.substr(at, row.find(',', at) - at));
  };
  EXPECT_EQ(t_of(first), 0.0) << first;
  EXPECT_NEAR(t_of(last), 0.29, 1e-6) << last;  // frame 29 at 100 Hz

  // Repeat: the last trial is rejected and recorded again as a new attempt.
  const auto repeat = post(s + "/trials/repeat", "", "experimenter");
  ASSERT_EQ(repeat->status, 202) << repeat->body;
  const json again = finished(body(repeat).at("trial_id"));
  EXPECT_EQ(again.at("attempt"), 2);
  EXPECT_EQ(again.at("frame_count"), 500);  // the protocol's 5 s
  EXPECT_EQ(body(get("/api/v1/trials/" + std::to_string(trial))).at("status"), "rejected");

  // Verdicts are idempotent; wrong states are 409.
  const std::string url = "/api/v1/trials/" + std::to_string(trial);
  EXPECT_EQ(post(url + "/accept", "", "experimenter")->status, 200);
  EXPECT_EQ(post(url + "/accept", "", "experimenter")->status, 200);
  EXPECT_EQ(body(get(url)).at("status"), "done");
  EXPECT_EQ(post(url + "/reject", "", "viewer")->status, 403);
  const json after = body(get(s + "/plan"));
  EXPECT_EQ(after.at("done"), 1);
  EXPECT_EQ(after.at("repeats"), 1);
  EXPECT_EQ(after.at("next").at("movement"), "P1");
  EXPECT_EQ(after.at("next").at("repetition"), 2);
}

TEST_F(Lab, StopKeepsAnInterruptedTrialAndAbortRejectsIt) {
  const std::string s = new_session("P01");
  capture_boresight(s);
  EXPECT_EQ(post(s + "/trials/stop", "", "experimenter")->status, 409);  // idle
  EXPECT_EQ(post(s + "/trials/abort", "", "experimenter")->status, 409);
  EXPECT_EQ(post(s + "/trials", R"({"movement": "Z9"})")->status, 422);
  const auto outside = post(s + "/trials", R"({"movement": "O1", "repetition": 77})");
  EXPECT_EQ(outside->status, 422);  // the protocol has 3
  EXPECT_EQ(body(outside).at("pointer"), "/repetition");
  const std::int64_t before_ms = api::unix_time_ms();
  const int first = start(s, {{"movement", "O1"}}).at("trial_id");
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  // What a cue screen opened now needs to count down the rest: what, since when, on whose clock.
  const json recorder = body(get(s + "/recorder"));
  EXPECT_TRUE(recorder.at("recording").get<bool>());
  EXPECT_EQ(recorder.at("trial_id"), first);
  EXPECT_EQ(recorder.at("movement"), "O1");
  EXPECT_EQ(recorder.at("seconds"), 5.0);  // the protocol's
  const json plan = body(get(s + "/plan"));
  EXPECT_EQ(plan.at("recorder"), recorder);
  const auto started_ms = recorder.at("started_at_ms").get<std::int64_t>();
  EXPECT_LE(before_ms, started_ms);
  EXPECT_LE(started_ms + 200, plan.at("server_time_ms").get<std::int64_t>());
  EXPECT_LE(plan.at("server_time_ms").get<std::int64_t>(), api::unix_time_ms());
  EXPECT_EQ(client->Delete(s + "?force=true", auth("admin"))->status, 409);  // recording
  EXPECT_EQ(post(s + "/boresights/capture", R"({"stage": 1})", "experimenter")->status, 409);
  const auto stopped = post(s + "/trials/stop", "", "experimenter");
  ASSERT_EQ(stopped->status, 200) << stopped->body;
  EXPECT_EQ(body(stopped).at("status"), "interrupted");
  EXPECT_GT(body(stopped).at("frame_count").get<int>(), 0);
  EXPECT_LT(body(stopped).at("frame_count").get<int>(), 500);
  // The ended recording is joined and let go; what it was is still said.
  const json ended = body(get(s + "/recorder"));
  EXPECT_FALSE(ended.at("recording").get<bool>());
  EXPECT_EQ(ended.at("trial_id"), first);
  EXPECT_EQ(ended.at("movement"), "O1");
  EXPECT_EQ(ended.at("started_at_ms"), started_ms);
  EXPECT_EQ(post("/api/v1/trials/" + std::to_string(first) + "/accept", "", "experimenter")->status,
            409);  // an interrupted trial cannot be accepted

  const int second = start(s, {{"movement", "O1"}}).at("trial_id");
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const auto aborted = post(s + "/trials/abort", "", "experimenter");
  ASSERT_EQ(aborted->status, 200) << aborted->body;
  EXPECT_EQ(body(get("/api/v1/trials/" + std::to_string(second))).at("status"), "rejected");
}

TEST_F(Lab, ATrackerSlowerThanTheProtocolIsRefusedWithBothRates) {
  ASSERT_EQ(put("/api/v1/trackers/slow", {{"kind", "simulated"}, {"rate_hz", 50}})->status, 200);
  const std::string s = new_session("P01", "slow");
  const auto r = post(s + "/boresights/capture", R"({"stage": 1})", "experimenter");
  EXPECT_EQ(r->status, 409) << r->body;
  const std::string detail = body(r).at("detail");
  EXPECT_NE(detail.find("'slow' delivers 50 Hz"), std::string::npos) << detail;
  EXPECT_NE(detail.find("protocol's 100 Hz"), std::string::npos) << detail;
}

TEST_F(Lab, TrackersAreConfiguredByNameAndReportTheirDevicesErrors) {
  const json list = body(get("/api/v1/trackers", "viewer"));
  ASSERT_EQ(list.at("items").size(), 1u);
  EXPECT_EQ(list["items"][0].at("name"), "simulated");
  EXPECT_EQ(list["items"][0].at("state"), "idle");

  const auto bad = put("/api/v1/trackers/rig", {{"kind", "liberty"}, {"device", "COM3"}});
  EXPECT_EQ(bad->status, 422);
  EXPECT_EQ(put("/api/v1/trackers/rig", {{"kind", "kinect"}})->status, 422);
  EXPECT_EQ(
      client->Put("/api/v1/trackers/rig", auth("experimenter"), "{}", "application/json")->status,
      403);
  const auto ok =
      put("/api/v1/trackers/rig", {{"kind", "liberty"}, {"device", "/dev/nonexistent-liberty"}});
  ASSERT_EQ(ok->status, 200) << ok->body;

  const std::string s = new_session("P01", "rig");
  const int id = std::stoi(s.substr(s.rfind('/') + 1));
  const auto connect = post("/api/v1/trackers/rig/connect", json{{"session", id}}.dump());
  EXPECT_EQ(connect->status, 503);
  EXPECT_NE(connect->body.find("cannot open /dev/nonexistent-liberty"), std::string::npos)
      << connect->body;
  const json rig = body(get("/api/v1/trackers/rig"));
  EXPECT_NE(rig.at("error").get<std::string>().find("cannot open"), std::string::npos);
  EXPECT_EQ(post(s + "/boresights/capture", R"({"stage": 1})", "experimenter")->status, 503);
  EXPECT_EQ(post("/api/v1/trackers/rig/disconnect", "", "experimenter")->status, 200);
  EXPECT_EQ(body(get("/api/v1/trackers/rig")).at("state"), "idle");
  EXPECT_EQ(client->Delete("/api/v1/trackers/simulated", auth("admin"))->status, 409);
  EXPECT_EQ(client->Delete("/api/v1/trackers/rig", auth("admin"))->status, 204);
  EXPECT_EQ(get("/api/v1/trackers/rig")->status, 404);
}

// Issue 13 item 4: a device that is not a terminal under /dev on its real path is refused when
// configured, before anything is written to it.
TEST_F(Lab, ATrackerDeviceMustBeATerminalUnderDev) {
  const auto file = dir / "some-file";
  test::write_file(file, "");
  const auto r =
      put("/api/v1/trackers/rig", {{"kind", "liberty"}, {"device", "/dev/.." + file.string()}});
  EXPECT_EQ(r->status, 422) << r->body;
  EXPECT_NE(r->body.find("not a terminal"), std::string::npos) << r->body;
  EXPECT_NE(r->body.find("/device"), std::string::npos) << r->body;
  EXPECT_EQ(get("/api/v1/trackers/rig")->status, 404);
  EXPECT_EQ(put("/api/v1/trackers/rig", {{"kind", "liberty"}, {"device", "/dev/null"}})->status,
            422);
  EXPECT_TRUE(test::read_file(file).empty());
}

// The issue's "done when": a whole shenoy2022 session through the API (two-stage boresight,
// 108 trials, with repeats), its data queryable at once. The simulated tracker runs 250 times
// faster than real time, so 9 minutes of trials take a few seconds.
TEST_F(Lab, AWholeShenoy2022SessionThroughTheApi) {
  ASSERT_EQ(put("/api/v1/trackers/fast", {{"kind", "simulated"}, {"speed", 250}})->status, 200);
  const std::string s = new_session("P01", "fast");
  capture_boresight(s);
  int recorded = 0;
  for (;;) {
    const auto r = post(s + "/trials/next", "", "experimenter");
    if (r->status == 409) break;
    ASSERT_EQ(r->status, 202) << r->body;
    const json t = finished(body(r).at("trial_id"));
    ASSERT_EQ(t.at("status"), "done") << t.dump();
    ASSERT_EQ(t.at("frame_count"), 500);
    ++recorded;
    if (recorded % 40 == 0) {  // a trial not performed in time is repeated
      const auto again = post(s + "/trials/repeat", "", "experimenter");
      ASSERT_EQ(again->status, 202) << again->body;
      ASSERT_EQ(finished(body(again).at("trial_id")).at("status"), "done");
      ++recorded;
    }
  }
  EXPECT_EQ(recorded, 110);
  const json plan = body(get(s + "/plan"));
  EXPECT_EQ(plan.at("done"), 108);
  EXPECT_EQ(plan.at("to_do"), 0);
  EXPECT_EQ(plan.at("repeats"), 2);
  const json joints = body(get(s + "/joints", "analyst"));
  ASSERT_EQ(joints.at("trials").size(), 108u);
  EXPECT_TRUE(joints.at("boresight").get<bool>());
  EXPECT_EQ(joints["trials"][0].at("dof_deg").at("I_MCP_flexion").size(), 500u);
}

// Issue 5's automated runs: a stored pipeline that runs on "session-completed" is queued once,
// when the last planned trial is accepted, over the completed session.
TEST_F(Lab, AStoredPipelineRunsByItselfWhenTheSessionsPlanIsComplete) {
  const json pipeline{{"name", "angles"},
                      {"version", 1},
                      {"run_on", "session-completed"},
                      {"steps", {{{"id", "angles"}, {"job", "joint-angles"}}}}};
  const auto stored = post("/api/v1/pipelines", pipeline.dump(), "analyst");
  ASSERT_EQ(stored->status, 201) << stored->body;
  EXPECT_EQ(post("/api/v1/pipelines", pipeline.dump(), "analyst")->status, 200);  // same again
  json changed = pipeline;
  changed["steps"][0]["params"] = {{"filter_hz", 6}};
  EXPECT_EQ(post("/api/v1/pipelines", changed.dump(), "analyst")->status, 409);  // same version
  const json protocol{{"name", "short"},
                      {"rate_hz", 100},
                      {"trials_per_movement", 1},
                      {"trial_duration_s", 0.3},
                      {"movements",
                       {{{"id", "P1"}, {"name", "flat hand"}, {"kind", "posture"}},
                        {{"id", "G1"}, {"name", "power grasp"}, {"kind", "grasp"}}}}};
  const auto pr = post("/api/v1/protocols", protocol.dump(), "experimenter");
  ASSERT_EQ(pr->status, 201) << pr->body;
  const json p = create_participant("P07");
  const auto sr =
      post("/api/v1/sessions",
           json{{"participant_id", p.at("id")}, {"protocol_id", body(pr).at("id")}}.dump());
  ASSERT_EQ(sr->status, 201) << sr->body;
  const int session = body(sr).at("id");
  const std::string s = "/api/v1/sessions/" + std::to_string(session);
  capture_boresight(s);
  const auto runs = [&] { return body(get("/api/v1/pipeline-runs")).at("items"); };

  const int first = start(s, {{"movement", "P1"}}).at("trial_id");
  ASSERT_EQ(finished(first).at("status"), "done");
  EXPECT_TRUE(runs().empty());  // one planned trial is still to do
  const int second = body(post(s + "/trials/next", "", "experimenter")).at("trial_id");
  ASSERT_EQ(finished(second).at("status"), "done");
  json all;
  for (int i = 0; i < 300 && (all = runs()).empty(); ++i)  // queued by the recording thread
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_EQ(all.size(), 1u);
  EXPECT_EQ(all[0].at("trigger"), "session-completed");
  EXPECT_EQ(all[0].at("completed_session"), session);
  EXPECT_EQ(all[0].at("sessions"), json{session});
  EXPECT_EQ(all[0].at("pipeline_id"), body(stored).at("id"));
  const int job = all[0].at("jobs")[0].at("job_id");
  json j;
  for (int i = 0; i < 1000; ++i) {
    j = body(get("/api/v1/jobs/" + std::to_string(job)));
    if (j.at("status") != "queued" && j.at("status") != "running") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(j.at("status"), "succeeded") << j.dump();
  EXPECT_EQ(j.at("result").at("trials").size(), 2u);

  // Rejecting and accepting again completes the plan with the same trials: no second run.
  const std::string t = "/api/v1/trials/" + std::to_string(second);
  ASSERT_EQ(post(t + "/reject", "", "experimenter")->status, 200);
  ASSERT_EQ(post(t + "/accept", "", "experimenter")->status, 200);
  EXPECT_EQ(runs().size(), 1u);
  // A repeat after completion replaces a trial: the pipeline runs again on the new set.
  const auto again = post(s + "/trials/repeat", "", "experimenter");
  ASSERT_EQ(again->status, 202) << again->body;
  ASSERT_EQ(finished(body(again).at("trial_id")).at("status"), "done");
  for (int i = 0; i < 300 && (all = runs()).size() < 2; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[1].at("completed_session"), session);

  // A stored pipeline runs by hand by name; an unknown name says where.
  const auto by_name =
      post("/api/v1/pipeline-runs", json{{"pipeline", "angles"}, {"sessions", {session}}}.dump(),
           "analyst");
  ASSERT_EQ(by_name->status, 202) << by_name->body;
  EXPECT_EQ(body(by_name).at("trigger"), "manual");
  const auto unknown = post("/api/v1/pipeline-runs",
                            json{{"pipeline", "nope"}, {"sessions", {session}}}.dump(), "analyst");
  EXPECT_EQ(unknown->status, 422);
  EXPECT_EQ(body(unknown).at("pointer"), "/pipeline");
}

TEST_F(Lab, ARunRecordsThePlanByItselfAndPausesResumesAndAborts) {
  ASSERT_EQ(put("/api/v1/trackers/fast", {{"kind", "simulated"}, {"speed", 250}})->status, 200);
  const std::string s = new_session("P01", "fast");
  EXPECT_EQ(post(s + "/run", "{}", "experimenter")->status, 409);  // no boresight yet
  capture_boresight(s);
  EXPECT_EQ(body(get(s + "/run")).at("state"), "none");
  EXPECT_EQ(post(s + "/run/pause", "", "experimenter")->status, 409);  // nothing running
  const auto started = post(s + "/run", R"({"rest_s": 0})", "experimenter");
  ASSERT_EQ(started->status, 202) << started->body;
  EXPECT_EQ(body(started).at("total"), 108);
  EXPECT_EQ(post(s + "/run", "{}", "experimenter")->status, 409);
  const auto wait_for = [&](const std::string& state) {
    json r;
    for (int i = 0; i < 2000; ++i) {
      r = body(get(s + "/run"));
      if (r.at("state") == state) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return r;
  };
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  ASSERT_EQ(post(s + "/run/pause", "", "experimenter")->status, 200);
  const json paused = wait_for("paused");
  ASSERT_EQ(paused.at("state"), "paused");
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(body(get(s + "/run")).at("index"), paused.at("index"));  // nothing recorded meanwhile
  EXPECT_FALSE(body(get(s + "/recorder")).at("recording").get<bool>());
  ASSERT_EQ(post(s + "/run/resume", "", "experimenter")->status, 200);
  const json finished = wait_for("finished");
  ASSERT_EQ(finished.at("state"), "finished") << finished.dump();
  EXPECT_EQ(finished.at("index"), 108);
  const json plan = body(get(s + "/plan"));
  EXPECT_EQ(plan.at("done"), 108);
  EXPECT_EQ(plan.at("repeats"), 0);

  // Abort ends the trial being recorded (rejected) and the run.
  const std::string other = new_session("P02");
  capture_boresight(other);
  ASSERT_EQ(post(other + "/run", R"({"rest_s": 0})", "experimenter")->status, 202);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // into the first 5 s trial
  ASSERT_EQ(post(other + "/run/abort", "", "experimenter")->status, 200);
  json aborted;
  for (int i = 0; i < 400 && (aborted = body(get(other + "/run"))).at("state") != "aborted"; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(aborted.at("state"), "aborted");
  EXPECT_EQ(body(get("/api/v1/trials/" + std::to_string(aborted.at("last_trial_id").get<int>())))
                .at("status"),
            "rejected");
}

// Reads a live stream on a client thread until `enough` says so.
std::vector<std::pair<std::string, json>> read_live(
    int port, const std::string& path, const std::string& token,
    const std::function<bool(const std::vector<std::pair<std::string, json>>&)>& enough) {
  httplib::Client c("127.0.0.1", port);
  c.set_read_timeout(10);
  std::vector<std::pair<std::string, json>> events;
  std::string buffer;
  c.Get(path, {{"Authorization", "Bearer " + token}}, [&](const char* data, size_t n) {
    buffer.append(data, n);
    for (std::size_t end; (end = buffer.find("\n\n")) != std::string::npos;) {
      const std::string block = buffer.substr(0, end);
      buffer.erase(0, end + 2);
      if (block.rfind("event: ", 0) != 0) continue;  // a keep-alive comment
      const auto nl = block.find('\n');
      events.emplace_back(block.substr(7, nl - 7), json::parse(block.substr(nl + 7)));
    }
    return !enough(events);  // false: disconnect
  });
  return events;
}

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
        return ev.first == "trial" && ev.second.at("status") == "done";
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
  EXPECT_EQ(t.at("status"), "done");
  EXPECT_EQ(t.at("frame_count"), 50);
  EXPECT_EQ(t.at("dropped_frames"), 1);
  EXPECT_EQ(t.at("station_counts")[8], 45);  // station 9 missing in the first 5 frames
  const json stored = samples(trial);
  EXPECT_EQ(stored.at("frames"), 50);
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
    storage::Database db = storage::Database::open((dir / "h.sqlite").string());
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
  EXPECT_EQ(body(get(s + "/model")).at("job_id"), job);

  std::vector<std::pair<std::string, json>> events;
  std::thread reader([&] {
    events = read_live(server->port(), s + "/live", tokens["analyst"], [](const auto& e) {
      return std::any_of(e.begin(), e.end(), [](const auto& ev) {
        return ev.first == "trial" && ev.second.at("status") == "done";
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
  EXPECT_EQ(finished(trial).at("status"), "done");
  int predicted = 0;
  for (const auto& [name, data] : events) {
    if (name == "trial" && data.at("status") == "done") {
      EXPECT_TRUE(data.at("predicted").get<bool>());
    }
    if (name != "frame") continue;
    EXPECT_TRUE(data.at("dof_deg").is_null());  // 8 of 16 stations: nothing measured whole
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
  ASSERT_EQ(finished(original).at("status"), "done");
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
  const int copy = start(b, {{"movement", "P4"}, {"seconds", 0.5}}).at("trial_id");
  ASSERT_EQ(finished(copy).at("status"), "done");
  EXPECT_EQ(samples(copy).at("quaternions"), samples(original).at("quaternions"));
}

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
