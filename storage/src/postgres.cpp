// The PostgreSQL engine, through libpq. Every difference from SQLite's dialect is here: `?N`
// parameters become `$N`, the migrations' types and functions are translated, writers take one
// advisory lock (as SQLite's single writer), and errors are mapped to SQLite's codes by SQLSTATE.
#include <libpq-fe.h>
#include <poll.h>

#include <array>
#include <charconv>
#include <cmath>
#include <cstring>
#include <iostream>
#include <limits>
#include <map>
#include <regex>
#include <string>
#include <utility>
#include <vector>

#include "sql.h"

namespace handlab::storage::detail {
namespace {

// SQLite's primary result codes, which StorageError's callers test.
constexpr int kError = 1, kBusy = 5, kFull = 13, kCantOpen = 14, kConstraint = 19;

// The SQLite code of the same kind as a SQLSTATE.
int code_of(std::string_view sqlstate) {
  // Integrity constraint violation; a data exception (text that is not UTF-8, a NUL): the
  // caller's input is at fault.
  if (sqlstate.starts_with("23") || sqlstate.starts_with("22")) return kConstraint;
  // Serialization failure, deadlock, lock not available, too many connections; the connection
  // lost or the server shutting down or starting (the next statement connects again): try again.
  if (sqlstate == "40001" || sqlstate == "40P01" || sqlstate == "55P03" || sqlstate == "53300" ||
      sqlstate.starts_with("08") || sqlstate.starts_with("57P"))
    return kBusy;
  if (sqlstate == "53100") return kFull;  // disk full
  return kError;
}

[[noreturn]] void fail(PGconn* conn, const std::string& what, const PGresult* r) {
  const char* state = r ? PQresultErrorField(r, PG_DIAG_SQLSTATE) : nullptr;
  std::string message = r ? PQresultErrorMessage(r) : "";
  if (message.empty() && conn) message = PQerrorMessage(conn);
  while (!message.empty() && (message.back() == '\n' || message.back() == ' ')) message.pop_back();
  const std::string sqlstate = state ? state : (PQstatus(conn) == CONNECTION_OK ? "" : "08006");
  const int code = code_of(sqlstate);
  throw StorageError(what + ": " + message, code, code, sqlstate);
}

struct ResultFree {
  void operator()(PGresult* r) const noexcept { PQclear(r); }
};
using Result = std::unique_ptr<PGresult, ResultFree>;

void check(PGconn* conn, const Result& r, const std::string& what) {
  const ExecStatusType s = PQresultStatus(r.get());
  if (s != PGRES_COMMAND_OK && s != PGRES_TUPLES_OK) fail(conn, what, r.get());
}

// SQLite's `?N` parameters as PostgreSQL's `$N`, outside quoted strings and names.
std::string numbered_parameters(std::string_view sql) {
  std::string out;
  out.reserve(sql.size());
  char quote = 0;
  for (const char c : sql) {
    if (quote) {
      if (c == quote) quote = 0;
    } else if (c == '\'' || c == '"') {
      quote = c;
    } else if (c == '?') {
      out += '$';
      continue;
    }
    out += c;
  }
  return out;
}

const std::array<signed char, 256> kHexValue = [] {
  std::array<signed char, 256> v{};
  v.fill(-1);
  for (int i = 0; i < 10; ++i) v['0' + i] = static_cast<signed char>(i);
  for (int i = 0; i < 6; ++i) v['a' + i] = v['A' + i] = static_cast<signed char>(10 + i);
  return v;
}();

class PostgresConnection;

class PostgresStatement final : public Statement {
 public:
  PostgresStatement(PostgresConnection& conn, std::string_view sql);
  ~PostgresStatement() override = default;  // its connection's end frees it
  PostgresStatement(const PostgresStatement&) = delete;
  PostgresStatement& operator=(const PostgresStatement&) = delete;

