#include <handlab/analysis/hand_model.h>
#include <handlab/server/acquisition/sources.h>

#include <cmath>
#include <stdexcept>
#include <thread>

namespace handlab::server::acquisition {

NetworkSource::NetworkSource(double rate_hz, std::size_t capacity) : capacity_(capacity) {
  status_.connected = true;
  status_.description = "network source";
  status_.rate_hz = rate_hz;
}

bool NetworkSource::push(api::TrackerFrame f, std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  if (!changed_.wait_for(lock, timeout, [&] { return frames_.size() < capacity_; })) return false;
  if (last_counter_ && f.frame_counter <= *last_counter_)
    throw std::invalid_argument("frame " + std::to_string(f.frame_counter) +
                                " does not follow frame " + std::to_string(*last_counter_));
  if (last_counter_) f.dropped_before = f.frame_counter - *last_counter_ - 1;
  status_.dropped_frames += f.dropped_before;
  last_counter_ = f.frame_counter;
  for (std::size_t s = 0; s < 16; ++s)
    if (f.present[s]) status_.active_stations |= static_cast<std::uint16_t>(1u << s);
  ++status_.frames;
  frames_.push_back(f);
  changed_.notify_all();
  return true;
}

std::optional<api::TrackerFrame> NetworkSource::next(std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  if (!changed_.wait_for(lock, timeout, [&] { return !frames_.empty(); })) return std::nullopt;
  api::TrackerFrame f = std::move(frames_.front());
  frames_.pop_front();
  changed_.notify_all();
  return f;
}

api::TrackerStatus NetworkSource::status() const {
  std::lock_guard lock(mutex_);
  return status_;
}

ReplaySource::ReplaySource(const std::string& db_path, storage::Id session, double speed)
    : db_(storage::Database::open(db_path)), session_(session), speed_(speed) {
  if (!storage::find_session(db_, session))
    throw std::runtime_error("replay: no session " + std::to_string(session));
  if (!(speed > 0)) throw std::runtime_error("replay: speed must be positive");
  status_.connected = true;
  status_.description = "replay of session " + std::to_string(session);
}

void ReplaySource::cue(const api::Cue& c) {
  std::lock_guard lock(mutex_);
  pending_ = c;
}

void ReplaySource::load(const api::Cue& c) {
  index_ = 0;
  start_ = Clock::now();
  if (c.movement == api::kBoresightCue) {  // the source's boresight as one still frame
    trial_ = {};
    const auto b1 = storage::latest_boresight(db_, session_, 1);
    const auto b2 = storage::latest_boresight(db_, session_, 2);
    if (!b1 || !b2) return;
    for (int s = 0; s < 16; ++s) {
      const auto& from = analysis::in_boresight_stage(2, s + 1) ? *b2 : *b1;
      trial_.quaternions.insert(trial_.quaternions.end(), from.quaternions.begin() + s * 4,
                                from.quaternions.begin() + s * 4 + 4);
    }
    trial_.frame_counter = {0};
    trial_.device_time = {0.0};
    trial_.host_time = {0.0};
    return;
  }
  std::optional<storage::Trial> best;
  for (storage::Page page{0, 1000};;) {
    const auto trials = storage::list_trials(db_, {session_, std::nullopt, c.movement, {}}, page);
    if (trials.empty()) break;
    page.after_id = trials.back().id;
    for (const auto& t : trials) {
      if (t.repetition != c.repetition || t.frame_count == 0) continue;
      const auto rank = [](const storage::Trial& x) {  // accepted, then waiting for review, newest
        return std::tuple(x.status == storage::TrialStatus::done,
                          x.status == storage::TrialStatus::review, x.id);
      };
      if (!best || rank(t) > rank(*best)) best = t;
    }
  }
  trial_ = best ? storage::read_samples(db_, best->id) : storage::SampleChunk{};
  rate_hz_ = best ? best->nominal_rate_hz.value_or(100.0) : 100.0;
  std::lock_guard lock(mutex_);
  status_.rate_hz = rate_hz_;
}

std::optional<api::TrackerFrame> ReplaySource::next(std::chrono::milliseconds timeout) {
  std::optional<api::Cue> cue;
  {
    std::lock_guard lock(mutex_);
    cue.swap(pending_);
  }
  if (cue) load(*cue);
  if (trial_.frames() == 0) {
    std::this_thread::sleep_for(timeout);
    return std::nullopt;
  }
  const std::size_t i = index_ % trial_.frames();
  const auto due =
      start_ + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(
                   static_cast<double>(index_) / (rate_hz_ * speed_)));
  if (due > Clock::now() + timeout) {
    std::this_thread::sleep_for(timeout);
    return std::nullopt;
  }
  std::this_thread::sleep_until(due);
  api::TrackerFrame f;
  f.frame_counter = counter_++;
  f.device_time_s = f.frame_counter / rate_hz_;
  f.host_time_s = std::chrono::duration<double>(Clock::now().time_since_epoch()).count();
  for (std::size_t s = 0; s < 16; ++s) {
    const double* q = &trial_.quaternions[(i * 16 + s) * 4];
    f.present[s] = !std::isnan(q[0]);
    if (f.present[s]) f.q[s] = analysis::Quat(q[0], q[1], q[2], q[3]);
  }
  if (!trial_.positions.empty()) {
    f.has_position = true;
    for (std::size_t s = 0; s < 16; ++s)
      for (std::size_t k = 0; k < 3; ++k) f.position[s][k] = trial_.positions[(i * 16 + s) * 3 + k];
  }
  ++index_;
  std::lock_guard lock(mutex_);
  ++status_.frames;
  return f;
}

api::TrackerStatus ReplaySource::status() const {
  std::lock_guard lock(mutex_);
  return status_;
}

}  // namespace handlab::server::acquisition
