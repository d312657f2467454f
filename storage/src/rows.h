#pragma once
// Internal: what the storage sources share to read rows and bind blobs.
#include <cstdint>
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

// This process as a trial's recorder or a job's worker: "host boot pid start". The boot id and
// the start time tell a running process from an earlier one that had the same pid.
const std::string& this_process();
std::int64_t unix_ms();
// Whether the process noted so is gone: none was noted (a row from before they were), a process
// of this host that is no longer running (or ran before the last boot), or on another host one
// whose heartbeat is older than stale_ms.
bool process_gone(const std::optional<std::string>& process,
                  std::optional<std::int64_t> heartbeat_ms, std::int64_t stale_ms);

inline std::string select(const char* columns, const char* rest) {
  return std::string("SELECT ") + columns + " " + rest;
}
inline std::string select(const std::string& columns, const char* rest) {
  return select(columns.c_str(), rest);
}

}  // namespace handlab::storage::detail
