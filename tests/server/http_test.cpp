// The HTTP server on an ephemeral port, in-process and as the `handlab serve` command.
#include <gtest/gtest.h>
#include <handlab/server/http.h>
#include <handlab/storage/database.h>
#include <httplib.h>

#include <nlohmann/json.hpp>
#include <thread>

#include "child_process.h"
#include "running_server.h"
#include "test_data.h"

namespace handlab::server {
namespace {

HttpConfig config_for(const test::TempDir& dir, std::string web_dir = "") {
  HttpConfig c;
  c.db_path = (dir / "h.sqlite").string();
  c.port = 0;
  c.threads = 2;
  c.web_dir = std::move(web_dir);
  return c;
}

TEST(Http, HealthzAndVersionAnswerJson) {
  test::TempDir dir;
  test::RunningServer s(config_for(dir));
  httplib::Client c("127.0.0.1", s.port());
  const auto health = c.Get("/healthz");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
  EXPECT_EQ(health->get_header_value("Content-Type"), "application/json");
  EXPECT_EQ(nlohmann::json::parse(health->body).at("status"), "ok");

  const auto version = c.Get("/api/v1/version");
  ASSERT_TRUE(version);
  EXPECT_EQ(version->status, 200);
  const auto v = nlohmann::json::parse(version->body);
  EXPECT_EQ(v.at("name"), "handlab");
  EXPECT_EQ(v.at("schema_version"), storage::Database::latest_schema_version());
  EXPECT_FALSE(v.at("commit").get<std::string>().empty());
}

TEST(Http, UnknownRoutesAreProblemJson) {
  test::TempDir dir;
  test::RunningServer s(config_for(dir));
  httplib::Client c("127.0.0.1", s.port());
  const auto r = c.Get("/api/v1/nothing-here");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 404);
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/problem+json");
  EXPECT_EQ(nlohmann::json::parse(r->body).at("status"), 404);
}

TEST(Http, ServesStaticPages) {
  test::TempDir web;
  test::write_file(web / "index.html", "<!doctype html><title>t</title>");
  test::RunningServer s(config_for(web, web.path().string()));
  httplib::Client c("127.0.0.1", s.port());
  const auto r = c.Get("/");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_NE(r->body.find("<title>t</title>"), std::string::npos);
}

TEST(Http, PortInUseIsAClearError) {
  test::TempDir dir;
  test::RunningServer s(config_for(dir));
  HttpConfig c = config_for(dir);
  c.port = s.port();
  HttpServer second(c);
  EXPECT_THROW(second.bind(), std::runtime_error);
}

// `handlab serve --port 0`: prints where it listens, creates its database, stops on SIGTERM.
TEST(Http, ServeCommandStartsAnswersAndStopsOnSigterm) {
  test::TempDir dir;
  const std::string db = (dir / "sub" / "h.sqlite").string();
  test::ChildProcess serve({"serve", "--port", "0", "--db", db});
  const std::string& line = serve.first_line();
  const auto colon = line.rfind(':');
  ASSERT_NE(line.find("listening on http://127.0.0.1:"), std::string::npos) << line;
  const int port = std::stoi(line.substr(colon + 1));

  httplib::Client c("127.0.0.1", port);
  const auto r = c.Get("/healthz");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_TRUE(std::filesystem::exists(db));

  EXPECT_EQ(serve.stop(), 0);
}

}  // namespace
}  // namespace handlab::server
