#pragma once
// A server on a free loopback port for the scope of a test; always stopped.
#include <handlab/server/http.h>

#include <thread>

namespace handlab::test {

class RunningServer {
 public:
  explicit RunningServer(server::HttpConfig config) : server_(std::move(config)) {
    server_.bind();
    thread_ = std::thread([this] { server_.serve(); });
  }
  ~RunningServer() {
    server_.stop();
    thread_.join();
  }
  int port() const { return server_.port(); }

 private:
  server::HttpServer server_;
  std::thread thread_;
};

}  // namespace handlab::test
