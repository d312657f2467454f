#include <gtest/gtest.h>
#include <handlab/analysis/random.h>
#include <handlab/storage/access.h>
#include <handlab/storage/analysis.h>
#include <handlab/storage/study.h>
#include <handlab/storage/trackers.h>
#include <sqlite3.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <thread>

#include "study_fixture.h"
#include "test_data.h"
#include "test_database.h"

namespace handlab::storage {
namespace {

SampleChunk chunk(std::int64_t first, std::size_t frames, std::uint64_t seed, bool positions) {
  analysis::Random rng(seed);
  const auto u = [](analysis::Random& r) { return r.uniform(-1.0, 1.0); };
  SampleChunk c;
  c.first_frame = first;
  for (std::size_t f = 0; f < frames; ++f) {
    c.frame_counter.push_back(static_cast<std::uint32_t>(first + static_cast<std::int64_t>(f)));
    c.device_time.push_back(0.01 * static_cast<double>(first + static_cast<std::int64_t>(f)));
    c.host_time.push_back(1000.0 + u(rng));
    for (int k = 0; k < 64; ++k) c.quaternions.push_back(u(rng));
    if (positions)
      for (int k = 0; k < 48; ++k) c.positions.push_back(100 * u(rng));
  }
  return c;
}

TEST_F(Study, ParticipantsCrudAndUniqueCodes) {
  Participant p;
  p.code = "P01";
  p.handedness = "right";
  p.hand_length_cm = 18.5;
  const Id id = insert_participant(db, p);
  const auto got = find_participant(db, id);
  ASSERT_TRUE(got);
  EXPECT_EQ(got->code, "P01");
  EXPECT_EQ(got->handedness, "right");
  EXPECT_EQ(got->hand_length_cm, 18.5);
  EXPECT_FALSE(got->sex.has_value());
  EXPECT_FALSE(got->created_at.empty());
  EXPECT_EQ(find_participant_by_code(db, "P01")->id, id);

  try {
    insert_participant(db, p);
    FAIL() << "duplicate code accepted";
  } catch (const StorageError& e) {
    EXPECT_TRUE(e.is_constraint());
  }
  Participant bad;
  bad.code = "P02";
  bad.handedness = "sideways";
  EXPECT_THROW(insert_participant(db, bad), StorageError);

  Participant changed = *got;
  changed.notes = "left-hand dominant task";
  EXPECT_TRUE(update_participant(db, changed));
  EXPECT_EQ(find_participant(db, id)->notes, "left-hand dominant task");
  changed.id = 999;
  EXPECT_FALSE(update_participant(db, changed));
  EXPECT_TRUE(delete_participant(db, id));
  EXPECT_FALSE(find_participant(db, id));
}

TEST_F(Study, ListsArePaginatedById) {
  for (int i = 1; i <= 5; ++i) participant("P0" + std::to_string(i));
  const auto first = list_participants(db, {0, 2});
  ASSERT_EQ(first.size(), 2u);
  const auto next = list_participants(db, {first.back().id, 2});
  ASSERT_EQ(next.size(), 2u);
  EXPECT_EQ(next[0].code, "P03");
  EXPECT_EQ(list_participants(db, {next.back().id, 10}).size(), 1u);
}

TEST_F(Study, AParticipantWithSessionsCannotBeDeleted) {
  const Id p = participant("P01");
  session(p);
  try {
    delete_participant(db, p);
    FAIL() << "deleted";
  } catch (const StorageError& e) {
    EXPECT_TRUE(e.is_constraint());
  }
  EXPECT_TRUE(find_participant(db, p));
}

TEST_F(Study, ProtocolsAreVersioned) {
  insert_protocol(db, Protocol{0, "lab", 1, "{\"v\":1}", ""});
  insert_protocol(db, Protocol{0, "lab", 2, "{\"v\":2}", ""});
  EXPECT_EQ(find_latest_protocol(db, "lab")->document, "{\"v\":2}");
  EXPECT_THROW(insert_protocol(db, Protocol{0, "lab", 2, "{}", ""}), StorageError);
  EXPECT_FALSE(find_latest_protocol(db, "other"));
}

TEST_F(Study, SessionsReferenceExistingRows) {
  Session s;
  s.participant_id = 42;
  s.protocol_id = protocol_id_ = protocol();
  EXPECT_THROW(insert_session(db, s), StorageError);
  const Id id = session(participant("P01"));
  const auto got = find_session(db, id);
  ASSERT_TRUE(got);
  EXPECT_EQ(got->device_to_source, (std::array<double, 4>{1, 0, 0, 0}));
  EXPECT_EQ(list_sessions(db, got->participant_id, {}).size(), 1u);
  EXPECT_TRUE(list_sessions(db, got->participant_id + 1, {}).empty());
}

TEST_F(Study, RepeatsAreNewAttempts) {
  const Id s = session(participant("P01"));
  const Id a1 = trial(s, "P3", 2);
  const Id a2 = trial(s, "P3", 2);
  EXPECT_EQ(find_trial(db, a1)->attempt, 1);
  EXPECT_EQ(find_trial(db, a2)->attempt, 2);
  Trial dup = *find_trial(db, a1);
  EXPECT_THROW(insert_trial(db, dup), StorageError);  // same attempt again
  Trial t = *find_trial(db, a1);
  t.status = TrialStatus::rejected;
  EXPECT_TRUE(update_trial(db, t));
  EXPECT_EQ(list_trials(db, {s, std::nullopt, "P3", TrialStatus::rejected}, {}).size(), 1u);
  // A status that is none is refused by the database (its CHECK).
  EXPECT_THROW(db.execute("UPDATE trials SET status = 'lost' WHERE id = " + std::to_string(t.id)),
               StorageError);
  EXPECT_EQ(find_trial(db, t.id)->status, TrialStatus::rejected);
}

TEST_F(Study, EachTrialStatusIsStoredByItsOwnNameAndNoOther) {
  const char* names[] = {"planned", "recording", "review", "done", "interrupted", "rejected"};
  const Id s = session(participant("P01"));
  for (std::size_t i = 0; i < std::size(names); ++i) {
    const auto status = kTrialStatus.parse(names[i]);
    ASSERT_TRUE(status) << names[i];
    EXPECT_EQ(name_of(*status), names[i]);
    Trial t = *find_trial(db, trial(s, "P1", static_cast<int>(i) + 1));
    t.status = *status;
    ASSERT_TRUE(update_trial(db, t));
    EXPECT_EQ(find_trial(db, t.id)->status, *status) << names[i];
    const auto listed = list_trials(db, {s, std::nullopt, std::nullopt, *status}, {});
    ASSERT_EQ(listed.size(), 1u) << names[i];
    EXPECT_EQ(listed[0].id, t.id);
  }
  EXPECT_FALSE(kTrialStatus.parse("Done"));
  EXPECT_FALSE(kTrialStatus.parse("to do"));
  EXPECT_FALSE(kTrialStatus.parse(""));
}

// Issue 18: recorders start their trials in transactions beside each other's (on PostgreSQL):
// two that ask for the same trial's next attempt at once still get 1 and 2, the second waiting
// for the first's commit; another trial's start does not wait.
TEST_F(Study, OnPostgresTwoStartsOfOneTrialAtOnceGetTheNextAttemptsInTurn) {
  if (db.engine() != Engine::postgresql) GTEST_SKIP() << "SQLite: one writer at a time";
  const Id s = session(participant("P01"));
  Database other = Database::open(url);
  const auto start = [&](Database& d, const std::string& movement) {
    Trial t;
    t.session_id = s;
    t.movement = movement;
    t.repetition = 1;
    t.attempt = next_attempt(d, s, movement, 1);
    return insert_trial(d, t);
  };
  Id first = 0, second = 0;
  std::atomic<Id> elsewhere = 0;
  {
    Transaction tx(db, Transaction::Writers::alongside);
    first = start(db, "P3");
    std::atomic<bool> other_done{false};
    std::thread t([&] {
      Transaction beside(other, Transaction::Writers::alongside);
      elsewhere = start(other, "P4");  // another trial: not held up
      beside.commit();
      Transaction again(other, Transaction::Writers::alongside);
      second = start(other, "P3");  // waits for tx
      again.commit();
      other_done = true;
    });
    for (int i = 0; i < 500 && elsewhere == 0; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    EXPECT_NE(elsewhere.load(), 0) << "the start of another trial waited";
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    EXPECT_FALSE(other_done) << "the same trial's next attempt did not wait";
    tx.commit();
    t.join();
  }
  EXPECT_EQ(find_trial(db, first)->attempt, 1);
  EXPECT_EQ(find_trial(db, second)->attempt, 2);
  EXPECT_EQ(find_trial(db, elsewhere.load())->attempt, 1);
}

// Every member of a Trial is read from its own column: each set to a value no other has, then
// read back by find_trial and list_trials (a column read into the wrong member shows here).
TEST_F(Study, EveryTrialMemberRoundTripsFromItsOwnColumn) {
  const Id sid = session(participant("P01"));
  Trial t;
  t.session_id = sid;
  t.movement = "P7";
  t.repetition = 3;
  t.attempt = 5;
  t.status = TrialStatus::planned;
  t.started_at = "2026-01-02T03:04:05Z";
  t.nominal_rate_hz = 240.0;
  t.acquisition = "liberty at 240 Hz";
  t.tracking_system = "Polhemus Liberty";
  t.id = insert_trial(db, t);
  t.status = TrialStatus::review;
  t.ended_at = "2026-01-02T03:05:06Z";
  t.measured_rate_hz = 239.5;
  t.frame_count = 1234;
  t.dropped_frames = 17;
  t.resync_events = 4;
  t.device_errors = 6;
  t.clock_offset_s = -12.5;
  t.clock_drift_ppm = 41.25;
  t.station_counts = std::array<std::int64_t, 16>{};
  for (std::size_t s = 0; s < 16; ++s) (*t.station_counts)[s] = 100 + static_cast<int>(s);
  t.damaged_records = 8;
  ASSERT_TRUE(update_trial(db, t));
  ASSERT_TRUE(set_trial_note(db, t.id, "a note"));
  t.note = "a note";
  const std::vector<Trial> listed = list_trials(db, {sid, {}, {}, {}}, {});
  ASSERT_EQ(listed.size(), 1u);
  for (const Trial& back : {*find_trial(db, t.id), listed[0]}) {
    EXPECT_EQ(back.id, t.id);
    EXPECT_EQ(back.session_id, sid);
    EXPECT_EQ(back.movement, "P7");
    EXPECT_EQ(back.repetition, 3);
    EXPECT_EQ(back.attempt, 5);
    EXPECT_EQ(back.status, TrialStatus::review);
    EXPECT_EQ(back.started_at, "2026-01-02T03:04:05Z");
    EXPECT_EQ(back.ended_at, "2026-01-02T03:05:06Z");
    EXPECT_EQ(back.nominal_rate_hz, 240.0);
    EXPECT_EQ(back.measured_rate_hz, 239.5);
    EXPECT_EQ(back.frame_count, 1234);
    EXPECT_EQ(back.dropped_frames, 17);
    EXPECT_EQ(back.resync_events, 4);
    EXPECT_EQ(back.device_errors, 6);
    EXPECT_EQ(back.clock_offset_s, -12.5);
    EXPECT_EQ(back.clock_drift_ppm, 41.25);
    EXPECT_EQ(back.station_counts, t.station_counts);
    EXPECT_EQ(back.acquisition, "liberty at 240 Hz");
    EXPECT_EQ(back.damaged_records, 8);
    EXPECT_EQ(back.note, "a note");
    EXPECT_EQ(back.tracking_system, "Polhemus Liberty");
  }
}

TEST_F(Study, TrialAcquisitionStatisticsRoundTrip) {
  Trial t = *find_trial(db, trial(session(participant("P01"))));
  EXPECT_FALSE(t.station_counts.has_value());
  EXPECT_FALSE(t.clock_offset_s.has_value());
  t.status = TrialStatus::done;
  t.resync_events = 3;
  t.device_errors = 2;
  t.clock_offset_s = -12.5;
  t.clock_drift_ppm = 41.25;
  t.station_counts = std::array<std::int64_t, 16>{};
  for (std::size_t s = 0; s < 16; ++s) (*t.station_counts)[s] = 500 - static_cast<int>(s);
  t.acquisition = "liberty at 240 Hz, decimated to 100 Hz";
  ASSERT_TRUE(update_trial(db, t));
  const Trial back = *find_trial(db, t.id);
  EXPECT_EQ(back.resync_events, 3);
  EXPECT_EQ(back.device_errors, 2);
  EXPECT_EQ(back.clock_offset_s, -12.5);
  EXPECT_EQ(back.clock_drift_ppm, 41.25);
  EXPECT_EQ(back.station_counts, t.station_counts);
  EXPECT_EQ(back.acquisition, t.acquisition);
}

// Issue 13 item 12: trials a crash left "recording" are found, and each is stored settled only
// while its row is still "recording" (api::mark_interrupted_trials measures them in between).
TEST_F(Study, AnOrphanedTrialIsSettledOnlyWhileStillRecording) {
  const Id sid = session(participant("P01"));
  Trial a = *find_trial(db, trial(sid, "P1"));
  Trial b = *find_trial(db, trial(sid, "P2"));
  trial(sid, "P3");  // not recording: never orphaned
  for (Trial* t : {&b, &a}) {
    t->status = TrialStatus::recording;
    ASSERT_TRUE(update_trial(db, *t));
  }
  EXPECT_EQ(orphaned_trials(db), (std::vector<Id>{a.id, b.id}));  // by id

  a.status = TrialStatus::interrupted;
  a.frame_count = 7;
  a.ended_at = "2026-01-02T03:04:05Z";
  EXPECT_TRUE(settle_orphaned_trial(db, a));
  EXPECT_EQ(find_trial(db, a.id)->status, TrialStatus::interrupted);
  EXPECT_EQ(find_trial(db, a.id)->frame_count, 7);
  EXPECT_FALSE(settle_orphaned_trial(db, a));  // no longer recording: not stored again

  Trial finished = b;  // its recorder finished before the settling
  finished.status = TrialStatus::done;
  finished.frame_count = 3;
  ASSERT_TRUE(update_trial(db, finished));
  b.status = TrialStatus::interrupted;
  b.frame_count = 99;
  EXPECT_FALSE(settle_orphaned_trial(db, b));
  EXPECT_EQ(find_trial(db, b.id)->status, TrialStatus::done);
  EXPECT_EQ(find_trial(db, b.id)->frame_count, 3);
  EXPECT_TRUE(orphaned_trials(db).empty());
}

// Issue 13 item 10: a trial recorded on another host is orphaned once its heartbeat is stale.
TEST_F(Study, ATrialOfAnotherHostIsOrphanedOnlyOnceItsHeartbeatIsStale) {
  Trial t = *find_trial(db, trial(session(participant("P01"))));
  t.status = TrialStatus::recording;
  ASSERT_TRUE(update_trial(db, t));
  const auto owned_by = [&](const std::string& recorder, std::int64_t age_ms) {
    const std::int64_t now = std::chrono::duration_cast<std::chrono::milliseconds>(
                                 std::chrono::system_clock::now().time_since_epoch())
                                 .count();
    const std::string sql = "UPDATE trials SET recorder = '" + recorder +
                            "', heartbeat_ms = " + std::to_string(now - age_ms) +
                            " WHERE id = " + std::to_string(t.id);
    db.execute(sql);
  };
  owned_by("elsewhere 5c1d 4242 77", 60'000);  // a minute ago: still recording there
  EXPECT_TRUE(orphaned_trials(db).empty());
  owned_by("elsewhere 5c1d 4242 77", 6 * 60'000);
  EXPECT_EQ(orphaned_trials(db), std::vector<Id>{t.id});
}

TEST_F(Study, SamplesRoundTripExactlyAcrossChunks) {
  const Id t = trial(session(participant("P01")));
  const SampleChunk a = chunk(0, 10, 1, true), b = chunk(10, 490, 2, true);
  append_samples(db, t, b);  // stored out of order: read back by frame
  append_samples(db, t, a);
  const SampleChunk got = read_samples(db, t);
  ASSERT_EQ(got.frames(), 500u);
  EXPECT_EQ(got.first_frame, 0);
  std::vector<double> q = a.quaternions;
  q.insert(q.end(), b.quaternions.begin(), b.quaternions.end());
  EXPECT_EQ(got.quaternions, q);  // bit-exact
  EXPECT_EQ(got.frame_counter[10], 10u);
  EXPECT_EQ(got.positions.size(), 500u * 48);
  EXPECT_EQ(session_frame_count(db, find_trial(db, t)->session_id), 500);
  EXPECT_THROW(append_samples(db, t, a), StorageError);  // a chunk is written once
  SampleChunk broken = chunk(600, 3, 3, false);
  broken.host_time.pop_back();
  EXPECT_THROW(append_samples(db, t, broken), StorageError);
}

TEST_F(Study, ADamagedSampleChunkIsAnErrorNotAnOverread) {
  const Id t = trial(session(participant("P01")));
  append_samples(db, t, chunk(0, 5, 6, false));
  db.execute("UPDATE sample_chunks SET frame_count = 50");
  try {
    read_samples(db, t);
    FAIL() << "read a damaged chunk";
  } catch (const StorageError& e) {
    EXPECT_NE(std::string(e.what()).find("damaged"), std::string::npos);
  }
  // Nothing is left open by the error: no transaction, no statement on a row (either would
  // keep an old snapshot, blind to new data).
  EXPECT_FALSE(db.in_transaction());
  if (sqlite3* raw = db.handle()) {
    for (sqlite3_stmt* st = sqlite3_next_stmt(raw, nullptr); st; st = sqlite3_next_stmt(raw, st))
      EXPECT_FALSE(sqlite3_stmt_busy(st)) << sqlite3_sql(st);
  }
}

TEST_F(Study, DeletingASessionRemovesItsTrialsAndSamples) {
  const Id s = session(participant("P01"));
  const Id t = trial(s);
  append_samples(db, t, chunk(0, 5, 4, false));
  EXPECT_TRUE(delete_session(db, s));
  EXPECT_FALSE(find_trial(db, t));
  EXPECT_EQ(read_samples(db, t).frames(), 0u);
}

TEST_F(Study, BoresightNewestCaptureIsInForce) {
  const Id s = session(participant("P01"));
  Boresight b;
  b.session_id = s;
  b.stage = 2;
  b.quaternions.fill(0.5);
  insert_boresight(db, b);
  b.quaternions.fill(0.25);
  insert_boresight(db, b);
  EXPECT_EQ(latest_boresight(db, s, 2)->quaternions[7], 0.25);
  EXPECT_FALSE(latest_boresight(db, s, 1));
}

TEST_F(Study, TransactionsRollBackOnScopeExitAndCommitOnRequest) {
  {
    Transaction tx(db);
    participant("P01");
  }  // not committed
  EXPECT_FALSE(find_participant_by_code(db, "P01"));
  try {
    Transaction tx(db);
    participant("P02");
    participant("P02");  // throws: the whole transaction goes
    tx.commit();
  } catch (const StorageError&) {
  }
  EXPECT_FALSE(find_participant_by_code(db, "P02"));
  {
    Transaction tx(db);
    participant("P03");
    tx.commit();
  }
  EXPECT_TRUE(find_participant_by_code(db, "P03"));
}

TEST_F(Study, TokensAndAudit) {
  const std::string hash("\x01\x00\xff", 3);  // binary digests survive intact
  insert_token(db, Token{0, "ci", "analyst", hash, "", std::nullopt, std::nullopt});
  const auto t = find_token_by_hash(db, hash);
  ASSERT_TRUE(t);
  EXPECT_EQ(t->role, "analyst");
  EXPECT_EQ(t->hash, hash);
  EXPECT_FALSE(find_token_by_hash(db, "nope"));
  audit(db, "ci", "create", "participant", 7, "P07");
  const auto log = list_audit(db, {});
  ASSERT_EQ(log.size(), 1u);
  EXPECT_EQ(log[0].entity_id, 7);
}

TEST_F(Study, TokensAreListedRevokedOnceAndKeepTheirExpiry) {
  const Id a = insert_token(db, Token{0, "ci", "analyst", "h1", "", std::nullopt, std::nullopt});
  const std::string later = utc_from_now(86400);
  const Id b = insert_token(db, Token{0, "lab", "viewer", "h2", "", std::nullopt, later});
  EXPECT_GT(later, now_utc());  // such times compare as text
  const auto tokens = list_tokens(db, {});
  ASSERT_EQ(tokens.size(), 2u);
  EXPECT_EQ(tokens[0].id, a);
  EXPECT_FALSE(tokens[0].expires_at);
  EXPECT_EQ(tokens[1].expires_at, later);
  EXPECT_TRUE(revoke_token(db, b));
  EXPECT_FALSE(revoke_token(db, b));  // once
  EXPECT_FALSE(revoke_token(db, 999));
  EXPECT_TRUE(find_token(db, b)->revoked_at);
  EXPECT_FALSE(find_token(db, a)->revoked_at);
  EXPECT_TRUE(find_token_by_hash(db, "h2")->revoked_at);
  EXPECT_EQ(list_tokens(db, {a, 10}).size(), 1u);
}

TEST_F(Study, CheckNamesTheTrialAndChunkWhoseSizeDoesNotFitItsFrames) {
  const Id t = trial(session(participant("P01")));
  append_samples(db, t, chunk(0, 5, 1, true));
  append_samples(db, t, chunk(5, 5, 2, true));
  EXPECT_TRUE(check_study(db).empty());
  db.execute(
      std::string("UPDATE sample_chunks SET quaternions = ") +
      (db.engine() == Engine::sqlite ? "zeroblob(100)" : "decode(repeat('00', 100), 'hex')") +
      " WHERE first_frame = 5");
  const auto problems = check_study(db);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0], "trial " + std::to_string(t) +
                             ", chunk at frame 5: quaternions has 100 bytes, 2560 expected for 5 "
                             "frames");
  db.execute("UPDATE sample_chunks SET positions = NULL WHERE first_frame = 0");
  EXPECT_EQ(check_study(db).size(), 2u);  // and the positions of only some chunks
}

// A backup taken while a trial records is one snapshot: every committed chunk with the trial's
// frame count of the same commit, and sound.
TEST(Backup, WhileATrialRecordsIsConsistent) {
  test::TempDir dir;
  const std::string path = (dir / "h.sqlite").string(), copy = (dir / "copy.sqlite").string();
  Id t = 0;
  {
    Database db = Database::open(path);
    Participant p;
    p.code = "P01";
    const Id pid = insert_participant(db, p);
    Session s;
    s.participant_id = pid;
    s.protocol_id = insert_protocol(db, Protocol{0, "test", 1, "{}", ""});
    Trial tr;
    tr.session_id = insert_session(db, s);
    tr.movement = "P1";
    t = insert_trial(db, tr);
    Transaction tx(db);  // some MB, so the copy takes a while
    for (int i = 0; i < 100; ++i) append_samples(db, t, chunk(i * 100, 100, 7, true));
    sqlite3_exec(db.handle(), "UPDATE trials SET frame_count = 10000", nullptr, nullptr, nullptr);
    tx.commit();
  }
  std::atomic<int> commits{0};
  std::atomic<bool> stop{false};
  std::thread recorder([&] {
    Database db = Database::open(path);
    for (std::int64_t frame = 10000; !stop; frame += 10) {
      Transaction tx(db);
      append_samples(db, t, chunk(frame, 10, 8, true));
      sqlite3_exec(db.handle(), "UPDATE trials SET frame_count = frame_count + 10", nullptr,
                   nullptr, nullptr);
      tx.commit();
      ++commits;
    }
  });
  while (commits < 5) std::this_thread::yield();
  Database::open(path).backup(copy);
  const int after_backup = commits;
  while (commits < after_backup + 5) std::this_thread::yield();
  stop = true;
  recorder.join();

  EXPECT_FALSE(std::filesystem::exists(copy + "-wal"));
  Database backup = Database::open_read_only(copy);
  EXPECT_TRUE(check_study(backup).empty());
  const auto frames = find_trial(backup, t)->frame_count;
  EXPECT_EQ(static_cast<std::int64_t>(read_samples(backup, t).frames()), frames);
  EXPECT_GE(frames, 10000 + 5 * 10);
  Database source = Database::open(path);
  EXPECT_LT(frames, find_trial(source, t)->frame_count);  // the recorder went on
}

TEST(Migrations, UpgradeFromEveryEarlierVersionKeepsData) {
  for (int from = 1; from < Database::latest_schema_version(); ++from) {
    test::TempDir dir;
    const std::string path = (dir / "old.sqlite").string();
    std::string created;
    {
      const Database old = Database::open_at_version(path, from);
      ASSERT_EQ(old.schema_version(), from);
      created = *old.meta("created_at");
    }
    Database db = Database::open(path);
    EXPECT_EQ(db.schema_version(), Database::latest_schema_version()) << "from " << from;
    EXPECT_EQ(*db.meta("created_at"), created);
    Participant p;
    p.code = "P01";
    EXPECT_GT(insert_participant(db, p), 0);
  }
}

// Version 13 rebuilds the trials table (a new CHECK for "review", a note): the trials, their
// ids and the samples that refer to them are kept, and foreign keys are enforced again after.
TEST(Migrations, TheTrialReviewRebuildKeepsTrialsSamplesAndForeignKeys) {
  test::TempDir dir;
  const std::string path = (dir / "v12.sqlite").string();
  Id trial = 0;
  {
    Database old = Database::open_at_version(path, 12);
    Participant p;
    p.code = "P01";
    Session s;
    s.participant_id = insert_participant(old, p);
    s.protocol_id = insert_protocol(old, Protocol{0, "test", 1, R"({"movements": []})", ""});
    // Version 12's columns (insert_trial writes today's).
    const std::string insert =
        "INSERT INTO trials (session_id, movement, repetition, attempt, status, frame_count) "
        "VALUES (" +
        std::to_string(insert_session(old, s)) + ", 'P1', 1, 1, 'done', 7)";
    ASSERT_EQ(sqlite3_exec(old.handle(), insert.c_str(), nullptr, nullptr, nullptr), SQLITE_OK);
    trial = sqlite3_last_insert_rowid(old.handle());
    append_samples(old, trial, chunk(0, 7, 3, false));
  }
  Database db = Database::open(path);
  ASSERT_EQ(db.schema_version(), Database::latest_schema_version());
  Trial t = *find_trial(db, trial);
  EXPECT_EQ(t.status, TrialStatus::done);
  EXPECT_EQ(t.note, "");
  EXPECT_EQ(read_samples(db, trial).frames(), 7u);
  EXPECT_TRUE(set_trial_status(db, trial, TrialStatus::done, TrialStatus::review));
  EXPECT_FALSE(set_trial_status(db, trial, TrialStatus::done,
                                TrialStatus::rejected));  // it is no longer done
  EXPECT_TRUE(set_trial_note(db, trial, "moved at 2 s"));
  t.frame_count = 8;  // the recorder's own copy, without the note: the note stays
  EXPECT_TRUE(update_trial(db, t));
  EXPECT_EQ(find_trial(db, trial)->note, "moved at 2 s");
  EXPECT_EQ(find_trial(db, trial)->status,
            TrialStatus::done);  // update_trial writes its copy's status
  EXPECT_THROW(set_trial_note(db, trial, std::string(2001, 'x')), StorageError);
  // Foreign keys are on again: a trial with samples cannot go, a chunk of no trial cannot come.
  const std::string remove = "DELETE FROM trials WHERE id = " + std::to_string(trial);
  EXPECT_EQ(sqlite3_exec(db.handle(), remove.c_str(), nullptr, nullptr, nullptr),
            SQLITE_CONSTRAINT_FOREIGNKEY);
  EXPECT_THROW(append_samples(db, trial + 100, chunk(0, 1, 4, false)), StorageError);
  EXPECT_TRUE(check_study(db).empty());
}

}  // namespace
}  // namespace handlab::storage
