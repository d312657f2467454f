#include <handlab/analysis/clock.h>
#include <handlab/server/acquisition/recorder.h>
#include <handlab/storage/group_commit.h>

#include <algorithm>
#include <cmath>
#include <optional>

namespace handlab::server::acquisition {

TrialRecorder::TrialRecorder(storage::Database& db, api::TrackerSource& source,
                             RecorderOptions options)
    : db_(db), source_(source), options_(options) {}

TrialResult TrialRecorder::record(const TrialPlan& plan,
                                  const std::function<void(storage::Id)>& started,
                                  const std::function<void()>& go) {
  storage::Trial t;
  t.session_id = plan.session;
  t.movement = plan.movement;
  t.repetition = plan.repetition;
  t.status = storage::TrialStatus::recording;
  t.nominal_rate_hz = plan.rate_hz;
  t.started_at = storage::now_utc();
  t.acquisition = plan.acquisition;
  t.tracking_system = plan.tracking_system;
  // Runs one write transaction, again while another writer holds the database (up to
  // busy_patience; at the start only until aborted); throws its last error.
  using Writers = storage::Transaction::Writers;
  const auto patiently = [this](bool abortable, Writers writers, const auto& write) {
    for (const auto until = std::chrono::steady_clock::now() + options_.busy_patience;;) {
      try {
        storage::Transaction tx(db_, writers);
        write();
        tx.commit();
        return;
      } catch (const storage::StorageError& e) {
        if (!e.is_busy() || std::chrono::steady_clock::now() >= until || (abortable && abort_))
          throw;
      }
    }
  };
  db_.keep_reserve();
  // Beside other recorders' starts (on PostgreSQL): many trials starting at once would otherwise
  // wait for each other's commits, their frames meanwhile waiting in the queue.
  patiently(true, Writers::alongside, [&] {
    t.attempt = storage::next_attempt(db_, plan.session, plan.movement, plan.repetition);
    t.id = storage::insert_trial(db_, t);
  });
  if (started) started(t.id);
  bool failed = false, storage_failed = false;
  if (plan.get_ready_s > 0) {
    const auto due = std::chrono::steady_clock::now() +
                     std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                         std::chrono::duration<double>(plan.get_ready_s));
    try {
      while (!abort_ && std::chrono::steady_clock::now() < due)
        source_.next(std::chrono::milliseconds(20));  // not the trial's yet
    } catch (const std::exception&) {
      failed = true;  // the device is gone before the trial began
    }
    if (go && !failed && !abort_) go();
    t.started_at = storage::now_utc();
  }

