#include <handlab/analysis/rotation.h>
#include <handlab/api/errors.h>
#include <handlab/api/joints.h>
#include <handlab/api/log.h>
#include <handlab/api/reduced.h>
#include <handlab/server/acquisition/feed.h>
#include <handlab/server/acquisition/liberty_driver.h>
#include <handlab/server/acquisition/recorder.h>
#include <handlab/server/acquisition/session_acquisition.h>
#include <handlab/server/acquisition/sources.h>
#include <handlab/storage/trackers.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <future>
#include <iomanip>
#include <sstream>
#include <thread>

#include "session_live.h"
#include "tracker_feed.h"

namespace handlab::server::acquisition {

using nlohmann::json;
namespace fs = std::filesystem;

// A tracker in use: its feed, for one session at a time. It holds the tracker on the database
// against other servers (PostgreSQL) while it lives.
struct SessionAcquisition::Slot {
  std::string name;
  std::string config_text;
  storage::Id session = 0;
  double rate_hz = 0;
  std::shared_ptr<NetworkSource> network;  // kind network: where POSTed frames go
  std::unique_ptr<Feed> feed;
  storage::Database* holder_db = nullptr;  // holds `key` on it, as `holder`
  std::string key, holder;

  Slot() = default;
  Slot(const Slot&) = delete;
  Slot& operator=(const Slot&) = delete;
  ~Slot() {
    feed.reset();  // the device is let go before the hold
    if (holder_db) try {
        storage::release_tracker(*holder_db, key, holder);
      } catch (const std::exception& e) {  // its row stays, named by the next holder's
        api::log_warning("release tracker '" + key + "': " + e.what());
      }
  }
};

namespace {

// A tracker's key in slots_ and on the database: a simulated tracker has one per session.
std::string slot_key(const std::string& name, api::TrackerKind kind, storage::Id session) {
  return kind == api::TrackerKind::simulated ? name + "#" + std::to_string(session) : name;
}

// "handlab on HOST (pid N)", or "handlab serve on HOST:PORT (pid N)".
std::string holder_name(int port) {
  char host[256] = {};
  ::gethostname(host, sizeof host - 1);
  return std::string(port > 0 ? "handlab serve on " : "handlab on ") + host +
         (port > 0 ? ":" + std::to_string(port) : "") + " (pid " + std::to_string(::getpid()) + ")";
}

api::Conflict held_elsewhere(const std::string& name, const storage::TrackerHold& h) {
  return api::Conflict("tracker '" + name + "' is in use by " + h.holder + " since " + h.since +
                       ": record there, or disconnect it there first");
}

}  // namespace

// A trial being recorded.
struct SessionAcquisition::Run {
  storage::ConnectionPool::Lease db;  // given back to the pool after the recorder has gone
  std::shared_ptr<FeedQueue> queue;
  Feed* feed;
  TrialRecorder recorder;
  std::thread thread;
  std::atomic<bool> recording{true};
  std::atomic<storage::Id> trial_id = 0;
  // unix_time_ms() of its first frame: when its trial row was stored, plus the get-ready time
  std::atomic<std::int64_t> started_at_ms = 0;
  std::string tracker;
  api::TrialRequest request;

