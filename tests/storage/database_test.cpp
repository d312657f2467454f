#include <gtest/gtest.h>
#include <handlab/storage/database.h>
#include <handlab/storage/pool.h>
#include <sqlite3.h>
#include <unistd.h>

#include <cstdlib>

#include "test_data.h"
#include "test_database.h"

namespace handlab::storage {
namespace {

TEST(Database, InMemoryIsMigratedToTheLatestVersion) {
  const Database db = Database::open(test::fresh_database());
  EXPECT_GE(Database::latest_schema_version(), 1);
  EXPECT_EQ(db.schema_version(), Database::latest_schema_version());
  EXPECT_TRUE(db.meta("created_at").has_value());
  EXPECT_FALSE(db.meta("no such key").has_value());
  EXPECT_TRUE(db.healthy());
}

TEST(Database, ReopeningKeepsItsDataAndVersion) {
  test::TempDir dir;
  const std::string path =
      test::postgres_host() ? test::fresh_database() : (dir / "h.sqlite").string();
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

TEST(Database, OnPostgresRefusesADatabaseFromANewerHandLab) {
  if (!test::postgres_host()) GTEST_SKIP() << "runs under tests/support/with_postgres";
  const std::string url = test::fresh_database();
  Database::open(url).execute("UPDATE handlab_schema_version SET version = " +
                              std::to_string(Database::latest_schema_version() + 1));
  try {
    Database::open(url);
    FAIL() << "opened a newer database";
  } catch (const StorageError& e) {
    EXPECT_EQ(e.code(), SQLITE_MISMATCH);
    EXPECT_NE(std::string(e.what()).find("newer"), std::string::npos);
  }
}

TEST(Database, OnPostgresAMissingDatabaseIsAStorageErrorThatNamesIt) {
  if (!test::postgres_host()) GTEST_SKIP() << "runs under tests/support/with_postgres";
  try {
    Database::open(test::postgres_url("no_such_study"));
    FAIL() << "opened";
  } catch (const StorageError& e) {
    EXPECT_EQ(e.code(), SQLITE_CANTOPEN);
    EXPECT_NE(std::string(e.what()).find("'no_such_study'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("createdb no_such_study"), std::string::npos) << e.what();
  }
  try {  // no server on that socket
    Database::open("postgresql://handlab@/study?host=/nonexistent-handlab-sockets");
    FAIL() << "opened";
  } catch (const StorageError& e) {
    EXPECT_NE(std::string(e.what()).find("?host=DIR"), std::string::npos) << e.what();
  }
}

// A server restart or failover drops connections: the statement that meets the drop fails as
// busy (try again), the next one connects again; within a transaction it is never made again.
TEST(Database, OnPostgresALostConnectionIsMadeAgainBetweenTransactions) {
  if (!test::postgres_host()) GTEST_SKIP() << "runs under tests/support/with_postgres";
  const std::string url = test::fresh_database();
  const std::string name = url.substr(url.find("@/") + 2, url.find('?') - url.find("@/") - 2);
  const auto drop_connections = [&] {
    test::postgres_command(
        "SELECT pg_terminate_backend(pid, 5000) FROM pg_stat_activity WHERE datname = '" + name +
        "'");
  };
  Database db = Database::open(url);
  const auto created = db.meta("created_at");
  ASSERT_TRUE(created);
  drop_connections();
  try {
    db.meta("created_at");
    FAIL() << "a dropped connection answered";
  } catch (const StorageError& e) {
    EXPECT_TRUE(e.is_busy()) << e.what();
  }
  EXPECT_EQ(db.meta("created_at"), created);  // connected again, its statement prepared again
  EXPECT_TRUE(db.healthy());

  {
    Transaction tx(db);
    drop_connections();
    EXPECT_THROW(db.meta("created_at"), StorageError);
    EXPECT_THROW(db.meta("created_at"), StorageError) << "not connected again mid-transaction";
    EXPECT_THROW(tx.commit(), StorageError);
  }
  EXPECT_EQ(db.meta("created_at"), created);
}

// Issue 18 item 4: a study database between sites over TLS, chosen by the URL's sslmode
// (libpq's): verify-full against the CA of the server's certificate connects; the same server
// under a name its certificate does not hold, or without TLS (which it rejects), does not.
TEST(Database, OnPostgresSslmodeInTheUrlConnectsOverVerifiedTls) {
  const char* port = std::getenv("HANDLAB_TEST_POSTGRES_PORT");
  if (!port || !*port) GTEST_SKIP() << "runs under tests/support/with_postgres --tls";
  const std::string name = "handlab_tls_" + std::to_string(::getpid());
  test::postgres_command("CREATE DATABASE " + name);
  const std::string ca = test::data_path("tls/localhost.crt").string();
  const auto url = [&](const std::string& host, const std::string& mode) {
    return "postgresql://handlab@" + host + ":" + port + "/" + name + "?sslmode=" + mode +
           "&sslrootcert=" + ca;
  };
  {
    Database db = Database::open(url("127.0.0.1", "verify-full"));  // migrated over TLS
    EXPECT_EQ(db.schema_version(), Database::latest_schema_version());
    EXPECT_TRUE(db.healthy());
  }
  const auto refused = [](const std::string& u) {
    try {
      Database::open(u);
      return std::string("opened");
    } catch (const StorageError& e) {
      return std::string(e.what());
    }
  };
  EXPECT_NE(refused(url("127.0.0.2", "verify-full")).find("does not match host name"),
            std::string::npos);
  EXPECT_NE(refused(url("127.0.0.1", "disable")).find("no encryption"), std::string::npos);
}

TEST(Database, AUrlLibpqCannotReadIsAStorageError) {
  for (const char* url : {"postgresql://lab@/study?host=/tmp&bogus=1",
                          "postgresql://lab@[::1/study", "postgresql://lab@/study?host=%zz"}) {
    try {
      Database::open(url);
      FAIL() << "opened " << url;
    } catch (const StorageError& e) {
      EXPECT_EQ(e.code(), SQLITE_CANTOPEN) << url;
      EXPECT_NE(std::string(e.what()).find("open PostgreSQL"), std::string::npos) << e.what();
    }
  }
}

TEST(Database, PostgresUrlsAreToldFromPaths) {
  EXPECT_TRUE(is_postgres_url("postgresql://u@host/db"));
  EXPECT_TRUE(is_postgres_url("postgres:///db?host=/tmp"));
  EXPECT_FALSE(is_postgres_url("postgresql.sqlite"));
  EXPECT_FALSE(is_postgres_url(":memory:"));
}

TEST(Database, AUrlIsShownWithoutItsPassword) {
  EXPECT_EQ(without_password("postgresql://lab:s3cr%40t@db.example.org:5432/study?sslmode=require"),
            "postgresql://lab@db.example.org:5432/study?sslmode=require");
  EXPECT_EQ(without_password("postgresql://lab@db/study"), "postgresql://lab@db/study");
  EXPECT_EQ(without_password("postgresql://db:5432/study"), "postgresql://db:5432/study");
  EXPECT_EQ(without_password("postgres:///study?host=/tmp&user=a@b"),
            "postgres:///study?host=/tmp&user=a@b");
  EXPECT_EQ(without_password("data/h:1.sqlite"), "data/h:1.sqlite");
  EXPECT_EQ(without_password("postgresql://lab@db/study?password=s3cret&sslmode=require"),
            "postgresql://lab@db/study?sslmode=require");
  EXPECT_EQ(without_password("postgresql://lab:pw@db/study?password=s3cret"),
            "postgresql://lab@db/study");
}

}  // namespace
}  // namespace handlab::storage

namespace handlab::storage {
namespace {

// Recorders' connections kept between trials: given back and reused (a connection's own
// temporary table tells which it is), at most the count kept ready; one given back
// mid-transaction is closed, not reused.
TEST(ConnectionPool, ReusesTheConnectionsGivenBackUpToItsCount) {
  test::TempDir dir;
  ConnectionPool pool(test::shared_database(dir / "pool.db"));
  const auto marked = [](Database& db) {
    try {
      db.execute("SELECT x FROM marked");
      return true;
    } catch (const StorageError&) {
      return false;
    }
  };
  pool.keep_ready(1);
  { pool.take()->execute("CREATE TEMP TABLE marked (x INTEGER)"); }
  {
    auto a = pool.take();
    EXPECT_TRUE(marked(*a)) << "the one given back";
    auto b = pool.take();
    EXPECT_FALSE(marked(*b)) << "a new one beside it";
  }  // b, given back first, is one too many: closed
  {
    auto a = pool.take();
    EXPECT_TRUE(marked(*a));
    a->execute("BEGIN");
  }
  EXPECT_FALSE(marked(*pool.take())) << "given back mid-transaction: closed";
}

}  // namespace
}  // namespace handlab::storage
