#pragma once
// The feed of a tracker's configuration (schemas/tracker.schema.json): a simulated tracker, a
// Liberty (serial or USB), a replay of a stored session or a network bridge.
#include <handlab/api/tracker.h>
#include <handlab/server/acquisition/feed.h>
#include <handlab/server/acquisition/sources.h>
#include <handlab/storage/database.h>

#include <chrono>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

namespace handlab::server::acquisition {

// The feed of a (schema-checked) configuration `c` of tracker `name`, of kind `kind` (what
// api::tracker_kind read from c), delivering rate_hz (a simulated tracker is seeded by its
// session); a network tracker's source is set in `network`. api::Conflict when the tracker
// delivers less than rate_hz.
std::unique_ptr<Feed> make_feed(const std::string& name, api::TrackerKind kind,
                                const nlohmann::json& c, storage::Id session, double rate_hz,
                                const std::string& db_path, std::chrono::milliseconds idle,
                                std::shared_ptr<NetworkSource>& network);

}  // namespace handlab::server::acquisition
