// The recording use cases (recording.h): the session's plan, trials and verdicts, event marks,
// runs, the live stream, a network source's frames and the reduced-sensor model.
#include <handlab/api/errors.h>
#include <handlab/api/figures/figure.h>
#include <handlab/api/io/stream_frame.h>
#include <handlab/api/joints.h>
#include <handlab/api/log.h>
#include <handlab/api/pipelines.h>
#include <handlab/api/protocols.h>
#include <handlab/api/recording.h>
#include <handlab/api/reduced.h>
#include <handlab/storage/access.h>
#include <handlab/storage/analysis.h>

#include <algorithm>

#include "existing.h"
#include "json_rows.h"

namespace handlab::api {
namespace {

using nlohmann::json;
using storage::name_of;
using storage::TrialStatus;

struct SessionSetup {
  storage::Session session;
  ProtocolSpec spec;
  std::string tracker;  // the session's tracker name
};

SessionSetup session_setup(const Services& s, storage::Id id) {
  storage::Session session = existing_session(s.db, id);
  const auto protocol = storage::find_protocol(s.db, session.protocol_id);
  ProtocolSpec spec = parse_protocol(json::parse(protocol->document), protocol->name);
  std::string tracker = tracker_of(session);
  return {std::move(session), std::move(spec), std::move(tracker)};
}

// Every trial of a session, in id order.
std::vector<storage::Trial> session_trials(storage::Database& db, storage::Id session) {
  std::vector<storage::Trial> out;
  for (storage::Page page{0, 1000};;) {
    auto trials = storage::list_trials(db, {session, {}, {}, {}}, page);
    if (trials.empty()) return out;
    page.after_id = trials.back().id;
    out.insert(out.end(), trials.begin(), trials.end());
  }
}

json plan_json(const Services& s, const SessionSetup& setup) {
  const auto trials = session_trials(s.db, setup.session.id);
  json items = json::array();
  std::optional<json> next;
  int done = 0, review = 0, to_do = 0, repeats = 0;
  const auto pictures = storage::picture_movements(s.db, setup.session.protocol_id);
  for (const MovementSpec& m : setup.spec.movements)
    for (int rep = 1; rep <= m.trials; ++rep) {
      json attempts = json::array();
      std::string status = "to do";
      for (const auto& t : trials) {
        if (t.movement != m.id || t.repetition != rep) continue;
        attempts.push_back({{"trial_id", t.id},
                            {"attempt", t.attempt},
                            {"status", name_of(t.status)},
                            {"note", t.note}});
        if (t.status == TrialStatus::done)
          status = "done";
        else if ((t.status == TrialStatus::review || t.status == TrialStatus::recording) &&
                 status != "done")
          status = name_of(t.status);
      }
      repeats += std::max(0, static_cast<int>(attempts.size()) - 1);
      json item{{"movement", m.id},        {"name", m.name},
                {"kind", m.kind},          {"repetition", rep},
                {"seconds", m.duration_s}, {"status", status},
                {"attempts", attempts},    {"target_deg", posture_json(m.target_deg)}};
      if (!m.target_note.empty()) item["target_note"] = m.target_note;
      item["picture"] =
          std::ranges::count(pictures, m.id) == 0
              ? json()
              : json("/api/v1/protocols/" + std::to_string(setup.session.protocol_id) +
                     "/movements/" + m.id + "/picture");
      if (status == "done")
        ++done;
      else if (status == "review")
        ++review;
      else
        ++to_do;
      if (!next && status == "to do") next = item;
      items.push_back(std::move(item));
    }
  const storage::Id id = setup.session.id;
  const bool ready =
      storage::latest_boresight(s.db, id, 1) && storage::latest_boresight(s.db, id, 2);
  const figures::HandSize hand = session_hand(s.db, id);
  return {{"session_id", id},
          {"protocol", setup.spec.name},
          {"hand", {{"hand_length_cm", hand.length_cm}, {"hand_breadth_cm", hand.breadth_cm}}},
          {"tracker", setup.tracker},
          {"boresight_ready", ready},
          {"recorder", s.acquisition ? recorder_json(s.acquisition->state(id)) : json()},
          {"server_time_ms", unix_time_ms()},
          {"done", done},
          {"review", review},
          {"to_do", to_do},
          {"repeats", repeats},
          {"next", next.value_or(json())},
          {"trials", items}};
}

void require_boresight(const Services& s, storage::Id session) {
  if (!storage::latest_boresight(s.db, session, 1) || !storage::latest_boresight(s.db, session, 2))
    throw Conflict("session " + std::to_string(session) +
                   " has no complete boresight: capture stages 1 and 2 first");
}

// What recording (movement, repetition) of the session means. seconds = 0: the protocol's;
// get_ready_s: the protocol's when not given.
TrialRequest trial_request(const SessionSetup& s, const std::string& movement, int repetition,
                           double seconds = 0, std::optional<double> get_ready_s = std::nullopt) {
  const MovementSpec* m = s.spec.movement(movement);
  if (!m)
    throw InputError("request body", 0, "/movement",
                     "movement '" + movement + "' is not in protocol '" + s.spec.name + "'");
  if (repetition < 1 || repetition > m->trials)
    throw InputError("request body", 0, "/repetition",
                     "movement '" + movement + "' has trials 1 to " + std::to_string(m->trials) +
                         " in protocol '" + s.spec.name + "', not " + std::to_string(repetition));
  TrialRequest r;
  r.session = s.session.id;
  r.tracker = s.tracker;
  r.movement = movement;
  r.repetition = repetition;
  r.seconds = seconds > 0 ? seconds : m->duration_s;
  r.rate_hz = s.spec.rate_hz;
  r.target = m->performed();
  r.shown_target = m->target_deg;
  r.get_ready_s = get_ready_s.value_or(s.spec.get_ready_s);
  r.auto_accept = s.spec.auto_accept;
  return r;
}

// While the session runs its plan, the run records: a trial asked for by hand would race it.
void require_no_run(Acquisition& acq, storage::Id session) {
  const std::string name = acq.run_state(session).at("state");
  const RunState run = kRunState.parse(name).value_or(RunState::none);
  if (run == RunState::running || run == RunState::paused || run == RunState::review)
    throw Conflict("session " + std::to_string(session) + " is running its plan (" + name +
                   (run == RunState::paused
                        ? "): abort the run first"
                        : "): abort the run first, or give your verdict on its trial "
                          "(a rejected one is recorded again by the run)"));
}

// Starts recording a trial of the session: needs both boresight stages and no run going.
StartedTrial start(const Services& s, const TrialRequest& r) {
  Acquisition& acq = s.acquire();
  require_boresight(s, r.session);
  require_no_run(acq, r.session);
  const storage::Id trial = acq.start_trial(r);
  storage::audit(s.db, s.actor, "record", "trial", trial,
                 r.movement + " repetition " + std::to_string(r.repetition));
  return {trial, r.movement, r.repetition};
}

// Gives a trial the verdict `to` (done: accepted, or rejected; none keeps its status; `why`
// for the audit trail) and, if given, a new note, in one transaction; tells the live stream. A
// status that changed since `t` was read is a 409, unless it is `to` already (two clicks). An
// accepted trial may complete the session's plan: the pipelines that run on completion are
// queued then.
void give_verdict(const Services& s, const storage::Trial& t, std::optional<TrialStatus> to,
                  const std::string& why = "",
                  const std::optional<std::string>& note = std::nullopt) {
  const bool verdict = to && *to != t.status;
  const bool noted = note && *note != t.note;
  if (!verdict && !noted) return;
  {
    storage::Transaction tx(s.db);
    if (noted) {
      storage::set_trial_note(s.db, t.id, *note);
      storage::audit(s.db, s.actor, "update", "trial", t.id, "note: " + *note);
    }
    if (verdict && !storage::set_trial_status(s.db, t.id, t.status, *to)) {
      const auto now = storage::find_trial(s.db, t.id);
      if (!now || now->status != *to)
        throw Conflict(trial_name(t) + " changed meanwhile; look again");
    } else if (verdict) {
      storage::audit(s.db, s.actor, "update", "trial", t.id,
                     name_of(t.status) + " -> " + name_of(*to) + why);
    }
    tx.commit();
  }
  json event{{"trial_id", t.id}, {"status", name_of(verdict ? *to : t.status)}};
  if (noted) event["note"] = *note;
  s.notify(t.session_id, "trial", event);
  if (verdict && *to == TrialStatus::done) try {  // the verdict stands whatever the pipelines do
      if (!run_completion_pipelines(s.db, t.session_id, s.actor).empty()) s.wake_workers();
    } catch (const std::exception& e) {
      log_error("pipelines on completion of session " + std::to_string(t.session_id) + ": " +
                e.what());
    }
}

}  // namespace

// ---- the session's plan and its trials ----

json session_plan(const Services& s, storage::Id session) {
  return plan_json(s, session_setup(s, session));
}

StartedTrial start_trial(const Services& s, storage::Id session, const std::string& movement,
                         int repetition, double seconds, std::optional<double> get_ready_s) {
  return start(
      s, trial_request(session_setup(s, session), movement, repetition, seconds, get_ready_s));
}

StartedTrial start_next_trial(const Services& s, storage::Id session,
                              std::optional<double> get_ready_s) {
  const SessionSetup setup = session_setup(s, session);
  const json plan = plan_json(s, setup);
  if (plan.at("next").is_null())
    throw Conflict(
        "every trial of session " + std::to_string(session) +
        (plan.at("review").get<int>() > 0 ? " is done or waiting for review" : " is done"));
  return start(s, trial_request(setup, plan["next"]["movement"], plan["next"]["repetition"], 0,
                                get_ready_s));
}

StartedTrial repeat_trial(const Services& s, storage::Id session,
                          std::optional<double> get_ready_s) {
  const SessionSetup setup = session_setup(s, session);
  require_no_run(s.acquire(), session);
  const auto trials = session_trials(s.db, session);
  if (trials.empty())
    throw Conflict("session " + std::to_string(session) + " has no trial to repeat");
  const storage::Trial last = trials.back();
  if (last.status == TrialStatus::recording)
    throw Conflict(trial_name(last) + " is recording; stop it first");
  if (last.status == TrialStatus::done || last.status == TrialStatus::review)
    give_verdict(s, last, TrialStatus::rejected, " (repeat)");
  return start(s, trial_request(setup, last.movement, last.repetition, 0, get_ready_s));
}

storage::Trial stop_trial(const Services& s, storage::Id session) {
  Acquisition& acq = s.acquire();
  existing_session(s.db, session);
  const storage::Id trial = acq.stop_trial(session);
  storage::audit(s.db, s.actor, "stop", "trial", trial);
  return existing_trial(s.db, trial);
}

storage::Trial abort_trial(const Services& s, storage::Id session) {
  Acquisition& acq = s.acquire();
  existing_session(s.db, session);
  const storage::Id trial = acq.stop_trial(session);
  give_verdict(s, existing_trial(s.db, trial), TrialStatus::rejected, " (abort)");
  return existing_trial(s.db, trial);
}

storage::Trial set_trial_verdict(const Services& s, storage::Id trial,
                                 std::optional<TrialStatus> to,
                                 const std::optional<std::string>& note) {
  using enum TrialStatus;
  if (to && *to != done && *to != rejected)
    throw InputError("request body", 0, "/status",
                     "a verdict is done or rejected, not " + name_of(*to));
  const storage::Trial t = existing_trial(s.db, trial);
  const bool allowed =
      !to || (*to == done ? t.status == done || t.status == review || t.status == rejected
                          : t.status != recording && t.status != planned);
  if (!allowed)
    throw Conflict(trial_name(t) + " is " + name_of(t.status) + "; it cannot be " +
                   (*to == done ? "accepted" : "rejected"));
  give_verdict(s, t, to, "", note);
  return existing_trial(s.db, t.id);
}

storage::TrialEvent mark_trial_event(const Services& s, storage::Id trial, const std::string& label,
                                     std::optional<double> trial_time_s) {
  const storage::Trial t = existing_trial(s.db, trial);
  storage::TrialEvent e;
  e.trial_id = t.id;
  e.label = label;
  e.host_time_ms = unix_time_ms();
  e.created_by = s.actor;
  if (trial_time_s) {
    e.trial_time_s = *trial_time_s;
    const double length = t.nominal_rate_hz && *t.nominal_rate_hz > 0
                              ? static_cast<double>(t.frame_count) / *t.nominal_rate_hz
                              : 0.0;
    if (t.status != TrialStatus::recording && length > 0 && e.trial_time_s > length)
      throw InputError("request body", 0, "/trial_time_s",
                       "trial " + std::to_string(t.id) + " lasts " + std::to_string(length) + " s");
  } else {
    const RecorderState r = s.acquisition ? s.acquisition->state(t.session_id) : RecorderState{};
    // The stored status too: a recorder ends a trial by storing it, then clears its state.
    if (t.status != TrialStatus::recording || !r.recording || r.trial_id != t.id)
      throw Conflict("trial " + std::to_string(t.id) + " is not being recorded" +
                     (r.recording ? " (session " + std::to_string(t.session_id) +
                                        " records trial " + std::to_string(r.trial_id) + ")"
                                  : "") +
                     ": give trial_time_s to mark a time in it");
    e.trial_time_s = static_cast<double>(e.host_time_ms - r.started_at_ms) / 1000.0;
    if (e.trial_time_s < 0)
      throw Conflict("trial " + std::to_string(t.id) +
                     " has not started: its get-ready countdown ends in " +
                     std::to_string(-e.trial_time_s) + " s");
  }
  e.created_at = storage::now_utc();
  storage::Transaction tx(s.db);
  e.id = storage::insert_trial_event(s.db, e);
  storage::audit(s.db, s.actor, "mark", "trial", t.id, e.label);
  tx.commit();
  s.notify(t.session_id, "event", to_json(e));  // the console's
  return e;
}

std::vector<storage::TrialEvent> list_trial_events(const Services& s, storage::Id trial) {
  existing_trial(s.db, trial);
  return storage::trial_events(s.db, trial);
}

json recorder_json(const RecorderState& r) {
  json j{{"recording", r.recording},
         {"trial_id", r.trial_id ? json(r.trial_id) : json()},
         {"tracker", r.tracker}};
  if (r.trial_id) {
    j["movement"] = r.movement;
    j["repetition"] = r.repetition;
    j["seconds"] = r.seconds;
    j["started_at_ms"] = r.started_at_ms;
  }
  return j;
}

json recorder_state(const Services& s, storage::Id session) {
  Acquisition& acq = s.acquire();
  existing_session(s.db, session);
  return recorder_json(acq.state(session));
}

// ---- the plan run by itself ----

json start_run(const Services& s, storage::Id session, double rest_s) {
  Acquisition& acq = s.acquire();
  const SessionSetup setup = session_setup(s, session);
  require_boresight(s, session);
  std::vector<TrialRequest> plan;
  const json all = plan_json(s, setup);
  for (const auto& item : all.at("trials"))
    if (item.at("status") == "to do")
      plan.push_back(trial_request(setup, item.at("movement"), item.at("repetition")));
  const json state = acq.start_run(session, std::move(plan), rest_s);
  storage::audit(s.db, s.actor, "run", "session", session);
  return state;
}

json control_run(const Services& s, storage::Id session, const std::string& action) {
  Acquisition& acq = s.acquire();
  existing_session(s.db, session);
  const json state = acq.control_run(session, action);
  storage::audit(s.db, s.actor, action, "session", session);
  return state;
}

json run_state(const Services& s, storage::Id session) {
  existing_session(s.db, session);
  return s.acquire().run_state(session);
}

// ---- live ----

LiveSubscription watch_session(const Services& s, storage::Id session, bool connect) {
  const SessionSetup setup = session_setup(s, session);
  Acquisition& acq = s.acquire();
  std::shared_ptr<LiveStream> stream = acq.subscribe(session);
  if (connect) try {  // frames start flowing, unless the tracker serves another session now
      const storage::Id user = acq.tracker(setup.tracker).session;
      if (user == 0 || user == session) acq.connect(setup.tracker, session);
    } catch (const std::exception&) {
      // a tracker that cannot connect says so with tracker events, and on /trackers
    }
  return {std::move(stream), {{"session_id", session}, {"tracker", setup.tracker}}};
}

StreamIngest ingest_stream(const Services& s, storage::Id session,
                           const std::function<bool(const Chunk& sink)>& read) {
  Acquisition& acq = s.acquire();
  const SessionSetup setup = session_setup(s, session);
  StreamIngest out;
  std::size_t& line = out.line;  // the line being read
  std::string pending;           // its bytes so far
  const auto take = [&] {
    if (pending.find_first_not_of(" \t\r") == std::string::npos) return;
    acq.ingest(session, setup.tracker, io::parse_stream_frame(pending, line));
    ++out.accepted_frames;
  };
  try {
    // Each byte is looked at once, whatever the pieces: a line is cut at its newline as it
    // arrives, and refused once longer than a frame can be.
    const auto feed = [&](std::string_view piece) {
      for (;;) {
        if (pending.empty() && !piece.empty()) ++line;
        const std::size_t nl = piece.find('\n');
        const std::string_view part = piece.substr(0, nl);
        if (pending.size() + part.size() > io::kMaxStreamLine)
          throw InputError("stream", line, "",
                           "a line is longer than " + std::to_string(io::kMaxStreamLine) +
                               " bytes (one frame a line)");
        pending.append(part);
        if (nl == std::string_view::npos) return true;
        take();
        pending.clear();
        piece.remove_prefix(nl + 1);
      }
    };
    if (!read(feed)) {
      out.error = "the upload was cut short";
      return out;
    }
    if (!pending.empty()) take();
  } catch (const InputError& e) {
    out.error = e.message();
    out.field = e.field();
  } catch (const std::invalid_argument& e) {
    out.error = e.what();
    out.field = "frame";
  }
  return out;
}

// ---- reduced-sensor mode ----

json session_model(const Services& s, storage::Id session) {
  existing_session(s.db, session);
  const auto attached = storage::find_session_model(s.db, session);
  if (!attached) return {{"session_id", session}, {"job_id", nullptr}};
  const ReducedSensorModel m = load_reduced_model(s.db, attached->job_id);
  json inputs = json::array(), outputs = json::array();
  for (const int j : m.inputs)
    inputs.push_back(analysis::kJointTable[static_cast<std::size_t>(j)].name);
  for (const int j : m.outputs)
    outputs.push_back(analysis::kJointTable[static_cast<std::size_t>(j)].name);
  return {{"session_id", session},
          {"job_id", attached->job_id},
          {"stations", m.stations},
          {"input_joints", inputs},
          {"predicted_joints", outputs},
          {"filter_hz", m.filter_hz ? json(*m.filter_hz) : json()},
          {"attached_by", attached->attached_by},
          {"attached_at", attached->attached_at}};
}

json attach_session_model(const Services& s, storage::Id session, storage::Id job) {
  existing_session(s.db, session);
  try {
    load_reduced_model(s.db, job);
  } catch (const NotFound& e) {
    throw InputError("request body", 0, "/job_id", e.what());
  }
  storage::Transaction tx(s.db);
  storage::set_session_model(s.db, session, job, s.actor);
  storage::audit(s.db, s.actor, "update", "session", session,
                 "model of job " + std::to_string(job));
  tx.commit();
  s.notify(session, "model", {{"job_id", job}});
  return session_model(s, session);
}

void detach_session_model(const Services& s, storage::Id session) {
  if (!storage::clear_session_model(s.db, session))
    throw NotFound("session " + std::to_string(session) + " has no model attached");
  storage::audit(s.db, s.actor, "update", "session", session, "model detached");
  s.notify(session, "model", {{"job_id", nullptr}});
}

}  // namespace handlab::api
