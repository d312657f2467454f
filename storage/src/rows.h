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

inline bool changed(Database& db) { return sqlite3_changes(db.handle()) > 0; }

template <class Row, class Read>
std::optional<Row> one(Statement& s, Read read) {
  if (!s.step()) return std::nullopt;
  Row r = read(s);
  s.reset();
  return r;
}

template <class Row, class Read>
std::vector<Row> all(Statement& s, Read read) {
  std::vector<Row> rows;
  while (s.step()) rows.push_back(read(s));
  return rows;
}

inline std::string select(const char* columns, const char* rest) {
  return std::string("SELECT ") + columns + " " + rest;
}

}  // namespace handlab::storage::detail
