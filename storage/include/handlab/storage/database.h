#pragma once
// The store: SQLite (a file, the embedded default) or PostgreSQL (a postgresql:// URL, for
// several servers and workers on one study). This module is the only code that holds SQL or
// includes <sqlite3.h> or <libpq-fe.h>.
#include <chrono>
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
class Connection;
class Statement;
class WriterTurn;
struct GroupCommitAccess;
}  // namespace detail

enum class Engine { sqlite, postgresql };

// True for the values of --db that name a PostgreSQL database (postgresql:// or postgres://).
bool is_postgres_url(std::string_view db);
// The value of --db to show: a URL's password left out (postgresql://user@host/db).
std::string without_password(std::string_view db);

// Broken storage: carries SQLite's primary and extended result codes; on PostgreSQL the
// error's SQLSTATE and the SQLite code of the same kind (constraint, busy, full or error).
class StorageError : public std::runtime_error {
 public:
  StorageError(const std::string& what, int code, int extended_code, std::string sqlstate = "")
      : std::runtime_error(what),
        code_(code),
        extended_code_(extended_code),
        sqlstate_(std::move(sqlstate)) {}
  int code() const { return code_; }
  int extended_code() const { return extended_code_; }
  const std::string& sqlstate() const { return sqlstate_; }
  // A UNIQUE, CHECK or FOREIGN KEY constraint refused the change: the caller's input is at fault.
  bool is_constraint() const { return code_ == 19; }  // SQLITE_CONSTRAINT
  // Another writer holds the database, or (PostgreSQL) a serialization failure or deadlock
  // ended the transaction: the same change may succeed when tried again.
  bool is_busy() const { return code_ == 5 || code_ == 6; }  // SQLITE_BUSY, SQLITE_LOCKED
  // The disk of the database is full.
  bool is_full() const { return code_ == 13; }  // SQLITE_FULL

 private:
  int code_;
  int extended_code_;
  std::string sqlstate_;
};

// One connection. Not thread-safe: use one Database per thread (SQLite's WAL mode and
// PostgreSQL let them read while one writes). Opening applies the pending numbered migrations
// in one transaction each, so a database is always at a known schema version; a database
// written by a newer HandLab (a schema version above ours) is refused rather than misread.
class Database {
 public:
  // path: a file (created if missing; its directory must exist), ":memory:", or a PostgreSQL
  // connection URL (postgresql://user@host/db?sslmode=…; the database must exist).
  // Throws StorageError.
  static Database open(const std::string& path);
  // As open, but migrates only up to `version` (for testing upgrades from earlier versions).
  static Database open_at_version(const std::string& path, int version);
  // An existing database as it is: read-only, not migrated (for checks and backups).
  static Database open_read_only(const std::string& path);

  Database(Database&&) noexcept;
  Database& operator=(Database&&) noexcept;
  ~Database();

  Engine engine() const;
  int schema_version() const;
  static int latest_schema_version();
  // A value of the meta table; nullopt when absent.
  std::optional<std::string> meta(const std::string& key) const;
  // True when the connection answers a trivial query (for health checks).
  bool healthy() const noexcept;
  // Copies the database into the file `path` (replaced) with SQLite's online backup: one
  // consistent snapshot, taken while others go on writing, as one self-contained file.
  // PostgreSQL's are pg_dump's: refused there.
  void backup(const std::string& path) const;
  // PRAGMA integrity_check: what is wrong with the file, empty when it is sound (PostgreSQL
  // checks its own pages: always empty there).
  std::vector<std::string> integrity_problems() const;
  // Room kept on the database's disk for the few writes that settle what a full disk stopped
  // (a trial's status): a file beside the database (FILE-reserve) of `bytes`, made when it is
  // missing and there is room; release_reserve() frees it once a write failed for want of
  // space. Each is false when nothing was done (in memory or PostgreSQL, no room, no file).
  static constexpr std::uint64_t kReserveBytes = 1u << 20;
  bool keep_reserve(std::uint64_t bytes = kReserveBytes) const;
  bool release_reserve() const;

