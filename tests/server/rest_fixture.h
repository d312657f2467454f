#pragma once
// A real server on an ephemeral port with a token per role, and a client, for REST tests.
#include <gtest/gtest.h>
#include <handlab/api/auth.h>
#include <httplib.h>

#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "contract.h"
#include "running_server.h"
#include "test_data.h"
#include "test_database.h"

namespace handlab::server {

class Rest : public ::testing::Test {
 protected:
  using json = nlohmann::json;
  test::TempDir dir;
  std::string db_path = test::shared_database(dir / "h.sqlite");  // the server's --db
  std::map<std::string, std::string> tokens;                      // role → token
  std::unique_ptr<test::RunningServer> server;
  std::unique_ptr<httplib::Client> client;

  virtual void configure(HttpConfig&) {}
  void SetUp() override {
    HttpConfig c;
    c.db_path = db_path;
    c.port = 0;
    c.threads = 4;
    c.max_body_bytes = 1 << 20;
    {
      storage::Database db = storage::Database::open(c.db_path);
      for (const char* role : {"viewer", "analyst", "experimenter", "admin"}) {
        tokens[role] = std::string("test-token-for-the-") + role + "-role-0123456789";
        api::create_token(db, std::string(role) + "-bot", *api::role_from_string(role),
                          tokens[role], "test");
      }
    }
    configure(c);
    server = std::make_unique<test::RunningServer>(c);
    client = std::make_unique<httplib::Client>("127.0.0.1", server->port());
    client->set_logger(test::check_answer);  // every answer against its declared contract
    // A whole session's joints under the sanitizers on a loaded machine takes more than the
    // default 5 s: a slow answer is not a wrong one.
    client->set_read_timeout(120);
  }

  httplib::Headers auth(const std::string& role) {
    return {{"Authorization", "Bearer " + tokens.at(role)}};
  }
  httplib::Result get(const std::string& path, const std::string& role = "admin") {
    return client->Get(path, auth(role));
  }
  httplib::Result post(const std::string& path, const std::string& body,
                       const std::string& role = "admin",
                       const std::string& type = "application/json") {
    return client->Post(path, auth(role), body, type);
  }
  json body(const httplib::Result& r) { return json::parse(r->body); }

  json create_participant(const std::string& code) {
    const auto r = post("/api/v1/participants", json{{"code", code}}.dump(), "experimenter");
    EXPECT_EQ(r->status, 201) << r->body;
    return body(r);
  }
  json import_fixture() {
    const auto r =
        post("/api/v1/imports",
             test::read_file(test::data_path("vectors/pipeline_small/recording.long.csv")),
             "experimenter", "text/csv");
    EXPECT_EQ(r->status, 201) << r->body;
    return body(r);
  }
};

}  // namespace handlab::server
