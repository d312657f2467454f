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

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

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
  // Issue 19: every answer names its request, a problem document too (the server's log lines
  // about it do: tests/api/log_test.cpp).
  const std::string id = r->get_header_value("X-Request-Id");
  EXPECT_EQ(id.size(), 16u) << id;
  EXPECT_EQ(nlohmann::json::parse(r->body).at("request_id"), id);
  const auto again = c.Get("/api/v1/nothing-here");
  EXPECT_NE(again->get_header_value("X-Request-Id"), id) << "one id a request";
  EXPECT_EQ(c.Get("/healthz")->get_header_value("X-Request-Id").size(), 16u);
}

// A loopback connection to `port` with 20 s timeouts, or -1.
int connect_to(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  timeval timeout{20, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &timeout, sizeof timeout);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) return fd;
  ::close(fd);
  return -1;
}

void send_all(int fd, std::string_view data) {
  while (!data.empty()) {
    const ssize_t n = ::send(fd, data.data(), data.size(), MSG_NOSIGNAL);
    if (n <= 0) return;  // the server ended the connection
    data.remove_prefix(static_cast<std::size_t>(n));
  }
}

// Reads from `fd` until `done(answer)` or the end of the connection.
std::string receive(int fd, const std::function<bool(const std::string&)>& done) {
  std::string answer;
  char buf[4096];
  for (ssize_t n; !done(answer) && (n = ::recv(fd, buf, sizeof buf, 0)) > 0;)
    answer.append(buf, static_cast<std::size_t>(n));
  return answer;
}

// Sends `request` (and then `body`, from another thread, for as long as the server reads it) as
// it is, no client library adding headers, and reads the answer until `done` or the end of the
// connection: what the server says, whether or not it read the body.
std::string answer_to(
    int port, const std::string& request, const std::string& body = "",
    const std::function<bool(const std::string&)>& done = [](const std::string&) {
      return false;
    }) {
  const int fd = connect_to(port);
  if (fd < 0) return "";
  send_all(fd, request);
  std::thread sender([&] { send_all(fd, body); });
  std::string answer = receive(fd, done);
  ::shutdown(fd, SHUT_RDWR);
  sender.join();
  ::close(fd);
  return answer;
}

// The status line of the answer to `request` (and `body`).
std::string status_line(int port, const std::string& request, const std::string& body = "") {
  const std::string answer = answer_to(port, request, body, [](const std::string& a) {
    return a.find("\r\n") != std::string::npos;
  });
  return answer.substr(0, answer.find("\r\n"));
}

