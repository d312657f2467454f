// Acquisition through the REST API, as the browser and scripts drive it: trackers, boresight
// capture, the trial state machine, the run of a session's plan, and pipelines on its completion.
#include <gtest/gtest.h>
#include <handlab/api/export.h>

#include <ctime>
#include <map>
#include <sstream>
#include <thread>

#include "lab_fixture.h"

namespace handlab::server {
namespace {

TEST_F(Lab, TrialsNeedBothBoresightStagesThenRecordRepeatAndTakeVerdicts) {
  const std::string s = new_session("P01");
  EXPECT_EQ(post(s + "/trials", R"({"movement": "P1"})", "experimenter")->status, 409);
  EXPECT_FALSE(body(get(s + "/plan")).at("boresight_ready").get<bool>());
  capture_boresight(s);
  const json plan = body(get(s + "/plan"));
  EXPECT_TRUE(plan.at("boresight_ready").get<bool>());
  EXPECT_EQ(plan.at("to_do"), 108);
  EXPECT_EQ(plan.at("next").at("movement"), "P1");
  // Its authored target (a flat hand) and where it comes from (issue 15 item 1).
  EXPECT_EQ(plan.at("next").at("target_deg").at("I_PIP_flexion"), 0.0);
  EXPECT_TRUE(plan.at("next").at("target_note").get<std::string>().starts_with("Approximate"));

  const int trial = start(s, {{"movement", "P1"}, {"seconds", 0.3}}).at("trial_id");
  const json done = finished(trial);
  EXPECT_EQ(done.at("status"), "review");  // recorded; waits for a verdict (issue 15 item 3)
  EXPECT_EQ(done.at("frame_count"), 30);   // 0.3 s at the protocol's 100 Hz
  EXPECT_EQ(done.at("dropped_frames"), 0);
  EXPECT_EQ(done.at("station_counts"), json(std::vector<int>(16, 30)));
  EXPECT_NE(done.at("acquisition").get<std::string>().find("simulated"), std::string::npos);
  EXPECT_FALSE(done.at("clock_offset_s").is_null());
  EXPECT_EQ(samples(trial).at("frames"), 30);
  const json in_review = body(get(s + "/plan"));
  EXPECT_EQ(in_review.at("review"), 1);
  EXPECT_EQ(in_review.at("done"), 0);
  EXPECT_EQ(in_review.at("trials").at(0).at("status"), "review");
  EXPECT_EQ(in_review.at("next").at("repetition"), 2);  // review is not to do
  // Not yet accepted: not exported, nor analysed.
  EXPECT_EQ(
      get("/api/v1/exports?format=long&session=" + s.substr(s.rfind('/') + 1))->body.find("P1,"),
      std::string::npos);
  ASSERT_EQ(accept(trial), "done");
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
  const auto repeat = record(s, "repeat");
  ASSERT_EQ(repeat->status, 202) << repeat->body;
  // One trial at a time: another while its 5 s record is refused (a 0.3 s one may end first on
  // a loaded machine).
  EXPECT_EQ(post(s + "/trials", R"({"movement": "P2"})", "experimenter")->status, 409);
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

// Issue 15 item 3: a trial counts down its get-ready time (the protocol's, 3 s unless it says)
// before its first frame; it keeps a note; a protocol may accept its trials at once.
TEST_F(Lab, ATrialCountsDownItsGetReadyTimeKeepsANoteAndMayBeAcceptedAtOnce) {
  const std::string s = new_session("P01");
  capture_boresight(s);
  const std::int64_t asked_ms = api::unix_time_ms();
  const auto r = post(s + "/trials", R"({"movement": "P1", "seconds": 0.3, "get_ready_s": 0.5})",
                      "experimenter");
  ASSERT_EQ(r->status, 202) << r->body;
  const int trial = body(r).at("trial_id");
  // The trial exists at once, recording; its first frame is due after the countdown.
  const json counting = body(get(s + "/recorder"));
  EXPECT_TRUE(counting.at("recording").get<bool>());
  EXPECT_GE(counting.at("started_at_ms").get<std::int64_t>(), asked_ms + 500);
  const json t = finished(trial);
  EXPECT_EQ(t.at("status"), "review");
  EXPECT_EQ(t.at("frame_count"), 30);  // the countdown's frames are not the trial's
  EXPECT_GE(api::unix_time_ms() - asked_ms, 800);

  // A note, alone or with a verdict; too long says where.
  const std::string url = "/api/v1/trials/" + std::to_string(trial);
  const auto noted =
      client->Patch(url, auth("experimenter"), R"({"note": "late start"})", "application/json");
  ASSERT_EQ(noted->status, 200) << noted->body;
  EXPECT_EQ(body(noted).at("note"), "late start");
  EXPECT_EQ(body(noted).at("status"), "review");
  EXPECT_EQ(body(get(s + "/plan")).at("trials").at(0).at("attempts").at(0).at("note"),
            "late start");
  const auto both = client->Patch(url, auth("experimenter"),
                                  R"({"status": "done", "note": "fine"})", "application/json");
  ASSERT_EQ(both->status, 200) << both->body;
  EXPECT_EQ(body(both).at("status"), "done");
  EXPECT_EQ(body(both).at("note"), "fine");
  const auto long_note = client->Patch(
      url, auth("experimenter"), json{{"note", std::string(2001, 'x')}}.dump(), "application/json");
  EXPECT_EQ(long_note->status, 422);
  EXPECT_EQ(body(long_note).at("pointer"), "/note");
  EXPECT_EQ(client->Patch(url, auth("experimenter"), "{}", "application/json")->status, 422);
  const auto review_is_not_a_verdict =
      client->Patch(url, auth("experimenter"), R"({"status": "review"})", "application/json");
  EXPECT_EQ(review_is_not_a_verdict->status, 422);
  EXPECT_EQ(body(get(url)).at("note"), "fine");

  // A bad body says where; nothing is recorded.
  const auto too_long = post(s + "/trials/next", R"({"get_ready_s": 61})", "experimenter");
  EXPECT_EQ(too_long->status, 422);
  EXPECT_EQ(body(too_long).at("pointer"), "/get_ready_s");
  EXPECT_EQ(post(s + "/trials/next", R"({"get_ready_s": )", "experimenter")->status, 400);
  EXPECT_EQ(post(s + "/trials/repeat", R"({"seconds": 1})", "experimenter")->status, 422);
  EXPECT_FALSE(body(get(s + "/recorder")).at("recording").get<bool>());
  // A body may be left out; the protocol's countdown is then 3 s.
  const auto next = client->Post(s + "/trials/next", auth("experimenter"), "", "");
  ASSERT_EQ(next->status, 202) << next->body;
  EXPECT_GE(body(get(s + "/recorder")).at("started_at_ms").get<std::int64_t>(),
            api::unix_time_ms() + 2000);
  ASSERT_EQ(post(s + "/trials/abort", "", "experimenter")->status, 200);  // in its countdown
  const json aborted =
      body(get("/api/v1/trials/" + std::to_string(body(next).at("trial_id").get<int>())));
  EXPECT_EQ(aborted.at("status"), "rejected");
  EXPECT_EQ(aborted.at("frame_count"), 0);

  // auto_accept: recorded is accepted.
  const json protocol{{"name", "quick"},
                      {"rate_hz", 100},
                      {"trials_per_movement", 1},
                      {"trial_duration_s", 0.2},
                      {"get_ready_s", 0},
                      {"auto_accept", true},
                      {"movements", {{{"id", "P1"}, {"name", "flat hand"}, {"kind", "posture"}}}}};
  const std::string quick = new_session("P02", "", protocol);
  capture_boresight(quick);
  const auto at_once = client->Post(quick + "/trials/next", auth("experimenter"), "", "");
  ASSERT_EQ(at_once->status, 202) << at_once->body;
  EXPECT_EQ(finished(body(at_once).at("trial_id")).at("status"), "done");
  EXPECT_EQ(body(get(quick + "/plan")).at("done"), 1);
}

// Issue 15 item 8: a recorded trial's joint angles run on its own time, from 0 s at its first
// frame, not on the tracker's clock (which has run since the tracker connected).
TEST_F(Lab, JointAnglesOfRecordedTrialsStartAtZeroSeconds) {
  const std::string s = new_session("P01");
  capture_boresight(s);
  for (const char* movement : {"P1", "P2"}) {
    const int trial = start(s, {{"movement", movement}, {"seconds", 0.3}}).at("trial_id");
    ASSERT_EQ(finished(trial).at("status"), "review");
    ASSERT_EQ(accept(trial), "done");
  }
  const auto r = post("/api/v1/jobs",
                      json{{"type", "joint-angles"},
                           {"sessions", {std::stoi(s.substr(s.rfind('/') + 1))}},
                           {"params", {{"include_series", true}}}}
                          .dump(),
                      "analyst");
  ASSERT_EQ(r->status, 202) << r->body;
  const std::string job = "/api/v1/jobs/" + std::to_string(body(r).at("id").get<int>());
  json j;
  for (int i = 0; i < 1000 && (j = body(get(job))).at("status") != "succeeded"; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_EQ(j.at("status"), "succeeded") << j.dump();
  const json& trials = j.at("result").at("trials");
  ASSERT_EQ(trials.size(), 2u);
  for (const json& t : trials) {
    EXPECT_EQ(t.at("t").front(), 0.0) << t.at("movement");
    EXPECT_NEAR(t.at("t").back().get<double>(), 0.29, 0.011) << t.at("movement");
  }
  const json figure = body(get(job + "/figures/timeseries_index.json"));
  EXPECT_EQ(figure.at("series").front().at("x").front(), 0.0) << figure.dump().substr(0, 300);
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

// Issue 16 item 5: an operator's marks in a trial, with host and trial time, as BIDS events;
// the BIDS tree names the tracking system that recorded, and each session's scans.
TEST_F(Lab, AnOperatorsMarksKeepHostAndTrialTimeAndBecomeBidsEvents) {
  const std::string s = new_session("P01");
  capture_boresight(s);
  const int trial = start(s, {{"movement", "O1"}, {"seconds", 1.5}}).at("trial_id");
  const std::string events = "/api/v1/trials/" + std::to_string(trial) + "/events";
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const std::int64_t before = api::unix_time_ms();
  const auto mark = post(events, R"({"label": "thumb slipped"})", "experimenter");
  ASSERT_EQ(mark->status, 201) << mark->body;
  const json m = body(mark);
  const auto started = body(get(s + "/recorder")).at("started_at_ms").get<std::int64_t>();
  const auto host = m.at("host_time_ms").get<std::int64_t>();
  EXPECT_GE(host, before);
  EXPECT_LE(host, api::unix_time_ms());
  EXPECT_DOUBLE_EQ(m.at("trial_time_s").get<double>(), static_cast<double>(host - started) / 1000);
  EXPECT_GT(m.at("trial_time_s").get<double>(), 0.25);
  EXPECT_EQ(post(events, R"({"label": "x"})", "viewer")->status, 403);
  EXPECT_EQ(post(events, R"({"note": "x"})", "experimenter")->status, 422);

  const json t = finished(trial);
  ASSERT_EQ(t.at("status"), "review");
  EXPECT_TRUE(t.at("tracking_system").get<std::string>().starts_with("HandLab simulated tracker"))
      << t;
  // After the trial, a mark says when in it, within its length.
  EXPECT_EQ(post(events, R"({"label": "late"})", "experimenter")->status, 409);
  EXPECT_EQ(post(events, R"({"label": "re-grasp", "trial_time_s": 0.1})", "experimenter")->status,
            201);
  const auto beyond = post(events, R"({"label": "x", "trial_time_s": 99})", "experimenter");
  EXPECT_EQ(beyond->status, 422);
  EXPECT_EQ(body(beyond).at("pointer"), "/trial_time_s");
  const json listed = body(get(events, "viewer")).at("items");
  ASSERT_EQ(listed.size(), 2u);
  EXPECT_EQ(listed[0].at("label"), "re-grasp");  // by trial time
  EXPECT_EQ(listed[1], m);
  EXPECT_EQ(accept(trial), "done");

  storage::Database db = storage::Database::open(db_path);
  std::map<std::string, std::string> files;
  api::export_bids(db, {}, [&](const std::string& path, const std::string& content) {
    files[path] = content;
    return true;
  });
  const auto file = [&](const std::string& suffix) {
    for (const auto& [path, content] : files)
      if (path.ends_with(suffix)) return content;
    ADD_FAILURE() << "no file " << suffix;
    return std::string();
  };
  // events.tsv: a row a mark, by onset; host_time the mark's, in UTC.
  std::istringstream rows(file("_events.tsv"));
  std::string line;
  std::getline(rows, line);
  EXPECT_EQ(line, "onset\tduration\ttrial_type\thost_time");
  for (const json& e : listed) {
    ASSERT_TRUE(std::getline(rows, line));
    std::istringstream fields(line);
    std::string onset, duration, type, when;
    std::getline(fields, onset, '\t');
    std::getline(fields, duration, '\t');
    std::getline(fields, type, '\t');
    std::getline(fields, when, '\t');
    EXPECT_EQ(std::stod(onset), e.at("trial_time_s").get<double>());
    EXPECT_EQ(duration, "0");
    EXPECT_EQ(type, e.at("label"));
    std::tm tm{};
    ASSERT_NE(strptime(when.c_str(), "%Y-%m-%dT%H:%M:%S", &tm), nullptr) << when;
    const auto ms = static_cast<std::int64_t>(timegm(&tm)) * 1000 + std::stoi(when.substr(20, 3));
    EXPECT_EQ(ms, e.at("host_time_ms").get<std::int64_t>()) << when;
  }
  EXPECT_TRUE(json::parse(file("_events.json")).contains("host_time"));
  const json motion = json::parse(file("_motion.json"));
  EXPECT_EQ(motion.at("TrackingSystemName"), t.at("tracking_system"));
  EXPECT_FALSE(motion.contains("Manufacturer"));  // a simulated hand is not a Polhemus
  const json frame = json::parse(file("_channels.json")).at("reference_frame");
  EXPECT_EQ(frame.at("Levels").at("source").at("SpatialAxes"), "FLU");
  std::string motion_tsv;
  for (const auto& [path, content] : files)
    if (path.ends_with("_motion.tsv")) motion_tsv = path.substr(path.rfind('/') + 1);
  EXPECT_EQ(file("_scans.tsv"), "filename\tacq_time\nmotion/" + motion_tsv + "\t" +
                                    t.at("started_at").get<std::string>() + "\n");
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
  // Only the session's own tracker connects for it.
  const auto other = post("/api/v1/trackers/simulated/connect", json{{"session", id}}.dump());
  EXPECT_EQ(other->status, 409);
  EXPECT_NE(other->body.find("records from tracker 'rig'"), std::string::npos) << other->body;
  const std::string plain = new_session("P02");  // names none: the simulated tracker's
  const auto simulated =
      post("/api/v1/trackers/simulated/connect",
           json{{"session", std::stoi(plain.substr(plain.rfind('/') + 1))}}.dump());
  EXPECT_EQ(simulated->status, 200) << simulated->body;
  EXPECT_EQ(post("/api/v1/trackers/simulated/disconnect", "", "experimenter")->status, 200);
  const auto none = post("/api/v1/trackers/rig/connect", json{{"session", 9999}}.dump());
  EXPECT_EQ(none->status, 422) << none->body;
  EXPECT_NE(none->body.find("/session"), std::string::npos) << none->body;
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
    auto r = record(s);
    if (r->status == 409) break;
    ASSERT_EQ(r->status, 202) << r->body;
    const json t = finished(body(r).at("trial_id"));
    ASSERT_EQ(t.at("status"), "review") << t.dump();
    ASSERT_EQ(t.at("frame_count"), 500);
    ++recorded;
    if (recorded % 40 == 0) {  // a trial not performed in time is repeated
      r = record(s, "repeat");
      ASSERT_EQ(r->status, 202) << r->body;
      ASSERT_EQ(finished(body(r).at("trial_id")).at("status"), "review");
      ++recorded;
    }
    ASSERT_EQ(accept(body(r).at("trial_id")), "done");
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
  const std::string s = new_session("P07", "", protocol);
  const int session = std::stoi(s.substr(s.rfind('/') + 1));
  capture_boresight(s);
  // A movement without target angles shows none, never an invented one.
  EXPECT_TRUE(body(get(s + "/plan")).at("next").at("target_deg").is_null());
  const auto runs = [&] { return body(get("/api/v1/pipeline-runs")).at("items"); };

  const int first = start(s, {{"movement", "P1"}}).at("trial_id");
  ASSERT_EQ(finished(first).at("status"), "review");
  ASSERT_EQ(accept(first), "done");
  EXPECT_TRUE(runs().empty());  // one planned trial is still to do
  const int second = body(record(s)).at("trial_id");
  ASSERT_EQ(finished(second).at("status"), "review");
  EXPECT_TRUE(runs().empty());  // recorded, not yet accepted
  ASSERT_EQ(accept(second), "done");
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
  const auto again = record(s, "repeat");
  ASSERT_EQ(again->status, 202) << again->body;
  ASSERT_EQ(finished(body(again).at("trial_id")).at("status"), "review");
  ASSERT_EQ(accept(body(again).at("trial_id")), "done");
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

// A run records the plan's trials one after another, each after the rest and its get-ready
// countdown, and waits in review for the experimenter's verdict: accepted, it goes on; rejected,
// the trial is recorded again (issue 15 item 3).
TEST_F(Lab, ARunRecordsThePlanByItselfWaitsForVerdictsAndPausesResumesAndAborts) {
  ASSERT_EQ(put("/api/v1/trackers/fast", {{"kind", "simulated"}, {"speed", 250}})->status, 200);
  const json protocol{{"name", "four"},
                      {"rate_hz", 100},
                      {"trials_per_movement", 2},
                      {"trial_duration_s", 0.2},
                      {"get_ready_s", 0.3},
                      {"movements",
                       {{{"id", "P1"}, {"name", "flat hand"}, {"kind", "posture"}},
                        {{"id", "G1"}, {"name", "power grasp"}, {"kind", "grasp"}}}}};
  const std::string s = new_session("P01", "fast", protocol);
  EXPECT_EQ(post(s + "/run", "{}", "experimenter")->status, 409);  // no boresight yet
  capture_boresight(s);
  EXPECT_EQ(body(get(s + "/run")).at("state"), "none");
  EXPECT_EQ(post(s + "/run/pause", "", "experimenter")->status, 409);  // nothing running
  const auto t0 = std::chrono::steady_clock::now();
  const auto started = post(s + "/run", R"({"rest_s": 0.2})", "experimenter");
  ASSERT_EQ(started->status, 202) << started->body;
  EXPECT_EQ(body(started).at("total"), 4);
  EXPECT_EQ(post(s + "/run", "{}", "experimenter")->status, 409);
  // The run's state once it is `state` at plan item `index` (-1: any) with a trial other than
  // `not_trial`.
  const auto wait_for = [&](const std::string& state, int index = -1, int not_trial = 0) {
    json r;
    for (int i = 0; i < 2000; ++i) {
      r = body(get(s + "/run"));
      if (r.at("state") == state && (index < 0 || r.at("index") == index) &&
          r.at("last_trial_id") != not_trial)
        break;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return r;
  };
  // The first trial: its get-ready countdown, then 0.2 s recorded, then it waits for a verdict.
  json review = wait_for("review");
  ASSERT_EQ(review.at("state"), "review") << review.dump();
  EXPECT_GE(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(300));
  const int first = review.at("last_trial_id");
  EXPECT_EQ(body(get("/api/v1/trials/" + std::to_string(first))).at("status"), "review");
  const auto by_hand = record(s);  // the run records, not a second hand
  EXPECT_EQ(by_hand->status, 409) << by_hand->body;
  EXPECT_NE(body(by_hand).at("detail").get<std::string>().find("running its plan"),
            std::string::npos);
  // It waits: longer than the rest and a countdown, nothing else is recorded.
  std::this_thread::sleep_for(std::chrono::milliseconds(700));
  EXPECT_FALSE(body(get(s + "/recorder")).at("recording").get<bool>());
  EXPECT_EQ(body(get(s + "/run")).at("last_trial_id"), first);
  // Rejected: recorded again as attempt 2.
  ASSERT_EQ(post("/api/v1/trials/" + std::to_string(first) + "/reject", "", "experimenter")->status,
            200);
  const json again = wait_for("review", 0, first);
  ASSERT_NE(again.at("last_trial_id"), first) << again.dump();
  EXPECT_EQ(body(get("/api/v1/trials/" + again.at("last_trial_id").dump())).at("attempt"), 2);
  EXPECT_EQ(again.at("index"), 0);
  // Accepted: on to the next; paused meanwhile, it waits after that trial.
  ASSERT_EQ(accept(again.at("last_trial_id")), "done");
  review = wait_for("review", 1);
  ASSERT_EQ(review.at("index"), 1) << review.dump();
  ASSERT_EQ(post(s + "/run/pause", "", "experimenter")->status, 200);
  ASSERT_EQ(accept(review.at("last_trial_id")), "done");
  const json paused = wait_for("paused");
  ASSERT_EQ(paused.at("state"), "paused");
  EXPECT_EQ(paused.at("index"), 2);
  EXPECT_FALSE(body(get(s + "/recorder")).at("recording").get<bool>());
  ASSERT_EQ(post(s + "/run/resume", "", "experimenter")->status, 200);
  for (int k = 2; k < 4; ++k) {
    review = wait_for("review", k);
    ASSERT_EQ(review.at("index"), k) << review.dump();
    ASSERT_EQ(accept(review.at("last_trial_id")), "done");
  }
  const json finished = wait_for("finished");
  ASSERT_EQ(finished.at("state"), "finished") << finished.dump();
  EXPECT_EQ(finished.at("index"), 4);
  const json plan = body(get(s + "/plan"));
  EXPECT_EQ(plan.at("done"), 4);
  EXPECT_EQ(plan.at("repeats"), 1);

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
  bool audited = false;  // the rejection is in the audit trail, as a verdict by hand is
  const json audit = body(get("/api/v1/audit?limit=1000"));
  for (const auto& a : audit.at("items"))
    audited |= a.at("entity") == "trial" && a.at("entity_id") == aborted.at("last_trial_id") &&
               a.at("detail").get<std::string>().ends_with("-> rejected (run aborted)");
  EXPECT_TRUE(audited) << audit.dump();
}

}  // namespace
}  // namespace handlab::server
