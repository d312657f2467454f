#pragma once
// Internal: what the storage sources share to read rows and bind blobs.
#include <cstring>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "sql.h"

namespace handlab::storage::detail {

template <class T>
std::vector<T> blob_array(const Statement& s, int col) {
  const auto b = s.blob(col);
  std::vector<T> v(b.size() / sizeof(T));
  if (!v.empty()) std::memcpy(v.data(), b.data(), v.size() * sizeof(T));
  return v;
}

template <class T>
std::span<const std::byte> as_blob(const std::vector<T>& v) {
  return detail::bytes(std::span<const T>(v));
}

inline bool changed(const Database& db) { return db.changes() > 0; }

// Resets a statement when it goes out of scope, also by an exception: a statement left on a
// row keeps its connection's read snapshot, which then stops seeing new data and holds back
// the WAL's checkpoints.
class Resetting {
 public:
  explicit Resetting(Statement& s) : s_(s) {}
  ~Resetting() { s_.reset(); }
  Resetting(const Resetting&) = delete;
  Resetting& operator=(const Resetting&) = delete;

 private:
  Statement& s_;
};

template <class Row, class Read>
std::optional<Row> one(Statement& s, Read read) {
  const Resetting done(s);
  if (!s.step()) return std::nullopt;
  return read(s);
}

template <class Row, class Read>
std::vector<Row> all(Statement& s, Read read) {
  const Resetting done(s);
  std::vector<Row> rows;
  while (s.step()) rows.push_back(read(s));
  return rows;
}

inline std::string select(const char* columns, const char* rest) {
  return std::string("SELECT ") + columns + " " + rest;
}

}  // namespace handlab::storage::detail
