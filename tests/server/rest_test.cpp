// The REST API as scripts use it: a real server on an ephemeral port, a client with tokens.
#include <gtest/gtest.h>
#include <handlab/api/auth.h>
#include <handlab/api/export.h>
#include <handlab/api/figures/figure.h>
#include <handlab/api/joints.h>
#include <handlab/api/rest.h>
#include <handlab/api/schema.h>
#include <handlab/storage/access.h>
#include <httplib.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <thread>

#include "child_process.h"
#include "rest_fixture.h"
#include "test_data.h"

namespace handlab::server {
namespace {

using nlohmann::json;

TEST_F(Rest, TokensAreRequiredExceptForHealthAndVersion) {
  EXPECT_EQ(client->Get("/healthz")->status, 200);
  EXPECT_EQ(client->Get("/api/v1/version")->status, 200);
  const auto r = client->Get("/api/v1/participants");
  EXPECT_EQ(r->status, 401);
  EXPECT_EQ(r->get_header_value("WWW-Authenticate"), "Bearer");
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/problem+json");
  EXPECT_EQ(client->Get("/api/v1/participants", {{"Authorization", "Bearer wrong"}})->status, 401);
  EXPECT_EQ(client->Get("/api/v1/participants", {{"Authorization", tokens["admin"]}})->status, 401);
}

TEST_F(Rest, RolesAreEnforcedPerRoute) {
  const std::string p = json{{"code", "P01"}}.dump();
  EXPECT_EQ(post("/api/v1/participants", p, "viewer")->status, 403);
  EXPECT_EQ(post("/api/v1/participants", p, "analyst")->status, 403);
  const auto created = post("/api/v1/participants", p, "experimenter");
  ASSERT_EQ(created->status, 201);
  const std::string url =
      "/api/v1/participants/" + std::to_string(body(created).at("id").get<int>());
  EXPECT_EQ(get(url, "viewer")->status, 200);
  EXPECT_EQ(client->Delete(url, auth("experimenter"))->status, 403);
  EXPECT_EQ(get("/api/v1/audit", "experimenter")->status, 403);
  EXPECT_EQ(client->Delete(url, auth("admin"))->status, 204);
  EXPECT_EQ(get(url)->status, 404);
  EXPECT_NE(body(post("/api/v1/participants", p, "viewer"))
                .at("detail")
                .get<std::string>()
                .find("experimenter"),
            std::string::npos);
}

TEST_F(Rest, ParticipantsCrudAndPagination) {
  const json p = create_participant("P01");
  EXPECT_EQ(p.at("code"), "P01");
  EXPECT_TRUE(p.at("handedness").is_null());
  for (const char* code : {"P02", "P03", "P04"}) create_participant(code);

  const json first = body(get("/api/v1/participants?limit=3"));
  ASSERT_EQ(first.at("items").size(), 3u);
  const auto after = first.at("next_after").get<int>();
  const json rest = body(get("/api/v1/participants?limit=3&after=" + std::to_string(after)));
  ASSERT_EQ(rest.at("items").size(), 1u);
  EXPECT_EQ(rest.at("items")[0].at("code"), "P04");
  EXPECT_TRUE(rest.at("next_after").is_null());
  EXPECT_EQ(get("/api/v1/participants?limit=0")->status, 400);

  const std::string url = "/api/v1/participants/" + std::to_string(p.at("id").get<int>());
  const auto put =
      client->Put(url, auth("experimenter"),
                  json{{"code", "P01"}, {"handedness", "left"}, {"hand_length_cm", 18.2}}.dump(),
                  "application/json");
  ASSERT_EQ(put->status, 200) << put->body;
  EXPECT_EQ(body(put).at("handedness"), "left");
  EXPECT_EQ(client->Put(url, auth("experimenter"), json{{"code", "P02"}}.dump(), "application/json")
                ->status,
            409);  // code taken
  EXPECT_EQ(post("/api/v1/participants", json{{"code", "P01"}}.dump())->status, 409);
  EXPECT_EQ(get("/api/v1/participants/999")->status, 404);
  EXPECT_EQ(get("/api/v1/participants/abc")->status, 404);
}

TEST_F(Rest, BadBodiesArePreciseProblems) {
  const auto pointer_of = [&](const std::string& b) {
    const auto r = post("/api/v1/participants", b);
    EXPECT_EQ(r->status, 422) << r->body;
    return body(r).value("pointer", "");
  };
  EXPECT_EQ(pointer_of(R"({"code": "has space"})"), "/code");
  EXPECT_EQ(pointer_of(R"({"code": "P01", "hand_length_cm": "long"})"), "/hand_length_cm");
  EXPECT_EQ(pointer_of(R"({"code": "P01", "name": "Alice"})"), "/");  // no names, no unknown fields
  EXPECT_EQ(pointer_of(R"({"handedness": "left"})"), "/");            // code missing

  const auto malformed = post("/api/v1/participants", R"({"code": )");
  EXPECT_EQ(malformed->status, 400);
  EXPECT_EQ(body(malformed).at("title"), "Malformed JSON");
  EXPECT_EQ(post("/api/v1/participants", "code=P01", "admin", "application/x-www-form-urlencoded")
                ->status,
            415);
  const auto huge = post("/api/v1/participants", std::string(2 << 20, ' '));
  EXPECT_EQ(huge->status, 413);
  EXPECT_EQ(huge->get_header_value("Content-Type"), "application/problem+json");
  EXPECT_TRUE(body(get("/api/v1/participants")).at("items").empty());  // nothing stored
}

// Issue 13, item 1: a tree this deep overflowed the stack once built (destroyed, validated or
// dumped); it is refused while parsed, with where.
TEST_F(Rest, DeeplyNestedBodiesAreRefusedWhileParsed) {
  std::string deep;
  for (int i = 0; i < 100000; ++i) deep += R"({"a": )";
  deep += "1" + std::string(100000, '}');
  const auto refused = [&](const std::string& path, const std::string& before,
                           const std::string& after, const std::string& pointer) {
    const auto r = post(path, before + deep + after);
    ASSERT_EQ(r->status, 400) << path << ": " << r->body.substr(0, 300);
    const json p = body(r);
    EXPECT_EQ(p.at("title"), "Malformed JSON");
    EXPECT_EQ(p.at("pointer").get<std::string>().substr(0, pointer.size()), pointer);
    EXPECT_NE(p.at("detail").get<std::string>().find("64"), std::string::npos) << p;
    EXPECT_EQ(client->Get("/healthz")->status, 200);
  };
  refused("/api/v1/jobs", R"({"type": "pca", "params": )", "}", "/params/a/a");
  const std::string step = R"({"name": "p", "version": 1, "steps": [{"id": "s", "job": "pca", )"
                           R"("params": )";
  refused("/api/v1/pipelines", step, "}]}", "/steps/0/params/a/a");
  refused("/api/v1/pipeline-runs", R"({"pipeline": )" + step, "}]}}",
          "/pipeline/steps/0/params/a/a");
}

// Issue 13, item 8: nlohmann refuses 1e999 with an exception that was a 500.
TEST_F(Rest, ANumberBeyondADoubleIsMalformedJsonWithItsPosition) {
  const auto r = post("/api/v1/participants", "{\"code\": \"P01\",\n \"hand_length_cm\": 1e999}");
  ASSERT_EQ(r->status, 400) << r->body;
  const json p = body(r);
  EXPECT_EQ(p.at("title"), "Malformed JSON");
  EXPECT_EQ(p.at("line"), 2);
  EXPECT_NE(p.at("detail").get<std::string>().find("line 2, column"), std::string::npos) << p;
  EXPECT_TRUE(body(get("/api/v1/participants")).at("items").empty());
}

// Issue 13, item 17: std::regex overflowed its stack matching the device pattern on 100 kB.
TEST_F(Rest, AHundredKilobyteDeviceIsA422WithItsPointer) {
  const json tracker{{"kind", "liberty"}, {"device", "/dev/" + std::string(100000, 'a')}};
  const auto r =
      client->Put("/api/v1/trackers/x", auth("admin"), tracker.dump(), "application/json");
  ASSERT_EQ(r->status, 422) << r->body.substr(0, 300);
  const json p = body(r);
  EXPECT_EQ(p.at("pointer"), "/device");
  EXPECT_LT(r->body.size(), 2000u);  // the value is not echoed
  EXPECT_EQ(client->Get("/healthz")->status, 200);
}

// Issue 13, item 7: an error echoed the bad field whole.
TEST_F(Rest, ProblemDetailsCutLongOffendingValues) {
  std::string csv = "participant,movement,trial,frame,t,station,qw,qx,qy,qz\n";
  csv += "P01,P1,1,0," + std::string(500000, '9') + "x,1,1,0,0,0\n";
  const auto r = post("/api/v1/imports", csv, "experimenter", "text/csv");
  ASSERT_EQ(r->status, 400) << r->body.substr(0, 300);
  const json p = body(r);
  EXPECT_EQ(p.at("line"), 2);
  EXPECT_EQ(p.at("field"), "t");
  EXPECT_LT(r->body.size(), 1500u);
  EXPECT_NE(p.at("detail").get<std::string>().find("(500001 bytes)"), std::string::npos) << p;
  // A key as long in a body: its pointer is cut too.
  const auto points =
      post("/api/v1/hand-points", json{{"posture_deg", {{std::string(300000, 'k'), "x"}}}}.dump(),
           "viewer");
  ASSERT_EQ(points->status, 422);
  EXPECT_LT(points->body.size(), 3000u);
}

TEST_F(Rest, UnknownRoutesAndMethods) {
  EXPECT_EQ(get("/api/v1/nothing")->status, 404);
  EXPECT_EQ(get("/api/v1/participants/%FF%FE")->status, 404);  // not UTF-8: still a clean 404
  EXPECT_EQ(client->Delete("/api/v1/participants", auth("admin"))->status, 405);
}

TEST_F(Rest, SessionsCreateUpdateAndGuardedDelete) {
  const json p = create_participant("P01");
  const auto bad = post("/api/v1/sessions", json{{"participant_id", 999}}.dump(), "experimenter");
  EXPECT_EQ(bad->status, 422);
  EXPECT_EQ(body(bad).at("pointer"), "/participant_id");
  const auto not_unit =
      post("/api/v1/sessions",
           json{{"participant_id", p.at("id")}, {"device_to_source", {1, 1, 0, 0}}}.dump());
  EXPECT_EQ(body(not_unit).at("pointer"), "/device_to_source");

  const auto created =
      post("/api/v1/sessions",
           json{{"participant_id", p.at("id")}, {"operator", "VS"}, {"hand", "left"}}.dump(),
           "experimenter");
  ASSERT_EQ(created->status, 201) << created->body;
  const json s = body(created);
  EXPECT_EQ(s.at("hand"), "left");
  const json protocols = body(get("/api/v1/protocols"));
  EXPECT_EQ(s.at("protocol_id"), protocols.at("items")[0].at("id"));  // the default protocol
  EXPECT_EQ(protocols.at("items")[0].at("document").at("movements").size(), 36u);

  const std::string url = "/api/v1/sessions/" + std::to_string(s.at("id").get<int>());
  const auto patched =
      client->Patch(url, auth("experimenter"), R"({"notes": "cap on"})", "application/json");
  ASSERT_EQ(patched->status, 200);
  EXPECT_EQ(body(patched).at("notes"), "cap on");
  EXPECT_EQ(body(patched).at("operator"), "VS");
  EXPECT_EQ(
      client->Patch(url, auth("experimenter"), R"({"hand": "right"})", "application/json")->status,
      422);

  const json imported = import_fixture();
  const std::string with_data =
      "/api/v1/sessions/" + std::to_string(imported.at("session_ids")[0].get<int>());
  EXPECT_EQ(client->Delete(with_data, auth("admin"))->status, 409);
  EXPECT_EQ(client->Delete(with_data + "?force=true", auth("admin"))->status, 204);
  EXPECT_EQ(client->Delete(url, auth("admin"))->status, 204);  // no data: no force needed
}

TEST_F(Rest, ProtocolsAreValidatedAndVersioned) {
  const json doc = json::parse(R"({"name": "lab", "rate_hz": 120, "trials_per_movement": 2,
      "trial_duration_s": 3, "movements": [{"id": "A", "name": "fist", "kind": "posture"}]})");
  const auto v1 = post("/api/v1/protocols", doc.dump(), "experimenter");
  ASSERT_EQ(v1->status, 201) << v1->body;
  EXPECT_EQ(body(v1).at("version"), 1);
  EXPECT_EQ(body(post("/api/v1/protocols", doc.dump())).at("version"), 2);
  json bad = doc;
  bad["movements"][0]["kind"] = "dance";
  const auto r = post("/api/v1/protocols", bad.dump());
  EXPECT_EQ(r->status, 422);
  EXPECT_EQ(body(r).at("pointer"), "/movements/0/kind");
  ASSERT_EQ(body(r).at("errors").size(), 1u);
  EXPECT_EQ(body(r)["errors"][0].at("pointer"), "/movements/0/kind");

