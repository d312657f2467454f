#include <handlab/api/errors.h>
#include <handlab/api/protocols.h>
#include <handlab/server/acquisition/session_runner.h>
#include <handlab/storage/access.h>

#include <cmath>

namespace handlab::server::acquisition {

using nlohmann::json;

SessionRunner::SessionRunner(api::Acquisition& acquisition, std::string db_path,
                             std::vector<api::TrialRequest> plan, double rest_s)
    : acquisition_(acquisition),
      db_path_(std::move(db_path)),
      plan_(std::move(plan)),
      rest_s_(rest_s),
      thread_([this] { run(); }) {}

SessionRunner::~SessionRunner() {
  abort();
  thread_.join();
}

void SessionRunner::pause() {
  std::lock_guard lock(mutex_);
  pause_ = true;
  changed_.notify_all();
}

void SessionRunner::resume() {
  {
    std::lock_guard lock(mutex_);
    pause_ = false;
    changed_.notify_all();
    if (state_ != api::RunState::paused) return;
  }
  announce(api::RunState::running);
}

void SessionRunner::abort() {
  std::lock_guard lock(mutex_);
  abort_ = true;
  changed_.notify_all();
}

void SessionRunner::verdict_given() {
  std::lock_guard lock(mutex_);
  verdict_ = true;
  changed_.notify_all();
}

bool SessionRunner::finished() const {
  std::lock_guard lock(mutex_);
  return state_ == api::RunState::finished || state_ == api::RunState::aborted ||
         state_ == api::RunState::failed;
}

json SessionRunner::state() const {
  std::lock_guard lock(mutex_);
  json next = nullptr;
  if (index_ < plan_.size())
    next = {{"movement", plan_[index_].movement}, {"repetition", plan_[index_].repetition}};
  return {{"state", api::name_of(state_)},
          {"error", error_},
          {"index", index_},
          {"total", plan_.size()},
          {"next", next},
          {"last_trial_id", last_trial_ == 0 ? json() : json(last_trial_)}};
}

void SessionRunner::announce(api::RunState state) {
  json e;
  {
    std::lock_guard lock(mutex_);
    state_ = state;
    e = {{"state", api::name_of(state_)}, {"index", index_}, {"total", plan_.size()}};
    if (!error_.empty()) e["error"] = error_;
  }
  acquisition_.notify(plan_.empty() ? 0 : plan_[0].session, "run", e);
}

bool SessionRunner::wait_unless_stopped(std::chrono::duration<double> d) {
  std::unique_lock lock(mutex_);
  return !changed_.wait_for(lock, d, [&] { return abort_; });
}

void SessionRunner::run() {
  try {
    run_plan();
  } catch (const std::exception& e) {  // the database or the live stream failed under it
    {
      std::lock_guard lock(mutex_);
      error_ = e.what();
    }
    try {
      announce(api::RunState::failed);
    } catch (const std::exception&) {
      // state() still says so
    }
  }
}

void SessionRunner::run_plan() {
  const storage::Id session = plan_.empty() ? 0 : plan_[0].session;
  storage::Database db = storage::Database::open(db_path_);
  for (bool first = true;; first = false) {
    bool pause = false;
    {
      std::lock_guard lock(mutex_);
      if (index_ >= plan_.size()) break;
      pause = pause_ && !abort_;
    }
    if (pause) {
      announce(api::RunState::paused);
      std::unique_lock lock(mutex_);
      changed_.wait(lock, [&] { return !pause_ || abort_; });
    }
    {
      std::lock_guard lock(mutex_);
      if (abort_) break;
    }
    const api::TrialRequest& r = plan_[index_];
    const double rest = first ? 0 : rest_s_;  // then the trial's own get-ready countdown
    const double lead = rest + r.get_ready_s;
    const std::int64_t now_ms = api::unix_time_ms();
    acquisition_.notify(session, "cue",
                        {{"movement", r.movement},
                         {"repetition", r.repetition},
                         {"seconds", r.seconds},
                         {"rest_s", rest},
                         {"rest_ends_at_ms", now_ms + std::llround(rest * 1000)},
                         {"starts_in_s", lead},
                         {"starts_at_ms", now_ms + std::llround(lead * 1000)},
                         {"target_deg", api::posture_json(r.shown_target)}});
    if (!wait_unless_stopped(std::chrono::duration<double>(rest))) continue;
    storage::Id trial = 0;
    try {
      trial = acquisition_.start_trial(r);
    } catch (const std::exception& e) {
      {
        std::lock_guard lock(mutex_);
        error_ = e.what();
      }
      return announce(api::RunState::failed);
    }
    {
      std::lock_guard lock(mutex_);
      last_trial_ = trial;
    }
    // Wait for the trial to end; abort ends it now and rejects it.
    while (acquisition_.state(session).recording) {
      if (!wait_unless_stopped(std::chrono::milliseconds(20))) {
        try {
          acquisition_.stop_trial(session);
        } catch (const api::Conflict&) {
          // it ended meanwhile
        }
        const auto t = storage::find_trial(db, trial);  // unless it changed meanwhile
        if (t && storage::set_trial_status(db, trial, t->status, storage::TrialStatus::rejected)) {
          storage::audit(db, "run", "update", "trial", trial,
                         storage::name_of(t->status) + " -> rejected (run aborted)");
          acquisition_.notify(session, "trial", {{"trial_id", trial}, {"status", "rejected"}});
        }
        break;
      }
    }
    auto t = storage::find_trial(db, trial);
    const bool reviewed = t && t->status == storage::TrialStatus::review;
    if (reviewed) {  // the experimenter's verdict: accept or reject
      announce(api::RunState::review);
      while (t && t->status == storage::TrialStatus::review) {
        std::unique_lock lock(mutex_);
        changed_.wait_for(lock, std::chrono::milliseconds(200), [&] { return abort_ || verdict_; });
        verdict_ = false;
        if (abort_) break;
        lock.unlock();
        t = storage::find_trial(db, trial);
      }
      {
        std::lock_guard lock(mutex_);
        if (abort_) break;
      }
      announce(api::RunState::running);
    }
    std::lock_guard lock(mutex_);
    if (t && t->status == storage::TrialStatus::done)
      ++index_;
    else if (reviewed && t && t->status == storage::TrialStatus::rejected && !abort_)
      continue;  // the experimenter's verdict: record it again
    else if (!abort_)
      pause_ = true;  // interrupted or aborted: the operator decides; resuming records it again
  }
  std::unique_lock lock(mutex_);
  const bool aborted = abort_ && index_ < plan_.size();
  lock.unlock();
  announce(aborted ? api::RunState::aborted : api::RunState::finished);
}

}  // namespace handlab::server::acquisition
