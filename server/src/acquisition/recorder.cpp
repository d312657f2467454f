#include <handlab/server/acquisition/recorder.h>
#include <handlab/storage/group_commit.h>

#include <cmath>
#include <optional>

namespace handlab::server::acquisition {
namespace {

// Least-squares line device = a + b · host: b as parts per million away from 1, and the offset
// device − host at the first frame.
struct ClockFit {
  double drift_ppm = 0.0;
  double offset_s = 0.0;
};
std::optional<ClockFit> fit_clock(const std::vector<double>& device,
                                  const std::vector<double>& host) {
  const std::size_t n = device.size();
  if (n < 3) return std::nullopt;
  double mh = 0, md = 0;
  for (std::size_t i = 0; i < n; ++i) mh += host[i], md += device[i];
  mh /= static_cast<double>(n);
  md /= static_cast<double>(n);
  double sxy = 0, sxx = 0;
  for (std::size_t i = 0; i < n; ++i) {
    sxy += (host[i] - mh) * (device[i] - md);
    sxx += (host[i] - mh) * (host[i] - mh);
  }
  if (!(sxx > 0)) return std::nullopt;
  const double b = sxy / sxx;
  return ClockFit{(b - 1.0) * 1e6, md + b * (host.front() - mh) - host.front()};
}

}  // namespace

TrialRecorder::TrialRecorder(storage::Database& db, api::TrackerSource& source,
                             RecorderOptions options)
    : db_(db), source_(source), options_(options) {}

TrialResult TrialRecorder::record(const TrialPlan& plan,
                                  const std::function<void(storage::Id)>& started) {
  storage::Trial t;
  t.session_id = plan.session;
  t.movement = plan.movement;
  t.repetition = plan.repetition;
  t.status = "recording";
  t.nominal_rate_hz = plan.rate_hz;
  t.started_at = storage::now_utc();
  t.acquisition = plan.acquisition;
  // Runs one write transaction, again while another writer holds the database (up to
  // busy_patience; at the start only until aborted); throws its last error.
  const auto patiently = [this](bool abortable, const auto& write) {
    for (const auto until = std::chrono::steady_clock::now() + options_.busy_patience;;) {
      try {
        storage::Transaction tx(db_);
        write();
        tx.commit();
        return;
      } catch (const storage::StorageError& e) {
        if (!e.is_busy() || std::chrono::steady_clock::now() >= until || (abortable && abort_))
          throw;
      }
    }
  };
  patiently(true, [&] {
    t.attempt = storage::next_attempt(db_, plan.session, plan.movement, plan.repetition);
    t.id = storage::insert_trial(db_, t);
  });
  if (started) started(t.id);

  const auto target = static_cast<std::int64_t>(std::llround(plan.seconds * plan.rate_hz));
  const auto chunk_frames =
      std::max<std::size_t>(1, static_cast<std::size_t>(options_.chunk_s * plan.rate_hz));
  const api::TrackerStatus before = source_.status();
  TrialResult result;
  result.trial_id = t.id;
  storage::SampleChunk chunk;
  std::vector<double> device, host;
  std::array<std::int64_t, 16> station_counts{};
  std::optional<bool> positions;  // decided by the first frame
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
  bool failed = false, storage_failed = false;
  auto last_frame = std::chrono::steady_clock::now();
  while (result.frames < target && !abort_) {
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
      } catch (const storage::StorageError&) {
        failed = storage_failed = true;  // e.g. the session was deleted, or the disk is full
        break;
      }
    }
  }
  if (!storage_failed) {  // what a failed device delivered is still kept
    try {
      while (!store()) {
      }
    } catch (const storage::StorageError&) {
      failed = true;
    }
  }
  result.frames = static_cast<std::int64_t>(chunk.first_frame);  // what is stored

  result.status = failed || abort_ ? "interrupted" : "done";
  if (device.size() >= 2 && device.back() > device.front())
    result.measured_rate_hz =
        static_cast<double>(device.size() - 1) / (device.back() - device.front());
  if (const auto clock = fit_clock(device, host)) {
    result.clock_drift_ppm = clock->drift_ppm;
    t.clock_drift_ppm = clock->drift_ppm;
    t.clock_offset_s = clock->offset_s;
  }
  const api::TrackerStatus after = source_.status();
  t.status = result.status;
  t.ended_at = storage::now_utc();
  t.frame_count = result.frames;
  t.dropped_frames = result.dropped_frames;
  t.resync_events = static_cast<std::int64_t>(after.resync_events - before.resync_events);
  t.station_counts = station_counts;
  if (result.measured_rate_hz > 0) t.measured_rate_hz = result.measured_rate_hz;
  try {
    patiently(false, [&] { storage::update_trial(db_, t); });
  } catch (const storage::StorageError&) {
    // left "recording": mark_interrupted_trials settles it at the next start
  }
  return result;
}

}  // namespace handlab::server::acquisition
