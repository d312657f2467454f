// The study records' use cases (study.h).
#include <handlab/api/errors.h>
#include <handlab/api/protocols.h>
#include <handlab/api/study.h>
#include <handlab/storage/access.h>

#include <cmath>

#include "existing.h"
#include "json_rows.h"

namespace handlab::api {
namespace {

void unique_code(storage::Database& db, const std::string& code, storage::Id except = 0) {
  if (const auto other = storage::find_participant_by_code(db, code); other && other->id != except)
    throw Conflict("participant code '" + code + "' is taken (id " + std::to_string(other->id) +
                   ")");
}

}  // namespace

storage::Participant create_participant(const Services& s, const storage::Participant& p) {
  storage::Transaction tx(s.db);
  unique_code(s.db, p.code);
  const storage::Id id = storage::insert_participant(s.db, p);
  storage::audit(s.db, s.actor, "create", "participant", id, p.code);
  tx.commit();
  return existing_participant(s.db, id);
}

storage::Participant replace_participant(const Services& s, const storage::Participant& p,
                                         const std::string& detail) {
  existing_participant(s.db, p.id);
  storage::Transaction tx(s.db);
  unique_code(s.db, p.code, p.id);
  storage::update_participant(s.db, p);
  storage::audit(s.db, s.actor, "update", "participant", p.id, detail);
  tx.commit();
  return existing_participant(s.db, p.id);
}

void delete_participant(const Services& s, storage::Id participant) {
  const storage::Participant p = existing_participant(s.db, participant);
  if (!storage::list_sessions(s.db, p.id, {0, 1}).empty())
    throw Conflict("participant " + p.code + " has sessions; delete them first");
  storage::Transaction tx(s.db);
  storage::delete_participant(s.db, p.id);
  storage::audit(s.db, s.actor, "delete", "participant", p.id, p.code);
  tx.commit();
}

storage::Session create_session(const Services& s, const storage::Session& session) {
  storage::Session row = session;
  if (!storage::find_participant(s.db, row.participant_id))
    throw InputError("request body", 0, "/participant_id",
                     "no participant " + std::to_string(row.participant_id));
  if (row.protocol_id == 0)
    row.protocol_id = ensure_default_protocol(s.db);
  else if (!storage::find_protocol(s.db, row.protocol_id))
    throw InputError("request body", 0, "/protocol_id",
                     "no protocol " + std::to_string(row.protocol_id));
  const auto& q = row.device_to_source;
  if (std::abs(std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]) - 1.0) > 1e-3)
    throw InputError("request body", 0, "/device_to_source", "must be a unit quaternion");
  storage::Transaction tx(s.db);
  const storage::Id id = storage::insert_session(s.db, row);
  storage::audit(s.db, s.actor, "create", "session", id);
  tx.commit();
  return existing_session(s.db, id);
}

storage::Session update_session(const Services& s, storage::Id session,
                                const std::optional<std::string>& operator_name,
                                const std::optional<std::string>& tracker,
                                const std::optional<std::string>& notes) {
  const storage::Session old = existing_session(s.db, session);
  storage::Transaction tx(s.db);
  storage::update_session_notes(s.db, old.id, operator_name.value_or(old.operator_name),
                                tracker.value_or(old.tracker), notes.value_or(old.notes));
  nlohmann::json changed = nlohmann::json::object();
  if (operator_name) changed["operator"] = *operator_name;
  if (tracker) changed["tracker"] = *tracker;
  if (notes) changed["notes"] = *notes;
  storage::audit(s.db, s.actor, "update", "session", old.id, changed.dump());
  tx.commit();
  return existing_session(s.db, old.id);
}

void delete_session(const Services& s, storage::Id session, bool force) {
  const storage::Session row = existing_session(s.db, session);
  if (s.acquisition && s.acquisition->state(row.id).recording)
    throw Conflict("session " + std::to_string(row.id) + " is recording; stop it first");
  const std::int64_t frames = storage::session_frame_count(s.db, row.id);
  if (frames > 0 && !force)
    throw Conflict("session " + std::to_string(row.id) + " has " + std::to_string(frames) +
                   " recorded frames; add ?force=true to delete them too");
  storage::Transaction tx(s.db);
  storage::delete_session(s.db, row.id);
  storage::audit(s.db, s.actor, "delete", "session", row.id, std::to_string(frames) + " frames");
  tx.commit();
}

storage::Protocol store_protocol(const Services& s, const nlohmann::json& document) {
  const ProtocolSpec spec = parse_protocol(document, "request body");
  storage::Transaction tx(s.db);
  const storage::Id id = store_protocol_version(s.db, spec, document);
  const storage::Protocol stored = *storage::find_protocol(s.db, id);
  storage::audit(s.db, s.actor, "create", "protocol", id,
                 spec.name + " v" + std::to_string(stored.version));
  tx.commit();
  return stored;
}

}  // namespace handlab::api