struct Answer {
  std::string status_line, headers, body;
};
// A whole answer to a GET of `target` (with `extra` header lines) on a connection closed after it.
Answer get(int port, const std::string& target, const std::string& extra = "") {
  const std::string a = answer_to(
      port, "GET " + target + " HTTP/1.1\r\nHost: t\r\nConnection: close\r\n" + extra + "\r\n");
  const auto line_end = a.find("\r\n"), head_end = a.find("\r\n\r\n");
  if (head_end == std::string::npos) return {a.substr(0, line_end), "", ""};
  return {a.substr(0, line_end), a.substr(line_end + 2, head_end - line_end),
          a.substr(head_end + 4)};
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

constexpr const char* kAdminSecret = "test-token-for-the-http-test-0123456789";
constexpr const char* kViewerSecret = "test-token-for-a-viewer-of-the-http-test";

HttpConfig config_with_tokens(const test::TempDir& dir) {
  HttpConfig config = config_for(dir);
  storage::Database db = storage::Database::open(config.db_path);
  api::create_token(db, "http-test", api::Role::admin, kAdminSecret, "test");
  api::create_token(db, "http-viewer", api::Role::viewer, kViewerSecret, "test");
  return config;
}

// Item 2 of issue 13: every route (not only /imports) decides from the headers alone, before it
// reads any of the body announced, by length or in chunks.
TEST(Http, EveryRouteRefusesFromTheHeadersBeforeReadingTheBody) {
  test::TempDir dir;
  test::RunningServer s(config_with_tokens(dir));
  const std::string json = "Content-Type: application/json\r\n";
  const std::string wrong = "Authorization: Bearer not-a-token-of-this-server-0123456789\r\n";
  for (const char* target :
       {"POST /api/v1/participants", "PUT /api/v1/participants/1", "PATCH /api/v1/sessions/1",
        "DELETE /api/v1/participants/1", "POST /api/v1/jobs", "POST /api/v1/sessions/1/stream"}) {
    SCOPED_TRACE(target);
    const std::string line = std::string(target) + " HTTP/1.1\r\nHost: t\r\n";
    EXPECT_EQ(status_line(s.port(), line + wrong + json + "Content-Length: 400000\r\n\r\n"),
              "HTTP/1.1 401 Unauthorized");
    EXPECT_EQ(status_line(s.port(), line + json + "Transfer-Encoding: chunked\r\n\r\n"),
              "HTTP/1.1 401 Unauthorized");
    EXPECT_EQ(status_line(s.port(), line + "Authorization: Bearer " + kViewerSecret + "\r\n" +
                                        json + "Content-Length: 400000\r\n\r\n"),
              "HTTP/1.1 403 Forbidden");
  }
  // curl's large uploads ask before sending: they are told the refusal, not to go ahead.
  EXPECT_EQ(status_line(s.port(), "POST /api/v1/imports HTTP/1.1\r\nHost: t\r\n" + wrong +
                                      "Content-Type: text/csv\r\nContent-Length: 400000\r\n"
                                      "Expect: 100-continue\r\n\r\n"),
            "HTTP/1.1 401 Unauthorized");
  // A length over the route's limit is refused as it is announced (JSON routes take 1 MiB).
  EXPECT_EQ(status_line(s.port(),
                        "POST /api/v1/participants HTTP/1.1\r\nHost: t\r\n"
                        "Authorization: Bearer " +
                            std::string(kAdminSecret) + "\r\n" + json +
                            "Content-Length: 2000000\r\n\r\n"),
            "HTTP/1.1 413 Payload Too Large");
  // A refusal from the headers names its own request (the id in its header and its document).
  httplib::Client c("127.0.0.1", s.port());
  for (int i = 0; i < 2; ++i) {
    const auto r =
        c.Post("/api/v1/participants", {{"Authorization", std::string("Bearer ") + kViewerSecret}},
               R"({"code": "P01"})", "application/json");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 403);
    EXPECT_EQ(nlohmann::json::parse(r->body).value("request_id", ""),
              r->get_header_value("X-Request-Id"));
  }
  // No route outside the API takes a body.
  EXPECT_EQ(status_line(s.port(),
                        "POST /index.html HTTP/1.1\r\nHost: t\r\n"
                        "Transfer-Encoding: chunked\r\n\r\n"),
            "HTTP/1.1 404 Not Found");
}

std::string chunked(const std::string& body) {
  std::string out;
  for (std::size_t i = 0; i < body.size(); i += 65536) {
    const std::string piece = body.substr(i, 65536);
    char size[32];
    std::snprintf(size, sizeof size, "%zx\r\n", piece.size());
    out += size + piece + "\r\n";
  }
  return out + "0\r\n\r\n";
}

template <class Compressor>
std::string compressed(const std::string& body) {
  std::string out;
  Compressor c;
  c.compress(body.data(), body.size(), true, [&out](const char* data, std::size_t n) {
    out.append(data, n);
    return true;
  });
  return out;
}

