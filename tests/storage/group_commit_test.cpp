#include <gtest/gtest.h>
#include <handlab/storage/group_commit.h>
#include <sqlite3.h>

#include <atomic>
#include <memory>
#include <thread>
#include <vector>

#include "test_data.h"
#include "test_database.h"

namespace handlab::storage {
namespace {

// Writers of one database, each on its own connection and thread, that hand in their chunks
// while another connection holds the write lock; then it lets go.
class GroupCommit : public ::testing::Test {
 protected:
  test::TempDir dir;
  std::string path = test::postgres_host() ? test::fresh_database() : (dir / "h.sqlite").string();
  Database db = Database::open(path);
  Id session = 0;

  void SetUp() override {
    Participant p;
    p.code = "P01";
    Session s;
    s.participant_id = insert_participant(db, p);
    s.protocol_id = insert_protocol(db, {0, "t", 1, "{}", ""});
    session = insert_session(db, s);
  }
  Id trial(int repetition) {
    Trial t;
    t.session_id = session;
    t.movement = "P1";
    t.repetition = repetition;
    return insert_trial(db, t);
  }
  static SampleChunk frames(std::size_t n, double value) {
    SampleChunk c;
    for (std::size_t f = 0; f < n; ++f) {
      c.frame_counter.push_back(static_cast<std::uint32_t>(f));
      c.device_time.push_back(0.01 * static_cast<double>(f));
      c.host_time.push_back(0.01 * static_cast<double>(f));
      c.quaternions.insert(c.quaternions.end(), 64, value);
    }
    return c;
  }

  struct Outcome {
    std::vector<std::string> errors;  // per writer: what commit_samples threw, or empty
    int commits = 0;  // transactions the writers' connections committed (counted on SQLite)
  };
  // Writer i stores frames(10, i) into trials[i]; all of them queue behind the held lock.
  Outcome write_while_held(const std::vector<Id>& trials) {
    Database holder = Database::open(path);
    auto held = std::make_unique<Transaction>(holder);
    // PostgreSQL's batches go beside other writers: held back by the rows they refer to.
    if (holder.engine() == Engine::postgresql) holder.execute("SELECT id FROM trials FOR UPDATE");
    Outcome out;
    out.errors.resize(trials.size());
    std::atomic<int> commits = 0, ready = 0;
    std::vector<std::thread> writers;
    for (std::size_t i = 0; i < trials.size(); ++i)
      writers.emplace_back([&, i] {
        Database own = Database::open(path);
        if (own.handle())
          sqlite3_commit_hook(
              own.handle(),
              [](void* n) {
                ++*static_cast<std::atomic<int>*>(n);
                return 0;
              },
              &commits);
        ++ready;
        try {
          commit_samples(own, trials[i], frames(10, static_cast<double>(i)));
        } catch (const StorageError& e) {
          out.errors[i] = e.what();
        }
      });
    while (ready < static_cast<int>(trials.size())) std::this_thread::yield();
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // all wait for the lock
    held->commit();
    for (auto& w : writers) w.join();
    out.commits = commits;
    return out;
  }
};

TEST_F(GroupCommit, ChunksHandedInTogetherShareOneTransaction) {
  std::vector<Id> trials;
  for (int i = 0; i < 8; ++i) trials.push_back(trial(i + 1));
  const Outcome out = write_while_held(trials);
  if (db.engine() == Engine::sqlite) {
    EXPECT_EQ(out.commits, 1);
  }
  for (std::size_t i = 0; i < trials.size(); ++i) {
    EXPECT_EQ(out.errors[i], "");
    const SampleChunk c = read_samples(db, trials[i]);
    ASSERT_EQ(c.frames(), 10u);
    EXPECT_EQ(c.quaternions[0], static_cast<double>(i));
  }
}

TEST_F(GroupCommit, AChunkAtFaultFailsAloneAndTheOthersAreStored) {
  const std::vector<Id> trials{trial(1), 9999, trial(2)};  // no trial 9999: a foreign key
  const Outcome out = write_while_held(trials);
  if (db.engine() == Engine::sqlite) {
    EXPECT_EQ(out.commits, 1);
  }
  EXPECT_EQ(out.errors[0], "");
  EXPECT_NE(out.errors[1].find(db.engine() == Engine::sqlite ? "FOREIGN KEY" : "foreign key"),
            std::string::npos)
      << out.errors[1];
  EXPECT_EQ(out.errors[2], "");
  EXPECT_EQ(read_samples(db, trials[0]).frames(), 10u);
  EXPECT_EQ(read_samples(db, trials[2]).frames(), 10u);
}

TEST_F(GroupCommit, AnInMemoryDatabaseStoresThroughItsOwnConnection) {
  Database memory = Database::open(test::fresh_database());
  Participant p;
  p.code = "P01";
  Session s;
  s.participant_id = insert_participant(memory, p);
  s.protocol_id = insert_protocol(memory, {0, "t", 1, "{}", ""});
  Trial t;
  t.session_id = insert_session(memory, s);
  t.movement = "P1";
  const Id id = insert_trial(memory, t);
  commit_samples(memory, id, frames(5, 0.5));
  EXPECT_EQ(read_samples(memory, id).frames(), 5u);
}

}  // namespace
}  // namespace handlab::storage
