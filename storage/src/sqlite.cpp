// The SQLite engine: a file (WAL, synchronous FULL) or an in-memory database.
#include <fcntl.h>
#include <sqlite3.h>
#include <unistd.h>

#include <cstdint>
#include <string>

#include "sql.h"

namespace handlab::storage::detail {

[[noreturn]] void fail(sqlite3* db, const std::string& what, int code) {
  const int extended = db ? sqlite3_extended_errcode(db) : code;
  throw StorageError(what + ": " + (db ? sqlite3_errmsg(db) : sqlite3_errstr(code)), code & 0xff,
                     extended);
}

namespace {

class SqliteStatement final : public Statement {
 public:
  SqliteStatement(sqlite3* db, std::string_view sql) : db_(db) {
    const int rc = sqlite3_prepare_v3(db, sql.data(), static_cast<int>(sql.size()),
                                      SQLITE_PREPARE_PERSISTENT, &stmt_, nullptr);
    if (rc != SQLITE_OK) fail(db, "prepare " + std::string(sql), rc);
  }
  ~SqliteStatement() override { sqlite3_finalize(stmt_); }
  SqliteStatement(const SqliteStatement&) = delete;
  SqliteStatement& operator=(const SqliteStatement&) = delete;

  Statement& reset() override {
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
    return *this;
  }
  Statement& bind(int i, std::int64_t v) override {
    sqlite3_bind_int64(stmt_, i, v);
    return *this;
  }
  Statement& bind(int i, double v) override {
    sqlite3_bind_double(stmt_, i, v);
    return *this;
  }
  Statement& bind(int i, std::string_view v) override {
    sqlite3_bind_text(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  Statement& bind_blob(int i, std::span<const std::byte> v) override {
    sqlite3_bind_blob64(stmt_, i, v.data(), v.size(), SQLITE_STATIC);  // valid until step()
    return *this;
  }
  Statement& bind_null(int i) override {
    sqlite3_bind_null(stmt_, i);
    return *this;
  }
  using Statement::bind;

  bool step() override {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    const std::string sql = sqlite3_sql(stmt_);
    sqlite3_reset(stmt_);
    fail(db_, sql.substr(0, sql.find_first_of("(\n")), rc);
  }

  std::int64_t int64(int col) const override { return sqlite3_column_int64(stmt_, col); }
  double real(int col) const override { return sqlite3_column_double(stmt_, col); }
  bool is_null(int col) const override { return sqlite3_column_type(stmt_, col) == SQLITE_NULL; }
  std::string text(int col) const override {
    const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(stmt_, col));
    return p ? std::string(p, static_cast<std::size_t>(sqlite3_column_bytes(stmt_, col))) : "";
  }
  std::span<const std::byte> blob(int col) const override {
    const auto* p = static_cast<const std::byte*>(sqlite3_column_blob(stmt_, col));
    return {p, static_cast<std::size_t>(sqlite3_column_bytes(stmt_, col))};
  }

 private:
  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
};

class SqliteConnection final : public Connection {
 public:
  explicit SqliteConnection(sqlite3* db) : db_(db) {}
  ~SqliteConnection() override { sqlite3_close_v2(db_); }
  SqliteConnection(const SqliteConnection&) = delete;
  SqliteConnection& operator=(const SqliteConnection&) = delete;

  Engine engine() const override { return Engine::sqlite; }
  std::unique_ptr<Statement> prepare(std::string_view sql) override {
    return std::make_unique<SqliteStatement>(db_, sql);
  }
  void exec(std::string_view sql, const std::string& what) override {
    const std::string text(sql);
    if (const int rc = sqlite3_exec(db_, text.c_str(), nullptr, nullptr, nullptr); rc != SQLITE_OK)
      fail(db_, what, rc);
  }
  std::int64_t changes() const override { return sqlite3_changes64(db_); }
  bool in_transaction() const override { return !sqlite3_get_autocommit(db_); }
  std::string key() const override {
    const char* file = sqlite3_db_filename(db_, "main");
    return file && *file ? std::string(file)
                         : "memory " + std::to_string(reinterpret_cast<std::uintptr_t>(db_));
  }
  void begin_write(bool) override { exec("BEGIN IMMEDIATE", "begin transaction"); }
  void commit() override {
    try {
      exec("COMMIT", "commit");
    } catch (...) {
      rollback();
      throw;
    }
  }
  void rollback() noexcept override { sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr); }
  int schema_version() override {
    SqliteStatement s(db_, "PRAGMA user_version");
    return s.step() ? static_cast<int>(s.int64(0)) : 0;
  }
  void set_schema_version(int version) override {
    exec("PRAGMA user_version = " + std::to_string(version), "set user_version");
  }
  std::string migration_sql(std::string_view sql) const override {
    // A migration's PostgreSQL variant, if it has one, follows its SQLite statements.
    return std::string(sql.substr(0, sql.find(kPostgresVariant)));
  }
  void begin_snapshot() override { exec("SAVEPOINT snapshot", "begin snapshot"); }
  void end_snapshot() noexcept override {
    sqlite3_exec(db_, "RELEASE snapshot", nullptr, nullptr, nullptr);
  }
  sqlite3* sqlite() const override { return db_; }

