#include <handlab/storage/study.h>
#include <handlab/storage/trackers.h>

#include "rows.h"

namespace handlab::storage {

using namespace detail;

void upsert_tracker(Database& db, const TrackerRow& t) {
  db.statement(
        "INSERT INTO trackers (name, config, updated_at) VALUES (?1, ?2, ?3) ON CONFLICT (name) "
        "DO UPDATE SET config = excluded.config, updated_at = excluded.updated_at")
      .bind(1, t.name)
      .bind(2, t.config)
      .bind(3, now_utc())
      .run();
}

namespace {

TrackerRow tracker_row(const Statement& s) { return {s.text(0), s.text(1), s.text(2)}; }

std::string lock_name(const std::string& key) { return "tracker " + key; }

TrackerHold hold_row(const Statement& s) { return {s.text(0), s.text(1), s.text(2)}; }

TrackerHold stored_hold(Database& db, const std::string& key) {
  auto& s = db.statement("SELECT tracker, holder, since FROM tracker_holders WHERE tracker = ?1");
  // Taken a moment ago, its holder not yet stored: the hold still names the tracker.
  return one<TrackerHold>(s.bind(1, key), hold_row)
      .value_or(TrackerHold{key, "another server", now_utc()});
}

}  // namespace

std::optional<TrackerRow> find_tracker(Database& db, const std::string& name) {
  auto& s = db.statement("SELECT name, config, updated_at FROM trackers WHERE name = ?1");
  return one<TrackerRow>(s.bind(1, name), tracker_row);
}

std::vector<TrackerRow> list_trackers(Database& db) {
  return all<TrackerRow>(
      db.statement("SELECT name, config, updated_at FROM trackers ORDER BY name"), tracker_row);
}

bool delete_tracker(Database& db, const std::string& name) {
  db.statement("DELETE FROM trackers WHERE name = ?1").bind(1, name).run();
  return changed(db);
}

std::optional<TrackerHold> hold_tracker(Database& db, const std::string& key,
                                        const std::string& holder) {
  if (db.engine() == Engine::sqlite) return std::nullopt;
  if (!db.try_lock(lock_name(key))) return stored_hold(db, key);
  try {
    db.statement(
          "INSERT INTO tracker_holders (tracker, holder, since) VALUES (?1, ?2, ?3) ON CONFLICT "
          "(tracker) DO UPDATE SET holder = excluded.holder, since = excluded.since")
        .bind(1, key)
        .bind(2, holder)
        .bind(3, now_utc())
        .run();
  } catch (...) {  // not held without its row
    db.unlock(lock_name(key));
    throw;
  }
  return std::nullopt;
}

bool holds_tracker(Database& db, const std::string& key) { return db.holds(lock_name(key)); }

void release_tracker(Database& db, const std::string& key, const std::string& holder) {
  if (db.engine() == Engine::sqlite) return;
  db.unlock(lock_name(key));  // first: a failure below leaves no hold behind
  db.statement("DELETE FROM tracker_holders WHERE tracker = ?1 AND holder = ?2")
      .bind(1, key)
      .bind(2, holder)
      .run();
}

std::vector<TrackerHold> stored_holds(Database& db, const std::string& tracker) {
  if (db.engine() == Engine::sqlite) return {};
  auto& s = db.statement(
      "SELECT tracker, holder, since FROM tracker_holders WHERE tracker = ?1 OR "
      "substr(tracker, 1, length(?1) + 1) = ?1 || '#' ORDER BY tracker");
  return all<TrackerHold>(s.bind(1, tracker), hold_row);
}

std::optional<TrackerHold> tracker_held_elsewhere(Database& db, const std::string& key) {
  if (db.engine() == Engine::sqlite || !db.lock_held_elsewhere(lock_name(key))) return std::nullopt;
  return stored_hold(db, key);
}

int forget_stale_tracker_holds(Database& db) {
  if (db.engine() == Engine::sqlite) return 0;
  auto& s = db.statement("SELECT tracker, holder, since FROM tracker_holders ORDER BY tracker");
  int forgotten = 0;
  for (const TrackerHold& h : all<TrackerHold>(s, hold_row)) {
    if (db.lock_held_elsewhere(lock_name(h.key))) continue;
    // Only the row seen: a server that took the hold meanwhile has stored a new one.
    db.statement("DELETE FROM tracker_holders WHERE tracker = ?1 AND holder = ?2 AND since = ?3")
        .bind(1, h.key)
        .bind(2, h.holder)
        .bind(3, h.since)
        .run();
    forgotten += changed(db) ? 1 : 0;
  }
  return forgotten;
}

}  // namespace handlab::storage
