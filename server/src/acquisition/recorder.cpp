#include <handlab/server/acquisition/recorder.h>

#include <cmath>

namespace handlab::server::acquisition {
namespace {

// Slope of device time against host time, as parts per million away from 1 (least squares).
double drift_ppm(const std::vector<double>& device, const std::vector<double>& host) {
  const std::size_t n = device.size();
  if (n < 3) return 0.0;
  double mh = 0, md = 0;
  for (std::size_t i = 0; i < n; ++i) mh += host[i], md += device[i];
  mh /= static_cast<double>(n);
  md /= static_cast<double>(n);
  double sxy = 0, sxx = 0;
  for (std::size_t i = 0; i < n; ++i) {
    sxy += (host[i] - mh) * (device[i] - md);
    sxx += (host[i] - mh) * (host[i] - mh);
  }
  return sxx > 0 ? (sxy / sxx - 1.0) * 1e6 : 0.0;
}

}  // namespace

TrialRecorder::TrialRecorder(storage::Database& db, api::TrackerSource& source,
                             RecorderOptions options)
    : db_(db), source_(source), options_(options) {}

TrialResult TrialRecorder::record(storage::Id session, const std::string& movement, int repetition,
                                  double seconds, double nominal_rate_hz,
                                  const std::function<void(storage::Id)>& started) {
  abort_ = false;
  storage::Trial t;
  t.session_id = session;
  t.movement = movement;
  t.repetition = repetition;
  t.status = "recording";
  t.nominal_rate_hz = nominal_rate_hz;
  t.started_at = storage::now_utc();
  {
    storage::Transaction tx(db_);
    t.attempt = storage::next_attempt(db_, session, movement, repetition);
    t.id = storage::insert_trial(db_, t);
    tx.commit();
  }
  if (started) started(t.id);

  const auto target = static_cast<std::int64_t>(std::llround(seconds * nominal_rate_hz));
  const auto chunk_frames =
      std::max<std::size_t>(1, static_cast<std::size_t>(options_.chunk_s * nominal_rate_hz));
  TrialResult result;
  result.trial_id = t.id;
  storage::SampleChunk chunk;
  std::vector<double> device, host;
  std::optional<std::uint32_t> first_counter, last_counter;
  const auto flush = [&] {
    if (chunk.frames() == 0) return;
    storage::Transaction tx(db_);
    storage::append_samples(db_, t.id, chunk);
    tx.commit();
    chunk.first_frame += static_cast<std::int64_t>(chunk.frames());
    chunk.frame_counter.clear();
    chunk.device_time.clear();
    chunk.host_time.clear();
    chunk.quaternions.clear();
  };
  bool failed = false, storage_failed = false;
  while (result.frames < target && !abort_) {
    std::optional<api::TrackerFrame> f;
    try {
      f = source_.next(std::chrono::milliseconds(500));
    } catch (const std::exception&) {
      failed = true;  // the device is gone: keep what we have
      break;
    }
    if (!f) continue;
    if (last_counter && f->frame_counter > *last_counter + 1)
      result.dropped_frames += f->frame_counter - *last_counter - 1;
    if (!first_counter) first_counter = f->frame_counter;
    last_counter = f->frame_counter;
    chunk.frame_counter.push_back(f->frame_counter);
    chunk.device_time.push_back(f->device_time_s);
    chunk.host_time.push_back(f->host_time_s);
    for (std::size_t s = 0; s < 16; ++s)
      for (int k = 0; k < 4; ++k)
        chunk.quaternions.push_back(f->present[s] ? f->q[s][k] : std::nan(""));
    device.push_back(f->device_time_s);
    host.push_back(f->host_time_s);
    ++result.frames;
    if (chunk.frames() >= chunk_frames) {
      try {
        flush();
      } catch (const storage::StorageError&) {
        failed = storage_failed = true;  // e.g. the session was deleted, or the disk is full
        break;
      }
    }
  }
  if (!storage_failed) {  // what a failed device delivered is still kept
    try {
      flush();
    } catch (const storage::StorageError&) {
      failed = true;
    }
  }
  result.frames = static_cast<std::int64_t>(chunk.first_frame);  // what is stored

  result.status = failed || abort_ ? "interrupted" : "done";
  if (device.size() >= 2 && device.back() > device.front())
    result.measured_rate_hz =
        static_cast<double>(device.size() - 1) / (device.back() - device.front());
  result.clock_drift_ppm = drift_ppm(device, host);
  t.status = result.status;
  t.ended_at = storage::now_utc();
  t.frame_count = result.frames;
  t.dropped_frames = result.dropped_frames;
  if (result.measured_rate_hz > 0) t.measured_rate_hz = result.measured_rate_hz;
  try {
    storage::Transaction tx(db_);
    storage::update_trial(db_, t);
    tx.commit();
  } catch (const storage::StorageError&) {
    // Left "recording": mark_interrupted_trials settles it at the next start.
  }
  return result;
}

}  // namespace handlab::server::acquisition
