#pragma once
// The HTTP server. http.cpp is the one file that includes httplib.h.
#include <handlab/storage/database.h>

#include <functional>
#include <memory>
#include <string>

namespace handlab::server {

struct HttpConfig {
  std::string bind = "127.0.0.1";
  int port = 8080;      // 0: any free port (see HttpServer::port)
  int threads = 8;      // request handler pool size
  std::string web_dir;  // static files served at /, empty for none
};

// Serves the REST API under /api/v1, /healthz and the static web pages.
// Threading: handlers run on the server's pool; the database connection is shared under a mutex.
class HttpServer {
 public:
  HttpServer(HttpConfig config, storage::Database db);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  // Binds the socket; throws std::runtime_error when it cannot. After this, port() is known.
  void bind();
  int port() const;
  // Serves until stop() is called from another thread (or a signal handler thread).
  void serve();
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace handlab::server