// Item 2 of issue 13: the body limit holds for chunked bodies and for what gzip, deflate and br
// inflate to, as the route gets it.
TEST(Http, ChunkedAndCompressedBodiesAreCutAtTheLimit) {
  test::TempDir dir;
  HttpConfig config = config_with_tokens(dir);
  config.max_body_bytes = 2u << 20;  // uploads; JSON routes take 1 MiB
  test::RunningServer s(config);
  std::string empties = "[";  // a viewer's 3 MiB of [[],[],…] (each takes ~30× in memory)
  while (empties.size() < (3u << 20)) empties += "[],";
  empties += "[]]";
  const std::string viewer = std::string("POST /api/v1/hand-points HTTP/1.1\r\nHost: t\r\n") +
                             "Authorization: Bearer " + kViewerSecret +
                             "\r\nContent-Type: application/json\r\n";
  EXPECT_EQ(status_line(s.port(), viewer + "Transfer-Encoding: chunked\r\n\r\n", chunked(empties)),
            "HTTP/1.1 413 Payload Too Large");

  const std::string upload = std::string("POST /api/v1/imports HTTP/1.1\r\nHost: t\r\n") +
                             "Authorization: Bearer " + kAdminSecret +
                             "\r\nContent-Type: text/csv\r\n";
  EXPECT_EQ(status_line(s.port(), upload + "Transfer-Encoding: chunked\r\n\r\n",
                        chunked(std::string(3u << 20, 'x'))),
            "HTTP/1.1 413 Payload Too Large");

  const std::string bomb(8u << 20, ' ');  // 8 MiB of spaces inflate from a few KiB
  for (const auto& [encoding, body] :
       {std::pair{"gzip", compressed<httplib::detail::gzip_compressor>(bomb)},
        std::pair{"deflate", compressed<httplib::detail::gzip_compressor>(bomb)},
        std::pair{"br", compressed<httplib::detail::brotli_compressor>(bomb)}}) {
    SCOPED_TRACE(encoding);
    ASSERT_LT(body.size(), 1u << 20);
    const std::string head = "Content-Encoding: " + std::string(encoding) +
                             "\r\nContent-Length: " + std::to_string(body.size()) + "\r\n\r\n";
    EXPECT_EQ(status_line(s.port(), viewer + head, body), "HTTP/1.1 413 Payload Too Large");
    EXPECT_EQ(status_line(s.port(), upload + head, body), "HTTP/1.1 413 Payload Too Large");
  }
  // A compressed body within the limit is taken as it was before compression.
  const std::string participant = compressed<httplib::detail::gzip_compressor>(R"({"code":"P7"})");
  const std::string created = answer_to(
      s.port(),
      std::string("POST /api/v1/participants HTTP/1.1\r\nHost: t\r\nConnection: close\r\n") +
          "Authorization: Bearer " + kAdminSecret +
          "\r\nContent-Type: application/json\r\nContent-Encoding: gzip\r\nContent-Length: " +
          std::to_string(participant.size()) + "\r\n\r\n" + participant);
  EXPECT_EQ(created.substr(0, created.find("\r\n")), "HTTP/1.1 201 Created") << created;
  EXPECT_NE(created.find(R"("code":"P7")"), std::string::npos) << created;
}

// Item 3 of issue 13: a client that sends its headers slowly is cut off at their deadline,
// however often it sends a line.
// From review: a method httplib parses beyond the served ones (PRI, whose body it would read
// whole) is refused from its headers; a chunk-size line that never ends is cut at the body's
// limit on the wire; a body a route refused before reading is never taken for the next request.
TEST(Http, OddMethodsEndlessChunkLinesAndUnreadBodiesAreRefused) {
  test::TempDir dir;
  test::RunningServer s(config_with_tokens(dir));
  EXPECT_EQ(status_line(s.port(),
                        "PRI /index.html HTTP/1.1\r\nHost: t\r\nTransfer-Encoding: chunked\r\n\r\n",
                        chunked(std::string(8u << 20, 'x'))),
            "HTTP/1.1 405 Method Not Allowed");
  EXPECT_EQ(status_line(s.port(),
                        std::string("POST /api/v1/hand-points HTTP/1.1\r\nHost: t\r\n") +
                            "Authorization: Bearer " + kViewerSecret +
                            "\r\nContent-Type: application/json\r\n"
                            "Transfer-Encoding: chunked\r\n\r\n",
                        std::string(8u << 20, 'f')),
            "HTTP/1.1 413 Payload Too Large");
  // The stream of a session that does not exist is refused before its body is read: the body,
  // here a request of its own, gets no answer.
  const std::string smuggled = "GET /api/v1/version HTTP/1.1\r\nHost: t\r\n\r\n";
  const std::string all = answer_to(
      s.port(), "POST /api/v1/sessions/999/stream HTTP/1.1\r\nHost: t\r\nAuthorization: Bearer " +
                    std::string(kAdminSecret) +
                    "\r\nContent-Type: application/x-ndjson\r\nContent-Length: " +
                    std::to_string(smuggled.size()) + "\r\n\r\n" + smuggled);
  EXPECT_EQ(all.substr(0, all.find("\r\n")), "HTTP/1.1 404 Not Found") << all;
  EXPECT_EQ(all.find("HTTP/1.1", 1), std::string::npos) << all;
  httplib::Client c("127.0.0.1", s.port());
  const auto health = c.Get("/healthz");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
}