  // Every cause is listed with its pointer, for a form to show beside its field; the notes
  // that only say something below failed are not.
  bad = doc;
  bad["trials_per_movement"] = 0;
  bad["movements"][0]["target_deg"] = {{"I_MCP_flexion", 400}};
  bad["movements"].push_back({{"id", "B"}, {"name", "pinch"}, {"kind", "grasp"}, {"tempo", 1}});
  const json several = body(post("/api/v1/protocols", bad.dump()));
  std::set<std::string> where;
  for (const json& e : several.at("errors")) {
    where.insert(e.at("pointer").get<std::string>());
    EXPECT_FALSE(e.at("detail").get<std::string>().empty());
  }
  EXPECT_NE(several.dump().find("greater than or equal to 1"), std::string::npos) << several.dump();
  EXPECT_EQ(several.dump().find("1.000000"), std::string::npos) << several.dump();
  EXPECT_EQ(where, (std::set<std::string>{"/trials_per_movement",
                                          "/movements/0/target_deg/I_MCP_flexion", "/movements/1"}))
      << several.dump();
  // A check beyond the schema names its one field the same way.
  bad = doc;
  bad["movements"].push_back(bad["movements"][0]);
  const json twice = body(post("/api/v1/protocols", bad.dump()));
  EXPECT_EQ(twice.at("errors"), json::parse(R"([{"pointer": "/movements/1/id",
      "detail": "movement id 'A' is used twice"}])"));
}

