#pragma once
// What a use case works with (recording, boresight, jobs, pipelines, models): the caller's
// database connection, this server's acquisition and job workers, and who asks. The routes make
// one per request; tests make one over an in-memory database and a fake Acquisition.
#include <handlab/api/acquisition.h>
#include <handlab/api/errors.h>
#include <handlab/api/jobs.h>
#include <handlab/storage/database.h>

#include <functional>
#include <string>
#include <string_view>

namespace handlab::api {

// A streamed piece of a body, in either direction; returns false to stop (the peer went away).
using Chunk = std::function<bool(std::string_view)>;

struct Services {
  storage::Database& db;
  Acquisition* acquisition = nullptr;  // null: acquisition is not available in this server
  JobScheduler* jobs = nullptr;        // null: queued jobs wait for workers to look
  std::string actor;                   // for the audit trail, e.g. "ana (token 3)"

  // The acquisition, or Unavailable when this server has none.
  Acquisition& acquire() const {
    if (!acquisition) throw Unavailable("acquisition is not available in this server");
    return *acquisition;
  }
  // Tells the session's live subscribers, when there is an acquisition.
  void notify(storage::Id session, const std::string& event, const nlohmann::json& data) const {
    if (acquisition) acquisition->notify(session, event, data);
  }
  // Wakes the job workers, when there are any in this process.
  void wake_workers() const {
    if (jobs) jobs->notify();
  }
};

}  // namespace handlab::api
