#include <handlab/storage/database.h>
#include <sqlite3.h>

#include "migrations.h"

namespace handlab::storage {
namespace {

[[noreturn]] void fail(sqlite3* db, const std::string& what, int code) {
  const int extended = db ? sqlite3_extended_errcode(db) : code;
  throw StorageError(what + ": " + (db ? sqlite3_errmsg(db) : sqlite3_errstr(code)), code,
                     extended);
}

void exec(sqlite3* db, const char* sql, const std::string& what) {
  if (const int rc = sqlite3_exec(db, sql, nullptr, nullptr, nullptr); rc != SQLITE_OK)
    fail(db, what, rc);
}

// A prepared statement, finalised on scope exit.
class Statement {
 public:
  Statement(sqlite3* db, const char* sql) : db_(db) {
    if (const int rc = sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr); rc != SQLITE_OK)
      fail(db, std::string("prepare ") + sql, rc);
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  bool step() {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    fail(db_, "step", rc);
  }
  sqlite3_stmt* get() { return stmt_; }

 private:
  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
};

int user_version(sqlite3* db) {
  Statement s(db, "PRAGMA user_version");
  return s.step() ? sqlite3_column_int(s.get(), 0) : 0;
}

// A transaction that rolls back unless committed.
class Transaction {
 public:
  explicit Transaction(sqlite3* db) : db_(db) { exec(db, "BEGIN IMMEDIATE", "begin transaction"); }
  ~Transaction() {
    if (db_) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
  }
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  void commit() {
    exec(db_, "COMMIT", "commit");
    db_ = nullptr;
  }

 private:
  sqlite3* db_;
};

void migrate(sqlite3* db) {
  const int current = user_version(db);
  if (current > Database::latest_schema_version())
    throw StorageError("database schema version " + std::to_string(current) +
                           " is newer than this HandLab supports (" +
                           std::to_string(Database::latest_schema_version()) + ")",
                       SQLITE_MISMATCH, SQLITE_MISMATCH);
  for (const auto& m : detail::migrations()) {
    if (m.number <= current) continue;
    Transaction tx(db);
    exec(db, std::string(m.sql).c_str(), "migration " + std::string(m.name));
    exec(db, ("PRAGMA user_version = " + std::to_string(m.number)).c_str(), "set user_version");
    tx.commit();
  }
}

}  // namespace

void Database::Closer::operator()(sqlite3* db) const noexcept { sqlite3_close_v2(db); }

Database::Database(sqlite3* db) : db_(db) {}
Database::Database(Database&&) noexcept = default;
Database& Database::operator=(Database&&) noexcept = default;
Database::~Database() = default;

Database Database::open(const std::string& path) {
  sqlite3* raw = nullptr;
  const int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX;
  const int rc = sqlite3_open_v2(path.c_str(), &raw, flags, nullptr);
  Database db(raw);  // closes on every exit below
  if (rc != SQLITE_OK) fail(raw, "open " + path, rc);
  sqlite3_extended_result_codes(raw, 1);
  sqlite3_busy_timeout(raw, 5000);
  exec(raw, "PRAGMA foreign_keys = ON", "enable foreign keys");
  if (path != ":memory:") exec(raw, "PRAGMA journal_mode = WAL", "enable WAL");
  exec(raw, "PRAGMA synchronous = NORMAL", "set synchronous");
  migrate(raw);
  return db;
}

int Database::schema_version() const { return user_version(db_.get()); }

int Database::latest_schema_version() {
  const auto& all = detail::migrations();
  return all.empty() ? 0 : all.back().number;
}

std::optional<std::string> Database::meta(const std::string& key) const {
  Statement s(db_.get(), "SELECT value FROM meta WHERE key = ?1");
  sqlite3_bind_text(s.get(), 1, key.c_str(), static_cast<int>(key.size()), SQLITE_TRANSIENT);
  if (!s.step()) return std::nullopt;
  return std::string(reinterpret_cast<const char*>(sqlite3_column_text(s.get(), 0)));
}

bool Database::healthy() const noexcept {
  try {
    Statement s(db_.get(), "SELECT 1");
    return s.step();
  } catch (...) {
    return false;
  }
}

}  // namespace handlab::storage
