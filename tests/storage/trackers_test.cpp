// Trackers: their configurations, and which server holds one (several servers on PostgreSQL).
#include <gtest/gtest.h>
#include <handlab/storage/analysis.h>
#include <handlab/storage/study.h>
#include <handlab/storage/trackers.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "study_fixture.h"
#include "test_data.h"
#include "test_database.h"

namespace handlab::storage {
namespace {

TEST_F(Study, TrackersAreNamedConfigurations) {
  ASSERT_EQ(list_trackers(db).size(), 1u);  // the built-in simulated tracker
  EXPECT_EQ(find_tracker(db, "simulated")->config, R"({"kind":"simulated"})");
  upsert_tracker(db, {"rig-a", R"({"kind":"liberty","device":"/dev/ttyUSB0"})", ""});
  upsert_tracker(db, {"rig-a", R"({"kind":"liberty","device":"/dev/ttyUSB1"})", ""});
  EXPECT_EQ(find_tracker(db, "rig-a")->config, R"({"kind":"liberty","device":"/dev/ttyUSB1"})");
  EXPECT_EQ(list_trackers(db).size(), 2u);
  EXPECT_TRUE(delete_tracker(db, "rig-a"));
  EXPECT_FALSE(delete_tracker(db, "rig-a"));
  EXPECT_FALSE(find_tracker(db, "rig-a").has_value());
}

// Several servers on one PostgreSQL database: a tracker is held by one connection at a time,
// until it lets go or the connection ends; the others are told which server holds it. A
// simulated tracker is held per session (name#session). SQLite's file is one host's: no holds.
TEST(Trackers, AreHeldByOneConnectionAtATimeAndNameTheirHolder) {
  test::TempDir dir;
  const std::string url = test::shared_database(dir / "study.db");
  Database a = Database::open(url);
  auto b = std::make_unique<Database>(Database::open(url));
  if (a.engine() == Engine::sqlite) {
    EXPECT_FALSE(hold_tracker(a, "rig-a", "server a"));
    EXPECT_FALSE(hold_tracker(*b, "rig-a", "server b"));
    EXPECT_FALSE(tracker_held_elsewhere(*b, "rig-a"));
    EXPECT_TRUE(stored_holds(a, "rig-a").empty());
    return;
  }
  EXPECT_FALSE(hold_tracker(*b, "rig-a", "server b"));
  EXPECT_FALSE(hold_tracker(*b, "rig-a", "server b")) << "taken again by its holder";
  EXPECT_FALSE(hold_tracker(*b, "sim#7", "server b"));
  const auto other = hold_tracker(a, "rig-a", "server a");
  ASSERT_TRUE(other);
  EXPECT_EQ(other->key, "rig-a");
  EXPECT_EQ(other->holder, "server b");
  EXPECT_EQ(tracker_held_elsewhere(a, "rig-a")->holder, "server b");
  EXPECT_FALSE(hold_tracker(a, "rig-b", "server a")) << "another tracker is free";
  EXPECT_FALSE(hold_tracker(a, "sim#8", "server a")) << "another session's simulated tracker";
  EXPECT_TRUE(hold_tracker(a, "sim#7", "server a"));
  std::vector<std::string> keys;
  for (const auto& h : stored_holds(a, "sim")) keys.push_back(h.key + " " + h.holder);
  EXPECT_EQ(keys, (std::vector<std::string>{"sim#7 server b", "sim#8 server a"}));
  EXPECT_TRUE(stored_holds(a, "si").empty());

  release_tracker(*b, "rig-a", "server b");
  EXPECT_FALSE(tracker_held_elsewhere(a, "rig-a"));
  EXPECT_FALSE(hold_tracker(a, "rig-a", "server a")) << "let go";
  EXPECT_EQ(tracker_held_elsewhere(*b, "rig-a")->holder, "server a");

  b.reset();  // its process gone: its connection's holds go with it, its rows stay
  // (once its server process has ended, a moment after the connection closed)
  for (int i = 0; i < 300 && tracker_held_elsewhere(a, "sim#7"); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_FALSE(tracker_held_elsewhere(a, "sim#7"));
  EXPECT_FALSE(hold_tracker(a, "sim#7", "server a"));
  EXPECT_EQ(stored_holds(a, "sim").at(0).holder, "server a");

  // A server that died holding a tracker left its row: the next one to start forgets it, and
  // only it.
  auto c = std::make_unique<Database>(Database::open(url));
  EXPECT_FALSE(hold_tracker(*c, "rig-c", "server c"));
  Database starting = Database::open(url);
  EXPECT_EQ(forget_stale_tracker_holds(starting), 0) << "every hold is held";
  c.reset();
  int forgotten = 0;
  for (int i = 0; i < 300 && (forgotten = forget_stale_tracker_holds(starting)) == 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(forgotten, 1);
  EXPECT_TRUE(stored_holds(a, "rig-c").empty());
  EXPECT_EQ(stored_holds(a, "rig-a").size(), 1u);
}

// Issue 18: a server whose database connection was lost takes its holds again with the new
// connection, unless another server took one meanwhile: it is told it no longer holds that one.
TEST(Trackers, AHoldLostWithItsConnectionIsTakenAgainUnlessAnotherServerHasIt) {
  if (!test::postgres_host()) GTEST_SKIP() << "runs under tests/support/with_postgres";
  const std::string url = test::fresh_database();
  Database a = Database::open(url + "&application_name=server-a"), b = Database::open(url);
  EXPECT_FALSE(hold_tracker(a, "rig-a", "server a"));
  EXPECT_FALSE(hold_tracker(a, "rig-b", "server a"));
  EXPECT_TRUE(holds_tracker(a, "rig-a"));
  EXPECT_FALSE(holds_tracker(b, "rig-a"));
  const auto drop_a = [&] {
    test::postgres_command(
        "SELECT pg_terminate_backend(pid, 5000) FROM pg_stat_activity WHERE application_name = "
        "'server-a'");
    // The server finds out at its next statement (slot_for looks up the tracker first).
    EXPECT_THROW(find_tracker(a, "rig-a"), StorageError);
  };
  drop_a();
  EXPECT_TRUE(holds_tracker(a, "rig-a")) << "taken again with the new connection";
  EXPECT_TRUE(tracker_held_elsewhere(b, "rig-b")) << "every hold taken again";

  drop_a();
  for (int i = 0; i < 300 && tracker_held_elsewhere(b, "rig-a"); ++i)  // its backend gone
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_FALSE(hold_tracker(b, "rig-a", "server b"));  // meanwhile
  EXPECT_FALSE(holds_tracker(a, "rig-a"));
  EXPECT_TRUE(holds_tracker(a, "rig-b"));
  EXPECT_EQ(hold_tracker(a, "rig-a", "server a")->holder, "server b");
}

}  // namespace
}  // namespace handlab::storage
