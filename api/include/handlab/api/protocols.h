#pragma once
// Protocols as data (SPEC §7): JSON documents validated by schemas/protocol.schema.json.
#include <handlab/analysis/simulator.h>
#include <handlab/storage/study.h>

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace handlab::api {

inline constexpr const char* kDefaultProtocol = "shenoy2022";

struct MovementSpec {
  std::string id;
  std::string name;
  std::string kind;  // posture | grasp | other
  int trials = 1;
  double duration_s = 0.0;
  std::optional<analysis::Posture> target_deg;  // display DoF targets, when the protocol has them
  std::string target_note;                      // where the target comes from, how exact it is
  // What a simulated hand performs: the target, else the simulator's own posture for the id.
  analysis::Posture performed() const;
};

struct ProtocolSpec {
  std::string name;
  double rate_hz = 100.0;
  double boresight_window_s = 1.0;
  double get_ready_s = 3.0;  // the countdown before each trial records
  bool auto_accept = false;  // false: a recorded trial waits as "review" for a verdict
  std::vector<MovementSpec> movements;
  const MovementSpec* movement(const std::string& id) const;
};

// A target posture as a protocol writes it (display DoF name → degrees), or null for none.
nlohmann::json posture_json(const std::optional<analysis::Posture>& p);

// Validates a protocol document (schema, then unique movement ids) and reads it. Throws
// InputError with the JSON pointer of the first problem; `source` names the document.
ProtocolSpec parse_protocol(const nlohmann::json& doc, const std::string& source);

// Stores `doc` (read as `spec`) as the next version of its protocol, which keeps the pictures
// of the movements it has in common with the latest; returns its id. In the caller's transaction.
storage::Id store_protocol_version(storage::Database& db, const ProtocolSpec& spec,
                                   const nlohmann::json& doc);

// The largest movement picture accepted, in bytes.
inline constexpr std::size_t kPictureLimit = 2u << 20;

// Stores the default protocol unless a protocol of that name exists, or as a new version when
// the latest stored is version 1 as HandLab shipped it, without target postures, unedited;
// returns the id of its latest version. Sessions keep the version they have.
storage::Id ensure_default_protocol(storage::Database& db);

// A trial as people read it, in messages: "P1 · rep 2 · attempt 1" (web/js/names.js's numbering,
// without the movement's name); database ids stay in URLs.
std::string trial_name(const storage::Trial& t);

// Whether every trial the session's protocol plans has an accepted (done) attempt.
bool session_plan_complete(storage::Database& db, storage::Id session);

}  // namespace handlab::api