  Statement& reset() override {
    result_.reset();
    row_ = -1;
    for (auto& v : values_) v.reset();
    std::fill(is_blob_.begin(), is_blob_.end(), false);
    for (auto& d : decoded_) d.row = -1;
    return *this;
  }
  Statement& bind(int i, std::int64_t v) override { return set(i, std::to_string(v)); }
  Statement& bind(int i, double v) override {
    if (std::isnan(v)) return set(i, "NaN");
    if (std::isinf(v)) return set(i, v > 0 ? "Infinity" : "-Infinity");
    std::array<char, 32> buf{};
    const auto end = std::to_chars(buf.data(), buf.data() + buf.size(), v).ptr;  // round trip
    return set(i, std::string(buf.data(), end));
  }
  Statement& bind(int i, std::string_view v) override {
    if (v.find('\0') != std::string_view::npos)  // libpq's text ends there; SQLite keeps it
      throw StorageError("text with a NUL character", kConstraint, kConstraint, "22021");
    return set(i, std::string(v));
  }
  Statement& bind_blob(int i, std::span<const std::byte> v) override {
    if (!v.data()) return bind_null(i);  // as SQLite binds an empty vector's bytes
    set(i, std::string());
    blobs_.at(static_cast<std::size_t>(i - 1)) = v;
    is_blob_[static_cast<std::size_t>(i - 1)] = true;
    return *this;
  }
  Statement& bind_null(int i) override {
    values_.at(static_cast<std::size_t>(i - 1)).reset();
    return *this;
  }
  using Statement::bind;

  bool step() override;
  void prepare();

  std::int64_t int64(int col) const override {
    const char* v = value(col);
    if (*v == 't' || *v == 'f') return *v == 't';  // a boolean
    std::int64_t out = 0;
    std::from_chars(v, v + std::strlen(v), out);
    return out;
  }
  double real(int col) const override {
    const std::string_view v = value(col);
    if (v == "NaN") return std::numeric_limits<double>::quiet_NaN();
    if (v == "Infinity") return std::numeric_limits<double>::infinity();
    if (v == "-Infinity") return -std::numeric_limits<double>::infinity();
    double out = 0;
    std::from_chars(v.data(), v.data() + v.size(), out);
    return out;
  }
  std::string text(int col) const override {
    return {value(col), static_cast<std::size_t>(PQgetlength(result_.get(), row_, col))};
  }
  bool is_null(int col) const override { return PQgetisnull(result_.get(), row_, col); }
  // bytea comes as text in hex ("\x0a1b…"), decoded once per row and column.
  std::span<const std::byte> blob(int col) const override {
    auto& out = decoded_.at(static_cast<std::size_t>(col));
    if (out.row != row_) {
      const std::string_view hex(value(col),
                                 static_cast<std::size_t>(PQgetlength(result_.get(), row_, col)));
      out.bytes.clear();
      if (hex.size() >= 2) {
        out.bytes.resize((hex.size() - 2) / 2);
        for (std::size_t i = 0; i < out.bytes.size(); ++i)
          out.bytes[i] =
              static_cast<std::byte>(kHexValue[static_cast<unsigned char>(hex[2 + 2 * i])] << 4 |
                                     kHexValue[static_cast<unsigned char>(hex[3 + 2 * i])]);
      }
      out.row = row_;
    }
    return out.bytes;
  }

 private:
  Statement& set(int i, std::string v) {
    values_.at(static_cast<std::size_t>(i - 1)) = std::move(v);
    is_blob_.at(static_cast<std::size_t>(i - 1)) = false;
    return *this;
  }
  const char* value(int col) const { return PQgetvalue(result_.get(), row_, col); }

