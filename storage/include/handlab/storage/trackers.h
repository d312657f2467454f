#pragma once
// Trackers: the named configurations a session records from, and which server holds one.
#include <handlab/storage/database.h>

#include <optional>
#include <string>
#include <vector>

namespace handlab::storage {

struct TrackerRow {
  std::string name;
  std::string config;  // JSON, schemas/tracker.schema.json
  std::string updated_at;
};
void upsert_tracker(Database& db, const TrackerRow& t);  // sets updated_at
std::optional<TrackerRow> find_tracker(Database& db, const std::string& name);
std::vector<TrackerRow> list_trackers(Database& db);
bool delete_tracker(Database& db, const std::string& name);

// A tracker in use by a server, when several share one PostgreSQL database: `key` is the
// tracker's name (a simulated tracker, one per session: name#session), `holder` the server.
struct TrackerHold {
  std::string key, holder, since;
};
// Takes the hold of `key` for `holder` on db's connection, until release_tracker or the
// connection ends (a server that dies lets go at once): nullopt when taken, else the other
// server's hold. SQLite's file is one host's: always taken, and nothing is stored.
std::optional<TrackerHold> hold_tracker(Database& db, const std::string& key,
                                        const std::string& holder);
// Whether db's connection still holds `key` (a lost connection takes its holds again, unless
// another server took one meanwhile): true on SQLite.
bool holds_tracker(Database& db, const std::string& key);
// Lets go of `key` and removes its row if `holder`'s.
void release_tracker(Database& db, const std::string& key, const std::string& holder);
// The holds stored of a tracker (name, or name#session), each as its holder stored it: held
// now, or left by a server that died.
std::vector<TrackerHold> stored_holds(Database& db, const std::string& tracker);
// Another server's hold of `key`, if one is held now (looked up without taking it).
std::optional<TrackerHold> tracker_held_elsewhere(Database& db, const std::string& key);
// Removes the rows of holds no other connection holds now (left by servers that died), on a
// connection that holds none itself (a server's start); returns how many.
int forget_stale_tracker_holds(Database& db);

}  // namespace handlab::storage
