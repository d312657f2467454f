#include <fcntl.h>
#include <handlab/storage/database.h>
#include <sqlite3.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>

#include "migrations.h"
#include "sql.h"

namespace handlab::storage {
namespace detail {

void fail(sqlite3* db, const std::string& what, int code) {
  const int extended = db ? sqlite3_extended_errcode(db) : code;
  throw StorageError(what + ": " + (db ? sqlite3_errmsg(db) : sqlite3_errstr(code)), code & 0xff,
                     extended);
}

std::string database_key(sqlite3* db) {
  const char* file = sqlite3_db_filename(db, "main");
  return file && *file ? std::string(file)
                       : "memory " + std::to_string(reinterpret_cast<std::uintptr_t>(db));
}

Statement::Statement(sqlite3* db, std::string_view sql) : db_(db) {
  const int rc = sqlite3_prepare_v3(db, sql.data(), static_cast<int>(sql.size()),
                                    SQLITE_PREPARE_PERSISTENT, &stmt_, nullptr);
  if (rc != SQLITE_OK) fail(db, "prepare " + std::string(sql), rc);
}

Statement::~Statement() { sqlite3_finalize(stmt_); }

Statement& Statement::reset() {
  sqlite3_reset(stmt_);
  sqlite3_clear_bindings(stmt_);
  return *this;
}

Statement& Statement::bind(int i, std::int64_t v) {
  sqlite3_bind_int64(stmt_, i, v);
  return *this;
}
Statement& Statement::bind(int i, double v) {
  sqlite3_bind_double(stmt_, i, v);
  return *this;
}
Statement& Statement::bind(int i, std::string_view v) {
  sqlite3_bind_text(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
  return *this;
}
Statement& Statement::bind_blob(int i, std::span<const std::byte> v) {
  sqlite3_bind_blob64(stmt_, i, v.data(), v.size(), SQLITE_STATIC);  // valid until step()
  return *this;
}
Statement& Statement::bind_null(int i) {
  sqlite3_bind_null(stmt_, i);
  return *this;
}

bool Statement::step() {
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  const std::string sql = sqlite3_sql(stmt_);
  sqlite3_reset(stmt_);
  fail(db_, sql.substr(0, sql.find_first_of("(\n")), rc);
}

std::int64_t Statement::int64(int col) const { return sqlite3_column_int64(stmt_, col); }
double Statement::real(int col) const { return sqlite3_column_double(stmt_, col); }
bool Statement::is_null(int col) const { return sqlite3_column_type(stmt_, col) == SQLITE_NULL; }
std::string Statement::text(int col) const {
  const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(stmt_, col));
  return p ? std::string(p, static_cast<std::size_t>(sqlite3_column_bytes(stmt_, col))) : "";
}
std::optional<std::string> Statement::opt_text(int col) const {
  if (is_null(col)) return std::nullopt;
  return text(col);
}
std::optional<double> Statement::opt_real(int col) const {
  if (is_null(col)) return std::nullopt;
  return real(col);
}
std::optional<std::int64_t> Statement::opt_int64(int col) const {
  if (is_null(col)) return std::nullopt;
  return int64(col);
}
std::span<const std::byte> Statement::blob(int col) const {
  const auto* p = static_cast<const std::byte*>(sqlite3_column_blob(stmt_, col));
  return {p, static_cast<std::size_t>(sqlite3_column_bytes(stmt_, col))};
}

// The turn of this process's write transactions on one database file (see Transaction). A
// mutex and a condition variable rather than std::timed_mutex, whose timed lock GCC 12's
// ThreadSanitizer does not see (pthread_mutex_clocklock), so it reported every turn as a race.
class WriterTurn {
 public:
  bool take(std::chrono::milliseconds timeout) {
    std::unique_lock lock(mutex_);
    if (!free_.wait_for(lock, timeout, [this] { return !held_; })) return false;
    held_ = true;
    return true;
  }
  void give_back() noexcept {
    {
      std::lock_guard lock(mutex_);
      held_ = false;
    }
    free_.notify_one();
  }