  PostgresConnection& conn_;
  std::string name_, sql_;
  std::uint64_t generation_ = 0;  // the connection's, when prepared
  std::vector<std::optional<std::string>> values_;
  std::vector<std::span<const std::byte>> blobs_;  // a bound bytea: sent as binary
  std::vector<bool> is_blob_;
  Result result_;
  int row_ = -1;
  struct Decoded {
    int row = -1;
    std::vector<std::byte> bytes;
  };
  mutable std::vector<Decoded> decoded_;
};

// A key no other application is likely to use for pg_advisory_xact_lock ("HandLab!").
constexpr std::int64_t kWriteLock = 0x48616e644c616221;

class PostgresConnection final : public Connection {
 public:
  PostgresConnection(PGconn* conn, std::string url, bool read_only)
      : conn_(conn), url_(std::move(url)), read_only_(read_only) {}
  ~PostgresConnection() override { PQfinish(conn_); }
  PostgresConnection(const PostgresConnection&) = delete;
  PostgresConnection& operator=(const PostgresConnection&) = delete;

  Engine engine() const override { return Engine::postgresql; }
  std::unique_ptr<Statement> prepare(std::string_view sql) override {
    return std::make_unique<PostgresStatement>(*this, sql);
  }
  void exec(std::string_view sql, const std::string& what) override {
    reconnect_if_lost();
    const Result r(PQexec(conn_, std::string(sql).c_str()));
    check(conn_, r, what);
  }
  std::int64_t changes() const override { return changes_; }
  bool in_transaction() const override {
    const PGTransactionStatusType s = PQtransactionStatus(conn_);
    return s == PQTRANS_INTRANS || s == PQTRANS_INERROR || s == PQTRANS_ACTIVE;
  }
  std::string key() const override { return "postgresql " + url_; }
  std::string url() const override { return url_; }
  void begin_write(bool alone) override {
    // READ COMMITTED whatever the database's default: each statement sees what others committed
    // before it, once a lock it waited for is had.
    exec("BEGIN ISOLATION LEVEL READ COMMITTED", "begin transaction");
    transaction_ = true;
    if (!alone) return;
    try {
      exec("SELECT pg_advisory_xact_lock(" + std::to_string(kWriteLock) + ")",
           "begin transaction: wait for the other writers");
    } catch (...) {
      rollback();
      throw;
    }
  }
  void lock_for_transaction(std::int64_t key) override {
    exec("SELECT pg_advisory_xact_lock(" + std::to_string(key) + ")",
         "wait for another writer of the same rows");
  }
  void commit() override {
    transaction_ = false;
    const Result r(PQexec(conn_, "COMMIT"));
    check(conn_, r, "commit");
    // A COMMIT of a transaction an error had ended is answered ROLLBACK: SQLite would have
    // committed what came before the error, so it is an error here.
    if (std::string_view(PQcmdStatus(r.get())) == "ROLLBACK")
      throw StorageError("commit: a statement of the transaction had failed: rolled back", kError,
                         kError, "25P02");
  }
  void rollback() noexcept override {
    transaction_ = false;
    if (PQstatus(conn_) == CONNECTION_OK) PQclear(PQexec(conn_, "ROLLBACK"));
  }
  int schema_version() override {
    const Result exists(PQexec(conn_, "SELECT to_regclass('handlab_schema_version') IS NULL"));
    check(conn_, exists, "read the schema version");
    if (*PQgetvalue(exists.get(), 0, 0) == 't') return 0;
    const Result r(PQexec(conn_, "SELECT coalesce(max(version), 0) FROM handlab_schema_version"));
    check(conn_, r, "read the schema version");
    return std::atoi(PQgetvalue(r.get(), 0, 0));
  }
  void set_schema_version(int version) override {
    exec(
        "CREATE TABLE IF NOT EXISTS handlab_schema_version (version INTEGER NOT NULL); "
        "DELETE FROM handlab_schema_version; INSERT INTO handlab_schema_version VALUES (" +
            std::to_string(version) + ")",
        "set the schema version");
  }
  std::string migration_sql(std::string_view sql) const override {
    if (const auto at = sql.find(kPostgresVariant); at != std::string_view::npos)
      sql = sql.substr(at + kPostgresVariant.size());
    static const std::array<std::pair<std::regex, const char*>, 8> kRules{{
        {std::regex(R"(\bINTEGER PRIMARY KEY REFERENCES\b)"), "BIGINT PRIMARY KEY REFERENCES"},
        {std::regex(R"(\bINTEGER PRIMARY KEY\b)"),
         "BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY"},
        {std::regex(R"(\bINTEGER\b)"), "BIGINT"},
        {std::regex(R"(\bREAL\b)"), "DOUBLE PRECISION"},
        {std::regex(R"(\bBLOB\b)"), "BYTEA"},
        // Text compared and sorted by its bytes, as SQLite's BINARY (not the cluster's locale).
        {std::regex(R"(\bTEXT\b)"), "TEXT COLLATE \"C\""},
        {std::regex(R"(\)\s*STRICT(,\s*WITHOUT ROWID)?)"), ")"},
        {std::regex(R"(strftime\('%Y-%m-%dT%H:%M:%fZ', 'now'\))"),
         R"(to_char(now() AT TIME ZONE 'UTC', 'YYYY-MM-DD"T"HH24:MI:SS.MS"Z"'))"},
    }};
    std::string out(sql);
    for (const auto& [from, to] : kRules) out = std::regex_replace(out, from, to);
    return out;
  }
  void begin_snapshot() override {
    if (snapshots_++ == 0) snapshot_began_ = !in_transaction();
    try {
      exec(snapshots_ > 1 || !snapshot_began_ ? "SAVEPOINT snapshot"
                                              : "BEGIN ISOLATION LEVEL REPEATABLE READ",
           "begin snapshot");
    } catch (...) {
      --snapshots_;
      throw;
    }
  }
  void end_snapshot() noexcept override {
    const bool outermost = --snapshots_ == 0;
    PQclear(PQexec(conn_, outermost && snapshot_began_ ? "COMMIT" : "RELEASE snapshot"));
  }