// From the browser test: answers are compressed with gzip, never with httplib's Brotli at its
// best quality, which took 2 s for three.js (1.4 MB) and so delayed the cue screen.
TEST(Http, AnswersAreGzippedNotBrotliCompressed) {
  test::TempDir dir;
  test::RunningServer s(config_with_tokens(dir));
  const Answer version = get(s.port(), "/api/v1/version", "Accept-Encoding: gzip, deflate, br\r\n");
  EXPECT_EQ(version.status_line, "HTTP/1.1 200 OK");
  EXPECT_NE(version.headers.find("Content-Encoding: gzip"), std::string::npos) << version.headers;
  const Answer only_br = get(s.port(), "/api/v1/version", "Accept-Encoding: br\r\n");
  EXPECT_EQ(only_br.headers.find("Content-Encoding"), std::string::npos) << only_br.headers;
  EXPECT_EQ(nlohmann::json::parse(only_br.body).at("name"), "handlab");
}

TEST(Http, HeadersHaveATotalDeadline) {
  test::TempDir dir;
  HttpConfig config = config_for(dir);
  config.header_timeout_s = 1;
  test::RunningServer s(config);
  const int fd = connect_to(s.port());
  ASSERT_GE(fd, 0);
  send_all(fd, "GET /healthz HTTP/1.1\r\nHost: t\r\n");
  const auto start = std::chrono::steady_clock::now();
  bool ended = false;
  while (!ended && std::chrono::steady_clock::now() - start < std::chrono::seconds(4)) {
    send_all(fd, "X-Slow: 1\r\n");
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    char c;
    const ssize_t n = ::recv(fd, &c, 1, MSG_DONTWAIT);
    ended = n == 0 || (n > 0 && c == 'H') || (n < 0 && errno != EAGAIN);
  }
  const auto took = std::chrono::steady_clock::now() - start;
  ::close(fd);
  EXPECT_TRUE(ended);
  EXPECT_LT(took, std::chrono::seconds(3));
}

// Item 3 of issue 13: headers have a size cap as a whole (httplib caps each line only).
TEST(Http, ManyHeadersAreRefused) {
  test::TempDir dir;
  test::RunningServer s(config_for(dir));
  std::string headers;
  while (headers.size() < (200u << 10)) headers += "X-Many: 1\r\n";
  EXPECT_EQ(status_line(s.port(), "GET /healthz HTTP/1.1\r\nHost: t\r\n" + headers + "\r\n"),
            "HTTP/1.1 400 Bad Request");
  httplib::Client c("127.0.0.1", s.port());
  const auto r = c.Get("/healthz");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
}

// Item 3 of issue 13: connections over --max-connections are told 503 at once; those open are
// served as before.
TEST(Http, ConnectionsOverTheCapAreAnswered503) {
  test::TempDir dir;
  HttpConfig config = config_for(dir);
  config.max_connections = 3;
  test::RunningServer s(config);
  std::vector<int> idle;
  for (int i = 0; i < 3; ++i) idle.push_back(connect_to(s.port()));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // all three accepted
  EXPECT_EQ(status_line(s.port(), "GET /healthz HTTP/1.1\r\nHost: t\r\n\r\n"),
            "HTTP/1.1 503 Service Unavailable");
  send_all(idle[0], "GET /healthz HTTP/1.1\r\nHost: t\r\nConnection: close\r\n\r\n");
  const std::string answer = receive(idle[0], [](const std::string&) { return false; });
  EXPECT_EQ(answer.substr(0, answer.find("\r\n")), "HTTP/1.1 200 OK");
  for (int fd : idle) ::close(fd);
}