  api::RecorderState state() const;
  Run(storage::ConnectionPool& p, Feed& f, const api::Cue& cue)
      : db(p.take()), queue(f.attach(cue)), feed(&f), recorder(*db, *queue) {}
  ~Run() {
    recorder.abort();
    if (thread.joinable()) thread.join();
  }
};

namespace {

// Refuses a trial the disk of the database cannot take: its samples twice (the write-ahead log
// holds them until a checkpoint), the recorder's reserve and `keep_free` beside them. A disk that
// fills up all the same (another program writing) ends the trial interrupted with what was stored
// (TrialRecorder).
void check_free_space(const std::string& db_path, const api::TrialRequest& r,
                      std::uint64_t keep_free) {
  if (storage::is_postgres_url(db_path)) return;  // its disk is the database server's
  const fs::path dir = fs::absolute(db_path).parent_path();
  std::error_code error;
  const fs::space_info space = fs::space(dir, error);
  if (error) return;  // cannot tell: the recorder's own handling of a full disk stays
  const double frames = std::ceil(r.seconds * r.rate_hz);
  const auto need = static_cast<std::uint64_t>(2 * frames * storage::kStoredFrameBytes) +
                    storage::Database::kReserveBytes;
  if (space.available >= need + keep_free) return;
  const auto mib = [](std::uint64_t bytes) {
    std::ostringstream out;
    out << std::fixed << std::setprecision(1) << static_cast<double>(bytes) / (1 << 20) << " MiB";
    return out.str();
  };
  std::ostringstream why;
  why << "the disk of the database (" << dir.string() << ") has " << mib(space.available)
      << " free; a " << r.seconds << " s trial at " << r.rate_hz << " Hz needs " << mib(need)
      << " and " << mib(keep_free) << " are kept free (--min-free-mb): make room first";
  throw api::Conflict(why.str());
}

}  // namespace

SessionAcquisition::SessionAcquisition(std::string db_path, AcquisitionOptions options)
    : db_path_(std::move(db_path)),
      options_(options),
      db_(std::make_unique<storage::Database>(storage::Database::open(db_path_))),
      recorders_(db_path_),
      holder_(holder_name(0)) {}

void SessionAcquisition::serving_at(int port) {
  std::lock_guard lock(mutex_);
  holder_ = holder_name(port);
}

SessionAcquisition::~SessionAcquisition() {
  {
    std::lock_guard lock(runners_mutex_);
    runners_.clear();  // joins them while they can still call in
  }
  std::lock_guard lock(mutex_);
  runs_.clear();  // joins the recordings before their feeds go
  slots_.clear();
  for (auto& [id, l] : lives_) l->hub.close();
}

void SessionAcquisition::close_streams() {
  std::lock_guard lock(mutex_);
  for (auto& [id, l] : lives_) l->hub.close();
}

bool SessionAcquisition::recording(storage::Id session) const {
  const auto it = runs_.find(session);
  return it != runs_.end() && it->second->recording;
}

double SessionAcquisition::protocol_rate(storage::Id session) {
  return api::session_rate_hz(*db_, session);
}

std::shared_ptr<SessionAcquisition::Live> SessionAcquisition::live(storage::Id session) {
  auto& l = lives_[session];
  if (!l) {
    l = std::make_shared<Live>(options_.display_hz);
    const auto s = storage::find_session(*db_, session);
    std::lock_guard lock(l->mutex);
    l->boresight = api::session_boresight(*db_, session);
    l->hand = api::session_hand(*db_, session);
    if (s) {
      l->frame_rate_hz = protocol_rate(session);
      l->use(api::attached_model(*db_, session));
      l->device_to_source = analysis::Quat(s->device_to_source[0], s->device_to_source[1],
                                           s->device_to_source[2], s->device_to_source[3])
                                .normalized();
    }
  }
  return l;
}

SessionAcquisition::Slot& SessionAcquisition::slot_for(const std::string& name, storage::Id session,
                                                       double rate_hz) {
  const auto row = storage::find_tracker(*db_, name);
  if (!row) throw api::NotFound("no tracker '" + name + "' is configured (GET /api/v1/trackers)");
  const json config = json::parse(row->config);
  const api::TrackerKind kind = api::tracker_kind(config);
  const bool per_session = kind == api::TrackerKind::simulated;
  const std::string key = slot_key(name, kind, session);
  auto& slot = slots_[key];
  if (slot && slot->session != session && recording(slot->session))
    throw api::Conflict("tracker '" + name + "' is recording for session " +
                        std::to_string(slot->session));
  if (!slot || slot->config_text != row->config || slot->rate_hz != rate_hz) {
    if (slot && recording(slot->session))
      throw api::Conflict("tracker '" + name + "' is recording at " +
                          std::to_string(slot->rate_hz) + " Hz; stop it first");
    slot.reset();  // closes the device before it is opened again
    auto fresh = std::make_unique<Slot>();
    fresh->name = name;
    fresh->config_text = row->config;
    fresh->rate_hz = rate_hz;
    fresh->key = key;
    try {
      if (const auto other = storage::hold_tracker(*db_, key, holder_))
        throw held_elsewhere(name, *other);
      fresh->holder_db = db_.get();
      fresh->holder = holder_;
      fresh->feed = make_feed(name, kind, config, session, rate_hz, db_path_, options_.tracker_idle,
                              fresh->network);
    } catch (...) {
      slots_.erase(key);  // no empty slot is left behind
      throw;
    }
    slot = std::move(fresh);
  } else if (slot->holder_db && !recording(slot->session) && !storage::holds_tracker(*db_, key)) {
    // Its hold went with a lost database connection: taken again, unless another server has
    // it now (the device is closed here then).
    if (const auto other = storage::hold_tracker(*db_, key, holder_)) {
      slots_.erase(key);
      throw held_elsewhere(name, *other);
    }
  }
  if (slot->session != session) {
    slot->session = session;
    std::shared_ptr<Live> l = live(session);
    slot->feed->listen([l](const api::TrackerFrame& f) { l->frame(f); });
    slot->feed->keep_while([l] { return l->hub.subscribers() > 0; });
    slot->feed->watch([l, name](api::TrackerState state, const std::string& error) {
      l->hub.publish("tracker",
                     json{{"name", name}, {"state", api::name_of(state)}, {"error", error}}.dump());
    });
  }
  // Simulated trackers of other sessions that are idle are closed: one per session in use.
  for (auto it = slots_.begin(); it != slots_.end();) {
    Slot& s = *it->second;
    const auto l = lives_.find(s.session);
    const bool idle = per_session && s.name == name && s.session != session &&
                      !recording(s.session) &&
                      (l == lives_.end() || l->second->hub.subscribers() == 0);
    it = idle ? slots_.erase(it) : std::next(it);
  }
  keep_recorder_connections();
  return *slots_.at(key);
}

SessionAcquisition::Slot& SessionAcquisition::connected_slot(const std::string& name,
                                                             storage::Id session, double rate_hz,
                                                             std::unique_lock<std::mutex>& lock) {
  const auto until = std::chrono::steady_clock::now() + options_.connect_wait;
  for (;;) {
    Slot& slot = slot_for(name, session, rate_hz);
    using enum api::TrackerState;
    const api::TrackerState state = slot.feed->state();
    if (state == connected) return slot;
    if (state == idle) slot.feed->resume();  // wanted again: it connects
    if (state == refused)                    // until the tracker is configured anew
      throw api::Conflict("tracker '" + name +
                          "' refused its configuration: " + slot.feed->error());
    // A failed attempt is reported at once; a first connection is waited for.
    if (state == reconnecting || state == disconnected || std::chrono::steady_clock::now() >= until)
      throw api::Unavailable("tracker '" + name + "' is not connected (" + api::name_of(state) +
                             ")" + (slot.feed->error().empty() ? "" : ": " + slot.feed->error()));
    lock.unlock();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    lock.lock();
  }
}

std::vector<storage::TrackerHold> SessionAcquisition::held_elsewhere_of(const std::string& name) {
  std::vector<storage::TrackerHold> out;
  for (const auto& h : storage::stored_holds(*db_, name))
    if (!slots_.contains(h.key))
      if (auto other = storage::tracker_held_elsewhere(*db_, h.key))
        out.push_back(std::move(*other));
  return out;
}

api::TrackerInfo SessionAcquisition::info(const std::string& name, const std::string& config) {
  api::TrackerInfo i;
  i.name = name;
  i.config = json::parse(config);
  i.held_elsewhere = held_elsewhere_of(name);
  i.state = i.held_elsewhere.empty()
                ? api::TrackerState::idle
                : api::TrackerState::held_elsewhere;  // unless this server has it
  for (const auto& [key, slot] : slots_) {
    if (slot->name != name) continue;
    if (i.session != 0 && !recording(slot->session)) continue;  // prefer the one recording
    i.session = slot->session;
    i.state = slot->feed->state();
    i.error = slot->feed->error();
    i.status = slot->feed->status();
  }
  return i;
}

std::vector<api::TrackerInfo> SessionAcquisition::trackers() {
  std::lock_guard lock(mutex_);
  std::vector<api::TrackerInfo> out;
  for (const auto& row : storage::list_trackers(*db_)) out.push_back(info(row.name, row.config));
  return out;
}

api::TrackerInfo SessionAcquisition::tracker(const std::string& name) {
  std::lock_guard lock(mutex_);
  const auto row = storage::find_tracker(*db_, name);
  if (!row) throw api::NotFound("no tracker '" + name + "'");
  return info(row->name, row->config);
}

api::TrackerInfo SessionAcquisition::configure_tracker(const std::string& name,
                                                       const json& config) {
  if (api::tracker_kind(config) == api::TrackerKind::liberty) try {  // refused before it is stored
      const std::string device = config.at("device").get<std::string>();
      if (!device.starts_with("usb")) liberty::terminal_device(device);  // USB: the schema's form
    } catch (const std::runtime_error& e) {
      throw api::InputError("request body", 0, "/device", e.what());
    }
  std::lock_guard lock(mutex_);
  std::vector<std::pair<storage::Id, double>> reconnect;
  for (const auto& [key, slot] : slots_)
    if (slot->name == name) {
      if (recording(slot->session))
        throw api::Conflict("tracker '" + name + "' is recording for session " +
                            std::to_string(slot->session) + "; stop it first");
      reconnect.emplace_back(slot->session, slot->rate_hz);
    }
  storage::upsert_tracker(*db_, {name, config.dump(), ""});
  std::erase_if(slots_, [&](const auto& kv) { return kv.second->name == name; });
  for (const auto& [session, rate] : reconnect) slot_for(name, session, rate);
  return info(name, config.dump());
}

api::TrackerInfo SessionAcquisition::connect(const std::string& name, storage::Id session) {
  std::unique_lock lock(mutex_);
  connected_slot(name, session, protocol_rate(session), lock);
  const auto row = storage::find_tracker(*db_, name);
  return info(name, row->config);
}

void SessionAcquisition::disconnect(const std::string& name) {
  std::lock_guard lock(mutex_);
  if (!storage::find_tracker(*db_, name)) throw api::NotFound("no tracker '" + name + "'");
  bool here = false;
  for (const auto& [key, slot] : slots_) {
    here = here || slot->name == name;
    if (slot->name == name && recording(slot->session))
      throw api::Conflict("tracker '" + name + "' is recording; stop it first");
  }
  if (!here)  // another server's is not this one's to close
    if (const auto others = held_elsewhere_of(name); !others.empty())
      throw held_elsewhere(name, others.front());
  std::erase_if(slots_, [&](const auto& kv) { return kv.second->name == name; });
  keep_recorder_connections();
}

void SessionAcquisition::keep_recorder_connections() {
  try {
    recorders_.keep_ready(slots_.size());
  } catch (const storage::StorageError& e) {  // a trial will connect when it starts
    api::log_warning(std::string("a connection for the recorders: ") + e.what());
  }
}

std::vector<api::TrackerFrame> SessionAcquisition::capture(storage::Id session,
                                                           const std::string& tracker,
                                                           double seconds, double rate_hz) {
  std::shared_ptr<FeedQueue> queue;
  Feed* feed = nullptr;
  {
    std::unique_lock lock(mutex_);
    if (recording(session))
      throw api::Conflict("session " + std::to_string(session) + " is recording a trial");
    Slot& slot = connected_slot(tracker, session, rate_hz, lock);
    feed = slot.feed.get();
    queue = feed->attach(api::Cue{std::string(api::kBoresightCue), 1, {}});  // flat hand, still
  }
  queue->wait_active(std::chrono::seconds(1));
  const auto wanted = static_cast<std::size_t>(std::llround(seconds * rate_hz));
  std::vector<api::TrackerFrame> frames;
  const auto until = std::chrono::steady_clock::now() +
                     std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                         std::chrono::duration<double>(seconds * 2 + 2));
  std::string failure;
  try {
    while (frames.size() < wanted && std::chrono::steady_clock::now() < until)
      if (auto f = queue->next(std::chrono::milliseconds(100))) frames.push_back(*f);
  } catch (const std::exception& e) {
    failure = e.what();
  }
  {
    std::lock_guard lock(mutex_);  // the feed may have been closed meanwhile
    if (std::any_of(slots_.begin(), slots_.end(),
                    [&](const auto& kv) { return kv.second->feed.get() == feed; }))
      feed->detach(queue);
  }
  if (frames.size() < wanted)
    throw api::Unavailable("the tracker delivered " + std::to_string(frames.size()) + " of " +
                           std::to_string(wanted) + " frames" +
                           (failure.empty() ? "" : ": " + failure));
  return frames;
}

