#include <handlab/analysis/clock.h>
#include <handlab/api/trial_statistics.h>

#include <array>
#include <cmath>
#include <cstdint>

namespace handlab::api {

void measure_samples(const storage::SampleChunk& c, storage::Trial& t) {
  const std::size_t n = c.frames();
  t.frame_count = static_cast<std::int64_t>(n);
  const analysis::ClockMeasure m = analysis::measure_clock(c.device_time, c.host_time);
  t.measured_rate_hz = m.rate_hz;
  t.clock_offset_s = m.offset_s;
  t.clock_drift_ppm = m.drift_ppm;
  std::array<std::int64_t, 16> counts{};
  for (std::size_t f = 0; f < n; ++f)
    for (std::size_t s = 0; s < 16; ++s) counts[s] += !std::isnan(c.quaternions[(f * 16 + s) * 4]);
  t.station_counts = counts;
  t.dropped_frames = analysis::dropped_frames(c.frame_counter, c.device_time, t.nominal_rate_hz);
}

int mark_interrupted_trials(storage::Database& db) {
  int marked = 0;
  for (const storage::Id id : storage::orphaned_trials(db)) {
    // Measured before the write transaction, which holds the database only for the update: the
    // recorder is gone, so nothing adds to the trial's samples meanwhile.
    auto t = storage::find_trial(db, id);
    if (!t || t->status != storage::TrialStatus::recording)
      continue;  // its recorder finished meanwhile
    try {
      measure_samples(storage::read_samples(db, id), *t);
    } catch (const storage::StorageError& e) {  // a damaged chunk: marked without its statistics
      if (e.is_busy()) throw;
    }
    t->status = storage::TrialStatus::interrupted;
    t->ended_at = storage::now_utc();
    if (storage::settle_orphaned_trial(db, *t)) ++marked;
  }
  return marked;
}

}  // namespace handlab::api