 private:
  sqlite3* db_;
};

}  // namespace

std::unique_ptr<Connection> open_sqlite(const std::string& path, bool read_only) {
  sqlite3* raw = nullptr;
  const int flags =
      (read_only ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE) |
      SQLITE_OPEN_NOMUTEX;
  const int rc = sqlite3_open_v2(path.c_str(), &raw, flags, nullptr);
  auto db = std::make_unique<SqliteConnection>(raw);  // closes on every exit below
  if (rc != SQLITE_OK) fail(raw, "open " + path, rc);
  sqlite3_extended_result_codes(raw, 1);
  sqlite3_busy_timeout(raw, kBusyTimeoutMs);
  if (read_only) return db;
  db->exec("PRAGMA foreign_keys = ON", "enable foreign keys");
  if (path != ":memory:") db->exec("PRAGMA journal_mode = WAL", "enable WAL");
  // FULL: a commit is on disk when it returns, so a power cut or an OS crash keeps every stored
  // chunk (NORMAL in WAL mode keeps them only through an application crash).
  db->exec("PRAGMA synchronous = FULL", "set synchronous");
  return db;
}

}  // namespace handlab::storage::detail

namespace handlab::storage {

using detail::fail;

// What only SQLite's files have: the online backup, the integrity check, the reserve file.

void Database::backup(const std::string& path) const {
  if (!handle()) throw StorageError("a PostgreSQL database is backed up with pg_dump", 1, 1);
  sqlite3* raw = nullptr;
  const int rc =
      sqlite3_open_v2(path.c_str(), &raw,
                      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  const std::unique_ptr<sqlite3, int (*)(sqlite3*)> to(raw, sqlite3_close_v2);
  if (rc != SQLITE_OK) fail(raw, "open " + path, rc);
  sqlite3_backup* copy = sqlite3_backup_init(raw, "main", handle(), "main");
  if (!copy) fail(raw, "backup to " + path, sqlite3_errcode(raw));
  // Every page in one step, so in one read transaction: a consistent snapshot that writers
  // (WAL) do not wait for. Copied in several steps, each commit of a recording trial between
  // two steps would restart the copy.
  int step = SQLITE_BUSY;
  for (int attempt = 0; attempt < 100 && (step == SQLITE_BUSY || step == SQLITE_LOCKED);
       ++attempt) {
    if (attempt) sqlite3_sleep(50);
    step = sqlite3_backup_step(copy, -1);
  }
  const int finished = sqlite3_backup_finish(copy);
  if (step != SQLITE_DONE) fail(raw, "backup to " + path, step);
  if (finished != SQLITE_OK) fail(raw, "backup to " + path, finished);
  // The copy keeps the source's WAL mode in its header: a rollback journal makes it one file.
  if (sqlite3_exec(raw, "PRAGMA journal_mode = DELETE", nullptr, nullptr, nullptr) != SQLITE_OK)
    fail(raw, "backup to " + path, sqlite3_errcode(raw));
}

namespace {

std::string reserve_path(sqlite3* db) {
  const char* file = db ? sqlite3_db_filename(db, "main") : nullptr;
  return file && *file ? std::string(file) + "-reserve" : std::string();
}
}  // namespace

bool Database::keep_reserve(std::uint64_t bytes) const {
  const std::string path = reserve_path(handle());
  if (path.empty()) return false;
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return false;  // kept already (EEXIST), or cannot be made
  const bool made = posix_fallocate(fd, 0, static_cast<off_t>(bytes)) == 0;
  ::close(fd);
  if (!made) ::unlink(path.c_str());  // no room for it: a partial one would hold room for nothing
  return made;
}

bool Database::release_reserve() const {
  const std::string path = reserve_path(handle());
  return !path.empty() && ::unlink(path.c_str()) == 0;
}

std::vector<std::string> Database::integrity_problems() const {
  std::vector<std::string> problems;
  if (!handle()) return problems;
  const auto s = db_->prepare("PRAGMA integrity_check");
  while (s->step())
    if (const std::string line = s->text(0); line != "ok") problems.push_back(line);
  return problems;
}

}  // namespace handlab::storage