#if defined(NDEBUG) && !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
// Item 3 of issue 13, measured (Release only): 200 idle sockets and 20 clients sending a header
// line every 2 s hold no request handler: /healthz answers in under 100 ms beside them.
TEST(Http, HealthzAnswersQuicklyBesideIdleAndSlowClients) {
  test::TempDir dir;
  HttpConfig config = config_for(dir);
  config.threads = 4;
  test::RunningServer s(config);
  std::vector<int> idle, slow;
  for (int i = 0; i < 200; ++i) idle.push_back(connect_to(s.port()));
  for (int i = 0; i < 20; ++i) {
    slow.push_back(connect_to(s.port()));
    send_all(slow.back(), "GET /healthz HTTP/1.1\r\nHost: t\r\n");
  }
  std::this_thread::sleep_for(std::chrono::seconds(1));  // all accepted (one at a time)
  std::atomic<bool> done{false};
  std::thread slowloris([&] {
    while (!done) {
      for (int fd : slow) send_all(fd, "X-Slow: 1\r\n");
      for (int i = 0; i < 20 && !done; ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
  std::chrono::duration<double, std::milli> slowest{0};
  for (int i = 0; i < 20; ++i) {
    const auto start = std::chrono::steady_clock::now();
    httplib::Client c("127.0.0.1", s.port());
    const auto r = c.Get("/healthz");
    slowest = std::max(slowest, std::chrono::duration<double, std::milli>(
                                    std::chrono::steady_clock::now() - start));
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  char c;  // the idle sockets were open all along (the server ends them after 5 s)
  EXPECT_EQ(::recv(idle.back(), &c, 1, MSG_DONTWAIT), -1);
  EXPECT_EQ(errno, EAGAIN);
  done = true;
  slowloris.join();
  for (int fd : idle) ::close(fd);
  for (int fd : slow) ::close(fd);
  std::cout << "slowest /healthz beside 200 idle and 20 slow clients: " << slowest.count()
            << " ms\n";
  EXPECT_LT(slowest.count(), 100.0);
}
#endif

// Item 13 of issue 13: an upload's spool file has no name while it is read (nor after), so a
// kill -9 leaves nothing in the temporary directory.
TEST(Http, AnUploadSpoolHasNoNameInTheTemporaryDirectory) {
  test::TempDir dir, tmp;
  const char* old_tmpdir = std::getenv("TMPDIR");
  const std::string saved = old_tmpdir ? old_tmpdir : "";
  ::setenv("TMPDIR", tmp.path().c_str(), 1);
  {
    test::RunningServer s(config_with_tokens(dir));
    const std::string csv =
        test::read_file(test::data_path("vectors/pipeline_small/recording.long.csv"));
    const int fd = connect_to(s.port());
    ASSERT_GE(fd, 0);
    send_all(fd, std::string("POST /api/v1/imports HTTP/1.1\r\nHost: t\r\nConnection: close\r\n") +
                     "Authorization: Bearer " + kAdminSecret +
                     "\r\nContent-Type: text/csv\r\nContent-Length: " + std::to_string(csv.size()) +
                     "\r\n\r\n" + csv.substr(0, csv.size() / 2));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the upload is being spooled
    EXPECT_TRUE(std::filesystem::is_empty(tmp.path()));
    send_all(fd, csv.substr(csv.size() / 2));
    const std::string answer = receive(fd, [](const std::string&) { return false; });
    ::close(fd);
    EXPECT_EQ(answer.substr(0, answer.find("\r\n")), "HTTP/1.1 201 Created") << answer;
    EXPECT_TRUE(std::filesystem::is_empty(tmp.path()));
  }
  if (old_tmpdir)
    ::setenv("TMPDIR", saved.c_str(), 1);
  else
    ::unsetenv("TMPDIR");
}

// Item 7 of issue 13: a static file answers one range at most (many are answered with the whole
// file once); an API answer ignores Range.
TEST(Http, RangesAreOneAtMostOnFilesAndNoneOnTheApi) {
  test::TempDir web;
  std::string script;
  for (int i = 0; i < 100; ++i) script += "// line " + std::to_string(i) + "\n";
  test::write_file(web / "app.js", script);
  test::RunningServer s(config_for(web, web.path().string()));
  const Answer one = get(s.port(), "/app.js", "Range: bytes=0-6\r\n");
  EXPECT_EQ(one.status_line, "HTTP/1.1 206 Partial Content");
  EXPECT_EQ(one.body, script.substr(0, 7));
  std::string ranges = "Range: bytes=0-";
  for (int i = 0; i < 2000; ++i) ranges += ",0-";
  const Answer many = get(s.port(), "/app.js", ranges + "\r\n");
  EXPECT_EQ(many.status_line, "HTTP/1.1 200 OK");
  EXPECT_EQ(many.body, script);
  const Answer api = get(s.port(), "/api/v1/version", "Range: bytes=0-5\r\n");
  EXPECT_EQ(api.status_line, "HTTP/1.1 200 OK");
  EXPECT_NO_THROW(nlohmann::json::parse(api.body)) << api.body;
}

// Item 16 of issue 13: no path with a control byte (%00 included) is served; only the files a
// browser loads are, not web/'s tests, npm files or dot files; API answers are not sniffed or
// cached; a token with a byte outside the token alphabet is no token.
TEST(Http, OnlyTheFrontEndIsServedAndApiAnswersCarrySecurityHeaders) {
  test::TempDir web;
  for (const char* sub : {"js", "tests/unit", "node_modules/x"})
    std::filesystem::create_directories(web / sub);
  test::write_file(web / "index.html", "<!doctype html><title>t</title>");
  test::write_file(web / "js" / "app.js", "export {};");
  test::write_file(web / "tests" / "e2e.mjs", "secret test");
  test::write_file(web / "tests" / "unit" / "a.test.mjs", "secret test");
  test::write_file(web / "package.json", "{}");
  test::write_file(web / "package-lock.json", "{}");
  test::write_file(web / "node_modules" / "x" / "index.js", "library");
  test::write_file(web / ".env", "secret");
  HttpConfig config = config_with_tokens(web);
  config.web_dir = web.path().string();
  test::RunningServer s(config);

  const Answer nul = get(s.port(), "/index.html%00.png");
  EXPECT_EQ(nul.status_line, "HTTP/1.1 400 Bad Request");
  EXPECT_EQ(nul.headers.find("image/png"), std::string::npos) << nul.headers;
  EXPECT_EQ(get(s.port(), "/index.html%0a").status_line, "HTTP/1.1 400 Bad Request");
  for (const char* hidden :
       {"/tests/e2e.mjs", "/tests/unit/a.test.mjs", "/package.json", "/package-lock.json",
        "/node_modules/x/index.js", "/.env", "/js/../tests/e2e.mjs"}) {
    SCOPED_TRACE(hidden);
    const Answer a = get(s.port(), hidden);
    EXPECT_EQ(a.status_line, "HTTP/1.1 404 Not Found");
    EXPECT_EQ(a.body.find("secret"), std::string::npos);
  }
  EXPECT_EQ(get(s.port(), "/").status_line, "HTTP/1.1 200 OK");
  EXPECT_EQ(get(s.port(), "/js/app.js").status_line, "HTTP/1.1 200 OK");

  for (const char* target : {"/healthz", "/api/v1/schemas", "/api/v1/nothing"}) {
    SCOPED_TRACE(target);
    const Answer a = get(s.port(), target);
    EXPECT_NE(a.headers.find("X-Content-Type-Options: nosniff"), std::string::npos) << a.headers;
    EXPECT_NE(a.headers.find("Cache-Control: no-store"), std::string::npos) << a.headers;
  }

  const std::string bearer = std::string("Authorization: Bearer ") + kAdminSecret;
  EXPECT_EQ(get(s.port(), "/api/v1/schemas", bearer + "\r\n").status_line, "HTTP/1.1 200 OK");
  for (const std::string& junk : {std::string("\0junk", 5), std::string("%00junk"),
                                  std::string(" junk"), std::string("\x01")}) {
    SCOPED_TRACE(junk);
    EXPECT_EQ(get(s.port(), "/api/v1/schemas", bearer + junk + "\r\n").status_line,
              "HTTP/1.1 401 Unauthorized");
  }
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

// Issue 19: the web pages' default is found beside the executable. The build's serves the
// source's web/ (through build/…/share/handlab/web); a copy laid out as installed (bin/handlab,
// share/handlab/web) serves its own; --web names another directory.
std::string served_page(const std::vector<std::string>& args, const std::string& binary,
                        const std::string& path) {
  test::ChildProcess serve(args, binary);
  httplib::Client c("127.0.0.1", test::port_of(serve.first_line()));
  const auto r = c.Get(path);
  EXPECT_EQ(serve.stop(), 0);
  if (!r) return "no answer";
  return std::to_string(r->status) + " " + r->body;
}

TEST(Http, ServeFindsTheWebPagesBesideTheExecutableUnlessToldWhere) {
  test::TempDir dir;
  const std::string db = (dir / "h.sqlite").string();
  const std::vector<std::string> serve{"serve", "--port", "0", "--db", db, "--no-worker"};
  const std::string source_page =
      test::read_file(test::data_path("README.md").parent_path().parent_path().parent_path() /
                      "web" / "index.html");
  ASSERT_FALSE(source_page.empty());
  EXPECT_EQ(served_page(serve, HANDLAB_BINARY, "/index.html"), "200 " + source_page);

  const auto installed = dir / "prefix";
  std::filesystem::create_directories(installed / "bin");
  std::filesystem::create_directories(installed / "share" / "handlab" / "web");
  std::filesystem::copy_file(HANDLAB_BINARY, installed / "bin" / "handlab");
  test::write_file(installed / "share" / "handlab" / "web" / "index.html", "installed pages");
  EXPECT_EQ(served_page(serve, (installed / "bin" / "handlab").string(), "/index.html"),
            "200 installed pages");

  std::filesystem::create_directories(dir / "other");
  test::write_file(dir / "other" / "index.html", "other pages");
  std::vector<std::string> told = serve;
  told.insert(told.end(), {"--web", (dir / "other").string()});
  EXPECT_EQ(served_page(told, (installed / "bin" / "handlab").string(), "/index.html"),
            "200 other pages");
  EXPECT_EQ(served_page(told, HANDLAB_BINARY, "/index.html"), "200 other pages");
}

// Issue 18 item 4: HTTPS between sites, with the server's certificate and key (PEM). A client
// that trusts the certificate is answered, bodies both ways; plain HTTP on that port is told to
// use https://, and a connection that never says hello is ended after the headers' deadline.
TEST(Http, ServesHttpsWithItsCertificateAndEndsASilentHandshake) {
  test::TempDir dir;
  HttpConfig config = config_with_tokens(dir);
  config.tls_cert = test::data_path("tls/localhost.crt").string();
  config.tls_key = test::data_path("tls/localhost.key").string();
  config.header_timeout_s = 1;
  test::RunningServer s(config);
  httplib::SSLClient c("127.0.0.1", s.port());
  c.set_ca_cert_path(config.tls_cert.c_str());
  c.enable_server_certificate_verification(true);
  const auto health = c.Get("/healthz");
  ASSERT_TRUE(health) << httplib::to_string(health.error());
  EXPECT_EQ(health->status, 200);
  const httplib::Headers auth{{"Authorization", std::string("Bearer ") + kAdminSecret}};
  const std::string notes(10000, 'n');  // more than a read's buffer
  const auto created =
      c.Post("/api/v1/participants", auth, R"({"code": "P01", "notes": ")" + notes + R"("})",
             "application/json");
  ASSERT_TRUE(created);
  ASSERT_EQ(created->status, 201) << created->body;
  const auto read = c.Get("/api/v1/participants", auth);
  ASSERT_TRUE(read);
  EXPECT_EQ(nlohmann::json::parse(read->body).at("items")[0].at("notes"), notes);
  const auto document = c.Get("/api/v1/openapi.json");  // many TLS records
  ASSERT_TRUE(document);
  EXPECT_GT(document->body.size(), 100000u);
  EXPECT_EQ(nlohmann::json::parse(document->body).at("openapi"), "3.1.0");

  httplib::Client plain("127.0.0.1", s.port());
  const auto refused = plain.Get("/healthz");
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 400);
  EXPECT_EQ(refused->body, "this server speaks HTTPS: use https://\n");

  // Silent from the start, or after the first bytes of a hello: ended within the deadline.
  for (const std::string& said : {std::string(), std::string("\x16\x03\x01", 3)}) {
    const int fd = connect_to(s.port());
    ASSERT_GE(fd, 0);
    ASSERT_EQ(::send(fd, said.data(), said.size(), 0), static_cast<ssize_t>(said.size()));
    const auto since = std::chrono::steady_clock::now();
    char byte;
    EXPECT_LE(::recv(fd, &byte, 1, 0), 0);
    EXPECT_LT(std::chrono::steady_clock::now() - since, std::chrono::seconds(5));
    ::close(fd);
  }
  EXPECT_EQ(c.Get("/healthz")->status, 200);  // still serving
}

TEST(Http, AMissingCertificateOrAKeyThatIsNotOneIsRefusedByName) {
  test::TempDir dir;
  HttpConfig config = config_for(dir);
  config.tls_cert = (dir / "none.crt").string();
  config.tls_key = test::data_path("tls/localhost.key").string();
  try {
    HttpServer server(config);
    FAIL() << "served";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("--tls-cert " + config.tls_cert), std::string::npos)
        << e.what();
  }
  config.tls_cert = test::data_path("tls/localhost.crt").string();
  // A certificate, not a key; and an encrypted key, refused rather than asked for on a terminal.
  for (const char* key : {"tls/localhost.crt", "tls/localhost.encrypted.key"}) {
    config.tls_key = test::data_path(key).string();
    try {
      HttpServer server(config);
      FAIL() << "served";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("--tls-key " + config.tls_key +
                                           ": not the unencrypted PEM private key"),
                std::string::npos)
          << e.what();
    }
  }
}

}  // namespace
}  // namespace handlab::server
