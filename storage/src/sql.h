#pragma once
// Internal: prepared statements over sqlite3, used by the repository files of this module.
#include <handlab/storage/database.h>
#include <sqlite3.h>

#include <bit>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace handlab::storage::detail {

[[noreturn]] void fail(sqlite3* db, const std::string& what, int code);

// What names the database of a connection within this process: its file, or for an in-memory
// database the connection itself.
std::string database_key(sqlite3* db);

// How long a connection waits for another one's write lock (sqlite3_busy_timeout).
inline constexpr int kBusyTimeoutMs = 5000;

// A prepared statement, reset and cleared for each use (Database caches them by SQL text).
class Statement {
 public:
  Statement(sqlite3* db, std::string_view sql);
  ~Statement();
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  Statement& reset();  // ready to bind and step again
  // Binds by 1-based index; returns *this for chaining.
  Statement& bind(int i, std::int64_t v);
  Statement& bind(int i, int v) { return bind(i, static_cast<std::int64_t>(v)); }
  Statement& bind(int i, double v);
  Statement& bind(int i, std::string_view v);
  Statement& bind(int i, const char* v) { return bind(i, std::string_view(v)); }
  Statement& bind(int i, const std::string& v) { return bind(i, std::string_view(v)); }
  Statement& bind_blob(int i, std::span<const std::byte> v);
  template <class T>
  Statement& bind(int i, const std::optional<T>& v) {
    return v ? bind(i, *v) : bind_null(i);
  }
  Statement& bind_null(int i);

  bool step();  // true: a row is ready; false: done. Throws StorageError.
  void run() { step(); }

  std::int64_t int64(int col) const;
  double real(int col) const;
  std::string text(int col) const;
  std::optional<std::string> opt_text(int col) const;
  std::optional<double> opt_real(int col) const;
  std::optional<std::int64_t> opt_int64(int col) const;
  bool is_null(int col) const;
  std::span<const std::byte> blob(int col) const;

  sqlite3* db() const { return db_; }

 private:
  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
};

// Little-endian byte views of arrays, for the sample blobs (x86-64 and ARM64 are little-endian).
template <class T>
std::span<const std::byte> bytes(std::span<const T> v) {
  static_assert(std::endian::native == std::endian::little);
  return std::as_bytes(v);
}

}  // namespace handlab::storage::detail