 private:
  std::mutex mutex_;
  std::condition_variable free_;
  bool held_ = false;
};

}  // namespace detail

namespace {

using detail::fail;

void exec(sqlite3* db, const char* sql, const std::string& what) {
  if (const int rc = sqlite3_exec(db, sql, nullptr, nullptr, nullptr); rc != SQLITE_OK)
    fail(db, what, rc);
}

int user_version(sqlite3* db) {
  detail::Statement s(db, "PRAGMA user_version");
  return s.step() ? static_cast<int>(s.int64(0)) : 0;
}

using detail::WriterTurn;

std::shared_ptr<WriterTurn> writer_turn(sqlite3* db) {
  static std::mutex mutex;
  static std::map<std::string, std::weak_ptr<WriterTurn>> turns;
  const std::string key = detail::database_key(db);
  std::lock_guard lock(mutex);
  std::erase_if(turns, [](const auto& t) { return t.second.expired(); });
  auto& slot = turns[key];
  auto turn = slot.lock();
  if (!turn) slot = turn = std::make_shared<WriterTurn>();
  return turn;
}

void migrate(Database& db, int target) {
  sqlite3* raw = db.handle();
  const int current = user_version(raw);
  if (current > Database::latest_schema_version())
    throw StorageError("database schema version " + std::to_string(current) +
                           " is newer than this HandLab supports (" +
                           std::to_string(Database::latest_schema_version()) + ")",
                       SQLITE_MISMATCH, SQLITE_MISMATCH);
  for (const auto& m : detail::migrations()) {
    if (m.number <= current || m.number > target) continue;
    // A migration that rebuilds a table others refer to runs with foreign keys off (SQLite
    // ignores the pragma inside a transaction) and checks them all before it commits.
    const bool rebuilds = std::string_view(m.sql).starts_with("-- handlab: foreign keys off");
    if (rebuilds) exec(raw, "PRAGMA foreign_keys = OFF", "disable foreign keys");
    {
      Transaction tx(db);
      // Another process opening the same old database may have applied it meanwhile.
      if (user_version(raw) < m.number) {
        exec(raw, std::string(m.sql).c_str(), "migration " + std::string(m.name));
        if (rebuilds) {
          detail::Statement check(raw, "PRAGMA foreign_key_check");
          if (check.step())
            throw StorageError("migration " + std::string(m.name) +
                                   " broke a reference from table " + check.text(0),
                               SQLITE_CONSTRAINT_FOREIGNKEY, SQLITE_CONSTRAINT);
        }
        exec(raw, ("PRAGMA user_version = " + std::to_string(m.number)).c_str(),
             "set user_version");
        tx.commit();
      }
    }
    if (rebuilds) exec(raw, "PRAGMA foreign_keys = ON", "enable foreign keys");
  }
}

}  // namespace

void Database::Closer::operator()(sqlite3* db) const noexcept { sqlite3_close_v2(db); }

Database::Database(sqlite3* db) : db_(db) {}
Database::Database(Database&&) noexcept = default;
Database& Database::operator=(Database&&) noexcept = default;
Database::~Database() { statements_.clear(); }  // finalise before closing

Database Database::open(const std::string& path) {
  return open_at_version(path, latest_schema_version());
}

Database Database::open_at_version(const std::string& path, int version) {
  sqlite3* raw = nullptr;
  const int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX;
  const int rc = sqlite3_open_v2(path.c_str(), &raw, flags, nullptr);
  Database db(raw);  // closes on every exit below
  if (rc != SQLITE_OK) fail(raw, "open " + path, rc);
  sqlite3_extended_result_codes(raw, 1);
  sqlite3_busy_timeout(raw, detail::kBusyTimeoutMs);
  exec(raw, "PRAGMA foreign_keys = ON", "enable foreign keys");
  if (path != ":memory:") exec(raw, "PRAGMA journal_mode = WAL", "enable WAL");
  // FULL: a commit is on disk when it returns, so a power cut or an OS crash keeps every stored
  // chunk (NORMAL in WAL mode keeps them only through an application crash).
  exec(raw, "PRAGMA synchronous = FULL", "set synchronous");
  migrate(db, version);
  return db;
}

Database Database::open_read_only(const std::string& path) {
  sqlite3* raw = nullptr;
  const int rc =
      sqlite3_open_v2(path.c_str(), &raw, SQLITE_OPEN_READONLY | SQLITE_OPEN_NOMUTEX, nullptr);
  Database db(raw);
  if (rc != SQLITE_OK) fail(raw, "open " + path, rc);
  sqlite3_extended_result_codes(raw, 1);
  sqlite3_busy_timeout(raw, 5000);
  return db;
}

detail::Statement& Database::statement(std::string_view sql) {
  auto it = statements_.find(sql);
  if (it == statements_.end())
    it = statements_.emplace(std::string(sql), std::make_unique<detail::Statement>(db_.get(), sql))
             .first;
  return it->second->reset();
}

int Database::schema_version() const { return user_version(db_.get()); }

int Database::latest_schema_version() {
  const auto& all = detail::migrations();
  return all.empty() ? 0 : all.back().number;
}

std::optional<std::string> Database::meta(const std::string& key) const {
  detail::Statement s(db_.get(), "SELECT value FROM meta WHERE key = ?1");
  s.bind(1, key);
  if (!s.step()) return std::nullopt;
  return s.text(0);
}

bool Database::healthy() const noexcept {
  try {
    detail::Statement s(db_.get(), "SELECT 1");
    return s.step();
  } catch (...) {
    return false;
  }
}

void Database::backup(const std::string& path) const {
  sqlite3* raw = nullptr;
  const int rc =
      sqlite3_open_v2(path.c_str(), &raw,
                      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  const Database to(raw);  // closes on every exit below
  if (rc != SQLITE_OK) fail(raw, "open " + path, rc);
  sqlite3_backup* copy = sqlite3_backup_init(raw, "main", db_.get(), "main");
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
  exec(raw, "PRAGMA journal_mode = DELETE", "backup to " + path);
}

namespace {
std::string reserve_path(sqlite3* db) {
  const char* file = sqlite3_db_filename(db, "main");
  return file && *file ? std::string(file) + "-reserve" : std::string();
}
}  // namespace

bool Database::keep_reserve(std::uint64_t bytes) const {
  const std::string path = reserve_path(db_.get());
  if (path.empty()) return false;
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return false;  // kept already (EEXIST), or cannot be made
  const bool made = posix_fallocate(fd, 0, static_cast<off_t>(bytes)) == 0;
  ::close(fd);
  if (!made) ::unlink(path.c_str());  // no room for it: a partial one would hold room for nothing
  return made;
}

bool Database::release_reserve() const {
  const std::string path = reserve_path(db_.get());
  return !path.empty() && ::unlink(path.c_str()) == 0;
}

std::vector<std::string> Database::integrity_problems() const {
  detail::Statement s(db_.get(), "PRAGMA integrity_check");
  std::vector<std::string> problems;
  while (s.step())
    if (const std::string line = s.text(0); line != "ok") problems.push_back(line);
  return problems;
}

Transaction::Transaction(Database& db)
    : db_(&db),
      turn_(writer_turn(db.handle())),
      // Not had within the busy timeout (e.g. this thread holds another connection's
      // transaction on the same file): SQLite's own busy handling decides.
      has_turn_(turn_->take(std::chrono::milliseconds(detail::kBusyTimeoutMs))) {
  try {
    exec(db.handle(), "BEGIN IMMEDIATE", "begin transaction");
  } catch (...) {
    release_turn();
    throw;
  }
}

Transaction::~Transaction() {
  if (db_) sqlite3_exec(db_->handle(), "ROLLBACK", nullptr, nullptr, nullptr);
  release_turn();
}

void Transaction::commit() {
  exec(db_->handle(), "COMMIT", "commit");
  db_ = nullptr;
  release_turn();
}

void Transaction::release_turn() noexcept {
  if (has_turn_) turn_->give_back();
  has_turn_ = false;
}

}  // namespace handlab::storage