storage::Id SessionAcquisition::start_trial(const api::TrialRequest& r) {
  std::unique_lock lock(mutex_);
  sweep_ended_runs();
  if (const auto it = runs_.find(r.session); it != runs_.end()) {
    if (it->second->recording) {
      // Its trial may be stored already, with the thread wrapping up: then it is done.
      const auto t = storage::find_trial(*db_, it->second->trial_id);
      if (!t || t->status == storage::TrialStatus::recording)
        throw api::Conflict("session " + std::to_string(r.session) + " is recording " +
                            it->second->request.movement + " · rep " +
                            std::to_string(it->second->request.repetition) + "; stop it first");
    }
    runs_.erase(it);  // joins the thread, gives back its connection
  }
  check_free_space(db_path_, r, options_.min_free_bytes);
  // Cued as the trial is asked for, and again after its get-ready countdown: the movement (a
  // simulated hand, a replayed trial) starts with the trial's first frame.
  const api::Cue cue{r.movement, r.repetition, r.target};
  Slot& slot = connected_slot(r.tracker, r.session, r.rate_hz, lock);
  auto run = std::make_unique<Run>(recorders_, *slot.feed, cue);
  Run* the = run.get();
  the->tracker = r.tracker;
  the->request = r;
  runs_.emplace(r.session, std::move(run));
  std::shared_ptr<Live> l = live(r.session);
  const TrialPlan plan{r.session,     r.movement,     r.repetition,
                       r.seconds,     r.rate_hz,      slot.feed->describe(),
                       r.get_ready_s, !r.auto_accept, slot.feed->tracking_system()};
  auto started = std::make_shared<std::promise<storage::Id>>();
  auto id = started->get_future();
  the->thread = std::thread([the, plan, l, started, cue, done = options_.trial_done] {
    bool announced = false;
    json event{{"movement", plan.movement}, {"repetition", plan.repetition}};
    try {
      const TrialResult result = the->recorder.record(
          plan,
          [&](storage::Id trial) {
            // The first frame's time: after the get-ready countdown, which the cue screens show.
            the->started_at_ms = api::unix_time_ms() + std::llround(plan.get_ready_s * 1000);
            the->trial_id = trial;
            announced = true;
            event["trial_id"] = trial;
            if (const auto t = storage::find_trial(*the->db, trial)) event["attempt"] = t->attempt;
            event["status"] = "recording";
            event["seconds"] = plan.seconds;
            event["get_ready_s"] = plan.get_ready_s;
            event["started_at_ms"] = the->started_at_ms.load();
            l->hub.publish("trial", event.dump());
            started->set_value(trial);
          },
          [&] {
            the->feed->recue(the->queue, cue);
            the->queue->wait_active(std::chrono::seconds(1));
          });
      event["status"] = storage::name_of(result.status);
      event["frames"] = result.frames;
      event["dropped_frames"] = result.dropped_frames;
      event["measured_rate_hz"] = result.measured_rate_hz;
      if (result.status != storage::TrialStatus::interrupted)
        try {  // reduced-sensor mode: the whole hand beside it
          event["predicted"] = api::store_trial_prediction(*the->db, result.trial_id);
        } catch (const std::exception& e) {
          api::log_warning("prediction of trial " + std::to_string(result.trial_id) + ": " +
                           e.what());
        }
      l->hub.publish("trial", event.dump());
      if (done && result.status == storage::TrialStatus::done) done(plan.session);
    } catch (const std::exception& e) {
      api::log_error("recording in session " + std::to_string(plan.session) +
                     " failed: " + e.what());
      if (!announced) started->set_exception(std::current_exception());
    }
    the->feed->detach(the->queue);
    the->recording = false;
  });
  const auto queue = the->queue;
  lock.unlock();
  const storage::Id trial = id.get();           // the trial row exists when this returns
  queue->wait_active(std::chrono::seconds(1));  // and frames from now on go to it
  return trial;
}

