#pragma once
// What a trial's stored frames say of its recording, and the settling of trials a crash left
// "recording" with those statistics.
#include <handlab/storage/study.h>

namespace handlab::api {

// Into t: frame count, measured rate and clock (analysis::measure_clock of device on host time),
// station counts (non-NaN samples) and dropped frames (analysis::dropped_frames against
// t.nominal_rate_hz).
void measure_samples(const storage::SampleChunk& c, storage::Trial& t);

// After a crash: every trial still "recording" whose recorder is gone (storage::orphaned_trials)
// becomes "interrupted", with the statistics its stored frames give (measure_samples; without
// them when a chunk is damaged). Returns how many. A busy database's StorageError is thrown.
int mark_interrupted_trials(storage::Database& db);

}  // namespace handlab::api
