// The tracker use cases (recording.h): list, configure, remove, connect and disconnect.
#include <handlab/api/errors.h>
#include <handlab/api/recording.h>
#include <handlab/storage/access.h>
#include <handlab/storage/trackers.h>

#include <regex>

namespace handlab::api {
namespace {

using nlohmann::json;

// The stations (1..16) of a device's active-station bitmask (bit s: station s + 1).
std::vector<int> station_numbers(std::uint16_t mask) {
  std::vector<int> out;
  for (int s = 0; s < 16; ++s)
    if (mask & (1u << s)) out.push_back(s + 1);
  return out;
}

}  // namespace

std::string checked_tracker_name(const std::string& name) {
  static const std::regex valid("[A-Za-z0-9_.-]{1,64}");
  if (!std::regex_match(name, valid) || name == "." || name == "..")
    throw NotFound("no tracker '" + name + "'");
  return name;
}

json tracker_json(const TrackerInfo& t) {
  json held_elsewhere = json::array();
  for (const auto& h : t.held_elsewhere)
    held_elsewhere.push_back({{"key", h.key}, {"holder", h.holder}, {"since", h.since}});
  return {{"name", t.name},
          {"config", t.config},
          {"state", name_of(t.state)},
          {"error", t.error},
          {"session_id", t.session == 0 ? json() : json(t.session)},
          {"held_elsewhere", held_elsewhere},
          {"status",
           {{"connected", t.status.connected},
            {"description", t.status.description},
            {"transport", t.status.transport},
            {"link", t.status.link},
            {"rate_hz", t.status.rate_hz},
            {"active_stations", t.status.active_stations},
            {"active_station_numbers", station_numbers(t.status.active_stations)},
            {"frames", t.status.frames},
            {"dropped_frames", t.status.dropped_frames},
            {"resync_events", t.status.resync_events},
            {"device_errors", t.status.device_errors},
            {"damaged_records", t.status.damaged_records}}}};
}

json list_trackers(const Services& s) {
  json items = json::array();
  for (const auto& t : s.acquire().trackers()) items.push_back(tracker_json(t));
  return {{"items", items}};
}

json find_tracker(const Services& s, const std::string& name) {
  return tracker_json(s.acquire().tracker(checked_tracker_name(name)));
}

json configure_tracker(const Services& s, const std::string& name, const json& config) {
  checked_tracker_name(name);
  const TrackerInfo t = s.acquire().configure_tracker(name, config);
  storage::audit(s.db, s.actor, "configure", "tracker", std::nullopt, name + ": " + config.dump());
  return tracker_json(t);
}

void delete_tracker(const Services& s, const std::string& name) {
  checked_tracker_name(name);
  if (name == "simulated") throw Conflict("the built-in simulated tracker stays");
  s.acquire().disconnect(name);
  if (!storage::delete_tracker(s.db, name)) throw NotFound("no tracker '" + name + "'");
  storage::audit(s.db, s.actor, "delete", "tracker", std::nullopt, name);
}

json connect_tracker(const Services& s, const std::string& name, storage::Id session) {
  checked_tracker_name(name);
  const auto row = storage::find_session(s.db, session);
  if (!row)
    throw InputError("request body", 0, "/session", "no session " + std::to_string(session));
  if (tracker_of(*row) != name)
    throw Conflict("session " + std::to_string(session) + " records from tracker '" +
                   tracker_of(*row) + "', not '" + name +
                   "': connect that one, or change the session's tracker first");
  return tracker_json(s.acquire().connect(name, session));
}

json disconnect_tracker(const Services& s, const std::string& name) {
  checked_tracker_name(name);
  Acquisition& acq = s.acquire();
  acq.disconnect(name);
  return tracker_json(acq.tracker(name));
}

}  // namespace handlab::api