// A movement's picture: PNG or JPEG by its own signature, capped, per protocol version, carried
// over to a new version for the movements it keeps, and named by the session's plan.
TEST_F(Rest, MovementPicturesAreCheckedStoredAndCarriedToANewVersion) {
  json doc = json::parse(R"({"name": "pictured", "rate_hz": 100, "trials_per_movement": 1,
      "trial_duration_s": 1, "movements": [
      {"id": "A", "name": "fist", "kind": "posture"}, {"id": "B", "name": "pinch", "kind": "grasp"}]})");
  const auto stored = post("/api/v1/protocols", doc.dump());
  ASSERT_EQ(stored->status, 201) << stored->body;
  const json v1 = body(stored);
  const std::string protocol = "/api/v1/protocols/" + std::to_string(v1.at("id").get<int>());
  EXPECT_EQ(v1.at("pictures"), json::array());
  const std::string png = api::figures::svg_to_png(
      R"(<svg xmlns="http://www.w3.org/2000/svg" width="4" height="3"><rect width="4" height="3"/></svg>)");
  const std::string jpeg = "\xff\xd8\xff\xe0" + std::string(16, 'j');
  const auto put = [&](const std::string& movement, const std::string& bytes,
                       const std::string& type, const std::string& role = "experimenter") {
    return client->Put(protocol + "/movements/" + movement + "/picture", auth(role), bytes, type);
  };
  auto r = put("A", png, "image/png");
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(body(r).at("bytes"), png.size());
  ASSERT_EQ(put("B", jpeg, "image/jpeg")->status, 200);

  const auto got = get(protocol + "/movements/A/picture", "viewer");
  ASSERT_EQ(got->status, 200);
  EXPECT_EQ(got->get_header_value("Content-Type"), "image/png");
  EXPECT_EQ(got->body, png);
  EXPECT_EQ(body(get(protocol)).at("pictures"), json::array({"A", "B"}));

  // What is refused, and why.
  r = put("A", jpeg, "image/png");
  EXPECT_EQ(r->status, 415);
  EXPECT_NE(body(r).at("detail").get<std::string>().find("PNG signature"), std::string::npos);
  EXPECT_EQ(put("A", "<svg xmlns='http://www.w3.org/2000/svg'/>", "image/png")->status, 415);
  r = put("A", "<svg xmlns='http://www.w3.org/2000/svg'/>", "image/svg+xml");
  EXPECT_EQ(r->status, 415);
  EXPECT_NE(body(r).at("detail").get<std::string>().find("image/png or image/jpeg"),
            std::string::npos);
  EXPECT_EQ(put("A", "", "image/png")->status, 400);
  EXPECT_EQ(put("A", png + std::string(2u << 20, '\0'), "image/png")->status, 413);
  EXPECT_EQ(put("A", png, "image/png", "viewer")->status, 403);
  r = put("C", png, "image/png");
  EXPECT_EQ(r->status, 404);
  EXPECT_NE(body(r).at("detail").get<std::string>().find("no movement 'C'"), std::string::npos);
  EXPECT_EQ(
      client->Put("/api/v1/protocols/999/movements/A/picture", auth("admin"), png, "image/png")
          ->status,
      404);
  EXPECT_EQ(get(protocol + "/movements/A/picture")->body, png);  // the refusals changed nothing

  // Version 2 keeps A and drops B: it has A's picture only; version 1 keeps both.
  doc["movements"].erase(1);
  const json v2 = body(post("/api/v1/protocols", doc.dump()));
  EXPECT_EQ(v2.at("version"), 2);
  EXPECT_EQ(v2.at("pictures"), json::array({"A"}));
  const std::string protocol2 = "/api/v1/protocols/" + std::to_string(v2.at("id").get<int>());
  EXPECT_EQ(get(protocol2 + "/movements/A/picture")->body, png);
  EXPECT_EQ(body(get(protocol)).at("pictures"), json::array({"A", "B"}));

  // The plan of a session on version 2 says where its movement's picture is.
  // It also gives the participant's hand size, to draw targets at.
  const json p =
      body(post("/api/v1/participants", json{{"code", "P01"}, {"hand_length_cm", 17.5}}.dump()));
  const json s =
      body(post("/api/v1/sessions",
                json{{"participant_id", p.at("id")}, {"protocol_id", v2.at("id")}}.dump()));
  const json plan =
      body(get("/api/v1/sessions/" + std::to_string(s.at("id").get<int>()) + "/plan"));
  EXPECT_EQ(plan.at("trials")[0].at("picture"), protocol2 + "/movements/A/picture");
  EXPECT_EQ(plan.at("hand"), json::parse(R"({"hand_length_cm": 17.5, "hand_breadth_cm": 8.0})"));
  json drawn = plan.at("hand");
  drawn["posture_deg"] = json::object();
  const json points = body(post("/api/v1/hand-points", drawn.dump(), "viewer")).at("points_cm");
  EXPECT_NEAR(points[9][3].get<double>(), 17.5, 1e-12);  // the middle fingertip, hand straight
  drawn["hand_breadth_cm"] = 25;
  EXPECT_EQ(post("/api/v1/hand-points", drawn.dump(), "viewer")->status, 422);

  EXPECT_EQ(client->Delete(protocol2 + "/movements/A/picture", auth("experimenter"))->status, 204);
  EXPECT_EQ(get(protocol2 + "/movements/A/picture")->status, 404);
  EXPECT_EQ(client->Delete(protocol2 + "/movements/A/picture", auth("experimenter"))->status, 404);
  EXPECT_EQ(get(protocol + "/movements/A/picture")->body, png);  // version 1's is its own
}

