// The PostgreSQL engine, through libpq. Every difference from SQLite's dialect is here: `?N`
// parameters become `$N`, the migrations' types and functions are translated, writers take one
// advisory lock (as SQLite's single writer), and errors are mapped to SQLite's codes by SQLSTATE.
#include <libpq-fe.h>

#include <array>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <regex>
#include <string>
#include <vector>

#include "sql.h"

namespace handlab::storage::detail {
namespace {

// SQLite's primary result codes, which StorageError's callers test.
constexpr int kError = 1, kBusy = 5, kFull = 13, kCantOpen = 14, kConstraint = 19, kIoErr = 10;

// The SQLite code of the same kind as a SQLSTATE.
int code_of(std::string_view sqlstate) {
  if (sqlstate.starts_with("23")) return kConstraint;  // integrity constraint violation
  if (sqlstate == "40001" || sqlstate == "40P01" || sqlstate == "55P03")
    return kBusy;  // serialization failure, deadlock, lock not available: try again
  if (sqlstate == "53100") return kFull;                                         // disk full
  if (sqlstate.starts_with("08") || sqlstate.starts_with("57P")) return kIoErr;  // connection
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
  Statement& bind(int i, std::string_view v) override { return set(i, std::string(v)); }
  Statement& bind_blob(int i, std::span<const std::byte> v) override {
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
  PostgresConnection(PGconn* conn, std::string url) : conn_(conn), url_(std::move(url)) {}
  ~PostgresConnection() override { PQfinish(conn_); }
  PostgresConnection(const PostgresConnection&) = delete;
  PostgresConnection& operator=(const PostgresConnection&) = delete;

  Engine engine() const override { return Engine::postgresql; }
  std::unique_ptr<Statement> prepare(std::string_view sql) override {
    return std::make_unique<PostgresStatement>(*this, sql);
  }
  void exec(std::string_view sql, const std::string& what) override {
    const Result r(PQexec(conn_, std::string(sql).c_str()));
    check(conn_, r, what);
  }
  std::int64_t changes() const override { return changes_; }
  bool in_transaction() const override {
    const PGTransactionStatusType s = PQtransactionStatus(conn_);
    return s == PQTRANS_INTRANS || s == PQTRANS_INERROR || s == PQTRANS_ACTIVE;
  }
  std::string key() const override { return "postgresql " + url_; }
  void begin_write() override {
    exec("BEGIN", "begin transaction");
    try {
      exec("SET LOCAL lock_timeout = '" + std::to_string(kBusyTimeoutMs) + "ms'",
           "begin transaction");
      exec("SELECT pg_advisory_xact_lock(" + std::to_string(kWriteLock) + ")",
           "begin transaction: wait for the other writers");
    } catch (...) {
      PQclear(PQexec(conn_, "ROLLBACK"));
      throw;
    }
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
      return std::string(sql.substr(at + kPostgresVariant.size()));
    static const std::array<std::pair<std::regex, const char*>, 7> kRules{{
        {std::regex(R"(\bINTEGER PRIMARY KEY REFERENCES\b)"), "BIGINT PRIMARY KEY REFERENCES"},
        {std::regex(R"(\bINTEGER PRIMARY KEY\b)"),
         "BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY"},
        {std::regex(R"(\bINTEGER\b)"), "BIGINT"},
        {std::regex(R"(\bREAL\b)"), "DOUBLE PRECISION"},
        {std::regex(R"(\bBLOB\b)"), "BYTEA"},
        {std::regex(R"(\)\s*STRICT(,\s*WITHOUT ROWID)?)"), ")"},
        {std::regex(R"(strftime\('%Y-%m-%dT%H:%M:%fZ', 'now'\))"),
         R"(to_char(now() AT TIME ZONE 'UTC', 'YYYY-MM-DD"T"HH24:MI:SS.MS"Z"'))"},
    }};
    std::string out(sql);
    for (const auto& [from, to] : kRules) out = std::regex_replace(out, from, to);
    return out;
  }
  void begin_snapshot() override {
    nested_snapshot_ = in_transaction();
    exec(nested_snapshot_ ? "SAVEPOINT snapshot" : "BEGIN ISOLATION LEVEL REPEATABLE READ",
         "begin snapshot");
  }
  void end_snapshot() noexcept override {
    PQclear(PQexec(conn_, nested_snapshot_ ? "RELEASE snapshot" : "COMMIT"));
  }

  PGconn* raw() const { return conn_; }
  void set_changes(std::int64_t n) { changes_ = n; }
  std::string next_statement_name() { return "handlab_" + std::to_string(++statements_); }

 private:
  PGconn* conn_;
  std::string url_;
  std::int64_t changes_ = 0;
  std::uint64_t statements_ = 0;
  bool nested_snapshot_ = false;
};

PostgresStatement::PostgresStatement(PostgresConnection& conn, std::string_view sql)
    : conn_(conn), name_(conn.next_statement_name()), sql_(sql) {
  const std::string text = numbered_parameters(sql);
  const Result prepared(PQprepare(conn.raw(), name_.c_str(), text.c_str(), 0, nullptr));
  check(conn.raw(), prepared, "prepare " + sql_);
  const Result described(PQdescribePrepared(conn.raw(), name_.c_str()));
  check(conn.raw(), described, "prepare " + sql_);
  values_.resize(static_cast<std::size_t>(PQnparams(described.get())));
  blobs_.resize(values_.size());
  is_blob_.resize(values_.size());
  decoded_.resize(static_cast<std::size_t>(PQnfields(described.get())));
}

bool PostgresStatement::step() {
  if (!result_) {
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
    if (const char* n_changed = PQcmdTuples(result_.get()); *n_changed)
      conn_.set_changes(std::atoll(n_changed));
  }
  return ++row_ < PQntuples(result_.get());
}

}  // namespace

std::unique_ptr<Connection> open_postgres(const std::string& url, bool read_only) {
  PGconn* raw = PQconnectdb(url.c_str());
  auto db = std::make_unique<PostgresConnection>(raw, url);  // closes on every exit below
  // Named without the URL, which may hold a password.
  if (!raw) throw StorageError("open PostgreSQL: out of memory", kCantOpen, kCantOpen);
  const std::string what = std::string("open PostgreSQL database '") + PQdb(raw) + "'";
  if (PQstatus(raw) != CONNECTION_OK) {
    std::string message = PQerrorMessage(raw);
    while (!message.empty() && message.back() == '\n') message.pop_back();
    throw StorageError(what + ": " + message, kCantOpen, kCantOpen, "08001");
  }
  PQsetNoticeProcessor(
      raw, [](void*, const char*) {}, nullptr);  // NOTICEs are not errors
  db->exec("SET client_min_messages = warning; SET standard_conforming_strings = on", what);
  if (read_only) db->exec("SET default_transaction_read_only = on", what);
  return db;
}

}  // namespace handlab::storage::detail