  bool try_lock(std::int64_t key) override {
    reconnect_if_lost();
    if (locks_.contains(key)) return true;
    if (!take_lock(key, false)) return false;
    locks_.emplace(key, false);
    return true;
  }
  void lock_shared(std::int64_t key) override {
    reconnect_if_lost();
    if (locks_.contains(key)) return;
    take_lock(key, true);
    locks_.emplace(key, true);
  }
  bool lock_held_elsewhere(std::int64_t key) override {
    reconnect_if_lost();
    // A bigint key shows as its high half in classid, its low half in objid, objsubid 1.
    const auto k = static_cast<std::uint64_t>(key);
    const std::string sql =
        "SELECT EXISTS (SELECT 1 FROM pg_locks WHERE locktype = 'advisory' AND granted AND "
        "objsubid = 1 AND classid::bigint = " +
        std::to_string(k >> 32) + " AND objid::bigint = " + std::to_string(k & 0xffffffffu) +
        " AND pid <> pg_backend_pid() AND database = (SELECT oid FROM pg_database WHERE datname "
        "= current_database()))";
    const Result r(PQexec(conn_, sql.c_str()));
    check(conn_, r, "look up a lock");
    return *PQgetvalue(r.get(), 0, 0) == 't';
  }
  bool holds(std::int64_t key) override {
    reconnect_if_lost();
    return locks_.contains(key);
  }
  void unlock(std::int64_t key) override {
    const auto it = locks_.find(key);
    if (it == locks_.end()) return;
    const bool shared = it->second;
    locks_.erase(it);
    if (PQstatus(conn_) == CONNECTION_OK)
      exec(
          std::string(shared ? "SELECT pg_advisory_unlock_shared(" : "SELECT pg_advisory_unlock(") +
              std::to_string(key) + ")",
          "release a lock");
  }

  void listen(std::string_view channel) override {
    exec("LISTEN " + std::string(channel), "listen for notifications");
  }
  std::vector<std::string> notifications(std::chrono::milliseconds timeout) override {
    std::vector<std::string> out;
    const auto take = [&] {
      if (PQconsumeInput(conn_) != 1) fail(conn_, "PostgreSQL: read notifications", nullptr);
      while (PGnotify* n = PQnotifies(conn_)) {
        out.emplace_back(n->extra);
        PQfreemem(n);
      }
    };
    take();
    if (!out.empty()) return out;
    pollfd p{PQsocket(conn_), POLLIN, 0};
    if (p.fd < 0) fail(conn_, "PostgreSQL: read notifications", nullptr);
    if (::poll(&p, 1, static_cast<int>(timeout.count())) > 0) take();
    return out;
  }

