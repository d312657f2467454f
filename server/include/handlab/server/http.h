#pragma once
// The HTTP server: api::Router behind cpp-httplib. http.cpp and its connections
// (http_connection.cpp) are the files that include httplib.h.
#include <cstdint>
#include <memory>
#include <string>

namespace handlab::server {

struct HttpConfig {
  std::string db_path;  // SQLite file; each handler thread opens its own connection to it
  std::string bind = "127.0.0.1";
  int port = 8080;            // 0: any free port (see HttpServer::port)
  int threads = 32;           // API requests handled at once; each open live stream holds one
  int max_connections = 512;  // open connections; more are answered 503 at once
  int header_timeout_s = 10;  // for a request's line and headers, in total
  double display_hz = 25.0;   // frames per second on the live streams
  int job_workers = 1;        // analysis jobs run at once; 0: none (handlab serve --no-worker)
  std::string web_dir;        // static files served at /, empty for none
  std::size_t max_body_bytes = 512u << 20;   // larger request bodies get 413
  std::uint64_t min_free_bytes = 64u << 20;  // kept free on the database's disk beside a trial
  std::string tls_cert, tls_key;             // PEM files: HTTPS when set (both, or neither)
};

// Serves the REST API (/api/v1, /healthz) and the static web pages, over HTTP or HTTPS.
class HttpServer {
 public:
  // Opens (and migrates) the database once, seeds the default protocol. Throws StorageError.
  explicit HttpServer(HttpConfig config);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  // Binds the socket; throws std::runtime_error when it cannot. After this, port() is known.
  void bind();
  int port() const;
  // Serves until stop() is called from another thread.
  void serve();
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace handlab::server
