#pragma once
// Internal: the stored rows a use case needs, or NotFound naming what is missing.
#include <handlab/api/errors.h>
#include <handlab/storage/study.h>

#include <string>

namespace handlab::api {

inline storage::Participant existing_participant(storage::Database& db, storage::Id id) {
  return found(storage::find_participant(db, id), "participant " + std::to_string(id));
}
inline storage::Session existing_session(storage::Database& db, storage::Id id) {
  return found(storage::find_session(db, id), "session " + std::to_string(id));
}
inline storage::Trial existing_trial(storage::Database& db, storage::Id id) {
  return found(storage::find_trial(db, id), "trial " + std::to_string(id));
}

}  // namespace handlab::api
