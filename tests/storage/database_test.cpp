#include <gtest/gtest.h>
#include <handlab/storage/database.h>
#include <sqlite3.h>

#include "test_data.h"

namespace handlab::storage {
namespace {

TEST(Database, InMemoryIsMigratedToTheLatestVersion) {
  const Database db = Database::open(":memory:");
  EXPECT_GE(Database::latest_schema_version(), 1);
  EXPECT_EQ(db.schema_version(), Database::latest_schema_version());
  EXPECT_TRUE(db.meta("created_at").has_value());
  EXPECT_FALSE(db.meta("no such key").has_value());
  EXPECT_TRUE(db.healthy());
}

TEST(Database, ReopeningAFileKeepsItsDataAndVersion) {
  test::TempDir dir;
  const std::string path = (dir / "h.sqlite").string();
  std::string created;
  {
    const Database db = Database::open(path);
    created = *db.meta("created_at");
  }
  const Database again = Database::open(path);
  EXPECT_EQ(*again.meta("created_at"), created);  // migrations ran once
  EXPECT_EQ(again.schema_version(), Database::latest_schema_version());
}

TEST(Database, RefusesADatabaseFromANewerHandLab) {
  test::TempDir dir;
  const std::string path = (dir / "future.sqlite").string();
  sqlite3* raw = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &raw), SQLITE_OK);
  const std::string sql =
      "PRAGMA user_version = " + std::to_string(Database::latest_schema_version() + 1);
  ASSERT_EQ(sqlite3_exec(raw, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(raw);
  try {
    Database::open(path);
    FAIL() << "opened a newer database";
  } catch (const StorageError& e) {
    EXPECT_EQ(e.code(), SQLITE_MISMATCH);
    EXPECT_NE(std::string(e.what()).find("newer"), std::string::npos);
  }
}

TEST(Database, UnopenablePathIsAStorageErrorWithCodes) {
  try {
    Database::open("/nonexistent-dir/for/sure/h.sqlite");
    FAIL() << "opened";
  } catch (const StorageError& e) {
    EXPECT_EQ(e.code(), SQLITE_CANTOPEN);
    EXPECT_EQ(e.extended_code() & 0xff, SQLITE_CANTOPEN);
  }
}

}  // namespace
}  // namespace handlab::storage