storage::Id SessionAcquisition::stop_trial(storage::Id session) {
  std::lock_guard lock(mutex_);
  const auto it = runs_.find(session);
  if (it == runs_.end() || !it->second->recording)
    throw api::Conflict("session " + std::to_string(session) + " is not recording");
  it->second->recorder.abort();
  it->second->thread.join();
  return it->second->trial_id;
}

api::RecorderState SessionAcquisition::Run::state() const {
  api::RecorderState s;
  s.recording = recording;
  s.trial_id = trial_id;
  s.tracker = tracker;
  s.movement = request.movement;
  s.repetition = request.repetition;
  s.seconds = request.seconds;
  s.started_at_ms = started_at_ms;
  return s;
}

void SessionAcquisition::sweep_ended_runs() {
  for (auto it = runs_.begin(); it != runs_.end();) {
    if (it->second->recording) {
      ++it;
      continue;
    }
    ended_[it->first] = it->second->state();
    it = runs_.erase(it);  // its thread has ended: joined at once, its connection given back
  }
}

api::RecorderState SessionAcquisition::state(storage::Id session) {
  std::lock_guard lock(mutex_);
  sweep_ended_runs();
  if (const auto it = runs_.find(session); it != runs_.end()) return it->second->state();
  const auto it = ended_.find(session);
  return it == ended_.end() ? api::RecorderState{} : it->second;
}

