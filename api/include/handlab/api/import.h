#pragma once
// Importing recordings (long or wide CSV, SPEC §8) into the store.
#include <handlab/storage/study.h>

#include <istream>
#include <string>
#include <vector>

namespace handlab::api {

struct ImportOptions {
  std::string protocol = "shenoy2022";  // its latest version; movements must belong to it
  double rate_hz = 0.0;                 // nominal rate; 0 = the protocol's
  std::string actor = "cli";            // for the audit trail
  std::size_t chunk_frames = 100;       // frames per stored sample chunk
};

struct ImportSummary {
  std::size_t participants_created = 0;
  std::size_t trials = 0;
  std::size_t frames = 0;
  std::vector<storage::Id> session_ids;  // one new session per participant in the file
};

// Streams the file into the store inside one transaction: participants are found by code or
// created, each participant of the file gets a new session (tracker "import", notes naming the
// source), each trial becomes a new attempt with status "done". Atomic: any InputError (with
// line and field) or StorageError leaves the store as it was. The rows of a trial must be
// contiguous (see stream_recording_csv).
ImportSummary import_recording(storage::Database& db, std::istream& in, const std::string& source,
                               const ImportOptions& options);

}  // namespace handlab::api