// A query parameter the route does not read is refused, naming it and those it takes: a typo
// must not list everything.
TEST_F(Rest, AnUnknownQueryParameterIsRefusedWithTheOnesTheRouteTakes) {
  import_fixture();
  const auto typo = get("/api/v1/trials?sesion=1");
  ASSERT_EQ(typo->status, 400) << typo->body;
  EXPECT_EQ(body(typo).at("field"), "sesion");
  const std::string detail = body(typo).at("detail");
  EXPECT_NE(detail.find("unknown query parameter 'sesion'"), std::string::npos) << detail;
  EXPECT_NE(detail.find("session"), std::string::npos) << detail;
  EXPECT_EQ(get("/api/v1/trials?session=1")->status, 200);
  EXPECT_NE(body(get("/api/v1/participants/1?x=1"))
                .at("detail")
                .get<std::string>()
                .find("this route takes none"),
            std::string::npos);
  // An XDF upload's options on a CSV: said, not ignored.
  const auto csv =
      post("/api/v1/imports?participant=P09",
           test::read_file(test::data_path("vectors/pipeline_small/recording.long.csv")),
           "experimenter", "text/csv");
  EXPECT_EQ(csv->status, 400);
  EXPECT_EQ(body(csv).at("field"), "participant");
}

TEST_F(Rest, MutationsAreAudited) {
  create_participant("P01");
  const json log = body(get("/api/v1/audit"));
  bool found = false;
  for (const auto& e : log.at("items"))  // the token's name and id: tokens are created in order
    found = found || (e.at("actor") == "experimenter-bot (token 3)" && e.at("action") == "create" &&
                      e.at("entity") == "participant");
  EXPECT_TRUE(found) << log.dump();
}

