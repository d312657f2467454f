// Routes that drive acquisition: start and stop trials, the recorder's state.
#include <handlab/api/errors.h>
#include <handlab/api/protocols.h>
#include <handlab/api/rest.h>

#include <functional>

namespace handlab::api {
namespace {

Acquisition& available(Acquisition* a) {
  if (!a) throw Unavailable("acquisition is not available in this server");
  return *a;
}

}  // namespace

void Router::add_recording_routes() {
  add({"POST", "/api/v1/sessions/{id}/trials",
       "record a new attempt of a movement from the session's tracker (202; runs in the "
       "background)",
       Role::experimenter, "application/json", "trial-start.schema.json", [this](Context& c) {
         Acquisition& acq = available(acquisition_);
         const auto session = storage::find_session(c.db, c.id());
         if (!session) throw NotFound("no session " + std::to_string(c.id()));
         const auto protocol = storage::find_protocol(c.db, session->protocol_id);
         const ProtocolSpec spec =
             parse_protocol(nlohmann::json::parse(protocol->document), protocol->name);
         TrialRequest r;
         r.session = session->id;
         r.movement = c.body.at("movement").get<std::string>();
         const MovementSpec* m = spec.movement(r.movement);
         if (!m)
           throw InputError("request body", 0, "/movement",
                            "movement '" + r.movement + "' is not in protocol '" + spec.name + "'");
         r.repetition = c.body.value("repetition", 1);
         r.seconds = c.body.value("seconds", m->duration_s);
         r.rate_hz = spec.rate_hz;
         r.target =
             m->target_deg.value_or(analysis::default_target(std::hash<std::string>{}(r.movement)));
         const storage::Id trial = acq.start_trial(r);
         storage::audit(c.db, c.actor(), "record", "trial", trial,
                        r.movement + " repetition " + std::to_string(r.repetition));
         Response res = json_response({{"trial_id", trial}, {"status", "recording"}}, 202);
         res.headers.emplace_back("Location", "/api/v1/trials/" + std::to_string(trial));
         return res;
       }});
  add({"POST", "/api/v1/sessions/{id}/trials/stop",
       "stop the session's recording now (the trial ends interrupted)", Role::experimenter, "", "",
       [this](Context& c) {
         Acquisition& acq = available(acquisition_);
         if (!storage::find_session(c.db, c.id())) throw NotFound("no session");
         acq.stop_trial(c.id());
         storage::audit(c.db, c.actor(), "stop", "session", c.id());
         return json_response({{"stopped", true}});
       }});
  add({"GET", "/api/v1/sessions/{id}/recorder", "what the session's recorder is doing",
       Role::viewer, "", "", [this](Context& c) {
         Acquisition& acq = available(acquisition_);
         if (!storage::find_session(c.db, c.id())) throw NotFound("no session");
         const RecorderState s = acq.state(c.id());
         return json_response(
             {{"recording", s.recording}, {"trial_id", s.trial_id}, {"tracker", s.tracker}});
       }});
}

}  // namespace handlab::api