  PGconn* raw() const { return conn_; }
  // Each connection of this object, counted: a statement prepared on an earlier one is
  // prepared again.
  std::uint64_t generation() const { return generation_; }
  // The session's settings: what SQLite does without being told.
  void set_up(const std::string& what) {
    PQsetNoticeProcessor(
        conn_, [](void*, const char*) {}, nullptr);  // NOTICEs are not errors
    exec(std::string("SET client_min_messages = warning; SET standard_conforming_strings = on; ") +
             // Exact doubles and hex bytea, whatever the database's defaults.
             "SET extra_float_digits = 3; SET bytea_output = hex; "
             // A row or the writers' lock held elsewhere: busy after the timeout, as SQLite.
             "SET lock_timeout = " +
             std::to_string(kBusyTimeoutMs) +
             (read_only_ ? "; SET default_transaction_read_only = on" : ""),
         what);
  }
  // A connection the server dropped (a restart, a failover) is made again, between
  // transactions; the statement that saw it drop has failed as busy.
  void reconnect_if_lost() {
    if (PQstatus(conn_) == CONNECTION_OK) return;
    // Not within a transaction: its statements must all be on one connection, or none.
    if (transaction_ || snapshots_ > 0)
      fail(conn_, "PostgreSQL: the connection was lost during a transaction", nullptr);
    PQreset(conn_);
    if (PQstatus(conn_) != CONNECTION_OK) fail(conn_, "connect again to PostgreSQL", nullptr);
    ++generation_;
    set_up("connect again to PostgreSQL");
    // The old session's locks went with it: taken again, unless another took one meanwhile
    // (each is in locks_ only once held again).
    for (const auto& [key, shared] : std::exchange(locks_, {})) {
      if (take_lock(key, shared))
        locks_.emplace(key, shared);
      else
        std::cerr << "handlab: PostgreSQL: a lock of the lost connection (" << key
                  << ") was taken by another meanwhile\n";
    }
  }
  void set_changes(std::int64_t n) { changes_ = n; }
  // Exclusive: at once or false; shared: waits for an exclusive holder (lock_timeout).
  bool take_lock(std::int64_t key, bool shared) {
    const std::string sql =
        shared ? "SELECT pg_advisory_lock_shared(" + std::to_string(key) + "), true"
               : "SELECT pg_try_advisory_lock(" + std::to_string(key) + ")";
    const Result r(PQexec(conn_, sql.c_str()));
    check(conn_, r, "take a lock");
    return *PQgetvalue(r.get(), 0, shared ? 1 : 0) == 't';
  }
  std::string next_statement_name() { return "handlab_" + std::to_string(++statements_); }