TEST_F(Rest, AdminsCreateListAndRevokeTokensAndTheAuditSaysWhichActed) {
  const json asked{{"name", "lab laptop"}, {"role", "experimenter"}, {"expires_days", 30}};
  EXPECT_EQ(post("/api/v1/tokens", asked.dump(), "experimenter")->status, 403);
  EXPECT_EQ(get("/api/v1/tokens", "experimenter")->status, 403);
  const auto created = post("/api/v1/tokens", asked.dump());
  ASSERT_EQ(created->status, 201) << created->body;
  EXPECT_EQ(created->get_header_value("Cache-Control"), "no-store");
  const json t = body(created);
  const std::string token = t.at("token");
  EXPECT_EQ(token.substr(0, 3), "hl_");
  EXPECT_EQ(token.size(), 3u + 64u);
  EXPECT_EQ(t.at("state"), "active");
  EXPECT_GT(t.at("expires_at").get<std::string>(), storage::utc_from_now(29 * 86400));
  EXPECT_LT(t.at("expires_at").get<std::string>(), storage::utc_from_now(31 * 86400));
  const std::string id = std::to_string(t.at("id").get<int>());

  // The new token acts under its name and id.
  const httplib::Headers bearer{{"Authorization", "Bearer " + token}};
  ASSERT_EQ(
      client->Post("/api/v1/participants", bearer, json{{"code", "P07"}}.dump(), "application/json")
          ->status,
      201);
  const json log = body(get("/api/v1/audit"));
  EXPECT_EQ(log.at("items").back().at("actor"), "lab laptop (token " + id + ")") << log.dump();
  EXPECT_EQ(log.at("items").back().at("entity"), "participant");

  // Listed without the token or its hash.
  const json list = body(get("/api/v1/tokens"));
  ASSERT_EQ(list.at("items").size(), 5u);
  EXPECT_EQ(list.at("items").back().at("name"), "lab laptop");
  EXPECT_FALSE(list.at("items").back().contains("token"));
  EXPECT_FALSE(list.at("items").back().contains("hash"));
  EXPECT_EQ(list.dump().find(token), std::string::npos);

  // Revoked: refused from now on; revoking again changes nothing.
  const auto revoked = client->Delete("/api/v1/tokens/" + id, auth("admin"));
  ASSERT_EQ(revoked->status, 200) << revoked->body;
  EXPECT_EQ(body(revoked).at("state"), "revoked");
  EXPECT_EQ(client->Get("/api/v1/participants", bearer)->status, 401);
  EXPECT_EQ(body(client->Delete("/api/v1/tokens/" + id, auth("admin"))).at("revoked_at"),
            body(revoked).at("revoked_at"));
  EXPECT_EQ(client->Delete("/api/v1/tokens/999", auth("admin"))->status, 404);
  EXPECT_EQ(body(get("/api/v1/audit")).at("items").back().at("action"), "revoke");

  // Bad requests name the field.
  const auto bad_role = post("/api/v1/tokens", json{{"name", "x"}, {"role", "root"}}.dump());
  EXPECT_EQ(bad_role->status, 422);
  EXPECT_EQ(body(bad_role).at("pointer"), "/role");
  EXPECT_EQ(
      post("/api/v1/tokens", json{{"name", "x"}, {"role", "viewer"}, {"expires_days", 0}}.dump())
          ->status,
      422);
}