  // A lock of `name` across every process on the database, held by this connection until
  // unlock() or the connection ends: a process that dies lets go at once (PostgreSQL's advisory
  // locks). try_lock takes it alone, or is false when another connection holds it; lock_shared
  // takes it beside other sharers, waiting for one that holds it alone (StorageError busy after
  // the busy timeout). Taking a lock held already does nothing. SQLite (one host's file) has no
  // locks: always granted there.
  bool try_lock(std::string_view name);
  void lock_shared(std::string_view name);
  void unlock(std::string_view name);
  // Whether another connection holds it (alone or shared), looked up without taking it: false
  // on SQLite.
  bool lock_held_elsewhere(std::string_view name);
  // Whether this connection holds it now (a lost connection is made again first, and its locks
  // taken again unless another connection took one meanwhile): true on SQLite.
  bool holds(std::string_view name);
  // Within a write transaction: waits for the lock of `name` and holds it until the transaction
  // ends (PostgreSQL's transaction-scoped advisory lock; StorageError busy after the busy
  // timeout), so that transactions that write alongside others still follow each other where
  // they touch the same thing. SQLite's write transactions are alone anyway: nothing to wait for.
  void lock_for_transaction(std::string_view name);

  // PostgreSQL's LISTEN/NOTIFY: listen() subscribes this connection to `channel`; notifications()
  // waits up to `timeout` and returns the payloads that came meanwhile (or before). SQLite has
  // none: empty at once. Throws StorageError when the connection is lost.
  void listen(std::string_view channel);
  std::vector<std::string> notifications(std::chrono::milliseconds timeout);

  // Runs SQL without parameters or results (for tools, and tests that damage rows on purpose).
  void execute(const std::string& sql);
  // True while a transaction is open on this connection.
  bool in_transaction() const;

  // Internal to this module: the cached prepared statement for `sql`, reset for use.
  detail::Statement& statement(std::string_view sql) const;
  detail::Connection& connection() const { return *db_; }
  // Rows changed by the last INSERT, UPDATE or DELETE.
  std::int64_t changes() const;
  // The SQLite connection (for tests that look at the file's rows); nullptr on PostgreSQL.
  sqlite3* handle() const;

 private:
  friend struct detail::GroupCommitAccess;
  explicit Database(std::unique_ptr<detail::Connection> db);
  std::unique_ptr<detail::Connection> db_;
  mutable std::map<std::string, std::unique_ptr<detail::Statement>, std::less<>> statements_;
  std::shared_ptr<void> group_;  // what group commit keeps for this connection while it lives
};

// A write transaction that rolls back on scope exit unless committed: BEGIN IMMEDIATE on
// SQLite; on PostgreSQL a transaction that first takes the database's write lock (an advisory
// lock), so writers follow each other as on SQLite, whichever server or worker they are in
// (unless Writers::alongside). Not nestable; commit() once. The destructor never throws. The
// write transactions of one process on one database first take turns, in the order they asked
// (waiting at most the busy timeout), so they follow each other at once: SQLite's busy handler
// would have them poll with sleeps of up to 100 ms, the lock going to whoever polls first, and
// refuse after the busy timeout under many writers.
class Transaction {
 public:
  // alongside: on PostgreSQL, a transaction that waits only for the writers of the rows it
  // writes (row locks, constraints), not for every other (as appends of new rows that nothing
  // reads back before they are committed); on SQLite the same as one_at_a_time.
  enum class Writers { one_at_a_time, alongside };
  explicit Transaction(Database& db, Writers writers = Writers::one_at_a_time);
  ~Transaction();
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  void commit();

 private:
  void release_turn() noexcept;
  Database* db_;
  bool alone_;
  std::shared_ptr<detail::WriterTurn> turn_;
  bool has_turn_;
};

}  // namespace handlab::storage
