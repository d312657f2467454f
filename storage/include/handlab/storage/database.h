#pragma once
// The SQLite store. This module is the only code that holds SQL or includes <sqlite3.h>.
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

struct sqlite3;

namespace handlab::storage {

namespace detail {
class Statement;
class WriterTurn;
}  // namespace detail

// Broken storage: carries SQLite's primary and extended result codes.
class StorageError : public std::runtime_error {
 public:
  StorageError(const std::string& what, int code, int extended_code)
      : std::runtime_error(what), code_(code), extended_code_(extended_code) {}
  int code() const { return code_; }
  int extended_code() const { return extended_code_; }
  // A UNIQUE, CHECK or FOREIGN KEY constraint refused the change: the caller's input is at fault.
  bool is_constraint() const { return code_ == 19; }  // SQLITE_CONSTRAINT
  // Another writer holds the database: the same change may succeed when tried again.
  bool is_busy() const { return code_ == 5 || code_ == 6; }  // SQLITE_BUSY, SQLITE_LOCKED
  // The disk of the database is full.
  bool is_full() const { return code_ == 13; }  // SQLITE_FULL

 private:
  int code_;
  int extended_code_;
};

// One connection. Not thread-safe: use one Database per thread (SQLite's WAL mode lets them
// read while one writes). Opening applies the pending numbered migrations in one transaction
// each, so a database is always at a known schema version; a database written by a newer
// HandLab (user_version above ours) is refused rather than misread.
class Database {
 public:
  // path: a file (created if missing; its directory must exist) or ":memory:".
  // Throws StorageError.
  static Database open(const std::string& path);
  // As open, but migrates only up to `version` (for testing upgrades from earlier versions).
  static Database open_at_version(const std::string& path, int version);
  // An existing database as it is: read-only, not migrated (for checks and backups).
  static Database open_read_only(const std::string& path);

  Database(Database&&) noexcept;
  Database& operator=(Database&&) noexcept;
  ~Database();

  int schema_version() const;
  static int latest_schema_version();
  // A value of the meta table; nullopt when absent.
  std::optional<std::string> meta(const std::string& key) const;
  // True when the connection answers a trivial query (for health checks).
  bool healthy() const noexcept;
  // Copies the database into the file `path` (replaced) with SQLite's online backup: one
  // consistent snapshot, taken while others go on writing, as one self-contained file.
  void backup(const std::string& path) const;
  // PRAGMA integrity_check: what is wrong with the file, empty when it is sound.
  std::vector<std::string> integrity_problems() const;
  // Room kept on the database's disk for the few writes that settle what a full disk stopped
  // (a trial's status): a file beside the database (FILE-reserve) of `bytes`, made when it is
  // missing and there is room; release_reserve() frees it once a write failed for want of
  // space. Each is false when nothing was done (an in-memory database, no room, no file).
  static constexpr std::uint64_t kReserveBytes = 1u << 20;
  bool keep_reserve(std::uint64_t bytes = kReserveBytes) const;
  bool release_reserve() const;

  // Internal to this module: the cached prepared statement for `sql`, reset for use.
  detail::Statement& statement(std::string_view sql);
  sqlite3* handle() const { return db_.get(); }

 private:
  explicit Database(sqlite3* db);
  struct Closer {
    void operator()(sqlite3* db) const noexcept;
  };
  std::unique_ptr<sqlite3, Closer> db_;
  std::map<std::string, std::unique_ptr<detail::Statement>, std::less<>> statements_;
};

// A write transaction (BEGIN IMMEDIATE) that rolls back on scope exit unless committed.
// Not nestable. The destructor never throws. The write transactions of one process on one
// database file first take turns (waiting at most the busy timeout), so they follow
// each other at once: SQLite's busy handler would have them poll with sleeps of up to 100 ms,
// the lock going to whoever polls first, and refuse after the busy timeout under many writers.
class Transaction {
 public:
  explicit Transaction(Database& db);
  ~Transaction();
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  void commit();

 private:
  void release_turn() noexcept;
  Database* db_;
  std::shared_ptr<detail::WriterTurn> turn_;
  bool has_turn_;
};

}  // namespace handlab::storage