TEST_F(Rest, AnExpiredTokenIs401) {
  const std::string secret = "an-expired-token-0123456789abcdef";
  {
    storage::Database db = storage::Database::open(db_path);
    storage::insert_token(db, storage::Token{0, "old", "admin", api::token_hash(secret), "",
                                             std::nullopt, storage::utc_from_now(-1)});
  }
  const auto r = client->Get("/api/v1/participants", {{"Authorization", "Bearer " + secret}});
  EXPECT_EQ(r->status, 401);
  EXPECT_EQ(body(get("/api/v1/tokens")).at("items").back().at("state"), "expired");
}

TEST_F(Rest, OpenApiDocumentsEveryRouteAndOnlyRealOnes) {
  const auto served = client->Get("/api/v1/openapi.json");  // no token needed, as /healthz
  ASSERT_EQ(served->status, 200);
  const json doc = json::parse(served->body);
  EXPECT_EQ(doc.at("openapi"), "3.1.0");
  api::Router router([]() -> storage::Database& { throw std::logic_error("not used"); });
  std::size_t operations = 0;
  for (const auto& route : router.routes()) {
    std::string method = route.method;
    std::transform(method.begin(), method.end(), method.begin(), ::tolower);
    ASSERT_TRUE(doc.at("paths").contains(route.pattern) &&
                doc.at("paths").at(route.pattern).contains(method))
        << route.method << " " << route.pattern;
    // Each operation says what it answers on success, and an error is a problem document.
    const json& responses = doc["paths"][route.pattern][method].at("responses");
    EXPECT_TRUE(std::any_of(responses.items().begin(), responses.items().end(),
                            [](const auto& r) { return r.key().starts_with("2"); }))
        << route.method << " " << route.pattern;
    EXPECT_EQ(responses.at("4XX").at("$ref"), "#/components/responses/problem");
  }
  // Self-contained: every $ref points inside the document, at something there.
  std::vector<std::string> refs;
  const std::function<void(const json&)> collect = [&](const json& node) {
    if (node.is_object() && node.contains("$ref")) refs.push_back(node.at("$ref"));
    if (node.is_structured())
      for (const json& child : node) collect(child);
  };
  collect(doc);
  EXPECT_GT(refs.size(), 100u);
  for (const std::string& ref : refs) {
    ASSERT_TRUE(ref.starts_with("#/")) << ref;
    EXPECT_TRUE(doc.contains(json::json_pointer(ref.substr(1)))) << ref;
  }
  // The request schemas are the files of schemas/, their definitions beside them.
  const json& schemas = doc.at("components").at("schemas");
  EXPECT_EQ(schemas.at("participant").at("properties").at("code"),
            json::parse(*api::schema_text("participant.schema.json"))["properties"]["code"]);
  EXPECT_TRUE(schemas.contains("protocol.movement"));
  EXPECT_TRUE(schemas.contains("answers.trial"));
  for (const auto& [path, methods] : doc.at("paths").items()) {
    std::string concrete = path;
    for (std::size_t b; (b = concrete.find('{')) != std::string::npos;)
      concrete.replace(b, concrete.find('}', b) - b + 1, "1");
    for (const auto& [method, op] : methods.items()) {
      ++operations;
      std::string m = method;
      std::transform(m.begin(), m.end(), m.begin(), ::toupper);
      const auto r = client->send([&] {
        httplib::Request q;
        q.method = m;
        q.path = concrete;
        return q;
      }());
      ASSERT_TRUE(r) << m << " " << concrete;
      EXPECT_NE(r->status, 404) << m << " " << concrete << ": " << r->body;  // the server has it
      EXPECT_NE(r->status, 405) << m << " " << concrete;
      if (!op.at("security").empty()) {  // a token it needs; [] for a public route
        EXPECT_EQ(r->status, 401) << m << " " << concrete;
      }
    }
  }
  EXPECT_EQ(operations, router.routes().size());
}

}  // namespace
}  // namespace handlab::server