std::unique_ptr<api::LiveStream> SessionAcquisition::subscribe(storage::Id session) {
  std::lock_guard lock(mutex_);
  std::size_t open = 0;
  for (const auto& [id, l] : lives_) open += l->hub.subscribers();
  if (open >= options_.max_subscribers)
    throw api::Unavailable("too many live streams (" + std::to_string(open) + ")");
  // Its frames come from its tracker: another server's, they are there.
  if (const auto s = storage::find_session(*db_, session))
    if (const auto row = storage::find_tracker(*db_, s->tracker)) {
      const std::string key =
          slot_key(row->name, api::tracker_kind(json::parse(row->config)), session);
      if (!slots_.contains(key))
        if (const auto other = storage::tracker_held_elsewhere(*db_, key))
          throw held_elsewhere(row->name, *other);
    }
  return live(session)->hub.subscribe();
}

void SessionAcquisition::ingest(storage::Id session, const std::string& tracker,
                                const api::TrackerFrame& f) {
  std::shared_ptr<NetworkSource> network;
  {
    std::unique_lock lock(mutex_);
    const auto row = storage::find_tracker(*db_, tracker);
    if (!row) throw api::NotFound("no tracker '" + tracker + "'");
    if (api::tracker_kind(json::parse(row->config)) != api::TrackerKind::network)
      throw api::Conflict("session " + std::to_string(session) + " records from tracker '" +
                          tracker + "', which is not a network source");
    network = connected_slot(tracker, session, protocol_rate(session), lock).network;
  }
  if (!network->push(f, std::chrono::milliseconds(2000)))
    throw api::Unavailable("the recorder is 1000 frames behind; send more slowly");
}