  const auto target = static_cast<std::int64_t>(std::llround(plan.seconds * plan.rate_hz));
  const auto chunk_frames =
      std::max<std::size_t>(1, static_cast<std::size_t>(options_.chunk_s * plan.rate_hz));
  const api::TrackerStatus before = source_.status();
  TrialResult result;
  result.trial_id = t.id;
  storage::SampleChunk chunk;
  std::vector<double> device, host;
  std::array<std::int64_t, 16> station_counts{};
  std::optional<bool> positions;              // decided by the first frame
  std::optional<std::uint32_t> last_counter;  // of the last frame stored
  std::int64_t refused_counter = -1;          // of the frame refused just before (-1: none)
  std::uint64_t resyncs_seen = before.resync_events;
  const auto flush = [&] {
    if (chunk.frames() == 0) return;
    storage::commit_samples(db_, t.id, chunk);  // with other recorders' chunks of this file
    if (options_.committed) options_.committed(chunk);
    chunk.first_frame += static_cast<std::int64_t>(chunk.frames());
    chunk.frame_counter.clear();
    chunk.device_time.clear();
    chunk.host_time.clear();
    chunk.quaternions.clear();
    chunk.positions.clear();
  };
  // Stores the chunk; false while another writer holds the database (within busy_patience),
  // so the frames stay in the chunk and the next try stores them all. Other failures throw.
  std::optional<std::chrono::steady_clock::time_point> busy_since;
  const auto store = [&] {
    try {
      flush();
      busy_since.reset();
      return true;
    } catch (const storage::StorageError& e) {
      const auto now = std::chrono::steady_clock::now();
      if (!busy_since) busy_since = now;
      if (!e.is_busy() || now - *busy_since > options_.busy_patience) throw;
      return false;
    }
  };
  auto last_frame = std::chrono::steady_clock::now();
  while (!failed && result.frames < target && !abort_) {
    std::optional<api::TrackerFrame> f;
    try {
      f = source_.next(std::chrono::milliseconds(100));
    } catch (const std::exception&) {
      failed = true;  // the device is gone: keep what we have
      break;
    }
    if (!f) {
      if (std::chrono::steady_clock::now() - last_frame > options_.stall) {
        failed = true;  // the device stopped answering
        break;
      }
      continue;
    }
    last_frame = std::chrono::steady_clock::now();
    if (result.frames > 0) result.dropped_frames += f->dropped_before;
    // Every record is checked before it is stored: a frame whose time is not finite, or whose
    // count does not advance, is left out, a damaged station's sample is stored as a hole. A
    // count that went back is the device's starting over, not damage, when the source says it
    // resynchronised since, or when the next frame runs on from it.
    if (!std::isfinite(f->device_time_s)) {
      ++result.damaged_records;
      continue;
    }
    if (last_counter && f->frame_counter <= *last_counter) {
      const std::uint64_t resyncs = source_.status().resync_events;
      const bool started_over = resyncs != resyncs_seen || f->frame_counter == refused_counter + 1;
      resyncs_seen = resyncs;
      if (!started_over) {
        refused_counter = f->frame_counter;
        ++result.damaged_records;
        continue;
      }
    }
    refused_counter = -1;
    last_counter = f->frame_counter;
    for (std::size_t s = 0; s < 16; ++s)
      if (f->present[s] && !api::sound_sample(*f, s)) {
        f->present[s] = false;
        ++result.damaged_records;
      }
    if (!positions) positions = f->has_position;
    chunk.frame_counter.push_back(f->frame_counter);
    chunk.device_time.push_back(f->device_time_s);
    chunk.host_time.push_back(f->host_time_s);
    for (std::size_t s = 0; s < 16; ++s) {
      station_counts[s] += f->present[s];
      t.device_errors += f->error[s] != 0;
      for (int k = 0; k < 4; ++k)
        chunk.quaternions.push_back(f->present[s] ? f->q[s][k] : std::nan(""));
      if (*positions)
        for (std::size_t k = 0; k < 3; ++k)
          chunk.positions.push_back(f->present[s] && f->has_position ? f->position[s][k]
                                                                     : std::nan(""));
    }
    device.push_back(f->device_time_s);
    host.push_back(f->host_time_s);
    ++result.frames;
    if (chunk.frames() >= chunk_frames) {
      try {
        store();
      } catch (const storage::StorageError& e) {
        failed = storage_failed = true;  // e.g. the session was deleted, or the disk is full
        if (e.is_full()) db_.release_reserve();  // room to store the trial's end
        break;
      }
    }
  }
  if (!storage_failed) {  // what a failed device delivered is still kept
    try {
      while (!store()) {
      }
    } catch (const storage::StorageError& e) {
      failed = true;
      if (e.is_full()) db_.release_reserve();
    }
  }
  result.frames = static_cast<std::int64_t>(chunk.first_frame);  // what is stored

  result.status = failed || abort_ ? storage::TrialStatus::interrupted
                  : plan.review    ? storage::TrialStatus::review
                                   : storage::TrialStatus::done;
  const analysis::ClockMeasure clock = analysis::measure_clock(device, host);
  result.measured_rate_hz = clock.rate_hz.value_or(0.0);
  result.clock_drift_ppm = clock.drift_ppm.value_or(0.0);
  t.measured_rate_hz = clock.rate_hz;
  t.clock_drift_ppm = clock.drift_ppm;
  t.clock_offset_s = clock.offset_s;
  const api::TrackerStatus after = source_.status();
  t.status = result.status;
  t.ended_at = storage::now_utc();
  t.frame_count = result.frames;
  t.dropped_frames = result.dropped_frames;
  t.resync_events = static_cast<std::int64_t>(after.resync_events - before.resync_events);
  result.damaged_records +=
      static_cast<std::int64_t>(after.damaged_records - before.damaged_records);
  t.damaged_records = result.damaged_records;
  t.station_counts = station_counts;
  const auto store_end = [&] {
    patiently(false, Writers::one_at_a_time, [&] { storage::update_trial(db_, t); });
  };
  try {
    try {
      store_end();
    } catch (const storage::StorageError& e) {
      if (!e.is_full() || !db_.release_reserve()) throw;
      store_end();  // in the reserve's room
    }
  } catch (const storage::StorageError&) {
    // left "recording": mark_interrupted_trials settles it at the next start
  }
  return result;
}

}  // namespace handlab::server::acquisition
