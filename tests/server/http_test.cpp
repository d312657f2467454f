// The HTTP server on an ephemeral port, in-process and as the `handlab serve` command.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <handlab/api/auth.h>
#include <handlab/server/http.h>
#include <handlab/storage/database.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <nlohmann/json.hpp>
#include <string>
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

// Sends `request` as it is (no client library adding headers) and reads the answer's status
// line: what the server says before any body the request announced has come.
std::string status_line(int port, const std::string& request) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  timeval timeout{20, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  std::string answer;
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
      ::send(fd, request.data(), request.size(), 0) == static_cast<ssize_t>(request.size())) {
    char buf[4096];
    for (ssize_t n;
         answer.find("\r\n") == std::string::npos && (n = ::recv(fd, buf, sizeof buf, 0)) > 0;)
      answer.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  return answer.substr(0, answer.find("\r\n"));
}

TEST(Http, APostWithoutABodyIsHandledAtOnceAndAnUploadIsRefusedBeforeItIsRead) {
  test::TempDir dir;
  const HttpConfig config = config_for(dir);
  const std::string secret = "test-token-for-the-http-test-0123456789";
  {
    storage::Database db = storage::Database::open(config.db_path);
    api::create_token(db, "http-test", api::Role::admin, secret, "test");
  }
  test::RunningServer s(config);
  // `curl -X POST URL` sends no Content-Length: the route answers (here: no such job), rather
  // than the server waiting for a body until it times out and answering 400.
  EXPECT_EQ(status_line(s.port(),
                        "POST /api/v1/jobs/999/cancel HTTP/1.1\r\nHost: t\r\n"
                        "Authorization: Bearer " +
                            secret + "\r\n\r\n"),
            "HTTP/1.1 404 Not Found");
  // An upload with a wrong token is refused at once: its announced megabytes are never awaited.
  EXPECT_EQ(status_line(s.port(),
                        "POST /api/v1/imports HTTP/1.1\r\nHost: t\r\n"
                        "Authorization: Bearer not-a-token-of-this-server-0123456789\r\n"
                        "Content-Type: text/csv\r\nContent-Length: 400000\r\n\r\n"),
            "HTTP/1.1 401 Unauthorized");
  // A body that is there is read as before.
  httplib::Client c("127.0.0.1", s.port());
  const auto r = c.Post("/api/v1/participants", {{"Authorization", "Bearer " + secret}},
                        R"({"code": "P01"})", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 201) << r->body;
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
