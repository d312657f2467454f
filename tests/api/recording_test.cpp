// The recording use cases (recording.h) without a server: over an in-memory database (or
// PostgreSQL under with_postgres) and a fake Acquisition. What each must do comes from the REST
// contract (the routes' summaries) and SPEC §3 and §7: a trial needs both boresight stages, the
// plan is the protocol's movements × trials in order, a run records what is left to do.
#include <gtest/gtest.h>
#include <handlab/api/io/stream_frame.h>
#include <handlab/api/protocols.h>
#include <handlab/api/recording.h>
#include <handlab/storage/access.h>

#include "fake_acquisition.h"
#include "test_database.h"

namespace handlab::api {
namespace {

using nlohmann::json;
using storage::TrialStatus;

// A protocol of two movements: A (2 trials of 4 s), B (1 trial of 2 s), at 50 Hz, 1.5 s get ready.
const json kTwoMovements = json::parse(R"({
  "name": "two", "rate_hz": 50, "trials_per_movement": 2, "trial_duration_s": 4,
  "get_ready_s": 1.5,
  "movements": [{"id": "A", "name": "Ay", "kind": "posture"},
                {"id": "B", "name": "Be", "kind": "grasp", "trials": 1, "duration_s": 2}]})");

class Recording : public ::testing::Test {
 protected:
  storage::Database db = storage::Database::open(handlab::test::fresh_database());
  test::FakeAcquisition acq{db};
  Services services{db, &acq, nullptr, "tester"};
  storage::Id session = make_session("");

  storage::Id make_session(const std::string& tracker) {
    storage::Participant p;
    p.code = "P" + std::to_string(storage::list_participants(db, {0, 1000}).size() + 1);
    storage::Session s;
    s.participant_id = storage::insert_participant(db, p);
    s.protocol_id =
        store_protocol_version(db, parse_protocol(kTwoMovements, "test"), kTwoMovements);
    s.tracker = tracker;
    return storage::insert_session(db, s);
  }
  void boresight(int stage, storage::Id in = 0) {
    storage::Boresight b;
    b.session_id = in ? in : session;
    b.stage = stage;
    for (int s = 0; s < 16; ++s) b.quaternions[static_cast<std::size_t>(s) * 4] = 1;
    storage::insert_boresight(db, b);
  }
  TrialStatus status_of(storage::Id trial) { return storage::find_trial(db, trial)->status; }
  bool audited(const std::string& action) {
    for (const auto& a : storage::list_audit(db, {0, 1000}))
      if (a.action == action && a.actor == "tester") return true;
    return false;
  }
};

TEST_F(Recording, ThePlanIsTheProtocolsMovementsTimesTrialsInOrder) {
  const json plan = session_plan(services, session);
  ASSERT_EQ(plan.at("trials").size(), 3u);
  const std::pair<const char*, int> order[] = {{"A", 1}, {"A", 2}, {"B", 1}};
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(plan["trials"][i]["movement"], order[i].first);
    EXPECT_EQ(plan["trials"][i]["repetition"], order[i].second);
    EXPECT_EQ(plan["trials"][i]["status"], "to do");
  }
  EXPECT_EQ(plan["trials"][2]["seconds"], 2.0);
  EXPECT_EQ(plan["to_do"], 3);
  EXPECT_EQ(plan["next"]["movement"], "A");
  EXPECT_EQ(plan["tracker"], "simulated");  // a session that names none
  EXPECT_FALSE(plan["boresight_ready"].get<bool>());
  EXPECT_THROW(session_plan(services, session + 100), NotFound);
}

