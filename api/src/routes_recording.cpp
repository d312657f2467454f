// Routes that drive acquisition: trackers, the session's plan, trials (start, stop, abort,
// repeat, accept, reject), event marks, the plan's run, the live stream, the network source and
// the reduced-sensor model. The use cases are recording.h's.
#include <handlab/api/errors.h>
#include <handlab/api/figures/figure.h>
#include <handlab/api/recording.h>
#include <handlab/api/rest.h>

#include "json_rows.h"

namespace handlab::api {
namespace {

using nlohmann::json;

std::optional<double> get_ready(const Context& c) {
  if (!c.body.contains("get_ready_s")) return std::nullopt;
  return c.body.at("get_ready_s").get<double>();
}

// 202 with the trial's address: it records in the background.
Response started(const StartedTrial& t) {
  Response r = json_response({{"trial_id", t.trial},
                              {"movement", t.movement},
                              {"repetition", t.repetition},
                              {"status", "recording"}},
                             202);
  r.headers.emplace_back("Location", "/api/v1/trials/" + std::to_string(t.trial));
  return r;
}

// A network source's refusal: the line it stopped at, the field, the frames taken before.
Response refused_stream(const StreamIngest& s) {
  Response r =
      problem(400, "Bad Request", "line " + std::to_string(s.line) + ": " + s.error.value_or(""));
  json p = json::parse(r.body);
  p["line"] = s.line;
  if (!s.field.empty()) p["field"] = s.field;
  p["accepted_frames"] = s.accepted_frames;
  r.body = p.dump(-1, ' ', false, json::error_handler_t::replace);
  return r;
}

}  // namespace

void Router::add_tracker_routes() {
  add({"GET", "/api/v1/trackers", "the configured trackers with their state and counters",
       Role::viewer, "", "", [](Context& c) { return json_response(list_trackers(c.services())); }})
      .returns(200, "tracker_list");
  add({"GET", "/api/v1/trackers/{name}", "one tracker's configuration, state and counters",
       Role::viewer, "", "",
       [](Context& c) { return json_response(find_tracker(c.services(), c.params.at("name"))); }})
      .returns(200, "tracker");
  add({"PUT", "/api/v1/trackers/{name}",
       "configure a tracker (simulated, liberty, replay or network); a connected one reconnects",
       Role::admin, "application/json", "tracker.schema.json",
       [](Context& c) {
         return json_response(configure_tracker(c.services(), c.params.at("name"), c.body));
       }})
      .returns(200, "tracker");
  add({"DELETE", "/api/v1/trackers/{name}", "remove a tracker's configuration", Role::admin, "", "",
       [](Context& c) {
         delete_tracker(c.services(), c.params.at("name"));
         return no_content();
       }})
      .returns_media(204);
  add({"POST", "/api/v1/trackers/{name}/connect",
       "connect a tracker for a session (frames flow to its live stream; 503 with the device's "
       "error)",
       Role::experimenter, "application/json", "tracker-connect.schema.json",
       [](Context& c) {
         return json_response(connect_tracker(c.services(), c.params.at("name"),
                                              c.body.at("session").get<storage::Id>()));
       }})
      .returns(200, "tracker");
  add({"POST", "/api/v1/trackers/{name}/disconnect", "close a tracker's connection",
       Role::experimenter, "", "",
       [](Context& c) {
         return json_response(disconnect_tracker(c.services(), c.params.at("name")));
       }})
      .returns(200, "tracker");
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
}

void Router::add_trial_routes() {
  add({"GET", "/api/v1/sessions/{id}/plan",
       "the protocol's trials in order with their attempts, progress and the next to record",
       Role::viewer, "", "",
       [](Context& c) { return json_response(session_plan(c.services(), c.id())); }})
      .returns(200, "plan");
  add({"POST", "/api/v1/sessions/{id}/trials",
       "record a new attempt of a movement from the session's tracker after the get-ready "
       "countdown (202: the trial exists, recording in the background; 409 before both "
       "boresight stages or while the plan runs); it ends in review unless the protocol "
       "accepts automatically",
       Role::experimenter, "application/json", "trial-start.schema.json",
       [](Context& c) {
         return started(start_trial(c.services(), c.id(), c.body.at("movement"),
                                    c.body.value("repetition", 1), c.body.value("seconds", 0.0),
                                    get_ready(c)));
       }})
      .returns(202, "trial_started");
  add({"POST", "/api/v1/sessions/{id}/trials/next",
       "record the plan's next trial, the first neither done nor in review (409 when there is "
       "none); the body may be left out",
       Role::experimenter, "application/json", "trial-next.schema.json",
       [](Context& c) { return started(start_next_trial(c.services(), c.id(), get_ready(c))); }})
      .returns(202, "trial_started");
  add({"POST", "/api/v1/sessions/{id}/trials/repeat",
       "reject the session's last trial (in review or accepted) and record it again as a new "
       "attempt; the body may be left out",
       Role::experimenter, "application/json", "trial-next.schema.json",
       [](Context& c) { return started(repeat_trial(c.services(), c.id(), get_ready(c))); }})
      .returns(202, "trial_started");
  add({"POST", "/api/v1/sessions/{id}/trials/stop",
       "end the session's recording now (the trial keeps its frames as interrupted)",
       Role::experimenter, "", "",
       [](Context& c) { return json_response(to_json(stop_trial(c.services(), c.id()))); }})
      .returns(200, "trial");
  add({"POST", "/api/v1/sessions/{id}/trials/abort",
       "end the session's recording now and reject the trial", Role::experimenter, "", "",
       [](Context& c) { return json_response(to_json(abort_trial(c.services(), c.id()))); }})
      .returns(200, "trial");
  add({"POST", "/api/v1/trials/{id}/accept", "accept a recorded trial in review (idempotent)",
       Role::experimenter, "", "",
       [](Context& c) {
         return json_response(
             to_json(set_trial_verdict(c.services(), c.id(), storage::TrialStatus::done)));
       }})
      .returns(200, "trial");
  add({"POST", "/api/v1/trials/{id}/reject", "reject a recorded trial (idempotent)",
       Role::experimenter, "", "",
       [](Context& c) {
         return json_response(
             to_json(set_trial_verdict(c.services(), c.id(), storage::TrialStatus::rejected)));
       }})
      .returns(200, "trial");
  add({"PATCH", "/api/v1/trials/{id}", "accept (done) or reject a recorded trial, or note on it",
       Role::experimenter, "application/json", "trial-update.schema.json",
       [](Context& c) {
         std::optional<std::string> note;
         if (c.body.contains("note")) note = c.body.at("note").get<std::string>();
         std::optional<storage::TrialStatus> status;
         if (c.body.contains("status")) {
           const std::string name = c.body.at("status");
           status = storage::kTrialStatus.parse(name);
           if (!status)
             throw InputError("request body", 0, "/status",
                              "no trial status is named '" + name + "'");
         }
         return json_response(to_json(set_trial_verdict(c.services(), c.id(), status, note)));
       }})
      .returns(200, "trial");
  add({"POST", "/api/v1/trials/{id}/events",
       "mark an event in a trial (a label; host and trial time kept, exported as BIDS events): "
       "now, in the trial being recorded (its time from the end of the get-ready countdown), or "
       "at trial_time_s of a recorded one",
       Role::experimenter, "application/json", "trial-event.schema.json",
       [](Context& c) {
         std::optional<double> at;
         if (c.body.contains("trial_time_s")) at = c.body.at("trial_time_s").get<double>();
         return json_response(
             to_json(mark_trial_event(c.services(), c.id(), c.body.at("label"), at)), 201);
       }})
      .returns(201, "trial_event");
  add({"GET", "/api/v1/trials/{id}/events", "a trial's event markers, by trial time", Role::viewer,
       "", "",
       [](Context& c) {
         json items = json::array();
         for (const auto& e : list_trial_events(c.services(), c.id())) items.push_back(to_json(e));
         return json_response({{"items", std::move(items)}});
       }})
      .returns(200, "trial_events");
  add({"GET", "/api/v1/sessions/{id}/recorder", "what the session's recorder is doing",
       Role::viewer, "", "",
       [](Context& c) { return json_response(recorder_state(c.services(), c.id())); }})
      .returns(200, "recorder");
}

void Router::add_run_routes() {
  add({"POST", "/api/v1/sessions/{id}/run",
       "record the plan's remaining trials one after another: a cue on the live stream, the rest "
       "(rest_s, default 3) and the trial's get-ready countdown, the trial, then its verdict "
       "(state review: accepted, the run goes on; rejected, it records the trial again); an "
       "interrupted or aborted trial pauses the run",
       Role::experimenter, "application/json", "session-run.schema.json",
       [](Context& c) {
         return json_response(start_run(c.services(), c.id(), c.body.value("rest_s", 3.0)), 202);
       }})
      .returns(202, "run");
  for (const std::string action : {"pause", "resume", "abort"})
    add({"POST", "/api/v1/sessions/{id}/run/" + action,
         action == "pause"    ? "pause the run after the trial being recorded"
         : action == "resume" ? "go on with the run (an interrupted trial is recorded again)"
                              : "end the run now (the trial being recorded is rejected)",
         Role::experimenter, "", "",
         [action](Context& c) { return json_response(control_run(c.services(), c.id(), action)); }})
        .returns(200, "run");
  add({"GET", "/api/v1/sessions/{id}/run", "the state of the session's run", Role::viewer, "", "",
       [](Context& c) { return json_response(run_state(c.services(), c.id())); }})
      .returns(200, "run");
  add({"GET", "/api/v1/sessions/{id}/live",
       "Server-Sent Events: hello, frame (display rate, with joint angles once boresighted), "
       "health (each station, about once a second), trial, event (a mark), cue, run, boresight, "
       "model, tracker and lagged; an experimenter's stream connects the tracker",
       Role::analyst, "", "",
       [](Context& c) {
         const LiveSubscription live =
             watch_session(c.services(), c.id(), allows(c.principal.role, Role::experimenter));
         Response r{200, "text/event-stream", "", {}, {}};
         r.headers.emplace_back("Cache-Control", "no-store");
         r.headers.emplace_back("X-Accel-Buffering", "no");
         r.stream = [stream = live.stream, hello = live.hello](const Chunk& write) {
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
       [](Context& c) {
         const StreamIngest s = ingest_stream(c.services(), c.id(), [&c](const Chunk& sink) {
           return c.request.body_reader ? c.request.body_reader(sink) : sink(c.request.body);
         });
         if (s.error) return refused_stream(s);
         return json_response({{"accepted_frames", s.accepted_frames}});
       },
       Route::kUpload, Route::Body::streamed})
      .returns(200, "stream_result");
  // ---- reduced-sensor mode ----
  add({"PUT", "/api/v1/sessions/{id}/model",
       "attach a succeeded sensor-reduction job's network: the live stream and every trial "
       "recorded from then on carry the whole hand it predicts from the layout's stations",
       Role::experimenter, "application/json", "session-model.schema.json",
       [](Context& c) {
         return json_response(
             attach_session_model(c.services(), c.id(), c.body.at("job_id").get<storage::Id>()));
       }})
      .returns(200, "model");
  add({"GET", "/api/v1/sessions/{id}/model", "the sensor-reduction model attached to the session",
       Role::viewer, "", "",
       [](Context& c) { return json_response(session_model(c.services(), c.id())); }})
      .returns(200, "model");
  add({"DELETE", "/api/v1/sessions/{id}/model", "detach the session's sensor-reduction model",
       Role::experimenter, "", "",
       [](Context& c) {
         detach_session_model(c.services(), c.id());
         return no_content();
       }})
      .returns_media(204);
}

}  // namespace handlab::api
