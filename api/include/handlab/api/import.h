#pragma once
// Importing recordings (long or wide CSV, SPEC §8; XDF) into the store.
#include <handlab/storage/study.h>

#include <istream>
#include <string>
#include <string_view>
#include <vector>

namespace handlab::api {

struct ImportOptions {
  std::string protocol = "shenoy2022";  // its latest version; movements must belong to it
  double rate_hz = 0.0;                 // nominal rate; 0 = the protocol's
  std::string actor = "cli";            // for the audit trail
  std::size_t chunk_frames = 100;       // frames per stored sample chunk
  // XDF only (a CSV names its participants and trials itself):
  std::string participant;  // code; empty: the tracker stream's desc/subject/id
  std::string movement;     // the whole file is one trial of this movement (markers ignored)
  int repetition = 1;       // …and repetition
  std::string stream;       // the tracker stream's name; empty: the one stream that fits
  std::string channel_order = "labels";  // labels (s1_qw … s16_qz) | station-major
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

// An XDF file (LabRecorder; io/xdf.h), atomic as above, into one new session of the participant.
// The tracker stream is the numeric stream of 64 channels, station s's w, x, y, z labelled
// s{s}_qw … s{s}_qz (any order; or channel_order "station-major": s1 w x y z, s2 …). Trials are
// cut by a marker stream's `trial_start MOVEMENT REPETITION` … `trial_end` (the samples stamped
// from one to the other, t from the start marker) or, given `movement`, the file is one trial.
// A sample whose four values are NaN is missing; any other must be a unit quaternion within
// 1e-3. Time stamps are libxdf's, with the stream's clock offsets applied; the trial keeps the
// offsets in its acquisition record.
ImportSummary import_xdf(storage::Database& db, std::string_view bytes, const std::string& source,
                         const ImportOptions& options);

// The first bytes of an XDF file.
inline bool is_xdf(std::string_view start) { return start.starts_with("XDF:"); }

}  // namespace handlab::api