void SessionAcquisition::notify(storage::Id session, const std::string& event, const json& data) {
  {
    std::lock_guard lock(mutex_);
    const auto l = live(session);
    if (event == "boresight") {
      const auto b = api::session_boresight(*db_, session);
      const auto hand = api::session_hand(*db_, session);
      std::lock_guard live_lock(l->mutex);
      l->boresight = b;
      l->hand = hand;
      if (l->predictor) l->predictor->reset();  // its filter held joints of the old boresight
    } else if (event == "model") {
      auto m = api::attached_model(*db_, session);
      std::lock_guard live_lock(l->mutex);
      l->use(std::move(m));
    }
    l->hub.publish(event, data.dump());
  }
  if (event == "trial") {  // perhaps a verdict the session's run waits for (mutex_ not held:
    std::lock_guard lock(runners_mutex_);  // start_run takes runners_mutex_, then mutex_)
    if (const auto it = runners_.find(session); it != runners_.end()) it->second->verdict_given();
  }
}

json SessionAcquisition::start_run(storage::Id session, std::vector<api::TrialRequest> plan,
                                   double rest_s) {
  std::unique_ptr<SessionRunner> finished;  // destroyed (joined) after the lock is released
  std::lock_guard lock(runners_mutex_);
  if (auto it = runners_.find(session); it != runners_.end()) {
    if (!it->second->finished())
      throw api::Conflict("session " + std::to_string(session) + " is running its plan");
    finished = std::move(it->second);
    runners_.erase(it);
  }
  if (state(session).recording)
    throw api::Conflict("session " + std::to_string(session) + " is recording a trial");
  if (plan.empty())
    throw api::Conflict("every trial of session " + std::to_string(session) + " is done");
  auto& r = runners_[session];
  r = std::make_unique<SessionRunner>(*this, db_path_, std::move(plan), rest_s);
  return r->state();
}

json SessionAcquisition::control_run(storage::Id session, const std::string& action) {
  std::lock_guard lock(runners_mutex_);
  const auto it = runners_.find(session);
  if (it == runners_.end() || it->second->finished())
    throw api::Conflict("session " + std::to_string(session) + " has no run going");
  if (action == "pause")
    it->second->pause();
  else if (action == "resume")
    it->second->resume();
  else
    it->second->abort();
  return it->second->state();
}

json SessionAcquisition::run_state(storage::Id session) {
  std::lock_guard lock(runners_mutex_);
  const auto it = runners_.find(session);
  return it == runners_.end() ? json{{"state", api::name_of(api::RunState::none)}}
                              : it->second->state();
}

}  // namespace handlab::server::acquisition
