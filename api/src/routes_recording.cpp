// Routes that drive acquisition: trackers, the session's plan, trials (start, stop, abort,
// repeat, accept, reject), the live stream and the network source.
#include <handlab/api/errors.h>
#include <handlab/api/figures/figure.h>
#include <handlab/api/io/stream_frame.h>
#include <handlab/api/joints.h>
#include <handlab/api/log.h>
#include <handlab/api/pipelines.h>
#include <handlab/api/protocols.h>
#include <handlab/api/reduced.h>
#include <handlab/api/rest.h>
#include <handlab/api/schema.h>
#include <handlab/storage/access.h>
#include <handlab/storage/analysis.h>
#include <handlab/storage/trackers.h>

#include <cmath>
#include <functional>
#include <regex>

#include "json_rows.h"

namespace handlab::api {
namespace {

using nlohmann::json;

Acquisition& available(Acquisition* a) {
  if (!a) throw Unavailable("acquisition is not available in this server");
  return *a;
}

// The stations (1..16) of a device's active-station bitmask (bit s: station s + 1).
std::vector<int> station_numbers(std::uint16_t mask) {
  std::vector<int> out;
  for (int s = 0; s < 16; ++s)
    if (mask & (1u << s)) out.push_back(s + 1);
  return out;
}

json tracker_json(const TrackerInfo& t) {
  json held_elsewhere = json::array();
  for (const auto& h : t.held_elsewhere)
    held_elsewhere.push_back({{"key", h.key}, {"holder", h.holder}, {"since", h.since}});
  return {{"name", t.name},
          {"config", t.config},
          {"state", t.state},
          {"error", t.error},
          {"session_id", t.session == 0 ? json() : json(t.session)},
          {"held_elsewhere", held_elsewhere},
          {"status",
           {{"connected", t.status.connected},
            {"description", t.status.description},
            {"transport", t.status.transport},
            {"link", t.status.link},
            {"rate_hz", t.status.rate_hz},
            {"active_stations", t.status.active_stations},
            {"active_station_numbers", station_numbers(t.status.active_stations)},
            {"frames", t.status.frames},
            {"dropped_frames", t.status.dropped_frames},
            {"resync_events", t.status.resync_events},
            {"device_errors", t.status.device_errors},
            {"damaged_records", t.status.damaged_records}}}};
}

std::string tracker_name(const Context& c) {
  const std::string& name = c.params.at("name");
  static const std::regex valid("[A-Za-z0-9_.-]{1,64}");
  if (!std::regex_match(name, valid)) throw NotFound("no tracker '" + name + "'");
  return name;
}

struct SessionSetup {
  storage::Session session;
  ProtocolSpec spec;
  std::string tracker;  // the session's tracker name
};

SessionSetup setup(Context& c) {
  const auto session = storage::find_session(c.db, c.id());
  if (!session) throw NotFound("no session " + std::to_string(c.id()));
  const auto protocol = storage::find_protocol(c.db, session->protocol_id);
  return {*session, parse_protocol(json::parse(protocol->document), protocol->name),
          tracker_of(*session)};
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

// The protocol's trials in order, each with its attempts. An item is done once an attempt is
// accepted, in review while its recorded attempt waits for a verdict; the next one to record is
// the first with neither.
json plan_json(Context& c, const SessionSetup& s, Acquisition* acq) {
  const auto trials = session_trials(c.db, s.session.id);
  json items = json::array();
  std::optional<json> next;
  int done = 0, review = 0, to_do = 0, repeats = 0;
  const auto pictures = storage::picture_movements(c.db, s.session.protocol_id);
  for (const MovementSpec& m : s.spec.movements)
    for (int rep = 1; rep <= m.trials; ++rep) {
      json attempts = json::array();
      std::string status = "to do";
      for (const auto& t : trials) {
        if (t.movement != m.id || t.repetition != rep) continue;
        attempts.push_back(
            {{"trial_id", t.id}, {"attempt", t.attempt}, {"status", t.status}, {"note", t.note}});
        if (t.status == "done")
          status = "done";
        else if ((t.status == "review" || t.status == "recording") && status != "done")
          status = t.status;
      }
      repeats += std::max(0, static_cast<int>(attempts.size()) - 1);
      json item{{"movement", m.id},        {"name", m.name},
                {"kind", m.kind},          {"repetition", rep},
                {"seconds", m.duration_s}, {"status", status},
                {"attempts", attempts},    {"target_deg", posture_json(m.target_deg)}};
      if (!m.target_note.empty()) item["target_note"] = m.target_note;
      item["picture"] = std::ranges::count(pictures, m.id) == 0
                            ? json()
                            : json("/api/v1/protocols/" + std::to_string(s.session.protocol_id) +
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
  const bool ready = storage::latest_boresight(c.db, s.session.id, 1) &&
                     storage::latest_boresight(c.db, s.session.id, 2);
  const figures::HandSize hand = session_hand(c.db, s.session.id);
  return {{"session_id", s.session.id},
          {"protocol", s.spec.name},
          {"hand", {{"hand_length_cm", hand.length_cm}, {"hand_breadth_cm", hand.breadth_cm}}},
          {"tracker", s.tracker},
          {"boresight_ready", ready},
          {"recorder", acq ? recorder_json(acq->state(s.session.id)) : json()},
          {"server_time_ms", unix_time_ms()},
          {"done", done},
          {"review", review},
          {"to_do", to_do},
          {"repeats", repeats},
          {"next", next.value_or(json())},
          {"trials", items}};
}

void require_boresight(Context& c, storage::Id session) {
  if (!storage::latest_boresight(c.db, session, 1) || !storage::latest_boresight(c.db, session, 2))
    throw Conflict("session " + std::to_string(session) +
                   " has no complete boresight: capture stages 1 and 2 first");
}

// What recording (movement, repetition) of the session means. seconds = 0: the protocol's;
// `options`: a request body's get_ready_s, else the protocol's.
TrialRequest trial_request(const SessionSetup& s, const std::string& movement, int repetition,
                           double seconds = 0, const json& options = json::object()) {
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
  r.get_ready_s = options.value("get_ready_s", s.spec.get_ready_s);
  r.auto_accept = s.spec.auto_accept;
  return r;
}

// While the session runs its plan, the run records: a trial asked for by hand would race it.
void require_no_run(Acquisition& acq, storage::Id session) {
  const std::string run = acq.run_state(session).at("state");
  if (run == "running" || run == "paused" || run == "review")
    throw Conflict("session " + std::to_string(session) + " is running its plan (" + run +
                   (run == "paused" ? "): abort the run first"
                                    : "): abort the run first, or give your verdict on its trial "
                                      "(a rejected one is recorded again by the run)"));
}

// Starts recording a trial of the session: needs both boresight stages and no run going.
Response start(Context& c, Acquisition& acq, const TrialRequest& r) {
  require_boresight(c, r.session);
  require_no_run(acq, r.session);
  const storage::Id trial = acq.start_trial(r);
  storage::audit(c.db, c.actor(), "record", "trial", trial,
                 r.movement + " repetition " + std::to_string(r.repetition));
  Response res = json_response({{"trial_id", trial},
                                {"movement", r.movement},
                                {"repetition", r.repetition},
                                {"status", "recording"}},
                               202);
  res.headers.emplace_back("Location", "/api/v1/trials/" + std::to_string(trial));
  return res;
}

// Gives a trial the verdict `to` ("done": accepted, or "rejected"; "" keeps its status; `why`
// for the audit trail) and, if given, a new note, in one transaction; tells the live stream. A
// status that changed since `t` was read is a 409, unless it is `to` already (two clicks). An
// accepted trial may complete the session's plan: the pipelines that run on completion are
// queued then.
void give_verdict(Context& c, Acquisition* acq, JobScheduler* jobs, const storage::Trial& t,
                  const std::string& to, const std::string& why = "",
                  const std::optional<std::string>& note = std::nullopt) {
  const bool verdict = !to.empty() && to != t.status;
  const bool noted = note && *note != t.note;
  if (!verdict && !noted) return;
  {
    storage::Transaction tx(c.db);
    if (noted) {
      storage::set_trial_note(c.db, t.id, *note);
      storage::audit(c.db, c.actor(), "update", "trial", t.id, "note: " + *note);
    }
    if (verdict && !storage::set_trial_status(c.db, t.id, t.status, to)) {
      const auto now = storage::find_trial(c.db, t.id);
      if (!now || now->status != to)
        throw Conflict(trial_name(t) + " changed meanwhile; look again");
    } else if (verdict) {
      storage::audit(c.db, c.actor(), "update", "trial", t.id, t.status + " -> " + to + why);
    }
    tx.commit();
  }
  if (acq) {
    json event{{"trial_id", t.id}, {"status", verdict ? to : t.status}};
    if (noted) event["note"] = *note;
    acq->notify(t.session_id, "trial", event);
  }
  if (verdict && to == "done") try {  // the verdict stands whatever the pipelines do
      if (!run_completion_pipelines(c.db, t.session_id, c.actor()).empty() && jobs) jobs->notify();
    } catch (const std::exception& e) {
      log_error("pipelines on completion of session " + std::to_string(t.session_id) + ": " +
                e.what());
    }
}

// Accept (done) a recorded trial in review, or a rejected one, or reject one that is not
// recording (`to`: "" keeps the status); `note`, if given, replaces the trial's note, also while
// it records. Idempotent.
Response set_verdict(Context& c, Acquisition* acq, JobScheduler* jobs, const std::string& to,
                     const std::optional<std::string>& note = std::nullopt) {
  auto t = storage::find_trial(c.db, c.id());
  if (!t) throw NotFound("no trial " + std::to_string(c.id()));
  const bool allowed =
      to.empty() ||
      (to == "done" ? t->status == "done" || t->status == "review" || t->status == "rejected"
                    : t->status != "recording" && t->status != "planned");
  if (!allowed)
    throw Conflict(trial_name(*t) + " is " + t->status + "; it cannot be " +
                   (to == "done" ? "accepted" : "rejected"));
  give_verdict(c, acq, jobs, *t, to, "", note);
  return json_response(to_json(*storage::find_trial(c.db, t->id)));
}

// The session's model: its job, layout and joints, or {"job_id": null}.
json model_json(storage::Database& db, storage::Id session) {
  const auto attached = storage::find_session_model(db, session);
  if (!attached) return {{"session_id", session}, {"job_id", nullptr}};
  const ReducedSensorModel m = load_reduced_model(db, attached->job_id);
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

}  // namespace

void Router::add_recording_routes() {
  // ---- trackers ----
  add({"GET", "/api/v1/trackers", "the configured trackers with their state and counters",
       Role::viewer, "", "",
       [this](Context&) {
         json items = json::array();
         for (const auto& t : available(acquisition_).trackers()) items.push_back(tracker_json(t));
         return json_response({{"items", items}});
       }})
      .returns(200, "tracker_list");
  add({"GET", "/api/v1/trackers/{name}", "one tracker's configuration, state and counters",
       Role::viewer, "", "",
       [this](Context& c) {
         return json_response(tracker_json(available(acquisition_).tracker(tracker_name(c))));
       }})
      .returns(200, "tracker");
  add({"PUT", "/api/v1/trackers/{name}",
       "configure a tracker (simulated, liberty, replay or network); a connected one reconnects",
       Role::admin, "application/json", "tracker.schema.json",
       [this](Context& c) {
         const std::string name = tracker_name(c);
         const TrackerInfo t = available(acquisition_).configure_tracker(name, c.body);
         storage::audit(c.db, c.actor(), "configure", "tracker", std::nullopt,
                        name + ": " + c.body.dump());
         return json_response(tracker_json(t));
       }})
      .returns(200, "tracker");
  add({"DELETE", "/api/v1/trackers/{name}", "remove a tracker's configuration", Role::admin, "", "",
       [this](Context& c) {
         const std::string name = tracker_name(c);
         if (name == "simulated") throw Conflict("the built-in simulated tracker stays");
         available(acquisition_).disconnect(name);
         if (!storage::delete_tracker(c.db, name)) throw NotFound("no tracker '" + name + "'");
         storage::audit(c.db, c.actor(), "delete", "tracker", std::nullopt, name);
         return Response{204, "", "", {}, {}};
       }})
      .returns_media(204);
  add({"POST", "/api/v1/trackers/{name}/connect",
       "connect a tracker for a session (frames flow to its live stream; 503 with the device's "
       "error)",
       Role::experimenter, "application/json", "tracker-connect.schema.json",
       [this](Context& c) {
         const std::string name = tracker_name(c);
         const auto session = storage::find_session(c.db, c.body.at("session").get<storage::Id>());
         if (!session)
           throw InputError("request body", 0, "/session",
                            "no session " + c.body.at("session").dump());
         if (tracker_of(*session) != name)
           throw Conflict("session " + std::to_string(session->id) + " records from tracker '" +
                          tracker_of(*session) + "', not '" + name +
                          "': connect that one, or change the session's tracker first");
         return json_response(tracker_json(available(acquisition_).connect(name, session->id)));
       }})
      .returns(200, "tracker");
  add({"POST", "/api/v1/trackers/{name}/disconnect", "close a tracker's connection",
       Role::experimenter, "", "",
       [this](Context& c) {
         const std::string name = tracker_name(c);
         available(acquisition_).disconnect(name);
         return json_response(tracker_json(available(acquisition_).tracker(name)));
       }})
      .returns(200, "tracker");

  // ---- the session's plan and its trials ----
  add({"GET", "/api/v1/sessions/{id}/plan",
       "the protocol's trials in order with their attempts, progress and the next to record",
       Role::viewer, "", "",
       [this](Context& c) { return json_response(plan_json(c, setup(c), acquisition_)); }})
      .returns(200, "plan");
  add({"POST", "/api/v1/sessions/{id}/trials",
       "record a new attempt of a movement from the session's tracker after the get-ready "
       "countdown (202: the trial exists, recording in the background; 409 before both "
       "boresight stages or while the plan runs); it ends in review unless the protocol "
       "accepts automatically",
       Role::experimenter, "application/json", "trial-start.schema.json",
       [this](Context& c) {
         const SessionSetup s = setup(c);
         return start(
             c, available(acquisition_),
             trial_request(s, c.body.at("movement").get<std::string>(),
                           c.body.value("repetition", 1), c.body.value("seconds", 0.0), c.body));
       }})
      .returns(202, "trial_started");
  add({"POST", "/api/v1/sessions/{id}/trials/next",
       "record the plan's next trial, the first neither done nor in review (409 when there is "
       "none); the body may be left out",
       Role::experimenter, "application/json", "trial-next.schema.json",
       [this](Context& c) {
         const SessionSetup s = setup(c);
         const json plan = plan_json(c, s, acquisition_);
         if (plan.at("next").is_null())
           throw Conflict(plan.at("review").get<int>() > 0
                              ? "every trial of session " + std::to_string(s.session.id) +
                                    " is done or waiting for review"
                              : "every trial of session " + std::to_string(s.session.id) +
                                    " is done");
         return start(
             c, available(acquisition_),
             trial_request(s, plan["next"]["movement"], plan["next"]["repetition"], 0, c.body));
       }})
      .returns(202, "trial_started");
  add({"POST", "/api/v1/sessions/{id}/trials/repeat",
       "reject the session's last trial (in review or accepted) and record it again as a new "
       "attempt; the body may be left out",
       Role::experimenter, "application/json", "trial-next.schema.json",
       [this](Context& c) {
         const SessionSetup s = setup(c);
         Acquisition& acq = available(acquisition_);
         require_no_run(acq, s.session.id);
         const auto trials = session_trials(c.db, s.session.id);
         if (trials.empty())
           throw Conflict("session " + std::to_string(s.session.id) + " has no trial to repeat");
         const storage::Trial last = trials.back();
         if (last.status == "recording")
           throw Conflict(trial_name(last) + " is recording; stop it first");
         if (last.status == "done" || last.status == "review")
           give_verdict(c, &acq, jobs_, last, "rejected", " (repeat)");
         return start(c, acq, trial_request(s, last.movement, last.repetition, 0, c.body));
       }})
      .returns(202, "trial_started");
  add({"POST", "/api/v1/sessions/{id}/trials/stop",
       "end the session's recording now (the trial keeps its frames as interrupted)",
       Role::experimenter, "", "",
       [this](Context& c) {
         Acquisition& acq = available(acquisition_);
         if (!storage::find_session(c.db, c.id())) throw NotFound("no session");
         const storage::Id trial = acq.stop_trial(c.id());
         storage::audit(c.db, c.actor(), "stop", "trial", trial);
         return json_response(to_json(*storage::find_trial(c.db, trial)));
       }})
      .returns(200, "trial");
  add({"POST", "/api/v1/sessions/{id}/trials/abort",
       "end the session's recording now and reject the trial", Role::experimenter, "", "",
       [this](Context& c) {
         Acquisition& acq = available(acquisition_);
         if (!storage::find_session(c.db, c.id())) throw NotFound("no session");
         const storage::Id trial = acq.stop_trial(c.id());
         give_verdict(c, &acq, jobs_, *storage::find_trial(c.db, trial), "rejected", " (abort)");
         return json_response(to_json(*storage::find_trial(c.db, trial)));
       }})
      .returns(200, "trial");
  add({"POST", "/api/v1/trials/{id}/accept", "accept a recorded trial in review (idempotent)",
       Role::experimenter, "", "",
       [this](Context& c) { return set_verdict(c, acquisition_, jobs_, "done"); }})
      .returns(200, "trial");
  add({"POST", "/api/v1/trials/{id}/reject", "reject a recorded trial (idempotent)",
       Role::experimenter, "", "",
       [this](Context& c) { return set_verdict(c, acquisition_, jobs_, "rejected"); }})
      .returns(200, "trial");
  add({"PATCH", "/api/v1/trials/{id}", "accept (done) or reject a recorded trial, or note on it",
       Role::experimenter, "application/json", "trial-update.schema.json",
       [this](Context& c) {
         return set_verdict(c, acquisition_, jobs_, c.body.value("status", ""),
                            c.body.contains("note")
                                ? std::optional(c.body.at("note").get<std::string>())
                                : std::nullopt);
       }})
      .returns(200, "trial");
  add({"POST", "/api/v1/trials/{id}/events",
       "mark an event in a trial (a label; host and trial time kept, exported as BIDS events): "
       "now, in the trial being recorded (its time from the end of the get-ready countdown), or "
       "at trial_time_s of a recorded one",
       Role::experimenter, "application/json", "trial-event.schema.json",
       [this](Context& c) {
         const auto t = storage::find_trial(c.db, c.id());
         if (!t) throw NotFound("no trial " + std::to_string(c.id()));
         storage::TrialEvent e;
         e.trial_id = t->id;
         e.label = c.body.at("label").get<std::string>();
         e.host_time_ms = unix_time_ms();
         e.created_by = c.actor();
         if (c.body.contains("trial_time_s")) {
           e.trial_time_s = c.body.at("trial_time_s").get<double>();
           const double length = t->nominal_rate_hz && *t->nominal_rate_hz > 0
                                     ? static_cast<double>(t->frame_count) / *t->nominal_rate_hz
                                     : 0.0;
           if (t->status != "recording" && length > 0 && e.trial_time_s > length)
             throw InputError(
                 "request body", 0, "/trial_time_s",
                 "trial " + std::to_string(t->id) + " lasts " + std::to_string(length) + " s");
         } else {
           const RecorderState r =
               acquisition_ ? acquisition_->state(t->session_id) : RecorderState{};
           // The stored status too: a recorder ends a trial by storing it, then clears its state.
           if (t->status != "recording" || !r.recording || r.trial_id != t->id)
             throw Conflict("trial " + std::to_string(t->id) + " is not being recorded" +
                            (r.recording ? " (session " + std::to_string(t->session_id) +
                                               " records trial " + std::to_string(r.trial_id) + ")"
                                         : "") +
                            ": give trial_time_s to mark a time in it");
           e.trial_time_s = static_cast<double>(e.host_time_ms - r.started_at_ms) / 1000.0;
           if (e.trial_time_s < 0)
             throw Conflict("trial " + std::to_string(t->id) +
                            " has not started: its get-ready countdown ends in " +
                            std::to_string(-e.trial_time_s) + " s");
         }
         e.created_at = storage::now_utc();
         storage::Transaction tx(c.db);
         e.id = storage::insert_trial_event(c.db, e);
         storage::audit(c.db, c.actor(), "mark", "trial", t->id, e.label);
         tx.commit();
         const json out = to_json(e);
         if (acquisition_) acquisition_->notify(t->session_id, "event", out);  // the console's
         return json_response(out, 201);
       }})
      .returns(201, "trial_event");
  add({"GET", "/api/v1/trials/{id}/events", "a trial's event markers, by trial time", Role::viewer,
       "", "",
       [](Context& c) {
         if (!storage::find_trial(c.db, c.id()))
           throw NotFound("no trial " + std::to_string(c.id()));
         json items = json::array();
         for (const auto& e : storage::trial_events(c.db, c.id())) items.push_back(to_json(e));
         return json_response({{"items", std::move(items)}});
       }})
      .returns(200, "trial_events");
  add({"POST", "/api/v1/hand-points",
       "joint positions (cm) of a posture of the 21 display DoF, as the figures and the browser "
       "draw the hand: per station, its segment's start and end (a hand of the length and "
       "breadth given, else the nominal 19.2 × 8.0 cm)",
       Role::viewer, "application/json", "hand-points.schema.json",
       [](Context& c) {
         std::array<double, 21> posture{};
         const json& given = c.body.at("posture_deg");
         for (std::size_t d = 0; d < posture.size(); ++d)
           posture[d] = given.value(std::string(analysis::kDisplayDofTable[d].name), 0.0);
         figures::HandSize size;
         size.length_cm = c.body.value("hand_length_cm", size.length_cm);
         size.breadth_cm = c.body.value("hand_breadth_cm", size.breadth_cm);
         return json_response({{"points_cm", figures::hand_points(posture, size)}});
       }})
      .returns(200, "hand_points");
  // ---- reduced-sensor mode ----
  add({"PUT", "/api/v1/sessions/{id}/model",
       "attach a succeeded sensor-reduction job's network: the live stream and every trial "
       "recorded from then on carry the whole hand it predicts from the layout's stations",
       Role::experimenter, "application/json", "session-model.schema.json",
       [this](Context& c) {
         const auto session = storage::find_session(c.db, c.id());
         if (!session) throw NotFound("no session " + std::to_string(c.id()));
         const storage::Id job = c.body.at("job_id");
         ReducedSensorModel model;
         try {
           model = load_reduced_model(c.db, job);
         } catch (const NotFound& e) {
           throw InputError("request body", 0, "/job_id", e.what());
         }
         storage::Transaction tx(c.db);
         storage::set_session_model(c.db, session->id, job, c.actor());
         storage::audit(c.db, c.actor(), "update", "session", session->id,
                        "model of job " + std::to_string(job));
         tx.commit();
         if (acquisition_) acquisition_->notify(session->id, "model", {{"job_id", job}});
         return json_response(model_json(c.db, session->id));
       }})
      .returns(200, "model");
  add({"GET", "/api/v1/sessions/{id}/model", "the sensor-reduction model attached to the session",
       Role::viewer, "", "",
       [](Context& c) {
         if (!storage::find_session(c.db, c.id()))
           throw NotFound("no session " + std::to_string(c.id()));
         return json_response(model_json(c.db, c.id()));
       }})
      .returns(200, "model");
  add({"DELETE", "/api/v1/sessions/{id}/model", "detach the session's sensor-reduction model",
       Role::experimenter, "", "",
       [this](Context& c) {
         if (!storage::clear_session_model(c.db, c.id()))
           throw NotFound("session " + std::to_string(c.id()) + " has no model attached");
         storage::audit(c.db, c.actor(), "update", "session", c.id(), "model detached");
         if (acquisition_) acquisition_->notify(c.id(), "model", {{"job_id", nullptr}});
         return Response{204, "", "", {}, {}};
       }})
      .returns_media(204);
  add({"GET", "/api/v1/sessions/{id}/recorder", "what the session's recorder is doing",
       Role::viewer, "", "",
       [this](Context& c) {
         Acquisition& acq = available(acquisition_);
         if (!storage::find_session(c.db, c.id())) throw NotFound("no session");
         return json_response(recorder_json(acq.state(c.id())));
       }})
      .returns(200, "recorder");

  // ---- the plan run by itself ----
  add({"POST", "/api/v1/sessions/{id}/run",
       "record the plan's remaining trials one after another: a cue on the live stream, the rest "
       "(rest_s, default 3) and the trial's get-ready countdown, the trial, then its verdict "
       "(state review: accepted, the run goes on; rejected, it records the trial again); an "
       "interrupted or aborted trial pauses the run",
       Role::experimenter, "application/json", "session-run.schema.json",
       [this](Context& c) {
         Acquisition& acq = available(acquisition_);
         const SessionSetup s = setup(c);
         require_boresight(c, s.session.id);
         std::vector<TrialRequest> plan;
         const json all = plan_json(c, s, acquisition_);
         for (const auto& item : all.at("trials"))
           if (item.at("status") == "to do")
             plan.push_back(trial_request(s, item.at("movement"), item.at("repetition")));
         const json state =
             acq.start_run(s.session.id, std::move(plan), c.body.value("rest_s", 3.0));
         storage::audit(c.db, c.actor(), "run", "session", s.session.id);
         return json_response(state, 202);
       }})
      .returns(202, "run");
  for (const std::string action : {"pause", "resume", "abort"})
    add({"POST", "/api/v1/sessions/{id}/run/" + action,
         action == "pause"    ? "pause the run after the trial being recorded"
         : action == "resume" ? "go on with the run (an interrupted trial is recorded again)"
                              : "end the run now (the trial being recorded is rejected)",
         Role::experimenter, "", "",
         [this, action](Context& c) {
           Acquisition& acq = available(acquisition_);
           const SessionSetup s = setup(c);
           const json state = acq.control_run(s.session.id, action);
           storage::audit(c.db, c.actor(), action, "session", s.session.id);
           return json_response(state);
         }})
        .returns(200, "run");
  add({"GET", "/api/v1/sessions/{id}/run", "the state of the session's run", Role::viewer, "", "",
       [this](Context& c) {
         const SessionSetup s = setup(c);
         return json_response(available(acquisition_).run_state(s.session.id));
       }})
      .returns(200, "run");

  // ---- live ----
  add({"GET", "/api/v1/sessions/{id}/live",
       "Server-Sent Events: hello, frame (display rate, with joint angles once boresighted), "
       "health (each station, about once a second), trial, event (a mark), cue, run, boresight, "
       "model, tracker and lagged; an experimenter's stream connects the tracker",
       Role::analyst, "", "",
       [this](Context& c) {
         const SessionSetup s = setup(c);
         std::shared_ptr<LiveStream> stream = available(acquisition_).subscribe(s.session.id);
         try {  // frames start flowing, unless the tracker serves another session now
           const storage::Id user = acquisition_->tracker(s.tracker).session;
           if (allows(c.principal.role, Role::experimenter) && (user == 0 || user == s.session.id))
             acquisition_->connect(s.tracker, s.session.id);
         } catch (const std::exception&) {
           // a tracker that cannot connect says so with tracker events, and on /trackers
         }
         Response r{200, "text/event-stream", "", {}, {}};
         r.headers.emplace_back("Cache-Control", "no-store");
         r.headers.emplace_back("X-Accel-Buffering", "no");
         const json hello{{"session_id", s.session.id}, {"tracker", s.tracker}};
         r.stream = [stream, hello](const Chunk& write) {
           if (!write("event: hello\ndata: " + hello.dump() + "\n\n")) return;
           while (stream->open()) {
             const auto e = stream->next(std::chrono::milliseconds(1000));
             if (!write(e ? *e : ": keep-alive\n\n")) return;
           }
         };
         return r;
       }})
      .returns_media(200, "text/event-stream");
  add({"POST", "/api/v1/sessions/{id}/stream",
       "frames from a network source as NDJSON, one per line: {\"frame\", \"t\", \"q\": 16 × "
       "[w,x,y,z] | null, \"p\"?}; the session's tracker must be of kind network",
       Role::experimenter, "application/x-ndjson", "",
       [this](Context& c) {
         Acquisition& acq = available(acquisition_);
         const SessionSetup s = setup(c);
         std::size_t line_number = 0, accepted = 0;  // line_number: the line being read
         std::string pending;                        // its bytes so far
         const auto take = [&] {
           if (pending.find_first_not_of(" \t\r") == std::string::npos) return;
           acq.ingest(s.session.id, s.tracker, io::parse_stream_frame(pending, line_number));
           ++accepted;
         };
         const auto answer = [&](const std::string& detail, const std::string& field) {
           Response r =
               problem(400, "Bad Request", "line " + std::to_string(line_number) + ": " + detail);
           json p = json::parse(r.body);
           p["line"] = line_number;
           if (!field.empty()) p["field"] = field;
           p["accepted_frames"] = accepted;
           r.body = p.dump(-1, ' ', false, json::error_handler_t::replace);
           return r;
         };
         try {
           // Each byte is looked at once, whatever the pieces: a line is cut at its newline
           // as it arrives, and refused once longer than a frame can be.
           const auto feed = [&](std::string_view piece) {
             for (;;) {
               if (pending.empty() && !piece.empty()) ++line_number;
               const std::size_t nl = piece.find('\n');
               const std::string_view part = piece.substr(0, nl);
               if (pending.size() + part.size() > io::kMaxStreamLine)
                 throw InputError("stream", line_number, "",
                                  "a line is longer than " + std::to_string(io::kMaxStreamLine) +
                                      " bytes (one frame a line)");
               pending.append(part);
               if (nl == std::string_view::npos) return true;
               take();
               pending.clear();
               piece.remove_prefix(nl + 1);
             }
           };
           if (c.request.body_reader) {
             if (!c.request.body_reader(feed)) return answer("the upload was cut short", "");
           } else {
             feed(c.request.body);
           }
           if (!pending.empty()) take();
         } catch (const InputError& e) {
           return answer(e.message(), e.field());
         } catch (const std::invalid_argument& e) {
           return answer(e.what(), "frame");
         }
         return json_response({{"accepted_frames", accepted}});
       },
       Route::kUpload})
      .returns(200, "stream_result");
}

}  // namespace handlab::api
