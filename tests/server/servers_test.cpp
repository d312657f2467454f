// Issue 18 item 3: several servers on one PostgreSQL database. A tracker is held by one server
// at a time; another asked to record on it, or for the live stream of a session it serves,
// answers 409 naming the holder, until the holder lets it go or dies.
#include <gtest/gtest.h>
#include <handlab/api/auth.h>
#include <handlab/storage/database.h>
#include <httplib.h>

#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "child_process.h"
#include "test_data.h"
#include "test_database.h"

namespace handlab::server {
namespace {

using nlohmann::json;

constexpr const char* kToken = "test-token-for-the-admin-role-0123456789ab";

struct Server {
  test::ChildProcess process;
  int port;
  httplib::Client client;
  explicit Server(const std::string& db)
      : process({"serve", "--db", db, "--port", "0", "--no-worker"}),
        port(test::port_of(process.first_line())),
        client("127.0.0.1", port) {
    client.set_default_headers({{"Authorization", "Bearer " + std::string(kToken)}});
  }
  httplib::Result post(const std::string& path, const json& body) {
    return client.Post(path, body.dump(), "application/json");
  }
};

TEST(Servers, ATrackerIsHeldByOneServerAndTheOthersNameItUntilItLetsGoOrDies) {
  if (!test::postgres_host()) GTEST_SKIP() << "runs under tests/support/with_postgres";
  test::TempDir dir;
  const std::string db = test::shared_database(dir / "h.sqlite");
  {
    storage::Database d = storage::Database::open(db);
    api::create_token(d, "lab-admin", api::Role::admin, kToken, "test");
  }
  auto a = std::make_unique<Server>(db);
  Server b(db);
  ASSERT_EQ(
      a->client.Put("/api/v1/trackers/glove", R"({"kind": "network"})", "application/json")->status,
      200);
  std::vector<int> sessions;
  for (const char* code : {"P01", "P02"}) {
    const auto p = a->post("/api/v1/participants", {{"code", code}});
    ASSERT_EQ(p->status, 201) << p->body;
    const auto s = b.post("/api/v1/sessions", {{"participant_id", json::parse(p->body).at("id")},
                                               {"tracker", "glove"}});
    ASSERT_EQ(s->status, 201) << s->body;
    sessions.push_back(json::parse(s->body).at("id"));
  }

  const auto connect = [](Server& s, int session) {
    return s.post("/api/v1/trackers/glove/connect", {{"session", session}});
  };
  const auto on_a = connect(*a, sessions[0]);
  ASSERT_EQ(on_a->status, 200) << on_a->body;
  const std::string holder = ":" + std::to_string(a->port) + " (pid ";
  const auto refused = connect(b, sessions[1]);
  ASSERT_EQ(refused->status, 409) << refused->body;
  EXPECT_NE(json::parse(refused->body).at("detail").get<std::string>().find(holder),
            std::string::npos)
      << refused->body;
  const auto live = b.client.Get("/api/v1/sessions/" + std::to_string(sessions[0]) + "/live");
  ASSERT_EQ(live->status, 409) << live->body;
  EXPECT_NE(live->body.find(holder), std::string::npos) << live->body;
  const json listed = json::parse(b.client.Get("/api/v1/trackers/glove")->body);
  ASSERT_EQ(listed.at("held_elsewhere").size(), 1u) << listed;
  EXPECT_EQ(listed.at("state"), "held_elsewhere");
  EXPECT_EQ(listed.at("held_elsewhere")[0].at("key"), "glove");
  EXPECT_NE(listed.at("held_elsewhere")[0].at("holder").get<std::string>().find(holder),
            std::string::npos);
  EXPECT_TRUE(
      json::parse(a->client.Get("/api/v1/trackers/glove")->body).at("held_elsewhere").empty())
      << "its own hold is not elsewhere";

  // Only its holder closes it.
  const auto not_here = b.client.Post("/api/v1/trackers/glove/disconnect");
  ASSERT_EQ(not_here->status, 409) << not_here->body;
  EXPECT_NE(not_here->body.find(holder), std::string::npos) << not_here->body;

  // Let go: the other server takes it, and the first is refused in turn.
  ASSERT_EQ(a->client.Post("/api/v1/trackers/glove/disconnect")->status, 200);
  ASSERT_EQ(connect(b, sessions[1])->status, 200);
  EXPECT_EQ(connect(*a, sessions[0])->status, 409);
  ASSERT_EQ(b.client.Post("/api/v1/trackers/glove/disconnect")->status, 200);

  // A server that dies lets go with its connection.
  ASSERT_EQ(connect(*a, sessions[0])->status, 200);
  a.reset();  // SIGKILL; its database session ends a moment later
  auto after = connect(b, sessions[1]);
  for (int i = 0; i < 100 && after->status == 409; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    after = connect(b, sessions[1]);
  }
  EXPECT_EQ(after->status, 200) << after->body;
}

}  // namespace
}  // namespace handlab::server
