#pragma once
// The study records' use cases, whatever asks for them: participants (codes unique), sessions
// (a protocol, the rotation C of SPEC §1) and protocol versions. Each change is audited, in one
// transaction with it. Errors: NotFound, Conflict, InputError (errors.h) with the field.
#include <handlab/api/services.h>
#include <handlab/storage/study.h>

#include <nlohmann/json.hpp>
#include <optional>

namespace handlab::api {

// Conflict when another participant has the code.
storage::Participant create_participant(const Services& s, const storage::Participant& p);
// Replaces participant p.id's record (NotFound), its code unique too; `detail` for the audit
// trail (the record as the request gave it).
storage::Participant replace_participant(const Services& s, const storage::Participant& p,
                                         const std::string& detail);
// Only a participant without sessions (Conflict).
void delete_participant(const Services& s, storage::Id participant);

// A session of a stored participant (InputError at /participant_id) and protocol (at
// /protocol_id; none: the default protocol), C a unit quaternion (at /device_to_source).
storage::Session create_session(const Services& s, const storage::Session& session);
// Changes its operator, tracker or notes (those given).
storage::Session update_session(const Services& s, storage::Id session,
                                const std::optional<std::string>& operator_name,
                                const std::optional<std::string>& tracker,
                                const std::optional<std::string>& notes);
// Deletes a session with its trials, samples and boresights: not while it records, nor one with
// recorded frames unless `force` (Conflict saying so).
void delete_session(const Services& s, storage::Id session, bool force);

// Stores a protocol document as the next version of its name (InputError with the pointer of
// what is wrong with it).
storage::Protocol store_protocol(const Services& s, const nlohmann::json& document);

}  // namespace handlab::api
