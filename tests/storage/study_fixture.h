#pragma once
// The storage tests' fixture: a new database (SQLite in memory, or PostgreSQL under
// tests/support/with_postgres) and helpers that store the rows a test needs.
#include <gtest/gtest.h>
#include <handlab/storage/analysis.h>
#include <handlab/storage/study.h>

#include <string>

#include "test_database.h"

namespace handlab::storage {

class Study : public ::testing::Test {
 protected:
  const std::string url = test::fresh_database();
  Database db = Database::open(url);

  // A queued pca job of session 1, request key "k".
  static Job pca_job() {
    Job j;
    j.type = "pca";
    j.params = "{}";
    j.inputs = R"({"sessions":[1]})";
    j.request_key = "k";
    return j;
  }

  Id participant(const std::string& code) {
    Participant p;
    p.code = code;
    return insert_participant(db, p);
  }
  Id protocol() { return insert_protocol(db, Protocol{0, "test", 1, R"({"movements": []})", ""}); }
  Id session(Id participant_id) {
    Session s;
    s.participant_id = participant_id;
    s.protocol_id = protocol_id_ ? protocol_id_ : (protocol_id_ = protocol());
    return insert_session(db, s);
  }
  Id trial(Id session_id, const std::string& movement = "P1", int repetition = 1) {
    Trial t;
    t.session_id = session_id;
    t.movement = movement;
    t.repetition = repetition;
    t.attempt = next_attempt(db, session_id, movement, repetition);
    return insert_trial(db, t);
  }
  Id protocol_id_ = 0;
};

}  // namespace handlab::storage
