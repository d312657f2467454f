// The study records' use cases (study.h) without a server: codes unique, sessions of stored
// participants and protocols with a unit C (SPEC §1), no deletion of what is recording or
// recorded unless forced, every change audited.
#include <gtest/gtest.h>
#include <handlab/api/study.h>
#include <handlab/storage/access.h>

#include "fake_acquisition.h"
#include "test_database.h"

namespace handlab::api {
namespace {

class StudyRecords : public ::testing::Test {
 protected:
  storage::Database db = storage::Database::open(handlab::test::fresh_database());
  test::FakeAcquisition acq{db};
  Services services{db, &acq, nullptr, "tester"};

  static storage::Participant named(const std::string& code) {
    storage::Participant p;
    p.code = code;
    return p;
  }
  std::size_t audited(const std::string& action, const std::string& entity) {
    std::size_t n = 0;
    for (const auto& a : storage::list_audit(db, {0, 1000}))
      n += a.action == action && a.entity == entity && a.actor == "tester";
    return n;
  }
  static std::string field_of(const std::function<void()>& f) {
    try {
      f();
    } catch (const InputError& e) {
      return e.field();
    }
    return "accepted";
  }
};

TEST_F(StudyRecords, ParticipantCodesAreUniqueAndOneWithSessionsStays) {
  const storage::Participant a = create_participant(services, named("A1"));
  EXPECT_THROW(create_participant(services, named("A1")), Conflict);
  storage::Participant b = create_participant(services, named("B1"));
  b.code = "A1";
  EXPECT_THROW(replace_participant(services, b, "b"), Conflict);
  b.code = "B2";
  b.hand_length_cm = 18.5;
  EXPECT_EQ(replace_participant(services, b, "as sent").hand_length_cm, 18.5);
  bool as_sent = false;  // the audit trail keeps the request as it came
  for (const auto& entry : storage::list_audit(db, {0, 1000}))
    as_sent |=
        entry.action == "update" && entry.entity == "participant" && entry.detail == "as sent";
  EXPECT_TRUE(as_sent);
  storage::Session s;
  s.participant_id = a.id;
  create_session(services, s);
  EXPECT_THROW(delete_participant(services, a.id), Conflict);
  delete_participant(services, b.id);
  EXPECT_FALSE(storage::find_participant(db, b.id));
  EXPECT_THROW(delete_participant(services, b.id), NotFound);
  EXPECT_EQ(audited("create", "participant"), 2u);
  EXPECT_EQ(audited("update", "participant"), 1u);  // the refused one is not
  EXPECT_EQ(audited("delete", "participant"), 1u);
}

TEST_F(StudyRecords, ASessionNeedsItsParticipantAProtocolAndAUnitRotation) {
  storage::Session s;
  s.participant_id = 99;
  EXPECT_EQ(field_of([&] { create_session(services, s); }), "/participant_id");
  s.participant_id = create_participant(services, named("C1")).id;
  s.protocol_id = 99;
  EXPECT_EQ(field_of([&] { create_session(services, s); }), "/protocol_id");
  s.protocol_id = 0;
  s.device_to_source = {0.9, 0, 0, 0};
  EXPECT_EQ(field_of([&] { create_session(services, s); }), "/device_to_source");
  s.device_to_source = {0.6, 0, 0.8, 0};
  const storage::Session made = create_session(services, s);
  EXPECT_EQ(storage::find_protocol(db, made.protocol_id)->name, "shenoy2022");  // the default
  const storage::Session changed = update_session(services, made.id, std::nullopt, "desk", "n");
  EXPECT_EQ(changed.tracker, "desk");
  EXPECT_EQ(changed.notes, "n");
  EXPECT_EQ(changed.operator_name, made.operator_name);
  EXPECT_THROW(update_session(services, made.id + 9, "x", std::nullopt, std::nullopt), NotFound);
}

TEST_F(StudyRecords, ASessionIsNotDeletedWhileItRecordsNorWithFramesUnlessForced) {
  storage::Session s;
  s.participant_id = create_participant(services, named("D1")).id;
  const storage::Id id = create_session(services, s).id;
  TrialRequest r;
  r.session = id;
  r.movement = "P1";
  acq.start_trial(r);
  EXPECT_THROW(delete_session(services, id, true), Conflict);  // recording
  const storage::Id trial = acq.finish(storage::TrialStatus::done);
  storage::SampleChunk frames;
  frames.first_frame = 0;
  frames.frame_counter = {0};
  frames.device_time = {0.0};
  frames.host_time = {0.0};
  frames.quaternions.assign(64, 0.0);
  for (std::size_t st = 0; st < 16; ++st) frames.quaternions[st * 4] = 1.0;
  storage::append_samples(db, trial, frames);
  try {
    delete_session(services, id, false);
    FAIL() << "a session with recorded frames";
  } catch (const Conflict& e) {
    EXPECT_NE(std::string(e.what()).find("1 recorded frames"), std::string::npos) << e.what();
  }
  delete_session(services, id, true);
  EXPECT_FALSE(storage::find_session(db, id));
  EXPECT_FALSE(storage::find_trial(db, trial));
  EXPECT_EQ(audited("delete", "session"), 1u);
}

TEST_F(StudyRecords, AProtocolIsStoredAsTheNextVersionOfItsName) {
  const nlohmann::json doc = nlohmann::json::parse(R"({
    "name": "mine", "rate_hz": 100, "trials_per_movement": 1, "trial_duration_s": 3,
    "movements": [{"id": "A", "name": "Ay", "kind": "posture"}]})");
  EXPECT_EQ(store_protocol(services, doc).version, 1);
  EXPECT_EQ(store_protocol(services, doc).version, 2);
  nlohmann::json bad = doc;
  bad["movements"][0]["kind"] = "dance";
  EXPECT_EQ(field_of([&] { store_protocol(services, bad); }), "/movements/0/kind");
}

}  // namespace
}  // namespace handlab::api
