#include <handlab/storage/database.h>

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <utility>

#include "migrations.h"
#include "sql.h"

namespace handlab::storage {

bool is_postgres_url(std::string_view db) {
  return db.starts_with("postgresql://") || db.starts_with("postgres://");
}

std::string without_password(std::string_view db) {
  if (!is_postgres_url(db)) return std::string(db);
  if (const auto q = db.find('?'); q != std::string_view::npos) {  // and ?password=… or &password=…
    std::string out = without_password(db.substr(0, q)) + "?";
    std::string_view rest = db.substr(q + 1);
    while (!rest.empty()) {
      const std::size_t amp = rest.find('&');
      const std::string_view param = rest.substr(0, amp);
      if (!param.starts_with("password=")) out += std::string(param) + "&";
      rest = amp == std::string_view::npos ? "" : rest.substr(amp + 1);
    }
    out.pop_back();  // the last '&', or a '?' left alone
    return out;
  }
  const std::size_t user = db.find("://") + 3, at = db.find('@', user),
                    end = db.find_first_of("/?", user);
  if (at == std::string_view::npos || (end != std::string_view::npos && at > end))
    return std::string(db);
  const std::size_t colon = db.find(':', user);
  if (colon == std::string_view::npos || colon > at) return std::string(db);
  return std::string(db.substr(0, colon)) + std::string(db.substr(at));
}

namespace detail {

std::int64_t Statement::returned_id() {
  if (!step()) throw StorageError("INSERT … RETURNING id gave no row", 1, 1);
  const std::int64_t id = int64(0);
  reset();
  return id;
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

// The turn of this process's write transactions on one database file (see Transaction). A
// mutex and a condition variable rather than std::timed_mutex, whose timed lock GCC 12's
// ThreadSanitizer does not see (pthread_mutex_clocklock), so it reported every turn as a race.
class WriterTurn {
 public:
  // In the order asked (first come, first served: a writer that comes back often, as group
  // commit's, is not passed over by many others waiting once each); false after `timeout`.
  bool take(std::chrono::milliseconds timeout) {
    std::unique_lock lock(mutex_);
    const std::uint64_t ticket = next_++;
    waiting_.push_back(ticket);
    if (!free_.wait_for(lock, timeout, [&] { return !held_ && waiting_.front() == ticket; })) {
      std::erase(waiting_, ticket);
      free_.notify_all();  // the next in line may be another now
      return false;
    }
    waiting_.pop_front();
    held_ = true;
    return true;
  }
  void give_back() noexcept {
    {
      std::lock_guard lock(mutex_);
      held_ = false;
    }
    free_.notify_all();  // the first in line takes it
  }

 private:
  std::mutex mutex_;
  std::condition_variable free_;
  bool held_ = false;
  std::uint64_t next_ = 0;
  std::deque<std::uint64_t> waiting_;
};

}  // namespace detail

namespace {

using detail::WriterTurn;

std::shared_ptr<WriterTurn> writer_turn(const detail::Connection& db) {
  static std::mutex mutex;
  static std::map<std::string, std::weak_ptr<WriterTurn>> turns;
  const std::string key = db.key();
  std::lock_guard lock(mutex);
  std::erase_if(turns, [](const auto& t) { return t.second.expired(); });
  auto& slot = turns[key];
  auto turn = slot.lock();
  if (!turn) slot = turn = std::make_shared<WriterTurn>();
  return turn;
}

constexpr int kMismatch = 20, kForeignKey = 787;  // SQLITE_MISMATCH, SQLITE_CONSTRAINT_FOREIGNKEY

void migrate(Database& db, int target) {
  detail::Connection& c = db.connection();
  const int current = c.schema_version();
  if (current > Database::latest_schema_version())
    throw StorageError("database schema version " + std::to_string(current) +
                           " is newer than this HandLab supports (" +
                           std::to_string(Database::latest_schema_version()) + ")",
                       kMismatch, kMismatch);
  for (const auto& m : detail::migrations()) {
    if (m.number <= current || m.number > target) continue;
    // A migration that rebuilds a table others refer to runs on SQLite with foreign keys off
    // (ignored inside a transaction) and checks them all before it commits.
    const bool rebuilds = c.engine() == Engine::sqlite &&
                          std::string_view(m.sql).starts_with("-- handlab: foreign keys off");
    if (rebuilds) c.exec("PRAGMA foreign_keys = OFF", "disable foreign keys");
    {
      Transaction tx(db);
      // Another process opening the same old database may have applied it meanwhile.
      if (c.schema_version() < m.number) {
        c.exec(c.migration_sql(m.sql), "migration " + std::string(m.name));
        if (rebuilds) {
          auto check = c.prepare("PRAGMA foreign_key_check");
          if (check->step())
            throw StorageError("migration " + std::string(m.name) +
                                   " broke a reference from table " + check->text(0),
                               kForeignKey, 19);
        }
        c.set_schema_version(m.number);
        tx.commit();
      }
    }
    if (rebuilds) c.exec("PRAGMA foreign_keys = ON", "enable foreign keys");
  }
}

std::unique_ptr<detail::Connection> connect(const std::string& db, bool read_only) {
  return is_postgres_url(db) ? detail::open_postgres(db, read_only)
                             : detail::open_sqlite(db, read_only);
}

}  // namespace

Database::Database(std::unique_ptr<detail::Connection> db) : db_(std::move(db)) {}
Database::Database(Database&&) noexcept = default;
Database& Database::operator=(Database&&) noexcept = default;
Database::~Database() { statements_.clear(); }  // finalise before closing

Database Database::open(const std::string& path) {
  return open_at_version(path, latest_schema_version());
}

Database Database::open_at_version(const std::string& path, int version) {
  Database db(connect(path, false));
  migrate(db, version);
  return db;
}

Database Database::open_read_only(const std::string& path) { return Database(connect(path, true)); }

detail::Statement& Database::statement(std::string_view sql) const {
  auto it = statements_.find(sql);
  if (it == statements_.end()) it = statements_.emplace(std::string(sql), db_->prepare(sql)).first;
  return it->second->reset();
}

Engine Database::engine() const { return db_->engine(); }
int Database::schema_version() const { return db_->schema_version(); }
std::int64_t Database::changes() const { return db_->changes(); }
sqlite3* Database::handle() const { return db_->sqlite(); }
void Database::execute(const std::string& sql) { db_->exec(sql, sql); }
bool Database::in_transaction() const { return db_->in_transaction(); }

namespace {
// The same 64-bit key for a name on every machine and build: FNV-1a.
std::int64_t lock_key(std::string_view name) {
  std::uint64_t h = 14695981039346656037ull;
  for (const char c : name) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
  return static_cast<std::int64_t>(h);
}
}  // namespace

bool Database::try_lock(std::string_view name) { return db_->try_lock(lock_key(name)); }
void Database::listen(std::string_view channel) { db_->listen(channel); }
std::vector<std::string> Database::notifications(std::chrono::milliseconds timeout) {
  return db_->notifications(timeout);
}
void Database::lock_shared(std::string_view name) { db_->lock_shared(lock_key(name)); }
void Database::unlock(std::string_view name) { db_->unlock(lock_key(name)); }
void Database::lock_for_transaction(std::string_view name) {
  db_->lock_for_transaction(lock_key(name));
}
bool Database::holds(std::string_view name) { return db_->holds(lock_key(name)); }
bool Database::lock_held_elsewhere(std::string_view name) {
  return db_->lock_held_elsewhere(lock_key(name));
}

int Database::latest_schema_version() {
  const auto& all = detail::migrations();
  return all.empty() ? 0 : all.back().number;
}

std::optional<std::string> Database::meta(const std::string& key) const {
  auto& s = statement("SELECT value FROM meta WHERE key = ?1");
  s.bind(1, key);
  std::optional<std::string> value;
  if (s.step()) value = s.text(0);
  s.reset();
  return value;
}

bool Database::healthy() const noexcept {
  try {
    db_->exec("SELECT 1", "health check");
    return true;
  } catch (...) {
    return false;
  }
}

Transaction::Transaction(Database& db, Writers writers)
    : db_(&db),
      alone_(writers == Writers::one_at_a_time || db.engine() == Engine::sqlite),
      turn_(alone_ ? writer_turn(db.connection()) : nullptr),
      // Not had within the busy timeout (e.g. this thread holds another connection's
      // transaction on the same file): the engine's own waiting decides.
      has_turn_(alone_ && turn_->take(std::chrono::milliseconds(detail::kBusyTimeoutMs))) {
  try {
    db.connection().begin_write(alone_);
  } catch (...) {
    release_turn();
    throw;
  }
}

Transaction::~Transaction() {
  if (db_) db_->connection().rollback();
  release_turn();
}

void Transaction::commit() {
  if (!db_) throw std::logic_error("Transaction::commit() called twice");
  Database* db = std::exchange(db_, nullptr);
  try {
    db->connection().commit();
  } catch (...) {
    db->connection().rollback();
    release_turn();
    throw;
  }
  release_turn();
}

void Transaction::release_turn() noexcept {
  if (has_turn_) turn_->give_back();
  has_turn_ = false;
}

}  // namespace handlab::storage
