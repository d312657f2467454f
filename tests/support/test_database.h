#pragma once
// The database a storage, api or server test runs on: SQLite in memory, or, when the test runs
// under tests/support/with_postgres (which sets HANDLAB_TEST_POSTGRES_HOST), a new database of
// that throwaway PostgreSQL cluster, already migrated.
#include <filesystem>
#include <optional>
#include <string>

namespace handlab::test {

// The cluster's socket directory when the tests run on PostgreSQL.
std::optional<std::string> postgres_host();

// A new, empty, migrated database for one test: ":memory:" or a postgresql:// URL.
std::string fresh_database();
// A database several connections or processes share: the SQLite file `file` (not created), or
// a new, migrated PostgreSQL database.
std::string shared_database(const std::filesystem::path& file);

// The URL of database `name` of the test cluster (which must be running).
std::string postgres_url(const std::string& name);

// Runs one SQL command on the test cluster's `postgres` database (CREATE DATABASE and such; a
// query's rows are dropped).
void postgres_command(const std::string& sql);

}  // namespace handlab::test