 private:
  PGconn* conn_;
  std::string url_;
  bool read_only_;
  bool transaction_ = false;  // begin_write's, open
  std::int64_t changes_ = 0;
  std::uint64_t statements_ = 0, generation_ = 0;
  int snapshots_ = 0;                   // begun and not ended
  bool snapshot_began_ = false;         // the outermost began a transaction
  std::map<std::int64_t, bool> locks_;  // session locks held: key → shared
};

PostgresStatement::PostgresStatement(PostgresConnection& conn, std::string_view sql)
    : conn_(conn), name_(conn.next_statement_name()), sql_(sql) {
  prepare();
}

// On the server, once per connection: after a reconnect, again.
void PostgresStatement::prepare() {
  conn_.reconnect_if_lost();
  const std::string text = numbered_parameters(sql_);
  PGconn* c = conn_.raw();
  const Result prepared(PQprepare(c, name_.c_str(), text.c_str(), 0, nullptr));
  check(c, prepared, "prepare " + sql_);
  const Result described(PQdescribePrepared(c, name_.c_str()));
  check(c, described, "prepare " + sql_);
  values_.resize(static_cast<std::size_t>(PQnparams(described.get())));
  blobs_.resize(values_.size());
  is_blob_.resize(values_.size());
  decoded_.resize(static_cast<std::size_t>(PQnfields(described.get())));
  generation_ = conn_.generation();
}

bool PostgresStatement::step() {
  if (!result_) {
    conn_.reconnect_if_lost();
    if (generation_ != conn_.generation()) prepare();
    const std::size_t n = values_.size();
    std::vector<const char*> values(n);
    std::vector<int> lengths(n), formats(n);
    for (std::size_t i = 0; i < n; ++i) {
      if (!values_[i]) continue;
      if (is_blob_[i]) {
        values[i] = blobs_[i].empty() ? "" : reinterpret_cast<const char*>(blobs_[i].data());
        lengths[i] = static_cast<int>(blobs_[i].size());
        formats[i] = 1;
      } else {
        values[i] = values_[i]->c_str();
      }
    }
    result_.reset(PQexecPrepared(conn_.raw(), name_.c_str(), static_cast<int>(n), values.data(),
                                 lengths.data(), formats.data(), 0));
    const ExecStatusType s = PQresultStatus(result_.get());
    if (s != PGRES_COMMAND_OK && s != PGRES_TUPLES_OK) {
      const Result failed = std::move(result_);
      fail(conn_.raw(), sql_.substr(0, sql_.find_first_of("(\n")), failed.get());
    }
    if (const std::string_view command = PQcmdStatus(result_.get());
        command.starts_with("INSERT") || command.starts_with("UPDATE") ||
        command.starts_with("DELETE"))
      conn_.set_changes(std::atoll(PQcmdTuples(result_.get())));
  }
  return ++row_ < PQntuples(result_.get());
}

}  // namespace

std::unique_ptr<Connection> open_postgres(const std::string& url, bool read_only) {
  // The URL's own settings, if it has them, come after ours and win.
  // TCP keepalives every 10 s after 30 s idle, 3 unanswered ending it: a connection a network
  // dropped silently (kept idle by a pool across a firewall) is found out in a minute, not
  // after the system's two hours.
  const char* keys[] = {"connect_timeout",
                        "application_name",
                        "keepalives_idle",
                        "keepalives_interval",
                        "keepalives_count",
                        "dbname",
                        nullptr};
  const char* values[] = {"10", "handlab", "30", "10", "3", url.c_str(), nullptr};
  PGconn* raw = PQconnectdbParams(keys, values, 1);
  auto db = std::make_unique<PostgresConnection>(raw, url, read_only);  // closed on every exit
  // Named without the URL, which may hold a password.
  if (!raw) throw StorageError("open PostgreSQL: out of memory", kCantOpen, kCantOpen);
  const char* name = PQdb(raw);  // none when libpq could not read the URL
  const std::string what =
      name ? std::string("open PostgreSQL database '") + name + "'" : "open PostgreSQL URL";
  if (PQstatus(raw) != CONNECTION_OK) {
    std::string message = PQerrorMessage(raw);
    while (!message.empty() && message.back() == '\n') message.pop_back();
    // What to do about the two a new site meets first.
    if (name &&
        message.find("database \"" + std::string(name) + "\" does not exist") != std::string::npos)
      message += " (create it first: createdb " + std::string(name) + ")";
    else if (message.find("No such file or directory") != std::string::npos ||
             message.find("Connection refused") != std::string::npos)
      message +=
          " (is PostgreSQL running there? Name its socket directory with ?host=DIR, or its "
          "machine as postgresql://USER@HOST:PORT/DB)";
    throw StorageError(what + ": " + message, kCantOpen, kCantOpen, "08001");
  }
  db->set_up(what);
  return db;
}

}  // namespace handlab::storage::detail