TEST_F(Recording, ATrialNeedsBothBoresightStages) {
  EXPECT_THROW(start_trial(services, session, "A", 1, 0, std::nullopt), Conflict);
  boresight(1);
  EXPECT_THROW(start_trial(services, session, "A", 1, 0, std::nullopt), Conflict);
  EXPECT_TRUE(acq.started.empty());
  boresight(2);
  const StartedTrial t = start_trial(services, session, "A", 2, 0, std::nullopt);
  ASSERT_EQ(acq.started.size(), 1u);
  const TrialRequest& r = acq.started[0];
  EXPECT_EQ(r.session, session);
  EXPECT_EQ(r.movement, "A");
  EXPECT_EQ(r.repetition, 2);
  EXPECT_EQ(r.seconds, 4.0);      // the protocol's trial_duration_s
  EXPECT_EQ(r.rate_hz, 50.0);     // its rate_hz
  EXPECT_EQ(r.get_ready_s, 1.5);  // its get_ready_s
  EXPECT_EQ(r.tracker, "simulated");
  EXPECT_FALSE(r.auto_accept);
  EXPECT_EQ(status_of(t.trial), TrialStatus::recording);
  EXPECT_TRUE(audited("record"));
  EXPECT_TRUE(session_plan(services, session)["boresight_ready"].get<bool>());
}

TEST_F(Recording, AMovementOrRepetitionNotInTheProtocolIsRefusedWithItsPointer) {
  boresight(1);
  boresight(2);
  const auto pointer = [&](const std::string& movement, int repetition) {
    try {
      start_trial(services, session, movement, repetition, 0, std::nullopt);
    } catch (const InputError& e) {
      return e.field();
    }
    return std::string("accepted");
  };
  EXPECT_EQ(pointer("C", 1), "/movement");
  EXPECT_EQ(pointer("B", 2), "/repetition");  // B has one trial
  EXPECT_EQ(pointer("A", 0), "/repetition");
  EXPECT_TRUE(acq.started.empty());
}

TEST_F(Recording, NextTakesTheFirstNeitherDoneNorInReviewAndRepeatRecordsTheLastAgain) {
  boresight(1);
  boresight(2);
  const StartedTrial first = start_next_trial(services, session, 0.25);
  EXPECT_EQ(first.movement, "A");
  EXPECT_EQ(first.repetition, 1);
  EXPECT_EQ(acq.started.back().get_ready_s, 0.25);
  acq.finish(TrialStatus::review);
  const StartedTrial second = start_next_trial(services, session, std::nullopt);
  EXPECT_EQ(second.repetition, 2);  // A 1 waits for review: not recorded again
  acq.finish(TrialStatus::review);

  const StartedTrial again = repeat_trial(services, session, std::nullopt);
  EXPECT_EQ(status_of(second.trial), TrialStatus::rejected);
  EXPECT_EQ(again.movement, "A");
  EXPECT_EQ(again.repetition, 2);
  EXPECT_EQ(storage::find_trial(db, again.trial)->attempt, 2);
  ASSERT_FALSE(acq.notices.empty());
  EXPECT_EQ(acq.notices.back().first, "trial");
  EXPECT_EQ(acq.notices.back().second["status"], "rejected");
  EXPECT_THROW(repeat_trial(services, session, std::nullopt), Conflict);  // it records
  acq.finish(TrialStatus::done);
  set_trial_verdict(services, first.trial, TrialStatus::done);
  start_next_trial(services, session, std::nullopt);
  acq.finish(TrialStatus::done);
  try {
    start_next_trial(services, session, std::nullopt);
    FAIL() << "every trial is done";
  } catch (const Conflict& e) {
    EXPECT_NE(std::string(e.what()).find("is done"), std::string::npos) << e.what();
  }
  EXPECT_EQ(session_plan(services, session)["done"], 3);
}

TEST_F(Recording, VerdictsAreIdempotentAndNotGivenWhileATrialRecords) {
  boresight(1);
  boresight(2);
  const storage::Id trial = start_trial(services, session, "B", 1, 0, std::nullopt).trial;
  EXPECT_THROW(set_trial_verdict(services, trial, TrialStatus::done), Conflict);
  EXPECT_THROW(set_trial_verdict(services, trial, TrialStatus::rejected), Conflict);
  EXPECT_EQ(set_trial_verdict(services, trial, std::nullopt, "a note while it records").note,
            "a note while it records");
  acq.finish(TrialStatus::review);
  acq.notices.clear();
  EXPECT_EQ(set_trial_verdict(services, trial, TrialStatus::done).status, TrialStatus::done);
  EXPECT_EQ(set_trial_verdict(services, trial, TrialStatus::done).status,
            TrialStatus::done);       // a second click
  EXPECT_EQ(acq.notices.size(), 1u);  // told once: the second changed nothing
  EXPECT_EQ(set_trial_verdict(services, trial, TrialStatus::rejected).status,
            TrialStatus::rejected);
  EXPECT_EQ(set_trial_verdict(services, trial, TrialStatus::done).status,
            TrialStatus::done);  // accepted again
  EXPECT_THROW(set_trial_verdict(services, trial + 100, TrialStatus::done), NotFound);
}

