#pragma once
// Internal: one connection to SQLite or PostgreSQL and its prepared statements, used by the
// repository files of this module. Statements are written in SQLite's SQL with `?N` parameters;
// the PostgreSQL side numbers them `$N` (postgres.cpp holds every difference of dialect).
#include <handlab/storage/database.h>

#include <bit>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace handlab::storage::detail {

// How long a connection waits for another one's write lock.
inline constexpr int kBusyTimeoutMs = 5000;

// A migration whose SQLite statements cannot run on PostgreSQL (a table rebuilt because SQLite
// cannot alter it) gives PostgreSQL's after this line; the rest is translated (postgres.cpp).
inline constexpr std::string_view kPostgresVariant = "-- handlab: on PostgreSQL instead\n";

// A prepared statement, reset and cleared for each use (Database caches them by SQL text).
class Statement {
 public:
  virtual ~Statement() = default;

  virtual Statement& reset() = 0;  // ready to bind and step again
  // Binds by 1-based index; returns *this for chaining.
  virtual Statement& bind(int i, std::int64_t v) = 0;
  Statement& bind(int i, int v) { return bind(i, static_cast<std::int64_t>(v)); }
  virtual Statement& bind(int i, double v) = 0;
  virtual Statement& bind(int i, std::string_view v) = 0;
  Statement& bind(int i, const char* v) { return bind(i, std::string_view(v)); }
  Statement& bind(int i, const std::string& v) { return bind(i, std::string_view(v)); }
  // The bytes must stay valid until the statement has stepped.
  virtual Statement& bind_blob(int i, std::span<const std::byte> v) = 0;
  template <class T>
  Statement& bind(int i, const std::optional<T>& v) {
    return v ? bind(i, *v) : bind_null(i);
  }
  virtual Statement& bind_null(int i) = 0;

  virtual bool step() = 0;  // true: a row is ready; false: done. Throws StorageError.
  void run() { step(); }
  // Runs an INSERT … RETURNING id and gives the new row's id.
  std::int64_t returned_id();

  virtual std::int64_t int64(int col) const = 0;
  virtual double real(int col) const = 0;
  virtual std::string text(int col) const = 0;
  virtual bool is_null(int col) const = 0;
  // Valid until the next step or reset.
  virtual std::span<const std::byte> blob(int col) const = 0;
  std::optional<std::string> opt_text(int col) const;
  std::optional<double> opt_real(int col) const;
  std::optional<std::int64_t> opt_int64(int col) const;
};

// One open connection of either engine.
class Connection {
 public:
  virtual ~Connection() = default;
  virtual Engine engine() const = 0;
  virtual std::unique_ptr<Statement> prepare(std::string_view sql) = 0;
  // Runs statements without parameters or results (migrations, transaction control).
  virtual void exec(std::string_view sql, const std::string& what) = 0;
  // Rows changed by the last INSERT, UPDATE or DELETE.
  virtual std::int64_t changes() const = 0;
  // False once an error has ended the transaction that was open (SQLite: disk full, I/O).
  virtual bool in_transaction() const = 0;
  // What names the database of this connection within this process: its file or connection
  // string, or for an in-memory database the connection itself.
  virtual std::string key() const = 0;
  // The URL to open another connection to the same database (PostgreSQL); "" for none.
  virtual std::string url() const { return ""; }
  // Begins a write transaction that waits for every other writer to this database (SQLite:
  // BEGIN IMMEDIATE; PostgreSQL: a transaction-scoped advisory lock), or, `alone` false, only for
  // those of the rows it writes (PostgreSQL; SQLite has one writer at a time whatever).
  virtual void begin_write(bool alone) = 0;
  // Ends the transaction begin_write began. commit() throws when it could not commit (the
  // transaction is then rolled back); rollback() never throws.
  virtual void commit() = 0;
  virtual void rollback() noexcept = 0;
  virtual int schema_version() = 0;
  // Within a transaction: records the version a migration brought the schema to.
  virtual void set_schema_version(int version) = 0;
  // A migration's SQL in this engine's dialect.
  virtual std::string migration_sql(std::string_view sqlite_sql) const = 0;
  // A consistent view over several statements: begins one (nesting in a caller's
  // transaction) and ends it.
  virtual void begin_snapshot() = 0;
  virtual void end_snapshot() noexcept = 0;
  // Session locks: held until unlocked or the connection ends (PostgreSQL's advisory locks,
  // taken again when a lost connection is made again), exclusive (try_lock: at once or false) or
  // shared (lock_shared: waits for an exclusive holder, busy after the timeout). Taking one held
  // already does nothing. SQLite has none: always granted.
  virtual bool try_lock(std::int64_t) { return true; }
  virtual void lock_shared(std::int64_t) {}
  virtual void unlock(std::int64_t) {}
  // Whether another connection holds the lock (alone or shared), looked up without taking it.
  virtual bool lock_held_elsewhere(std::int64_t) { return false; }
  // Whether this connection holds it now: a connection found lost is made again first (its
  // locks taken again, unless another took one meanwhile).
  virtual bool holds(std::int64_t) { return true; }
  // Within a write transaction: a lock held until it ends, waited for (busy after the timeout).
  virtual void lock_for_transaction(std::int64_t) {}
  // PostgreSQL's LISTEN/NOTIFY: listen subscribes this connection to `channel`; notifications
  // waits up to `timeout` for some and returns their payloads. SQLite has none: empty at once.
  virtual void listen(std::string_view) {}
  virtual std::vector<std::string> notifications(std::chrono::milliseconds) { return {}; }
  virtual sqlite3* sqlite() const { return nullptr; }
};

std::unique_ptr<Connection> open_sqlite(const std::string& path, bool read_only);
std::unique_ptr<Connection> open_postgres(const std::string& url, bool read_only);

// Little-endian byte views of arrays, for the sample blobs (x86-64 and ARM64 are little-endian).
template <class T>
std::span<const std::byte> bytes(std::span<const T> v) {
  static_assert(std::endian::native == std::endian::little);
  return std::as_bytes(v);
}

}  // namespace handlab::storage::detail
