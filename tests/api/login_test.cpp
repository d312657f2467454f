// First run (issue 15 item 10): a database without tokens gets one admin login code, made from
// the kernel's random source, stored only as its SHA-256 and exchanged once.
#include <gtest/gtest.h>
#include <handlab/api/auth.h>
#include <handlab/storage/access.h>
#include <sqlite3.h>

#include <atomic>
#include <filesystem>
#include <thread>

#include "test_database.h"

namespace handlab::api {
namespace {

TEST(Login, AnEmptyDatabaseGetsOneCodeThatBecomesAnAdminTokenOnce) {
  storage::Database db = storage::Database::open(test::fresh_database());
  const auto code = first_run_login_code(db);
  ASSERT_TRUE(code);
  EXPECT_TRUE(code->starts_with("lc_"));
  EXPECT_EQ(code->size(), 3u + 64u);
  EXPECT_FALSE(first_run_login_code(db)) << "a second start within minutes makes none";

  // Only the hash is stored (looked at in SQLite's file).
  if (sqlite3* raw = db.handle()) {
    sqlite3_stmt* s = nullptr;
    ASSERT_EQ(sqlite3_prepare_v2(raw, "SELECT hash FROM login_codes", -1, &s, nullptr), 0);
    ASSERT_EQ(sqlite3_step(s), SQLITE_ROW);
    const std::string stored(static_cast<const char*>(sqlite3_column_blob(s, 0)),
                             static_cast<std::size_t>(sqlite3_column_bytes(s, 0)));
    sqlite3_finalize(s);
    EXPECT_EQ(stored, token_hash(*code));
    EXPECT_EQ(stored.find(code->substr(3)), std::string::npos);
  }

  EXPECT_FALSE(redeem_login_code(db, "lc_" + std::string(64, '0')));
  const auto token = redeem_login_code(db, *code);
  ASSERT_TRUE(token);
  const auto who = authenticate(db, *token);
  ASSERT_TRUE(who);
  EXPECT_EQ(who->role, Role::admin);
  EXPECT_FALSE(redeem_login_code(db, *code)) << "a code is used once";
  EXPECT_FALSE(first_run_login_code(db)) << "tokens exist now";
}

TEST(Login, ACodeIsRefusedOnceItIsOldOrATokenExists) {
  storage::Database db = storage::Database::open(test::fresh_database());
  const auto old = first_run_login_code(db);
  ASSERT_TRUE(old);
  db.execute("UPDATE login_codes SET created_at = '2000-01-01T00:00:00Z'");
  EXPECT_FALSE(redeem_login_code(db, *old)) << "over an hour old";
  const auto fresh = first_run_login_code(db);  // a later start replaces it
  ASSERT_TRUE(fresh);
  EXPECT_FALSE(redeem_login_code(db, *old));
  create_token(db, "lab laptop", Role::experimenter, random_token(), "test");
  EXPECT_FALSE(redeem_login_code(db, *fresh)) << "no longer a first run";
}

TEST(Login, TwoServersStartingTogetherMakeOneCode) {
  const auto file = std::filesystem::temp_directory_path() / "handlab-login-test.sqlite";
  std::filesystem::remove(file);
  const std::string path = test::shared_database(file);
  storage::Database::open(path);  // migrated once
  std::atomic<int> made{0};
  std::vector<std::thread> starts;
  for (int i = 0; i < 4; ++i)
    starts.emplace_back([&] {
      storage::Database db = storage::Database::open(path);
      if (first_run_login_code(db)) ++made;
    });
  for (auto& t : starts) t.join();
  EXPECT_EQ(made, 1);
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(file.string() + suffix);
}

}  // namespace
}  // namespace handlab::api