TEST_F(Recording, StopKeepsTheTrialInterruptedAndAbortRejectsIt) {
  boresight(1);
  boresight(2);
  start_trial(services, session, "A", 1, 0, std::nullopt);
  EXPECT_EQ(stop_trial(services, session).status, TrialStatus::interrupted);
  EXPECT_TRUE(audited("stop"));
  start_trial(services, session, "A", 1, 0, std::nullopt);
  const storage::Trial aborted = abort_trial(services, session);
  EXPECT_EQ(aborted.status, TrialStatus::rejected);
  EXPECT_EQ(aborted.attempt, 2);
}

TEST_F(Recording, NoTrialByHandWhileThePlanRunsAndARunRecordsWhatIsLeftToDo) {
  EXPECT_THROW(start_run(services, session, 3.0), Conflict);  // no boresight
  boresight(1);
  boresight(2);
  start_trial(services, session, "A", 1, 0, std::nullopt);
  acq.finish(TrialStatus::done);
  EXPECT_EQ(start_run(services, session, 3.0)["state"], "running");
  ASSERT_EQ(acq.run_plan.size(), 2u);
  EXPECT_EQ(acq.run_plan[0].movement, "A");
  EXPECT_EQ(acq.run_plan[0].repetition, 2);
  EXPECT_EQ(acq.run_plan[1].movement, "B");
  EXPECT_EQ(acq.run_plan[1].seconds, 2.0);
  for (const auto& start :
       {+[](const Services&s, storage::Id id) { start_trial(s, id, "B", 1, 0, std::nullopt); },
        +[](const Services&s, storage::Id id) { start_next_trial(s, id, std::nullopt); },
        +[](const Services&s, storage::Id id) { repeat_trial(s, id, std::nullopt); }}) {
    try {
      start(services, session);
      ADD_FAILURE() << "a trial by hand while the plan runs";
    } catch (const Conflict& e) {
      EXPECT_NE(std::string(e.what()).find("running its plan"), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(control_run(services, session, "pause")["state"], "paused");
  EXPECT_TRUE(audited("pause"));
  EXPECT_EQ(control_run(services, session, "abort")["state"], "none");
}

TEST_F(Recording, EventMarksAreAtATimeOfARecordedTrialOrNowInTheOneRecording) {
  boresight(1);
  boresight(2);
  const storage::Id trial = start_trial(services, session, "B", 1, 0, std::nullopt).trial;
  acq.started_at_ms = unix_time_ms() - 1500;  // its countdown ended 1.5 s ago
  const storage::TrialEvent now = mark_trial_event(services, trial, "go", std::nullopt);
  EXPECT_GE(now.trial_time_s, 1.5);
  EXPECT_LT(now.trial_time_s, 60.0);
  EXPECT_EQ(acq.notices.back().first, "event");
  EXPECT_EQ(acq.notices.back().second["label"], "go");
  acq.started_at_ms = unix_time_ms() + 60000;  // still counting down
  EXPECT_THROW(mark_trial_event(services, trial, "early", std::nullopt), Conflict);
  acq.finish(TrialStatus::review);
  EXPECT_THROW(mark_trial_event(services, trial, "late", std::nullopt), Conflict);  // not recording
  EXPECT_EQ(mark_trial_event(services, trial, "at", 0.5).trial_time_s, 0.5);
  EXPECT_EQ(list_trial_events(services, trial).size(), 2u);
  EXPECT_THROW(list_trial_events(services, trial + 100), NotFound);
}

TEST_F(Recording, WithoutAnAcquisitionRecordingIsUnavailableButThePlanIsRead) {
  const Services none{db, nullptr, nullptr, "tester"};
  EXPECT_TRUE(session_plan(none, session)["recorder"].is_null());
  boresight(1);
  boresight(2);
  EXPECT_THROW(start_trial(none, session, "A", 1, 0, std::nullopt), Unavailable);
  EXPECT_THROW(stop_trial(none, session), Unavailable);
  EXPECT_THROW(list_trackers(none), Unavailable);
  EXPECT_THROW(watch_session(none, session, true), Unavailable);
}

TEST_F(Recording, ATrackerConnectsOnlyForASessionThatRecordsFromIt) {
  EXPECT_THROW(connect_tracker(services, "desk", session), Conflict);  // session: simulated
  EXPECT_EQ(connect_tracker(services, "simulated", session)["session_id"], session);
  try {
    connect_tracker(services, "simulated", session + 100);
    FAIL() << "no such session";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "/session");
  }
  // Names a tracker cannot have are refused before the acquisition is asked (it knows them).
  for (const std::string& bad :
       {std::string("no/such"), std::string(65, 'a'), std::string(), std::string("..")}) {
    acq.configs_[bad] = {{"kind", "simulated"}};
    EXPECT_THROW(find_tracker(services, bad), NotFound) << bad;
    EXPECT_THROW(configure_tracker(services, bad, {{"kind", "simulated"}}), NotFound) << bad;
    acq.configs_.erase(bad);
  }
  EXPECT_THROW(delete_tracker(services, "simulated"), Conflict);
  EXPECT_EQ(list_trackers(services)["items"].size(), 1u);
  // A live subscriber with the experimenter's role connects the session's tracker.
  acq.disconnect("simulated");
  const LiveSubscription live = watch_session(services, session, true);
  EXPECT_EQ(live.hello["tracker"], "simulated");
  EXPECT_EQ(acq.connected.at("simulated"), session);
}

// One NDJSON line of a frame: counter n, time n/100 s, every station at the identity.
std::string frame_line(int n) {
  json q = json::array();
  for (int s = 0; s < 16; ++s) q.push_back({1, 0, 0, 0});
  return json{{"frame", n}, {"t", n / 100.0}, {"q", q}}.dump() + "\n";
}

TEST_F(Recording, ANetworkSourcesFramesStopAtTheFirstBadLineWhichIsNamed) {
  const storage::Id net = make_session("net");
  acq.configure_tracker("net", {{"kind", "network"}});
  const std::string text =
      frame_line(0) + "\n" + frame_line(1) + "{\"frame\": 2}\n" + frame_line(3);
  // In pieces of 7 bytes: lines are cut wherever the pieces end.
  const StreamIngest s = ingest_stream(services, net, [&](const Chunk& sink) {
    for (std::size_t at = 0; at < text.size(); at += 7)
      if (!sink(std::string_view(text).substr(at, 7))) return false;
    return true;
  });
  EXPECT_EQ(s.accepted_frames, 2u);
  EXPECT_EQ(s.line, 4u);  // the blank third line counts
  ASSERT_TRUE(s.error.has_value());
  ASSERT_EQ(acq.ingested.size(), 2u);
  EXPECT_EQ(acq.ingested[1].frame_counter, 1u);

  const std::string longer(io::kMaxStreamLine + 1, ' ');
  const StreamIngest too_long = ingest_stream(
      services, net, [&](const Chunk& sink) { return sink(frame_line(5)) && sink(longer); });
  EXPECT_EQ(too_long.accepted_frames, 1u);
  EXPECT_EQ(too_long.line, 2u);
  EXPECT_NE(too_long.error.value_or("").find("longer than"), std::string::npos);

  const StreamIngest cut =
      ingest_stream(services, net, [&](const Chunk& sink) { return sink(frame_line(6)) && false; });
  EXPECT_EQ(cut.error.value_or(""), "the upload was cut short");
}

}  // namespace
}  // namespace handlab::api