namespace handlab::server {
namespace {

json identity_window(int frames, double wobble_rad) {
  json samples = json::array();
  for (int f = 0; f < frames; ++f) {
    json frame = json::array();
    const double a = (f % 2 ? 1 : -1) * wobble_rad / 2;  // ± half the wobble about x
    for (int s = 0; s < 16; ++s) frame.push_back({std::cos(a / 2), std::sin(a / 2), 0.0, 0.0});
    samples.push_back(frame);
  }
  return samples;
}

TEST_F(Rest, TwoStageBoresightWithStillnessCheck) {
  const json imported = import_fixture();
  const int session = imported.at("session_ids")[0];
  const std::string url = "/api/v1/sessions/" + std::to_string(session) + "/boresights";
  EXPECT_FALSE(body(get(url, "viewer")).at("ready").get<bool>());

  // Moving 5° during the window is refused with the station named.
  const auto moving = post(url, json{{"stage", 1}, {"samples", identity_window(20, 0.0873)}}.dump(),
                           "experimenter");
  EXPECT_EQ(moving->status, 422);
  EXPECT_NE(body(moving).at("detail").get<std::string>().find("station 1 moved"),
            std::string::npos);

  const auto s1 =
      post(url, json{{"stage", 1}, {"samples", identity_window(20, 0.01)}}.dump(), "experimenter");
  ASSERT_EQ(s1->status, 201) << s1->body;
  EXPECT_EQ(body(s1).at("quaternions").size(), 13u);  // REF + 12 finger stations
  EXPECT_NEAR(body(s1).at("quaternions")[0].at("q")[0].get<double>(), 1.0, 1e-12);
  EXPECT_EQ(post(url, json{{"stage", 3}, {"samples", identity_window(2, 0)}}.dump())->status, 422);
  EXPECT_EQ(post(url, json{{"stage", 2}}.dump())->status, 422);  // neither samples nor quaternions

  json q = json::array();
  for (int s = 0; s < 16; ++s) q.push_back({1, 0, 0, 0});
  ASSERT_EQ(post(url, json{{"stage", 2}, {"quaternions", q}}.dump())->status, 201);
  EXPECT_TRUE(body(get(url)).at("ready").get<bool>());

  const int trial =
      body(get("/api/v1/trials?session=" + std::to_string(session))).at("items")[0].at("id");
  const json raw = body(get("/api/v1/trials/" + std::to_string(trial) + "/samples"));
  const json bs =
      body(get("/api/v1/trials/" + std::to_string(trial) + "/samples?boresighted=true"));
  EXPECT_TRUE(bs.at("boresighted").get<bool>());
  // Identity boresight: segments are the normalised raw samples.
  EXPECT_NEAR(bs.at("quaternions")[5][3][1].get<double>(),
              raw.at("quaternions")[5][3][1].get<double>(), 1e-7);
  EXPECT_TRUE(body(get("/api/v1/sessions/" + std::to_string(session) + "/joints"))
                  .at("boresight")
                  .get<bool>());
}

TEST_F(Rest, TrialsAreAcceptedOrRejectedNeverRewritten) {
  import_fixture();
  const int trial = body(get("/api/v1/trials")).at("items")[0].at("id");
  const std::string url = "/api/v1/trials/" + std::to_string(trial);
  const auto rejected =
      client->Patch(url, auth("experimenter"), R"({"status": "rejected"})", "application/json");
  ASSERT_EQ(rejected->status, 200) << rejected->body;
  EXPECT_EQ(body(rejected).at("status"), "rejected");
  EXPECT_EQ(
      client->Patch(url, auth("experimenter"), R"({"status": "recording"})", "application/json")
          ->status,
      422);
  EXPECT_EQ(client->Patch(url, auth("viewer"), R"({"status": "done"})", "application/json")->status,
            403);
  EXPECT_EQ(body(get(url + "/samples")).at("frames"), 40);  // the samples are still there
}

}  // namespace
}  // namespace handlab::server
