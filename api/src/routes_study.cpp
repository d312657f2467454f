// Routes of the study records: participants, protocols, sessions, trials, tokens, the audit
// trail.
#include <handlab/api/auth.h>
#include <handlab/api/errors.h>
#include <handlab/api/protocols.h>
#include <handlab/api/rest.h>
#include <handlab/api/study.h>
#include <handlab/storage/access.h>
#include <handlab/storage/study.h>

#include "json_rows.h"

namespace handlab::api {
namespace {

storage::Participant participant_from(const nlohmann::json& b) {
  storage::Participant p;
  p.code = b.at("code").get<std::string>();
  const auto text = [&](const char* k) -> std::optional<std::string> {
    if (!b.contains(k) || b.at(k).is_null()) return std::nullopt;
    return b.at(k).get<std::string>();
  };
  const auto number = [&](const char* k) -> std::optional<double> {
    if (!b.contains(k) || b.at(k).is_null()) return std::nullopt;
    return b.at(k).get<double>();
  };
  p.handedness = text("handedness");
  p.age_range = text("age_range");
  p.sex = text("sex");
  p.hand_length_cm = number("hand_length_cm");
  p.hand_breadth_cm = number("hand_breadth_cm");
  p.notes = b.value("notes", "");
  return p;
}

nlohmann::json protocol_json(storage::Database& db, const storage::Protocol& p) {
  nlohmann::json j = to_json(p);
  j["pictures"] = storage::picture_movements(db, p.id);
  return j;
}

// The protocol version and movement a picture route names (404 when it has no such movement).
std::pair<storage::Protocol, std::string> protocol_movement(Context& c) {
  storage::Protocol p =
      found(storage::find_protocol(c.db, c.id()), "protocol " + c.params.at("id"));
  const std::string& m = c.params.at("movement");
  if (!parse_protocol(nlohmann::json::parse(p.document), p.name).movement(m))
    throw NotFound("protocol " + p.name + " v" + std::to_string(p.version) + " has no movement '" +
                   m + "'");
  return {std::move(p), m};
}

// Refuses a body that is not the PNG or JPEG its media type says, by the file's own signature.
std::optional<Response> refused_picture(const storage::Picture& p) {
  if (p.data.empty()) return problem(400, "Bad Request", "the picture is empty");
  if (p.data.size() > kPictureLimit)  // a backstop: the server refuses it before reading it
    return problem(413, "Payload Too Large",
                   "a picture may have at most " + std::to_string(kPictureLimit) + " bytes");
  const bool png = p.media_type == "image/png";
  const std::string_view signature = png ? "\x89PNG\r\n\x1a\n" : "\xff\xd8\xff";
  if (!p.data.starts_with(signature))
    return problem(415, "Unsupported Media Type",
                   std::string("the body is not a ") + (png ? "PNG" : "JPEG") +
                       " image: its first bytes are not the " + (png ? "PNG" : "JPEG") +
                       " signature");
  return std::nullopt;
}

}  // namespace

void Router::add_participant_routes() {
  add({"GET", "/api/v1/participants", "list participants", Role::viewer, "", "",
       [](Context& c) {
         return json_response(page_json(storage::list_participants(c.db, c.page()), c.page()));
       }})
      .returns(200, "participant_page");
  add({"POST", "/api/v1/participants", "create a participant", Role::experimenter,
       "application/json", "participant.schema.json",
       [](Context& c) {
         const storage::Participant p = create_participant(c.services(), participant_from(c.body));
         Response r = json_response(to_json(p), 201);
         r.headers.emplace_back("Location", "/api/v1/participants/" + std::to_string(p.id));
         return r;
       }})
      .returns(201, "participant");
  add({"GET", "/api/v1/participants/{id}", "one participant", Role::viewer, "", "",
       [](Context& c) {
         return json_response(to_json(
             found(storage::find_participant(c.db, c.id()), "participant " + c.params.at("id"))));
       }})
      .returns(200, "participant");
  add({"PUT", "/api/v1/participants/{id}", "replace a participant's record", Role::experimenter,
       "application/json", "participant.schema.json",
       [](Context& c) {
         storage::Participant p = participant_from(c.body);
         p.id = c.id();
         return json_response(to_json(replace_participant(c.services(), p, c.body.dump())));
       }})
      .returns(200, "participant");
  add({"DELETE", "/api/v1/participants/{id}", "delete a participant without sessions", Role::admin,
       "", "",
       [](Context& c) {
         delete_participant(c.services(), c.id());
         return no_content();
       }})
      .returns_media(204);
}

void Router::add_protocol_routes() {
  add({"GET", "/api/v1/protocols", "list protocols (every version)", Role::viewer, "", "",
       [](Context& c) {
         ensure_default_protocol(c.db);
         return json_response(page_json(storage::list_protocols(c.db, c.page()), c.page()));
       }})
      .returns(200, "protocol_page");
  add({"POST", "/api/v1/protocols", "store a protocol; an existing name gets a new version",
       Role::experimenter, "application/json", "protocol.schema.json",
       [](Context& c) {
         return json_response(protocol_json(c.db, store_protocol(c.services(), c.body)), 201);
       }})
      .returns(201, "protocol");
  add({"GET", "/api/v1/protocols/{id}",
       "one protocol version with its document and the movements that have a picture", Role::viewer,
       "", "",
       [](Context& c) {
         return json_response(protocol_json(
             c.db, found(storage::find_protocol(c.db, c.id()), "protocol " + c.params.at("id"))));
       }})
      .returns(200, "protocol");

  // ---- a movement's picture, shown on the cue screen ----
  const std::string picture = "/api/v1/protocols/{id}/movements/{movement}/picture";
  add({"PUT", picture,
       "attach a picture (PNG or JPEG, at most 2 MiB) to a movement of a protocol version",
       Role::experimenter, "image/png image/jpeg", "",
       [](Context& c) {
         const auto [protocol, movement] = protocol_movement(c);
         const storage::Picture p{c.request.content_type, c.request.body, ""};
         if (auto refused = refused_picture(p)) return *refused;
         storage::Transaction tx(c.db);
         storage::put_picture(c.db, protocol.id, movement, p);
         storage::audit(
             c.db, c.actor(), "picture", "protocol", protocol.id,
             movement + ": " + p.media_type + ", " + std::to_string(p.data.size()) + " bytes");
         tx.commit();
         return json_response({{"protocol_id", protocol.id},
                               {"movement", movement},
                               {"media_type", p.media_type},
                               {"bytes", p.data.size()}});
       },
       kPictureLimit})
      .returns(200, "picture");
  add({"GET", picture, "a movement's picture", Role::viewer, "", "",
       [](Context& c) {
         const auto [protocol, movement] = protocol_movement(c);
         const storage::Picture p = found(storage::find_picture(c.db, protocol.id, movement),
                                          "picture of movement '" + movement + "'");
         return Response{200, p.media_type, p.data, {{"Cache-Control", "no-cache"}}, {}};
       }})
      .returns_media(200, "image/png image/jpeg");
  add({"DELETE", picture, "remove a movement's picture", Role::experimenter, "", "",
       [](Context& c) {
         const auto [protocol, movement] = protocol_movement(c);
         storage::Transaction tx(c.db);
         if (!storage::delete_picture(c.db, protocol.id, movement))
           throw NotFound("movement '" + movement + "' of protocol " + std::to_string(protocol.id) +
                          " has no picture");
         storage::audit(c.db, c.actor(), "delete picture", "protocol", protocol.id, movement);
         tx.commit();
         return no_content();
       }})
      .returns_media(204);
}

void Router::add_session_routes() {
  add({"GET", "/api/v1/sessions", "list sessions (?participant=ID)", Role::viewer, "", "",
       [](Context& c) {
         return json_response(page_json(
             storage::list_sessions(c.db, c.query_id("participant"), c.page()), c.page()));
       }})
      .returns(200, "session_page")
      .query("participant", nlohmann::json::parse(R"({"type": "integer", "minimum": 1})"),
             "one participant's sessions");
  add({"POST", "/api/v1/sessions", "create a session", Role::experimenter, "application/json",
       "session.schema.json",
       [](Context& c) {
         storage::Session s;
         s.participant_id = c.body.at("participant_id").get<storage::Id>();
         s.protocol_id = c.body.value("protocol_id", storage::Id{0});
         s.operator_name = c.body.value("operator", "");
         s.tracker = c.body.value("tracker", "");
         s.hand = c.body.value("hand", "right");
         s.notes = c.body.value("notes", "");
         if (c.body.contains("device_to_source")) {
           const auto q = c.body.at("device_to_source").get<std::vector<double>>();
           std::copy(q.begin(), q.end(), s.device_to_source.begin());
         }
         s = create_session(c.services(), s);
         Response r = json_response(to_json(s), 201);
         r.headers.emplace_back("Location", "/api/v1/sessions/" + std::to_string(s.id));
         return r;
       }})
      .returns(201, "session");
  add({"GET", "/api/v1/sessions/{id}", "one session", Role::viewer, "", "",
       [](Context& c) {
         return json_response(
             to_json(found(storage::find_session(c.db, c.id()), "session " + c.params.at("id"))));
       }})
      .returns(200, "session");
  add({"PATCH", "/api/v1/sessions/{id}", "change a session's operator, tracker or notes",
       Role::experimenter, "application/json", "session-update.schema.json",
       [](Context& c) {
         const auto given = [&c](const char* key) -> std::optional<std::string> {
           if (!c.body.contains(key)) return std::nullopt;
           return c.body.at(key).get<std::string>();
         };
         return json_response(to_json(update_session(c.services(), c.id(), given("operator"),
                                                     given("tracker"), given("notes"))));
       }})
      .returns(200, "session");
  add({"DELETE", "/api/v1/sessions/{id}",
       "delete a session; one with recorded data only with ?force=true", Role::admin, "", "",
       [](Context& c) {
         delete_session(c.services(), c.id(), c.query("force") == "true");
         return no_content();
       }})
      .returns_media(204)
      .query("force", nlohmann::json::parse(R"({"enum": ["true"]})"),
             "also a session with recorded trials, and its samples");

  // ---- trials ----
  add({"GET", "/api/v1/trials", "list trials (?session, ?participant, ?movement, ?status)",
       Role::viewer, "", "",
       [](Context& c) {
         storage::TrialFilter f{c.query_id("session"), c.query_id("participant"),
                                c.query("movement"), c.query_as("status", storage::kTrialStatus)};
         return json_response(page_json(storage::list_trials(c.db, f, c.page()), c.page()));
       }})
      .returns(200, "trial_page")
      .query("session", nlohmann::json::parse(R"({"type": "integer", "minimum": 1})"),
             "one session's trials")
      .query("participant", nlohmann::json::parse(R"({"type": "integer", "minimum": 1})"),
             "one participant's trials")
      .query("movement", nlohmann::json::parse(R"({"type": "string"})"), "one movement")
      .query("status", enum_schema(storage::kTrialStatus), "only trials in this state");
  add({"GET", "/api/v1/trials/{id}", "one trial", Role::viewer, "", "",
       [](Context& c) {
         return json_response(
             to_json(found(storage::find_trial(c.db, c.id()), "trial " + c.params.at("id"))));
       }})
      .returns(200, "trial");
}

void Router::add_access_routes() {
  add({"GET", "/api/v1/tokens", "list access tokens (never the tokens themselves)", Role::admin, "",
       "",
       [](Context& c) {
         return json_response(page_json(storage::list_tokens(c.db, c.page()), c.page()));
       }})
      .returns(200, "token_page");
  add({"POST", "/api/v1/tokens",
       "create an access token: the answer's \"token\" is shown once, only its SHA-256 is stored",
       Role::admin, "application/json", "token.schema.json",
       [](Context& c) {
         const std::string token = random_token();
         const std::optional<int> days = c.body.contains("expires_days")
                                             ? std::optional(c.body.at("expires_days").get<int>())
                                             : std::nullopt;
         const storage::Id id = create_token(
             c.db, c.body.at("name").get<std::string>(),
             *role_from_string(c.body.at("role").get<std::string>()), token, c.actor(), days);
         nlohmann::json out = to_json(*storage::find_token(c.db, id));
         out["token"] = token;
         Response r = json_response(out, 201);
         r.headers.emplace_back("Cache-Control", "no-store");
         return r;
       }})
      .returns(201, "token_created");
  add({"POST", "/api/v1/login",
       "exchange the one-time login code of a first run (printed by handlab serve) for an admin "
       "token, shown once",
       std::nullopt, "application/json", "login.schema.json",
       [](Context& c) {
         const auto token = redeem_login_code(c.db, c.body.at("code").get<std::string>());
         if (!token)
           return problem(401, "Unauthorized",
                          "this login code is unknown, was used already or is over an hour old: "
                          "restart handlab serve for a new one, or log in with a token");
         Response r = json_response({{"token", *token}, {"role", "admin"}}, 201);
         r.headers.emplace_back("Cache-Control", "no-store");
         return r;
       }})
      .returns(201, "login");
  add({"DELETE", "/api/v1/tokens/{id}", "revoke an access token: refused (401) from now on",
       Role::admin, "", "",
       [](Context& c) {
         found(storage::find_token(c.db, c.id()), "token " + std::to_string(c.id()));
         revoke_token(c.db, c.id(), c.actor());  // false: revoked already, and so it stays
         return json_response(to_json(*storage::find_token(c.db, c.id())));
       }})
      .returns(200, "token");

  // ---- audit ----
  add({"GET", "/api/v1/audit", "the audit trail of every change", Role::admin, "", "",
       [](Context& c) {
         return json_response(page_json(storage::list_audit(c.db, c.page()), c.page()));
       }})
      .returns(200, "audit_page");
}

}  // namespace handlab::api
